#!/usr/bin/env bash
# FBE (perfect and noisy detection) and the oracle on the same ObjectNav benchmark:
# 10 generated houses (seed 100) x 5 episodes, through the real services over Zenoh.
#   benchmarks/bench_fbe.sh [OUT_DIR] [WIDTH_PX HEIGHT_PX]
# Results: OUT_DIR/results/{fbe_perfect,fbe_noisy,oracle}/{summary.md,episodes.jsonl,pictures}
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-runs/bench}"
export HSGNAV_SIM__WIDTH_PX="${2:-640}" HSGNAV_SIM__HEIGHT_PX="${3:-480}"
hsgnav=.venv/bin/hsgnav
[ -d "$out/scenes" ] || $hsgnav scenes generate --count 10 --seed 100 --style classic --surprise 0 --out "$out/scenes"
[ -f "$out/objectnav50.json.gz" ] || $hsgnav episodes generate --scenes "$out/scenes" \
    --per-scene 5 --seed 100 --out "$out/objectnav50.json.gz"
for run in "fbe perfect" "fbe noisy" "oracle noisy"; do
  set -- $run
  $hsgnav eval --episodes "$out/objectnav50.json.gz" --scenes "$out/scenes" --agent "$1" \
      --detector "$2" --out "$out/results" --no-progress
done
cat "$out"/results/*/summary.md
