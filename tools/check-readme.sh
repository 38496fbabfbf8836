#!/usr/bin/env bash
# Runs the commands README.md shows, as written (the long ones with tiny settings, said below),
# checks that each exits 0 and prints what the README says it prints, and gives each one's wall
# time (the times the README quotes come from here). The set-up commands themselves
# (tools/demo.sh, tools/run-tests.sh) are CI's and tools/check-fresh-machine.sh's business;
# the install commands are tools/check-install.sh's.
#   bash tools/check-readme.sh [BUILD_DIR]      (default build; run by tools/run-tests.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
b=${1:-build}/bin
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fails=0
# run NAME EXPECTED-TEXT COMMAND...: the command's stdout and stderr must contain the text
run() {
  local name=$1 expect=$2 t0 t1 out rc=0 verdict=ok
  shift 2
  t0=$(date +%s%N)
  out=$("$@" 2>&1) || rc=$?
  t1=$(date +%s%N)
  if [ $rc -ne 0 ] || ! grep -qF -- "$expect" <<<"$out"; then
    echo "check-readme: FAILED ($rc): $*" >&2
    echo "  expected to print: $expect" >&2
    tail -5 <<<"$out" | sed 's/^/  | /' >&2
    fails=$((fails + 1))
    verdict=FAILED
  fi
  printf 'readme %-44s %4d.%02d s  %s\n' "$name" $(((t1 - t0) / 1000000000)) $(((t1 - t0) / 10000000 % 100)) \
    "$verdict"
}
g=examples/graphs/apartment.json
# "The C API in one screen"
run "plan_c (custom cost)" "path: 0 ->" "$b/plan_c" $g 0 9
run "plan_c (neural, custom-cost fallback)" "path: 0 -> 1 -> 2 -> 3 -> 4 -> 9" "$b/plan_c" $g 0 9 weights/planner_probs_embedded.tpw
# "Performance (measured)", as written
run "topoplan bench (paper planner, 30 runs)" '"median_ms"' \
  "$b/topoplan" bench --model planner --config paper --threads 1 --backend dnnl --runs 30 --json
run "topoplan sim --bench (5 s)" '"frames_per_second"' "$b/topoplan" sim --bench --threads 1 --seconds 5 --json
run "bench_models BM_PlannerPath/1" "BM_PlannerPath/1/real_time" "$b/bench_models" --benchmark_filter=BM_PlannerPath/1
# the benchmark names the README quotes are the ones the programs register
run "bench_nn names" "BM_StreamRead/8448/real_time" "$b/bench_nn" --benchmark_list_tests
run "bench_nn names" "BM_HostGemm/" "$b/bench_nn" --benchmark_list_tests
run "bench_train names" "BM_TrainStepEmbedded" "$b/bench_train" --benchmark_list_tests
# "Shipped weights": the data set and evaluation commands, tiny (the README's: --train 20000)
run "gen-graphs (tiny: 20/5/5 graphs)" "" "$b/topoplan" gen-graphs --out "$work/g" --train 20 --val 5 --test 5 --seed 2026
run "eval-planner (tiny set, 50 resamples)" "H-SPL" "$b/topoplan" eval-planner --graphs "$work/g" \
  --weights weights/planner_probs_embedded.tpw --resamples 50
# the navigation demo, as written
run "topoplan demo (3 worlds, 20 episodes)" "neural+custom-cost" \
  "$b/topoplan" demo --seed 1 --worlds 3 --episodes 20 --planner all --fallback custom-cost
# Table 3 (the README's command with 20 worlds; here 2, two values of m)
run "topoplan eval-nav (2 worlds, m = 5 and 10)" "order by success" \
  "$b/topoplan" eval-nav --seed 1 --worlds 2 --episodes 5 --replan-steps 5,10 --controller policy-sampled --out "$work/en"
[ $fails -eq 0 ] || { echo "check-readme: $fails command(s) did not do what README.md says" >&2; exit 1; }
echo "check-readme: every command checked ran and printed what README.md says"
