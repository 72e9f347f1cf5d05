#!/usr/bin/env bash
# The issue-6 evaluation: 24 generated houses (seed 200) x 10 ObjectNav episodes, noisy
# detection, offline prior, 320x240, through the real services over Zenoh.
#   benchmarks/bench_eval.sh [OUT_DIR] [main|ablation|curve|all] [WORKERS]
# main:     hsg, fbe, greedy-semantic and oracle on all 240 episodes (Tab. 1)
# ablation: full, H = 0, levels 1, no evidence on the first 60 episodes with d0 > 10 m (Tab. 3);
#           the full run doubles as the determinism check against the main hsg run
# curve:    levels {1, 2} x horizon {0..5} on the same 60 long episodes (Fig. 4)
# Tables and figures: OUT_DIR/{main,ablation,curve}/report.md (python -m hsgnav.eval_report DIR)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-runs/eval200}"
what="${2:-all}"
workers="${3:-1}"
export HSGNAV_SIM__WIDTH_PX=320 HSGNAV_SIM__HEIGHT_PX=240
hsgnav=.venv/bin/hsgnav
episodes="$out/objectnav240.json.gz"
[ -d "$out/scenes" ] || $hsgnav scenes generate --count 24 --seed 200 --out "$out/scenes"
[ -f "$episodes" ] || $hsgnav episodes generate --scenes "$out/scenes" --per-scene 10 \
    --seed 200 --out "$episodes"
common=(--episodes "$episodes" --scenes "$out/scenes" --workers "$workers" --no-progress)
if [[ $what == main || $what == all ]]; then
  $hsgnav eval "${common[@]}" --run hsg --run fbe --run greedy-semantic --run oracle \
      --out "$out/main"
fi
long=(--long-only --limit 60)
if [[ $what == ablation || $what == all ]]; then
  $hsgnav eval "${common[@]}" "${long[@]}" --run hsg_long=hsg --run h0=hsg:horizon=0 \
      --run l1=hsg:levels=1 --run noev=hsg:evidence=false --out "$out/ablation"
fi
if [[ $what == curve || $what == all ]]; then
  runs=()
  for l in 1 2; do for h in 0 1 2 3 4 5; do runs+=(--run "l${l}h${h}=hsg:levels=$l,horizon=$h"); done; done
  $hsgnav eval "${common[@]}" "${long[@]}" "${runs[@]}" --out "$out/curve"
fi
