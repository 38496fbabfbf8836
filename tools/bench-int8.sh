#!/usr/bin/env bash
# Times the integer and the float passes of the three networks, one thread, alternating binaries
# in each round so that a before/after comparison sees the same machine state. The quantized files
# are made here, once, from the shipped weights (the paper policy from `init`: no paper-size policy
# is shipped): the link classifier calibrated on 4 explored worlds, the planner on 50 of those
# worlds' graphs, the policies on their own episodes.
# Usage: tools/bench-int8.sh [ROUNDS] [BINARY...]   (default: 3 rounds of build/bin/topoplan)
# Prints one line per round, network and binary: int8 and float medians in ms.
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-3}; shift || true
bins=("$@"); [ ${#bins[@]} -gt 0 ] || bins=(build/bin/topoplan)
T=${bins[-1]}
[ -x "$T" ] || { echo "bench-int8: $T not built (cmake --build build)" >&2; exit 2; }
work=${BENCH_INT8_WORK:-build/bench-int8}
mkdir -p "$work"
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
median() { "$@" --json 2>/dev/null | python3 -c "import json,sys; print('%.4f' % json.load(sys.stdin)['median_ms'])"; }
nets=("policy paper $work/policy_paper_q.tpw $work/policy_paper.tpw 1000"
      "policy embedded $work/policy_q.tpw weights/policy_embedded.tpw 1000"
      "link embedded $work/link_q.tpw weights/link_embedded.tpw 1000"
      "planner embedded $work/planner_q.tpw weights/planner_sim_embedded.tpw 100")
for round in $(seq "$rounds"); do
  for net in "${nets[@]}"; do
    read -r model config q f runs <<<"$net"
    for b in "${bins[@]}"; do
      i8=$(median "$b" bench --model "$model" --config "$config" --weights "$q" --runs "$runs" --threads 1)
      fp=$(median "$b" bench --model "$model" --config "$config" --weights "$f" --runs "$runs" --threads 1)
      echo "round $round  $model $config  $b  int8 $i8 ms  float $fp ms"
    done
  done
done
