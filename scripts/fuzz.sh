#!/usr/bin/env bash
# Builds and runs the libFuzzer targets (clang, -fsanitize=fuzzer,address,undefined). Separate
# from the CMake build on purpose: each target compiles just the parser sources it exercises.
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]     default: 600 s, every target below
#
# Seeds come from tests/fuzz/corpus/<name>/ (committed, small); the growing working corpus and
# any crash/leak/timeout artifacts go to $AFFORDBENCH_FUZZ_DIR (default build-fuzz/). A crash
# makes the script fail; copy the artifact into the seed corpus as a regression case once fixed.
# FUZZ_BUILD_ONLY=1 only builds the binaries (a compile check).
set -euo pipefail
cd "$(dirname "$0")/.."

SECONDS_PER_TARGET="${1:-600}"
shift || true
OUT="${AFFORDBENCH_FUZZ_DIR:-build-fuzz}"
CXX="${FUZZ_CXX:-clang++}"
FLAGS=(-std=c++17 -g -O1 -fno-omit-frame-pointer -fsanitize=fuzzer,address,undefined
       -fno-sanitize-recover=undefined -Icore/include -Isim/include -isystem /usr/include/eigen3
       "-DAFFORDBENCH_SOURCE_DIR=\"$PWD\"")
CORE_FILES="core/src/files.cpp core/src/error.cpp"
TORCH_FLAGS="-isystem /usr/include/torch/csrc/api/include -Iengine/include -Iengine/src"

# target name -> sources (besides tests/fuzz/fuzz_<name>.cpp)
declare -A SOURCES=(
  [pickle]="sim/src/dataset/pickle.cpp core/src/error.cpp"
  [scenario]="sim/src/scenario/scenario.cpp sim/src/physics/protocol.cpp $CORE_FILES"
  [protocol]="sim/src/physics/protocol.cpp $CORE_FILES"
  [ply_cloud]="core/src/cloud.cpp $CORE_FILES"
  [mesh]="$(echo sim/src/objects/*.cpp) $CORE_FILES"
  [urdf]="sim/src/physics/gripper.cpp $CORE_FILES"
  [checkpoint]="engine/src/checkpoint.cpp $CORE_FILES"
  [manifest]="core/src/dataset.cpp core/src/cloud.cpp $CORE_FILES"
)
# target name -> extra compile and link flags
declare -A EXTRA=(
  [pickle]="-Isim/src/dataset"
  [scenario]="-lyaml-cpp"
  [protocol]="-lyaml-cpp"
  [mesh]="-Isim/src/objects -isystem /usr/include/bullet -lassimp -lLinearMath"
  [urdf]="-lurdfdom_model -lconsole_bridge"
  [checkpoint]="$TORCH_FLAGS -ltorch -ltorch_cpu -lc10"
)
# target name -> seconds per input before libFuzzer calls it a hang (default 10). Convex
# decomposition alone takes about 10 s per concave mesh under the sanitizers on a busy machine.
declare -A TIMEOUT=(
  [mesh]=30
)
TARGETS=("$@")
if [ ${#TARGETS[@]} -eq 0 ]; then TARGETS=("${!SOURCES[@]}"); fi

mkdir -p "$OUT"
status=0
for name in "${TARGETS[@]}"; do
  if [ -z "${SOURCES[$name]+x}" ]; then echo "unknown fuzz target '$name'" >&2; exit 2; fi
  binary="$OUT/fuzz_$name"
  echo "== building $binary"
  # shellcheck disable=SC2086
  "$CXX" "${FLAGS[@]}" "tests/fuzz/fuzz_$name.cpp" ${SOURCES[$name]} ${EXTRA[$name]:-} \
    -o "$binary"
  if [ "${FUZZ_BUILD_ONLY:-0}" = 1 ]; then continue; fi
  work="$OUT/corpus_$name"
  artifacts="$OUT/artifacts_$name/"
  mkdir -p "$work" "$artifacts"
  dict=()
  if [ -f "tests/fuzz/$name.dict" ]; then dict=(-dict="tests/fuzz/$name.dict"); fi
  echo "== fuzzing $name for $SECONDS_PER_TARGET s (log: $OUT/fuzz_$name.log)"
  # Files the targets write per input (fuzz_files.h); in RAM when /dev/shm exists.
  scratch="$(mktemp -d /dev/shm/affordbench-fuzz-XXXXXX 2>/dev/null || mktemp -d)"
  # LSan suppressions of the sanitizer build: leaks inside Debian's assimp/Mesa, not our code
  # (tests/fuzz/README.md, finding 7).
  set +e
  AFFORDBENCH_FUZZ_SCRATCH="$scratch" \
  ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=0 \
  LSAN_OPTIONS=suppressions=tests/sanitizers/lsan.supp \
  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$binary" "$work" "tests/fuzz/corpus/$name" "${dict[@]}" \
      -max_total_time="$SECONDS_PER_TARGET" -timeout="${TIMEOUT[$name]:-10}" -rss_limit_mb=2048 \
      -max_len=65536 \
      -artifact_prefix="$artifacts" -print_final_stats=1 >"$OUT/fuzz_$name.log" 2>&1
  rc=$?
  set -e
  rm -rf "$scratch"
  grep -E "^stat::number_of_executed_units|^stat::average_exec_per_sec|^stat::peak_rss_mb" \
    "$OUT/fuzz_$name.log" || true
  tail -n 3 "$OUT/fuzz_$name.log"
  if [ $rc -ne 0 ]; then
    echo "== $name: FAILED (exit $rc); artifacts in $artifacts" >&2
    status=1
  else
    echo "== $name: no crash, leak or timeout in $SECONDS_PER_TARGET s"
  fi
done
exit $status
