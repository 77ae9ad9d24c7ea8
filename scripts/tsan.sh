#!/usr/bin/env bash
# ThreadSanitizer build of the runner's torch-free stages, run on the multithreaded ones:
# RunTrials (Bullet trials on 1-3 worker threads fed fixed poses, records going into the SQLite
# store from those threads) and VerifyGroundTruthPoses (the dataset verification on 2 threads).
# No LibTorch or OpenMP is in the process (their prebuilt libraries are not instrumented).
# Usage: scripts/tsan.sh   (build folder: build-tsan, or $AFFORDBENCH_TSAN_BUILD_DIR)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${AFFORDBENCH_TSAN_BUILD_DIR:-build-tsan}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DAFFORDBENCH_TSAN=ON -DAFFORDBENCH_WITH_TORCH=OFF >/dev/null
cmake --build "$BUILD_DIR" -j "${AFFORDBENCH_JOBS:-2}" --target runner_tests
TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 "$BUILD_DIR/tests/runner_tests" \
  --gtest_filter='RunTrials.*:VerifyGroundTruthPoses.*'
