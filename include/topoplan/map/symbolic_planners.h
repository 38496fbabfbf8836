// Symbolic planners on the uncertain graph (paper section 5, "Symbolic baselines"):
//   threshold   - Dijkstra on the graph {E >= tau}, edge cost D
//   custom cost - Dijkstra with cost(i, j) = D_ij - lambda * log(E_ij)   (eq. 8), E_ij = 0 = no edge
//   Bellman-Ford- the same custom cost by Bellman-Ford (the neural planner's inductive bias)
// Each computes, for every node, its next hop toward the target and its cost to the target
// (single-target search on the reversed graph). Edges are directed: E[i][j] is the edge i -> j.
// Self loops (E[i][i]) are ignored. Edge costs are >= 0, so the search is a dense O(n^2)
// Dijkstra from the target over reversed edges (right for the n <= 256 of a topological map).
// Ties: among equal-cost next hops the lowest index wins, so results are deterministic. (With
// zero-cost edges, e.g. two nodes at the same position joined by E = 1, the next hop is taken
// among nodes already settled toward the target, so next-hop chains never loop.)
// Dijkstra and Bellman-Ford reach the same fixpoint cost[i] = min_j (c(i, j) + cost[j]) with the
// same float additions, so CustomCost and BellmanFord give bit-identical results.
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
  void resize(int capacity) {
    visited.assign(std::size_t(capacity), 0);
    candidate.assign(std::size_t(capacity), 0);
    cost.assign(std::size_t(capacity) * capacity, 0.f);
  }
  int capacity() const { return int(visited.size()); }
  std::vector<unsigned char> visited;
  std::vector<int> candidate;  // per node: best settled successor so far
  std::vector<float> cost;     // edge cost matrix, n x n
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
// cost[i] = path cost (kInfiniteCost when unreachable; 0 for the target). Both arrays have n
// entries and are written only on success.
// Errors: TP_ERR_NULL_ARGUMENT, TP_ERR_INVALID_ARGUMENT (n < 1, stride < n, threshold outside
// [0, 1], lambda not finite or < 0, unknown planner, negative distance), TP_ERR_OUT_OF_RANGE
// (target), TP_ERR_BUFFER_TOO_SMALL (scratch), TP_ERR_NOT_FINITE / TP_ERR_PROBABILITY_RANGE
// (E or D entries).
Status plan_symbolic(const GraphView& graph, int target, const PlanParams& params,
                     PlanScratch& scratch, int* next_hop, float* cost, ErrorDetail* detail);

// Follows next_hop from source to target; writes at most max_len nodes (source first, target
// last) and their count. TP_ERR_NO_PATH if the chain breaks or loops (*length = 0 then),
// TP_ERR_BUFFER_TOO_SMALL if the path has more than max_len nodes, TP_ERR_OUT_OF_RANGE for a
// source/target outside [0, n) or a next hop outside [-1, n).
Status extract_path(const int* next_hop, int n, int source, int target, int* path, int max_len,
                    int* length, ErrorDetail* detail);

// Cost of edge i -> j under params (kInfiniteCost when there is no edge; i == j is no edge);
// the one definition used by the planners, exposed for tests and evaluators.
float edge_cost(float probability, float distance, const PlanParams& params);

// Name of a planner ("threshold", "custom-cost", "bellman-ford") and its inverse.
const char* symbolic_planner_name(SymbolicPlanner planner);
bool parse_symbolic_planner(const char* name, SymbolicPlanner* out);

}  // namespace tp
