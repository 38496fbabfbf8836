#!/usr/bin/env bash
# Runs the libFuzzer targets of tests/fuzz (built by the `asan` preset: clang, ASan + UBSan) on
# seed corpora made from the repository's own files, and prints one line per target: executions,
# edge coverage (libFuzzer's cov), features (ft), corpus size, and whether it found anything.
#   bash tools/fuzz.sh [--build build-asan] [--seconds 45] [--parallel 1] [--nice 10] [--timeout 20]
#                      [--work DIR] [--cli build/bin/topoplan] [TARGET...]
# TARGETs: tpw graph_json graph_binary safetensors floorplan_text floorplan_png urdf (default all,
# --parallel of them at a time, each at niceness --nice: a long run beside other work wants a low
# one, since a starved fuzzer hits the per-input timeout on inputs that are not slow). A crash, a
# leak, a timeout (--timeout, 20 s per input; more for a long run on a loaded machine) or a memory
# blow-up (-rss_limit_mb=2048) fails the run: the input is kept in WORK/<target>/artifacts/ and the
# exit status is 1. The seeds: weights/*.tpw, tests/data/golden/*.tpw, examples/graphs/*.json,
# examples/floorplans/*, examples/robots/*.urdf, and files the release CLI (--cli) makes from
# them when it is built (graph sets by gen-graphs, .safetensors by convert, a checkpoint of the
# safetensors target's tiny trainer, weights of every model kind by init, a quantized planner). The corpus grows in
# WORK/<target>/corpus (default WORK: build-asan/fuzz-work), so a later run continues from it.
set -euo pipefail
cd "$(dirname "$0")/.."
build=build-asan
seconds=45
work=""
cli=build/bin/topoplan
parallel=1
niceness=10
timeout=20
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --build) build="$2"; shift 2 ;;
    --seconds) seconds="$2"; shift 2 ;;
    --work) work="$2"; shift 2 ;;
    --cli) cli="$2"; shift 2 ;;
    --parallel) parallel="$2"; shift 2 ;;
    --nice) niceness="$2"; shift 2 ;;
    --timeout) timeout="$2"; shift 2 ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    *) targets+=("$1"); shift ;;
  esac
