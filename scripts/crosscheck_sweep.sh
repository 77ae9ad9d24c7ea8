#!/usr/bin/env bash
# The crosscheck agreement sweep (issue 11): our Bullet trial and the MuJoCo referee on the same
# grasps, in one `affordbench crosscheck` call, so that one summary covers them all:
#   - boxes: a 40 mm cube, a 60 x 30 x 20 mm block, and a knife handle's size
#     (16 x 100 x 13 mm) at 3 g and at 29 g (the light-object case);
#   - the real scans in $AFFORDBENCH_REAL_SCANS/dev/*.obj (a folder you provide: the project's
#     nine dev scans, sim/src/crosscheck/README.md), at the default density;
#   - every procedural category, two instances each (`run`'s seeds for --seed 1);
#   - N antipodal candidates per object from the dataset sampler, on the object's collision
#     hulls (pre-check collisions dropped); the default protocol.
# Prints the confusion matrix, the agreement with its Wilson interval, per-object figures and
# the disagreeing trials, and writes the JSON (sim/src/crosscheck/README.md explains it).
#
# Usage: scripts/crosscheck_sweep.sh [OUT.json [CANDIDATES [extra crosscheck options...]]]
#   e.g. scripts/crosscheck_sweep.sh runs/sweep.json 10 --mujoco swinging_links_collide=false
# Environment: AFFORDBENCH_BIN (default build/sim/affordbench), AFFORDBENCH_REAL_SCANS,
# THREADS (default 2).
set -euo pipefail
cd "$(dirname "$0")/.."

OUT=${1:-runs/crosscheck_sweep.json}
CANDIDATES=${2:-10}
shift $(( $# > 2 ? 2 : $# ))
BIN=${AFFORDBENCH_BIN:-build/sim/affordbench}
SCANS=${AFFORDBENCH_REAL_SCANS:-}
THREADS=${THREADS:-2}

if [ ! -x "$BIN" ]; then
  echo "crosscheck_sweep: $BIN not built (run scripts/setup.sh)" >&2
  exit 2
fi
objects=(
  --box "0.04 0.04 0.04" --box "0.06 0.03 0.02"
  --box "0.016 0.1 0.013 0.003" --box "0.016 0.1 0.013 0.029"
)
if [ -n "$SCANS" ] && compgen -G "$SCANS/dev/*.obj" >/dev/null; then
  for scan in "$SCANS"/dev/*.obj; do objects+=(--object "$scan"); done
else
  echo "crosscheck_sweep: no scans in \$AFFORDBENCH_REAL_SCANS/dev ('${SCANS}'); boxes and" \
       "procedural objects only" >&2
fi
for category in bottle bowl cup hammer kettle knife mug pan scissors screwdriver spatula; do
  objects+=(--generated "$category:2")
done
mkdir -p "$(dirname "$OUT")"
exec nice "$BIN" crosscheck "${objects[@]}" --candidates "$CANDIDATES" --seed 1 \
  --threads "$THREADS" --out "$OUT" "$@"
