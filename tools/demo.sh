#!/usr/bin/env bash
# The main job: builds topoplan, maps simulated apartments and navigates them with every
# planner (the navigation demo), then plans on the bundled apartment graph through the command
# line and the C example (with the shipped planner weights when weights/ has them).
#   bash tools/demo.sh                 from the repository root
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)" --target topoplan plan_c plan_cpp
echo "== topoplan demo: map 3 simulated apartments by exploration, then navigate 20 episodes in each"
echo "   with every planner, the neural ones also with the custom cost where their chain loops;"
echo "   the shipped learned local policy drives between waypoints on rendered RGB-D"
echo "   (pictures in build/demo/)"
build/bin/topoplan demo --seed 1 --worlds 3 --episodes 20 --planner all --fallback custom-cost --out build/demo
graph=examples/graphs/apartment.json
echo "== $graph: 12 places of a small apartment; ground-truth shortest path 0 -> 2 -> 4 -> 9"
echo "== topoplan plan: Dijkstra on edges with probability >= 0.5"
build/bin/topoplan plan --graph "$graph" --source 0 --target 9 --planner threshold --threshold 0.5
echo "== topoplan plan: Dijkstra on the custom cost D - 5 log E"
build/bin/topoplan plan --graph "$graph" --source 0 --target 9 --planner custom-cost --lambda 5
weights=weights/planner_probs_embedded.tpw
if [ -f "$weights" ]; then
  echo "== topoplan plan: neural planner ($weights); where its argmax chain loops, the custom cost"
  build/bin/topoplan plan --graph "$graph" --source 0 --target 9 --planner neural --weights "$weights" \
    --fallback custom-cost --lambda 5
  echo "== C example (plan_next_waypoint: neural, custom-cost fallback where the neural chain loops)"
  build/bin/plan_c "$graph" 0 9 "$weights"
else
  echo "== C example (plan_next_waypoint, custom cost)"
  build/bin/plan_c "$graph" 0 9
fi
