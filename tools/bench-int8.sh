#!/usr/bin/env bash
# Times the integer and the float passes of the three networks, one thread, alternating binaries
# in each round so that a before/after comparison sees the same machine state. The quantized files
# are made here, once, from the shipped weights (the paper policy from `init`: no paper-size policy
# is shipped): the link classifier calibrated on 4 explored worlds, the planner on 50 of those
# worlds' graphs, the policies on their own episodes.
# Usage: tools/bench-int8.sh [ROUNDS] [BINARY...]   (default: 3 rounds of build/bin/topoplan)
# Prints one line per round, network and binary: int8 and float medians in ms; where the CPU has
# them, also int8 on AVX-512BW forced (TOPOPLAN_INT_PATH) next to the VNNI path, and the float
# file with the GRU in bf16 (--precision bf16; the planners and policies).
# BENCH_INT8_AVX2=1 adds int8 on the AVX2 path forced (an AVX-512 CPU; a binary that has it).
# BENCH_INT8_PAPER_PLANNER=1 adds the paper-size planner (int8 from a random init quantized on
# explored worlds' graphs with visual features; about a minute more to make).
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-3}; shift || true
bins=("$@"); [ ${#bins[@]} -gt 0 ] || bins=(build/bin/topoplan)
T=${bins[-1]}
[ -x "$T" ] || { echo "bench-int8: $T not built (cmake --build build)" >&2; exit 2; }
work=${BENCH_INT8_WORK:-build/bench-int8}
mkdir -p "$work"
# the quantized files are remade when the quantizer's sources changed since they were written
stamp=$(cat src/train/planner_quantize.cpp src/train/conv_quantize.cpp src/train/quantize_common.h src/models/planner_int8.cpp 2>/dev/null | sha256sum | cut -c1-16)
if [ "$(cat "$work/quantizer.stamp" 2>/dev/null)" != "$stamp" ]; then
  rm -f "$work"/*_q.tpw
  echo "$stamp" > "$work/quantizer.stamp"
fi
if [ ! -f "$work/planner_q.tpw" ]; then
  echo "bench-int8: quantizing into $work (about a minute)" >&2
  "$T" init --model policy --config paper --seed 1 -o "$work/policy_paper.tpw" >/dev/null
  "$T" quantize --weights "$work/policy_paper.tpw" --out "$work/policy_paper_q.tpw" --calib-episodes 2 >/dev/null 2>&1
  "$T" quantize --weights weights/policy_embedded.tpw --out "$work/policy_q.tpw" --calib-episodes 20 >/dev/null 2>&1
  "$T" gen-data --out "$work/data" --train 0 --val 4 --test 0 --seed 5 --threads 2 >/dev/null 2>&1
  "$T" quantize --weights weights/link_embedded.tpw --calib "$work/data" --out "$work/link_q.tpw" >/dev/null 2>&1
  "$T" link-graphs --data "$work/data" --weights weights/link_embedded.tpw --out "$work/graphs" --no-features >/dev/null 2>&1
  "$T" quantize --weights weights/planner_sim_embedded.tpw --calib "$work/graphs/val.tpg" --out "$work/planner_q.tpw" >/dev/null 2>&1
fi
if [ "${BENCH_INT8_PAPER_PLANNER:-0}" = 1 ] && [ ! -f "$work/planner_paper_q.tpw" ]; then
  "$T" init --model planner --config paper --seed 1 -o "$work/planner_paper.tpw" >/dev/null
  "$T" init --model link --config paper --seed 1 -o "$work/link_paper.tpw" >/dev/null
  "$T" link-graphs --data "$work/data" --weights "$work/link_paper.tpw" --out "$work/graphs_paper" >/dev/null 2>&1
  "$T" quantize --weights "$work/planner_paper.tpw" --calib "$work/graphs_paper/val.tpg" --out "$work/planner_paper_q.tpw" >/dev/null 2>&1
fi
median() { "$@" --json 2>/dev/null | python3 -c "import json,sys; print('%.4f' % json.load(sys.stdin)['median_ms'])"; }
nets=("policy paper $work/policy_paper_q.tpw $work/policy_paper.tpw 1000"
      "policy embedded $work/policy_q.tpw weights/policy_embedded.tpw 1000"
      "link embedded $work/link_q.tpw weights/link_embedded.tpw 1000"
      "planner embedded $work/planner_q.tpw weights/planner_sim_embedded.tpw 100")
[ "${BENCH_INT8_PAPER_PLANNER:-0}" = 1 ] && nets+=("planner paper $work/planner_paper_q.tpw $work/planner_paper.tpw 20")
# what this CPU runs: the integer path of Best, and whether bf16 applies
path=$("$T" bench --model link --config embedded --weights "$work/link_q.tpw" --runs 1 --json 2>/dev/null |
       python3 -c "import json,sys; print(json.load(sys.stdin)['int_path'])")
bf16=0
"$T" bench --model policy --config embedded --weights weights/policy_embedded.tpw --runs 1 --precision bf16 \
  >/dev/null 2>&1 && bf16=1
for round in $(seq "$rounds"); do
  for net in "${nets[@]}"; do
    read -r model config q f runs <<<"$net"
    for b in "${bins[@]}"; do
      args=(bench --model "$model" --config "$config" --runs "$runs" --threads 1)
      i8=$(median "$b" "${args[@]}" --weights "$q")
      line="round $round  $model $config  $b  int8 ($path) $i8 ms"
      if [ "$path" = avx512vnni ]; then
        line+="  int8 (avx512bw) $(TOPOPLAN_INT_PATH=avx512bw median "$b" "${args[@]}" --weights "$q") ms"
      fi
      if [ "${BENCH_INT8_AVX2:-0}" = 1 ] && [ "$path" != avx2 ] && [ "$path" != neon ] && [ "$path" != reference ]; then
        line+="  int8 (avx2) $(TOPOPLAN_INT_PATH=avx2 median "$b" "${args[@]}" --weights "$q") ms"
      fi
      line+="  float $(median "$b" "${args[@]}" --weights "$f") ms"
      if [ "$bf16" = 1 ] && [ "$model" != link ]; then
        line+="  bf16 GRU $(median "$b" "${args[@]}" --weights "$f" --precision bf16) ms"
      fi
      echo "$line"
    done
  done
done
