#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the quickstart.
# Today the quickstart is one demo grasp trial (a 40 mm box grasped across its middle by the
# floating 2F-85); it becomes `affordbench run scenarios/quickstart.yaml` once the runner lands.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
BUILD_DIR=${AFFORDBENCH_BUILD_DIR:-build}
"$BUILD_DIR/affordbench" trial --object assets/objects/box_40mm.obj --pose "0 0 0 1 0 0 -0.13" "$@"
