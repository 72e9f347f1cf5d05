#!/usr/bin/env bash
# The issue-21 benchmark: `hsgnav bench make` (48 houses of four families, mixed household
# styles, surprise 0.2), the realistic detector, offline prior, 320x240, through the real
# services over Zenoh. Every set resumes (--resume): a set interrupted, or run in slices
# across sessions, continues where it stopped, valid only while the code it ran is the
# same (each episode line names its commit; the report lists them).
#   benchmarks/bench_issue21.sh [OUT_DIR] [quick|main|far|curve|all] [WORKERS] [EVAL ARGS...]
# quick: the 60-episode subset (hsg, greedy-semantic, fbe, oracle), OUT_DIR/quick
# main:  Table 1 on the 480 episodes, 500 steps, OUT_DIR/main (with issue 22's peers,
#        vlfm and apexnav: oracle, hsg, greedy-semantic, fbe, vlfm, apexnav)
# far:   the wings' 60 far episodes (d0 >= 15 m), 1000 steps, OUT_DIR/far (no oracle)
# curve: hsg, greedy-semantic, fbe on the surprise curve (the same 10 hallway houses at
#        surprise 0, 0.15, 0.3; 100 episodes each), OUT_DIR/curve/surprise_P
# Tables: OUT_DIR/<set>/report.md (python -m hsgnav.eval_report DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-runs/bench}"
what="${2:-quick}"
workers="${3:-2}"
export HSGNAV_SIM__WIDTH_PX=320 HSGNAV_SIM__HEIGHT_PX=240
hsgnav=.venv/bin/hsgnav
agents=(--run hsg=hsg --run greedy-semantic=greedy-semantic --run fbe=fbe)
peers=(--run vlfm=vlfm --run apexnav=apexnav)
run() {  # run DATA_DIR EPISODES MAX_STEPS OUT RUNS...
  local data=$1 episodes=$2 steps=$3 dest=$4
  shift 4
  $hsgnav eval --episodes "$data/$episodes" --scenes "$(dirname "$data/$episodes")/scenes" \
      --detector realistic --max-steps "$steps" --workers "$workers" --no-progress \
      --resume "$@" --out "$dest"
}
if [[ $what == quick ]]; then
  [ -f "$out/data-quick/bench.json" ] || $hsgnav bench make --quick --out "$out/data-quick"
  run "$out/data-quick" episodes.json.gz 500 "$out/quick" --run oracle=oracle "${agents[@]}" \
      "${@:4}"
  exit 0
fi
[ -f "$out/data/bench.json" ] || $hsgnav bench make --out "$out/data"
if [[ $what == main || $what == all ]]; then
  run "$out/data" episodes.json.gz 500 "$out/main" --run oracle=oracle "${agents[@]}" \
      "${peers[@]}" "${@:4}"
fi
if [[ $what == far || $what == all ]]; then
  run "$out/data" far.json.gz 1000 "$out/far" "${agents[@]}" "${@:4}"
fi
if [[ $what == curve || $what == all ]]; then
  for p in 0.00 0.15 0.30; do
    run "$out/data" "curve/surprise_$p/episodes.json.gz" 500 "$out/curve/surprise_$p" \
        "${agents[@]}" "${@:4}"
  done
fi
