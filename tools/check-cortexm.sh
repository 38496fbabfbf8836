#!/usr/bin/env bash
# The Cortex-M firmware test: the runtime built for Cortex-M4F bare metal (gcc-arm-none-eabi +
# newlib; no threads, files, exceptions or RTTI: include/topoplan/core/platform.h) with an int8
# planner, link classifier and policy in flash, run on QEMU's MPS2 AN386 board with semihosting,
# and the same program (tests/firmware/planner_firmware.c) built for this host; their outputs must
# be the same line for line (every next hop of a fixed 16-node map toward each target, a waypoint
# walk, two views' features and their link, six policy steps), and the board must count no heap
# allocation in any of those calls. Prints the firmware's code size, each model's flash and state
# and the heap after init (docs/firmware.md). The same program is also cross-built for aarch64
# Linux and run under qemu-aarch64 on each of its integer paths (neondot, neon, reference): the
# three int8 networks end to end on the NEON kernels, which must print the host's lines too.
#   bash tools/check-cortexm.sh [BUILD_DIR]   BUILD_DIR: the release build whose `topoplan`
#                                             quantizes the planner (default build)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
cli=$build/bin/topoplan
[ -x "$cli" ] || { echo "check-cortexm: $cli not built (cmake --preset release && cmake --build --preset release)" >&2; exit 2; }
work=build-cortexm-work
mkdir -p "$work"
# the int8 planner: the shipped embedded probability planner, calibrated on 8 generated graphs
# (written only when it changed, so an unchanged planner relinks nothing)
"$cli" gen-graphs --out "$work/calib" --train 0 --val 8 --test 0 --seed 1 >/dev/null
"$cli" quantize --weights weights/planner_probs_embedded.tpw --calib "$work/calib/val.tpg" \
  --out "$work/new.tpw" >/dev/null
cmp -s "$work/new.tpw" "$work/planner_int8.tpw" || mv "$work/new.tpw" "$work/planner_int8.tpw"
# the int8 link classifier: the shipped one, calibrated on one small generated world's views
"$cli" gen-data --out "$work/linkdata" --train 0 --val 1 --test 0 --steps 150 --nodes 8 --seed 1 >/dev/null
"$cli" quantize --weights weights/link_embedded.tpw --calib "$work/linkdata" --out "$work/new.tpw" >/dev/null
cmp -s "$work/new.tpw" "$work/link_int8.tpw" || mv "$work/new.tpw" "$work/link_int8.tpw"
# the int8 policy: the shipped one, calibrated on two of its own episodes (the test is that the
# board computes the host's bits)
"$cli" quantize --weights weights/policy_embedded.tpw --calib-episodes 2 --out "$work/new.tpw" >/dev/null
cmp -s "$work/new.tpw" "$work/policy_int8.tpw" || mv "$work/new.tpw" "$work/policy_int8.tpw"
rm -f "$work/new.tpw"
weights=$PWD/$work/planner_int8.tpw
link=$PWD/$work/link_int8.tpw
policy=$PWD/$work/policy_int8.tpw

models=(-DTOPOPLAN_FIRMWARE_WEIGHTS="$weights" -DTOPOPLAN_FIRMWARE_LINK_WEIGHTS="$link"
  -DTOPOPLAN_FIRMWARE_POLICY_WEIGHTS="$policy")
cmake -S tests/firmware -B build-cortexm --toolchain "$PWD/tools/cmake/arm-none-eabi.cmake" "${models[@]}" >/dev/null
cmake -S tests/firmware -B build-firmware-host "${models[@]}" >/dev/null
cmake -S tests/firmware -B build-firmware-aarch64 --toolchain "$PWD/tools/cmake/aarch64-linux-gnu.cmake" \
  "${models[@]}" >/dev/null
cmake --build build-cortexm -j "$(nproc)"
cmake --build build-firmware-host -j "$(nproc)"
cmake --build build-firmware-aarch64 -j "$(nproc)"
bash tools/check-deps.sh build-cortexm
bash tools/check-deps.sh build-firmware-host

build-firmware-host/bin/planner_firmware >"$work/host.txt"
t0=$(date +%s)
rc=0
timeout 900 qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none \
  -semihosting-config enable=on,target=native -kernel build-cortexm/bin/planner_firmware.elf >"$work/board.txt" || rc=$?
t1=$(date +%s)
cat "$work/board.txt"
if [ $rc -ne 0 ]; then echo "check-cortexm: the firmware exited with status $rc (output above)" >&2; exit 1; fi
if ! diff <(grep -v '^#' "$work/host.txt") <(grep -v '^#' "$work/board.txt"); then
  echo "check-cortexm: the board's output differs from the host's (< host, > board)" >&2
  exit 1
fi
# the same program on aarch64 Linux, on each integer path (neondot where qemu emulates the
# dot-product instructions; TOPOPLAN_INT_PATH falls back to neon where a CPU lacks them)
for path in neondot neon reference; do
  TOPOPLAN_INT_PATH=$path qemu-aarch64 -L /usr/aarch64-linux-gnu build-firmware-aarch64/bin/planner_firmware \
    >"$work/aarch64-$path.txt"
  if ! diff <(grep -v '^#' "$work/host.txt") <(grep -v '^#' "$work/aarch64-$path.txt"); then
    echo "check-cortexm: the aarch64 program's output on $path differs from the host's (< host, > aarch64)" >&2
    exit 1
  fi
done
echo "aarch64: the same program under qemu-aarch64 prints the host's lines on neondot, neon and reference"
# sizes: the firmware's text holds the weights (.rodata): code = text - weights
read -r text data bss _ < <(arm-none-eabi-size build-cortexm/bin/planner_firmware.elf | tail -1)
wbytes=$(($(stat -c %s "$weights") + $(stat -c %s "$link") + $(stat -c %s "$policy")))
echo "cortex-m: same output as the host ($(grep -c '^target' "$work/board.txt") targets, 2 views, $(grep -c '^policy step' "$work/board.txt") policy steps, $((t1 - t0)) s under qemu);" \
  "code $((text - wbytes)) bytes, weights $wbytes bytes of flash (planner, link, policy), static RAM $((data + bss)) bytes"
