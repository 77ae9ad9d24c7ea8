#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer build of the torch-free modules and their tests
# (core, metrics, objects, physics, dataset, render, scenario, crosscheck, the runner's stages),
# then runs them; then a ThreadSanitizer build of the runner's stage tests, run on the
# multithreaded stages (RunTrials: Bullet trials on worker threads fed fixed poses, records
# into the SQLite store; VerifyGroundTruthPoses: the dataset verification on 2 threads).
# LibTorch is left out: its prebuilt libraries (and their OpenMP) are not instrumented.
# Usage: scripts/sanitize.sh   (build folders: build-asan and build-tsan, or
#        $AFFORDBENCH_ASAN_BUILD_DIR and $AFFORDBENCH_TSAN_BUILD_DIR)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${AFFORDBENCH_ASAN_BUILD_DIR:-build-asan}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DAFFORDBENCH_SANITIZE=ON -DAFFORDBENCH_WITH_TORCH=OFF >/dev/null
cmake --build "$BUILD_DIR" -j "${AFFORDBENCH_JOBS:-2}"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:strict_string_checks=1:detect_stack_use_after_return=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export LSAN_OPTIONS=suppressions=$PWD/tests/sanitizers/lsan.supp:print_suppressions=0
ctest --test-dir "$BUILD_DIR" -j 2 --output-on-failure --timeout 900

TSAN_BUILD_DIR=${AFFORDBENCH_TSAN_BUILD_DIR:-build-tsan}
cmake -S . -B "$TSAN_BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DAFFORDBENCH_TSAN=ON -DAFFORDBENCH_WITH_TORCH=OFF >/dev/null
cmake --build "$TSAN_BUILD_DIR" -j "${AFFORDBENCH_JOBS:-2}" --target runner_tests
TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 "$TSAN_BUILD_DIR/tests/runner_tests" \
  --gtest_filter='RunTrials.*:VerifyGroundTruthPoses.*'
