#!/usr/bin/env bash
# Installs topoplan's build and test dependencies from Debian's packages (run as root, or with
# sudo). Skips apt entirely when everything is already present. The list is the whole set-up: a
# fresh machine installs it with --no-install-recommends, and tools/check-deps.sh (run by
# tools/run-tests.sh) fails when the build uses a file of a package this list does not pull in.
#   bash tools/install-deps.sh          install what is missing
#   bash tools/install-deps.sh --list   print the list, one package a line
set -euo pipefail
packages=(
  build-essential cmake
  ccache                   # tools/run-tests.sh compiles through it: CI's later runs reuse unchanged objects
  libeigen3-dev            # the runtime's only required dependency
  libdnnl-dev              # optional oneDNN host GEMM backend (x86); probed, see tools/cmake/dnnl.cmake
  liburdfdom-dev libtinyxml2-dev libpng-dev   # simulator: URDF robots, floor-plan PNGs
  libopencv-dev            # pictures, videos, training curves
  libopenmpi-dev openmpi-bin  # optional MPI layer of the offline side (src/dist): gen-data, gen-graphs, train-planner under mpirun
  nlohmann-json3-dev       # graph files and .safetensors headers (offline side)
  libgtest-dev libgmock-dev libbenchmark-dev  # tests and benchmarks
  clang libclang-rt-14-dev llvm-14  # the asan and tsan presets: sanitizer and libFuzzer runtimes, llvm-symbolizer
  pkgconf                  # tools/check-install.sh builds the examples with pkg-config too
  g++-aarch64-linux-gnu qemu-user   # the aarch64 preset: the runtime cross-built, its tests under qemu
  gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib qemu-system-arm  # the Cortex-M firmware test (tools/check-cortexm.sh)
)
if [ "${1:-}" = "--list" ]; then
  printf '%s\n' "${packages[@]}"
  exit 0
fi
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
