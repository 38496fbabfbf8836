#!/usr/bin/env bash
# Everything CI runs (.ci/run calls this on a clean clone), in order:
#   1. release build (portable x86-64-v3), the dependency check, every test (ctest)
#   2. the install: headers, libtopoplan.a/.so, CMake package and pkg-config files, and the
#      examples built against them out of tree (tools/check-install.sh); the commands README.md
#      shows (tools/check-readme.sh)
#   3. the runtime cross-built for aarch64, its tests under qemu-user (tools/check-aarch64.sh), and
#      for Cortex-M4 bare metal, the firmware test under qemu-system-arm, its program also on
#      aarch64 under qemu-user (tools/check-cortexm.sh)
#   4. the `asan` preset (clang, ASan + UBSan): every test again, then a short run of each
#      libFuzzer target on the repository's seeds (tools/fuzz.sh)
#   5. the `tsan` preset (clang, ThreadSanitizer, runtime only): threads sharing models, the worker pool
# Each stage prints its wall time. Builds are reused when the build directories exist.
#   bash tools/run-tests.sh            from the repository root
#   TOPOPLAN_FUZZ_SECONDS=60 ...       seconds per fuzz target (default 40)
#   TOPOPLAN_SANITIZERS=0 ...          stages 1-3 only (a quick local run; CI runs them all)
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)
t_all=$(date +%s)
stage() {  # NAME: prints the previous stage's time and starts a new one
  local now
  now=$(date +%s)
  [ -n "${stage_name:-}" ] && echo "== ${stage_name}: $((now - stage_start)) s"
  stage_name=$1
  stage_start=$now
  [ -n "$1" ] && echo "== $1"
  return 0
}

stage "dependencies"
bash tools/install-deps.sh

# every build below compiles through ccache (in the install list): a run reuses the objects of the
# previous runs on this machine whatever the checkout's path (paths are hashed relative to it)
export CMAKE_C_COMPILER_LAUNCHER=ccache CMAKE_CXX_COMPILER_LAUNCHER=ccache CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1

stage "release: build, dependency check, tests"
cmake --preset release
cmake --build --preset release -j "$jobs"
bash tools/check-deps.sh build
ctest --preset release -j "$jobs"

stage "install: package, examples built against it (CMake, pkg-config); the README's commands"
bash tools/check-install.sh build
bash tools/check-readme.sh build

stage "aarch64: cross build, runtime tests under qemu-user"
bash tools/check-aarch64.sh

stage "cortex-m: the firmware test (bare-metal runtime, int8 planner in flash) under qemu-system-arm, its program on aarch64"
bash tools/check-cortexm.sh build

if [ "${TOPOPLAN_SANITIZERS:-1}" = 1 ]; then
stage "asan (clang, ASan + UBSan): build, tests"
cmake --preset asan
cmake --build --preset asan -j "$jobs"
bash tools/check-deps.sh build-asan
ctest --preset asan -j "$jobs"

stage "fuzz: a short run of each target"
bash tools/fuzz.sh --build build-asan --seconds "${TOPOPLAN_FUZZ_SECONDS:-40}" --parallel "$jobs"

stage "tsan (clang, ThreadSanitizer): threads sharing models"
cmake --preset tsan
cmake --build --preset tsan -j "$jobs" --target test_capi test_core
TSAN_OPTIONS=halt_on_error=1 TOPOPLAN_THREADS_ROUNDS=${TOPOPLAN_THREADS_ROUNDS:-500} TEST_TMPDIR="$PWD/build-tsan/" \
  build-tsan/bin/test_capi --gtest_filter='CApiThreads.*'
TSAN_OPTIONS=halt_on_error=1 TEST_TMPDIR="$PWD/build-tsan/" build-tsan/bin/test_core --gtest_filter='WorkerPool.*'
fi

stage ""
echo "== all stages passed in $(( $(date +%s) - t_all )) s"
