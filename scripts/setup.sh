#!/usr/bin/env bash
# Installs every Debian 12 package AffordBench needs (idempotent: apt runs only when something
# is missing), then configures and builds into ./build (Release, Ninja).
# Usage: scripts/setup.sh [extra cmake -D options]
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  cmake ninja-build g++ pkg-config git clang libclang-rt-14-dev
  libeigen3-dev libbullet-dev libbullet-extras-dev liburdfdom-dev libassimp-dev libpcl-dev
  libosmesa6-dev libgl-dev libpng-dev libtorch-dev libopenblas0-openmp
  libmujoco-dev libsqlite3-dev sqlite3 libyaml-cpp-dev nlohmann-json3-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev wordnet-base wordnet-dev
  libopenmpi-dev openmpi-bin  # mpirun -np N affordbench run (README "Running on a cluster")
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]})); then
  echo "setup: installing ${#missing[@]} Debian packages: ${missing[*]}"
  SUDO=""
  if [ "$(id -u)" != 0 ]; then SUDO=sudo; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q "${missing[@]}"
fi

# LibTorch pulls netlib's reference BLAS; OpenBLAS (installed above) must win the alternative,
# or matrix products run ~38x slower.
if ! update-alternatives --query libblas.so.3-x86_64-linux-gnu 2>/dev/null | grep -q '^Value:.*openblas'; then
  echo "setup: warning: libblas.so.3 does not point at OpenBLAS; LibTorch will be slow" >&2
fi

BUILD_DIR=${AFFORDBENCH_BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
cmake --build "$BUILD_DIR" -j "${AFFORDBENCH_JOBS:-2}"
