#!/usr/bin/env bash
# The test command: installs what is missing, builds, and runs every CTest-registered test.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
ctest --test-dir "${AFFORDBENCH_BUILD_DIR:-build}" -j 2 --output-on-failure --timeout 900