done
[ ${#targets[@]} -gt 0 ] || targets=(tpw graph_json graph_binary safetensors floorplan_text floorplan_png urdf)
work=${work:-$build/fuzz-work}
mkdir -p "$work"
root=$(pwd)

# seed files for one target into DIR (copies: the fuzzer adds to its corpus, never to the tree)
seed() {
  local target=$1 dir=$2 tmp
  mkdir -p "$dir"
  tmp=$(mktemp -d)
  case "$target" in
    tpw)
      # (weights/ and the golden files share names: each keeps its folder in its name)
      for f in weights/*.tpw; do cp "$f" "$dir/weights_$(basename "$f")"; done
      for f in tests/data/golden/*.tpw; do cp "$f" "$dir/golden_$(basename "$f")"; done
      if [ -x "$cli" ]; then
        for m in planner link policy; do "$cli" init --model "$m" --config embedded --seed 1 -o "$dir/init_$m.tpw" >/dev/null; done
        # a quantized planner (int8/int16 tensors, quantization scales), calibrated on 3 graphs
        "$cli" gen-graphs --out "$tmp/g" --train 0 --val 3 --test 0 >/dev/null &&
          "$cli" quantize --weights weights/planner_gt_embedded.tpw --calib "$tmp/g/val.tpg" \
            --out "$dir/quantized_planner_gt_embedded.tpw" >/dev/null
      fi ;;
    graph_json)
      cp examples/graphs/*.json "$dir"/
      [ -x "$cli" ] && "$cli" gen-graphs --out "$tmp/g" --train 2 --val 1 --test 1 --n-min 3 --n-max 6 --json-examples 3 >/dev/null &&
        cp "$tmp"/g/json/*.json "$dir"/ 2>/dev/null || true ;;
    graph_binary)
      [ -x "$cli" ] && "$cli" gen-graphs --out "$tmp/g" --train 3 --val 1 --test 1 --n-min 3 --n-max 6 >/dev/null &&
        cp "$tmp"/g/*.tpg "$dir"/ || true ;;
    safetensors)
      TOPOPLAN_FUZZ_SEED_OUT="$dir/checkpoint.safetensors" "$build/bin/fuzz_safetensors" -runs=0 >/dev/null 2>&1 || true
      rm -f "$dir"/*.prev.safetensors
      if [ -x "$cli" ]; then
        for w in weights/*.tpw; do "$cli" convert "$w" "$dir/$(basename "$w" .tpw).safetensors" >/dev/null; done
        "$cli" init --model policy --config embedded --seed 1 -o "$tmp/p.tpw" >/dev/null &&
          "$cli" convert "$tmp/p.tpw" "$dir/policy.safetensors" >/dev/null
      fi ;;
    floorplan_text) cp examples/floorplans/*.txt "$dir"/ ;;
    floorplan_png) cp examples/floorplans/*.png "$dir"/ ;;
    urdf) cp examples/robots/*.urdf "$dir"/ ;;
    *) echo "fuzz.sh: unknown target '$target'" >&2; rm -rf "$tmp"; return 2 ;;
  esac
  rm -rf "$tmp"
}

# one target: seeds, the run, its summary line in WORK/<target>/summary; the exit status
run_target() {
  local t=$1 bin="$build/bin/fuzz_$1" d="$work/$1" rc=0 dict=() log execs last cov ft corp verdict
  mkdir -p "$d/corpus" "$d/artifacts"
  rm -rf "$d/seeds"
  seed "$t" "$d/seeds"
  [ -f "tests/fuzz/$t.dict" ] && dict=(-dict="$root/tests/fuzz/$t.dict")
  log="$d/last.log"
  # new inputs go to the first directory (the corpus); the seeds are read
  (cd "$d" && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
     nice -n "$niceness" "$root/$bin" -max_total_time="$seconds" -timeout="$timeout" -rss_limit_mb=2048 -print_final_stats=1 \
     -artifact_prefix=artifacts/ "${dict[@]}" corpus seeds) >"$log" 2>&1 || rc=$?
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  last=$(grep -E '^#[0-9]+' "$log" | tail -1 || true)
  cov=$(echo "$last" | sed -n 's/.* cov: \([0-9]*\).*/\1/p')
  ft=$(echo "$last" | sed -n 's/.* ft: \([0-9]*\).*/\1/p')
  corp=$(echo "$last" | sed -n 's/.* corp: \([0-9]*\/[0-9a-zA-Z]*\).*/\1/p')
  if [ $rc -eq 0 ]; then verdict=ok; else verdict="FOUND SOMETHING (exit $rc: $log, $d/artifacts)"; fi
  printf 'fuzz %-15s %6ss  execs %-10s cov %-6s ft %-7s corpus %-10s %s\n' "$t" "$seconds" "${execs:-?}" \
    "${cov:-?}" "${ft:-?}" "${corp:-?}" "$verdict" >"$d/summary"
  return $rc
}

for t in "${targets[@]}"; do
  [ -x "$build/bin/fuzz_$t" ] ||
    { echo "fuzz.sh: $build/bin/fuzz_$t not built (cmake --preset asan && cmake --build build-asan --target fuzz_$t)" >&2; exit 2; }
done
# up to --parallel targets at a time
pids=()
names=()
for t in "${targets[@]}"; do
  while [ "$(jobs -rp | wc -l)" -ge "$parallel" ]; do wait -n || true; done
  run_target "$t" &
  pids+=($!)
  names+=("$t")
done
status=0
for k in "${!pids[@]}"; do
  rc=0
  wait "${pids[$k]}" || rc=$?
  t=${names[$k]}
  cat "$work/$t/summary"
  if [ $rc -ne 0 ]; then status=1; tail -40 "$work/$t/last.log" >&2; fi
done
exit $status
