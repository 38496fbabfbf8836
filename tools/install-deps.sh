#!/usr/bin/env bash
# Installs topoplan's build and test dependencies from Debian's packages (run as root).
# Skips apt entirely when everything is already present.
set -euo pipefail
packages=(
  build-essential cmake pkg-config
  libeigen3-dev            # the runtime's only required dependency
  libdnnl-dev              # optional oneDNN host GEMM backend (x86)
  liburdfdom-dev libtinyxml2-dev libpng-dev   # simulator: URDF robots, floor-plan PNGs
  libopencv-dev            # pictures, videos, training curves
  nlohmann-json3-dev       # graph files and .safetensors headers (offline side)
  libgtest-dev libgmock-dev libbenchmark-dev  # tests and benchmarks
)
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
