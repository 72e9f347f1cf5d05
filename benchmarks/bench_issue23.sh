#!/usr/bin/env bash
# Issue 23's measurements on the issue-21 benchmark (the data of `hsgnav bench make`): the
# realistic detector, 320x240, through the real services, every set resumable (--resume).
#   benchmarks/bench_issue23.sh [OUT_DIR] [table3|curve] [WORKERS] [EVAL ARGS...]
# table3: hsg and its ablations on the main set, 500 steps, OUT_DIR/table3 (pass --limit N
#         to run the first N episodes; the families are round-robin, so any prefix has all):
#         hsg (the default, issue 23's model), no_evidence, h0 (H = 0), no_zones (L = 1),
#         uniform (the paper's uniform rollouts), one_ru (the model before issue 23: one r_u,
#         uniform rollouts, a decision every 10 steps), minilm (the MiniLM prior)
# curve:  the level x horizon curve, L in {1, 2} x H in {0..5}, on the far set (wings,
#         d0 >= 15 m), 1000 steps, OUT_DIR/curve (l2h3 is the default hsg)
# Tables: python -m hsgnav.eval_report OUT_DIR/<set>; benchmarks/eval_stats.py for pairs.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-runs/bench}"
what="${2:-table3}"
workers="${3:-2}"
export HSGNAV_SIM__WIDTH_PX=320 HSGNAV_SIM__HEIGHT_PX=240
hsgnav=.venv/bin/hsgnav
[ -f "$out/data/bench.json" ] || $hsgnav bench make --out "$out/data"
run() {  # run EPISODES MAX_STEPS OUT RUNS...
  local episodes=$1 steps=$2 dest=$3
  shift 3
  $hsgnav eval --episodes "$out/data/$episodes" --scenes "$out/data/scenes" \
      --detector realistic --max-steps "$steps" --workers "$workers" --no-progress \
      --resume "$@" --out "$dest"
}
h=planner.hsg
if [[ $what == table3 ]]; then
  run episodes.json.gz 500 "$out/table3" --run hsg=hsg \
      --run no_evidence=hsg:$h.evidence=false --run h0=hsg:$h.horizon=0 \
      --run no_zones=hsg:$h.levels=1 --run uniform=hsg:$h.rollout=uniform \
      --run one_ru=hsg:$h.unexplored=prior,$h.rollout=uniform,$h.replan=steps \
      --run minilm=hsg:prior=minilm "${@:4}"
elif [[ $what == curve ]]; then
  runs=()
  for level in 1 2; do
    for horizon in 0 1 2 3 4 5; do
      runs+=(--run "l${level}h${horizon}=hsg:$h.levels=$level,$h.horizon=$horizon")
    done
  done
  run far.json.gz 1000 "$out/curve" "${runs[@]}" "${@:4}"
else
  echo "bench_issue23.sh: unknown set '$what' (table3 or curve)" >&2
  exit 2
fi
