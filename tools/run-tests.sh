#!/usr/bin/env bash
# Builds topoplan (Release, portable x86-64-v3 flags), checks that every package the build used
# comes from the install list, and runs every test with ctest.
#   bash tools/run-tests.sh            from the repository root
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
cmake --preset release
cmake --build --preset release -j "$(nproc)"
bash tools/check-deps.sh build
ctest --preset release -j "$(nproc)"
