#!/usr/bin/env bash
# The runtime for 64-bit Arm: cross-built with Debian's g++-aarch64-linux-gnu (preset aarch64:
# runtime, C API, examples and the runtime's test suites; no simulator, trainer or oneDNN), its
# tests run under qemu-user. The integer kernels take their NEON path there and must give the
# x86 bits (FixedPoint.SameBitsOnEveryPlatform). Emulation is 20-100x slower than the host, so
# the tests that build or run paper-size models or repeat whole planner passes hundreds of times
# (1.5-8 minutes each under qemu) are left to the host suite; the script prints how many.
#   bash tools/check-aarch64.sh
set -euo pipefail
cd "$(dirname "$0")/.."
slow='paper|ModelTables.InitWrites|PlannerParityCheck.DetectsAPerturbedWeight|InitWeights.DeterministicPerSeedAndLoadable'
slow+='|CApi.CallerMemoryHoldsEverything|CApi.NoAllocationInPlanNextWaypoint|CApi.SameInputsSameBits'
slow+='|PlannerParity.MatchesReference/.*(padded|2threads)|Setup[.]'
cmake --preset aarch64 > /dev/null
cmake --build --preset aarch64 -j "$(nproc)"
total=$(ctest --preset aarch64 -N | sed -n 's/^Total Tests: //p')
left=$(ctest --preset aarch64 -N -R "$slow" | sed -n 's/^Total Tests: //p')
echo "aarch64: running $((total - left)) of $total runtime tests under qemu-aarch64 ($left slow ones run on the host only)"
ctest --preset aarch64 -j "$(nproc)" -E "$slow"
