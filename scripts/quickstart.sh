#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the quickstart scenario on the
# shipped model (assets/models/3dapnet-default.abck). Output: runs/quickstart/ (results.sqlite,
# report/report.html). Extra arguments go to `affordbench run` (e.g. --threads 1, --resume).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
BUILD_DIR=${AFFORDBENCH_BUILD_DIR:-build}
OUT=${AFFORDBENCH_QUICKSTART_OUT:-runs/quickstart}
if [ -e "$OUT/results.sqlite" ] && [[ " $* " != *" --resume "* ]]; then
  # A rerun starts afresh; the previous run is kept beside it.
  mv "$OUT" "$OUT.previous.$(date +%Y%m%d-%H%M%S)"
fi
"$BUILD_DIR/sim/affordbench" run scenarios/quickstart.yaml --out "$OUT" "$@"
