#!/usr/bin/env bash
# Installs what is missing (Debian 12 packages only), then configures and builds tiltopt
# in Release mode into build/ (or $TILTOPT_BUILD_DIR). Safe to run again: it installs
# nothing that is present and rebuilds only what changed. Run as root, or as a user with
# sudo.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  build-essential cmake pkg-config
  libeigen3-dev libyaml-cpp-dev libcli11-dev nlohmann-json3-dev
  libnlopt-cxx-dev coinor-libipopt-dev libceres-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  gnuplot-nox
  python3-dev python3-pybind11 python3-numpy python3-pytest python3-matplotlib
  clang libclang-rt-14-dev
  libopenmpi-dev openmpi-bin
  time  # /usr/bin/time: scripts/shipped_problems.sh and the README's measurements
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# TILTOPT_BUILD_DIR: where to build (build/); TILTOPT_ARCH: -march for tiltopt's own targets
# (empty: the portable x86-64 build; x86-64-v3: AVX2, README "The native-SIMD build"), set
# anew on every run.
BUILD_DIR=${TILTOPT_BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release -DTILTOPT_ARCH="${TILTOPT_ARCH:-}" >/dev/null
cmake --build "$BUILD_DIR" -j "$(nproc)"
