#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer build of the torch-free modules and their tests
# (core, metrics, objects, physics, dataset, render, scenario, crosscheck, the runner's stages),
# then runs them; with AFFORDBENCH_SANITIZE_TSAN=1 also scripts/tsan.sh. LibTorch is left out: its
# prebuilt libraries are not instrumented and its start-up dominates under ASan.
# Usage: scripts/sanitize.sh   (build folder: build-asan, or $AFFORDBENCH_ASAN_BUILD_DIR)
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

# The ThreadSanitizer run is its own build of ~60 translation units; AFFORDBENCH_SANITIZE_TSAN=1 adds it.
if [ "${AFFORDBENCH_SANITIZE_TSAN:-0}" = 1 ]; then scripts/tsan.sh; fi
