// Symbolic planners on the uncertain graph (paper section 5, "Symbolic baselines"):
//   threshold   - Dijkstra on the graph {E >= tau}, edge cost D
//   custom cost - Dijkstra with cost(i, j) = D_ij - lambda * log(E_ij)   (eq. 8), E_ij = 0 = no edge
//   Bellman-Ford- the same custom cost by Bellman-Ford (the neural planner's inductive bias)
// Each computes, for every node, its next hop toward the target and its cost to the target
// (single-target search on the reversed graph). Edges are directed: E[i][j] is the edge i -> j.
// Ties: among equal-cost next hops the lowest index wins, so results are deterministic.
// No allocation: callers pass a PlanScratch sized for the capacity.
#pragma once

#include <limits>
#include <vector>

#include "topoplan/core/error.h"

namespace tp {

constexpr int kNoNode = -1;
constexpr float kInfiniteCost = std::numeric_limits<float>::infinity();

enum class SymbolicPlanner : int { Threshold = 0, CustomCost = 1, BellmanFord = 2 };

struct PlanScratch {
  explicit PlanScratch(int capacity = 0) { resize(capacity); }
  void resize(int capacity) { visited.assign(capacity, 0); cost.assign(std::size_t(capacity) * capacity, 0.f); }
  std::vector<unsigned char> visited;
  std::vector<float> cost;  // edge cost matrix
};

// Graph view: n nodes, row stride `stride` (>= n) for both matrices.
struct GraphView {
  int n = 0;
  int stride = 0;
  const float* probabilities = nullptr;  // E
  const float* distances = nullptr;      // D
};

struct PlanParams {
  SymbolicPlanner planner = SymbolicPlanner::Threshold;
  float threshold = 0.5f;  // tau, for Threshold
  float lambda = 1.0f;     // for CustomCost and BellmanFord
};

// next_hop[i] = next node from i toward target (target's own = target, unreachable = kNoNode);
// cost[i] = path cost (kInfiniteCost when unreachable). Both arrays have n entries.
Status plan_symbolic(const GraphView& graph, int target, const PlanParams& params,
                     PlanScratch& scratch, int* next_hop, float* cost, ErrorDetail* detail);

// Follows next_hop from source to target; writes at most max_len nodes (source first, target
// last) and their count. TP_ERR_NO_PATH if the chain breaks or loops.
Status extract_path(const int* next_hop, int n, int source, int target, int* path, int max_len,
                    int* length, ErrorDetail* detail);

}  // namespace tp
