#!/usr/bin/env bash
# Builds topoplan (Release, portable x86-64-v3 flags) and runs every test with ctest.
#   bash tools/run-tests.sh            from the repository root
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
cmake --preset release
cmake --build --preset release -j "$(nproc)"
ctest --preset release -j "$(nproc)"
