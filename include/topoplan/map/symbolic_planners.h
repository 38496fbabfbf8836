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

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "topoplan/core/error.h"
#include "topoplan/map/planner_kind.h"

namespace tp {

constexpr int kNoNode = -1;
constexpr float kInfiniteCost = std::numeric_limits<float>::infinity();

// Scratch of one search: n x n edge costs and two n-vectors. Owned (the capacity constructor) or
// placed in caller memory of bytes(capacity) bytes (64-byte aligned), for states that live in
// caller memory.
class PlanScratch {
 public:
  explicit PlanScratch(int capacity = 0) { resize(capacity); }
  PlanScratch(int capacity, void* memory);
  static std::size_t bytes(int capacity);
  // Owned storage of `capacity` nodes (drops caller memory).
  void resize(int capacity);
  int capacity() const { return capacity_; }
  unsigned char* visited = nullptr;  // n
  int* candidate = nullptr;          // n: per node, best settled successor so far
  float* cost = nullptr;             // n x n: edge costs, transposed

 private:
  void place(int capacity, void* memory);
  int capacity_ = 0;
  std::vector<std::uint64_t> owned_;
};

// A graph as the planners read it: n nodes, rows `stride` (>= n) floats apart in every matrix.
// E and D are required; the rest is optional and only read by the planners that use it.
struct GraphView {
  int n = 0;
  int stride = 0;
  const float* probabilities = nullptr;  // E
  const float* distances = nullptr;      // D (metres)
  const float* ground_truth = nullptr;   // E* (0/1), optional
  const float* features = nullptr;       // n x feature_dim (rows feature_dim apart), optional
  int feature_dim = 0;
};

struct PlanParams {
  PlannerKind planner = PlannerKind::Threshold;  // a symbolic kind
  float threshold = 0.5f;  // tau, for Threshold
  float lambda = 1.0f;     // for CustomCost and BellmanFord
};

// next_hop[i] = next node from i toward target (target's own = target, unreachable = kNoNode);
// cost[i] = path cost (kInfiniteCost when unreachable; 0 for the target). Both arrays have n
// entries and are written only on success. The search reads graph.probabilities (E) and
// graph.distances (D) only.
// Errors: TP_ERR_NULL_ARGUMENT, TP_ERR_INVALID_ARGUMENT (n < 1, stride < n, threshold outside
// [0, 1], lambda not finite or < 0, a planner that is not symbolic, negative distance),
// TP_ERR_OUT_OF_RANGE (target), TP_ERR_BUFFER_TOO_SMALL (scratch), TP_ERR_NOT_FINITE /
// TP_ERR_PROBABILITY_RANGE (E or D entries).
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

}  // namespace tp
