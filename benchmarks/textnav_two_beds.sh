#!/usr/bin/env bash
# issue 25's acceptance episodes (tests/data/textnav_two_beds.*: the described bed is the
# farther one), fbe and hsg with and without the check before the stop.
#   benchmarks/textnav_two_beds.sh [OUT]     (default runs/textnav_two_beds)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-runs/textnav_two_beds}"
rm -rf "$out" && mkdir -p "$out/scenes" && cp tests/data/textnav_two_beds.scene.json "$out/scenes/"
HSGNAV_SIM__WIDTH_PX=160 HSGNAV_SIM__HEIGHT_PX=120 .venv/bin/hsgnav eval \
  --episodes tests/data/textnav_two_beds.episodes.json --scenes "$out/scenes" \
  --detector perfect --max-steps 300 --no-progress --no-pictures --no-report \
  --run fbe=fbe --run fbe_nv=fbe:instance.verify=false \
  --run hsg=hsg --run hsg_nv=hsg:instance.verify=false --out "$out/out"
