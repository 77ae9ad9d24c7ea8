#!/usr/bin/env bash
# The test command: installs what is missing, builds, runs every CTest-registered test (unit,
# integration, CLI, and the ci-smoke regression benchmark on the shipped model), then the
# AddressSanitizer + UndefinedBehaviorSanitizer build of the torch-free tests.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
ctest --test-dir "${AFFORDBENCH_BUILD_DIR:-build}" -j 2 --output-on-failure --timeout 900
scripts/sanitize.sh
