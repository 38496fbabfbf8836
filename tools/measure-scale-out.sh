#!/usr/bin/env bash
# The 1-versus-2-rank measurement of docs/scale-out.md ("Quiet machine"): the embedded and the
# paper planner (train-planner) and the embedded policy (train-policy, DD-PPO), each on 1 rank and
# on 2 ranks of 1 thread, then one line per rank from each run's --json per_rank: items, items/s,
# seconds per step, the ordered sum and the wait per step, the share of time in communication.
# Run it on a machine with nothing else running (it prints the load average before and after).
#   bash tools/measure-scale-out.sh [WORK_DIR]     (default /tmp/topoplan-scale-out; ~2 min here)
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-/tmp/topoplan-scale-out}
bin=build/bin/topoplan
[ -x "$bin" ] || { echo "measure-scale-out: build first ($bin missing)" >&2; exit 1; }
# (as root, e.g. in a container, Open MPI asks for these)
[ "$(id -u)" = 0 ] && export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
runs="$work/runs"
rm -rf "$runs"
mkdir -p "$runs"
[ -f "$work/graphs/train.tpg" ] ||
  "$bin" gen-graphs --out "$work/graphs" --train 256 --val 8 --test 1 --seed 1 >/dev/null
g="$work/graphs"
planner_embedded="train-planner --graphs $g --config embedded --epochs 1 --batch 32 --max-val 1 --seed 1 --threads 1 --json"
planner_paper="train-planner --graphs $g --config paper --epochs 1 --batch 32 --max-train 64 --max-val 1 --seed 1 --threads 1 --json"
policy="train-policy --envs 8 --steps 32 --epochs 2 --minibatches 2 --updates 3 --no-eval --seed 1 --threads 1 --json"
uptime
for job in planner_embedded planner_paper policy; do
  args=${!job}
  # shellcheck disable=SC2086
  "$bin" $args --out "$runs/${job}_1" >"$runs/${job}_1.json" 2>/dev/null
  # shellcheck disable=SC2086
  mpirun -np 2 --oversubscribe "$bin" $args --out "$runs/${job}_2" >"$runs/${job}_2.json" 2>/dev/null
done
uptime
python3 - "$runs" <<'EOF'
import json, sys
runs = sys.argv[1]
for job in ["planner_embedded", "planner_paper", "policy"]:
    for ranks in (1, 2):
        report = json.load(open(f"{runs}/{job}_{ranks}.json"))
        total = 0.0
        for r in report["per_rank"]:
            unit = "frames" if "frames" in r else "graphs"
            total += r[unit + "_per_s"]
            print(f"{job:17s} {ranks} rank(s)  rank {r['rank']}  {r[unit]:5d} {unit}  {r[unit + '_per_s']:8.2f} {unit}/s"
                  f"  {r['step_s'] / r['steps']:7.3f} s/step  sum {r['reduce_ms_per_step']:7.2f} ms/step"
                  f"  wait {1e3 * r['wait_s'] / r['steps']:8.1f} ms/step  comm {r['comm_fraction']:.3f}")
        print(f"{job:17s} {ranks} rank(s)  total {total:.2f}/s")
EOF
