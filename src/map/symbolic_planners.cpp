#include "topoplan/map/symbolic_planners.h"

#include <cmath>
#include <cstring>

namespace tp {
namespace {

// The edge costs are stored transposed, ct[u * n + i] = c(i -> u): every loop below walks the
// edges INTO one node (the reverse search), and this keeps those walks contiguous.

// Dense Dijkstra from the target over reversed edges: dist[i] = cost of the best path i -> target.
void dijkstra(const float* ct, int n, int target, float* dist, unsigned char* settled) {
  for (int i = 0; i < n; ++i) {
    dist[i] = kInfiniteCost;
    settled[i] = 0;
  }
  dist[target] = 0.f;
  for (int round = 0; round < n; ++round) {
    // the unsettled node of least cost (lowest index on ties)
    int u = -1;
    for (int i = 0; i < n; ++i)
      if (!settled[i] && dist[i] < kInfiniteCost && (u < 0 || dist[i] < dist[u])) u = i;
    if (u < 0) break;  // the rest cannot reach the target
    settled[u] = 1;
    // relax every edge i -> u (a settled i cannot improve: costs are >= 0)
    const float* into = ct + std::size_t(u) * n;
    const float du = dist[u];
    for (int i = 0; i < n; ++i) {
      const float v = into[i] + du;
      if (v < dist[i] && !settled[i]) dist[i] = v;
    }
  }
}

// Bellman-Ford on the same costs: rounds relaxing every edge (grouped by head node u) until a
// full round changes nothing; with costs >= 0 that takes at most n rounds. The fixpoint
// dist[i] = min_j (c(i, j) + dist[j]) is the same as Dijkstra's whatever the relaxation order.
void bellman_ford(const float* ct, int n, int target, float* dist) {
  for (int i = 0; i < n; ++i) dist[i] = kInfiniteCost;
  dist[target] = 0.f;
  for (int round = 0; round <= n; ++round) {
    bool changed = false;
    for (int u = 0; u < n; ++u) {
      const float du = dist[u];
      if (!(du < kInfiniteCost)) continue;
      const float* into = ct + std::size_t(u) * n;
      for (int i = 0; i < n; ++i) {
        const float v = into[i] + du;  // inf where there is no edge
        if (v < dist[i]) {
          dist[i] = v;
          changed = true;
        }
      }
    }
    if (!changed) break;
  }
}

// Next hops from final costs: node i goes to the lowest-index j with c(i, j) + dist[j] == dist[i]
// among nodes already attached to the target's tree; nodes attach in order of (cost, index), so
// every chain ends at the target even across zero-cost edges. O(n^2).
void assign_next_hops(const float* ct, int n, int target, const float* dist, unsigned char* attached,
                      int* candidate, int* next_hop) {
  for (int i = 0; i < n; ++i) {
    next_hop[i] = kNoNode;
    attached[i] = 0;
    candidate[i] = kNoNode;
  }
  int u = target;
  next_hop[u] = u;
  for (;;) {
    attached[u] = 1;
    // u may be the next hop of every unattached node whose best cost goes through it
    const float* into = ct + std::size_t(u) * n;
    const float du = dist[u];
    for (int k = 0; k < n; ++k) {
      // (inf == inf must not count: unreachable nodes get no next hop)
      if (into[k] + du == dist[k] && dist[k] < kInfiniteCost && !attached[k] &&
          (candidate[k] == kNoNode || u < candidate[k]))
        candidate[k] = u;
    }
    u = -1;
    for (int k = 0; k < n; ++k)
      if (!attached[k] && candidate[k] != kNoNode && (u < 0 || dist[k] < dist[u])) u = k;
    if (u < 0) break;
    next_hop[u] = candidate[u];
  }
}

}  // namespace

float edge_cost(float probability, float distance, const PlanParams& params) {
  switch (params.planner) {
    case PlannerKind::Threshold:
      return probability >= params.threshold ? distance : kInfiniteCost;
    case PlannerKind::CustomCost:
    case PlannerKind::BellmanFord:
      // eq. 8: D - lambda log E; E = 0 is no edge (whatever lambda)
      if (!(probability > 0.f)) return kInfiniteCost;
      return distance - params.lambda * std::log(probability);
    case PlannerKind::Neural:
      break;
  }
  return kInfiniteCost;
}

// ---- scratch -----------------------------------------------------------------------------------

namespace {
std::size_t round64(std::size_t b) { return (b + 63) & ~std::size_t(63); }
}  // namespace

std::size_t PlanScratch::bytes(int capacity) {
  const std::size_t n = std::size_t(capacity < 0 ? 0 : capacity);
  return round64(n * n * sizeof(float)) + round64(n * sizeof(int)) + round64(n);
}

PlanScratch::PlanScratch(int capacity, void* memory) { place(capacity, memory); }

void PlanScratch::resize(int capacity) {
  owned_.assign((bytes(capacity) + 7) / 8 + 8, 0);
  // 64-byte alignment inside the owned block
  const uintptr_t a = (reinterpret_cast<uintptr_t>(owned_.data()) + 63) & ~uintptr_t(63);
  place(capacity, reinterpret_cast<void*>(a));
}

void PlanScratch::place(int capacity, void* memory) {
  capacity_ = capacity < 0 ? 0 : capacity;
  const std::size_t n = std::size_t(capacity_);
  uint8_t* p = static_cast<uint8_t*>(memory);
  cost = reinterpret_cast<float*>(p);
  p += round64(n * n * sizeof(float));
  candidate = reinterpret_cast<int*>(p);
  p += round64(n * sizeof(int));
  visited = p;
}

Status plan_symbolic(const GraphView& graph, int target, const PlanParams& params,
                     PlanScratch& scratch, int* next_hop, float* cost, ErrorDetail* detail) {
  // arguments
  const int n = graph.n;
  if (next_hop == nullptr || cost == nullptr || graph.probabilities == nullptr ||
      graph.distances == nullptr)
    return fail(detail, TP_ERR_NULL_ARGUMENT, "plan_symbolic: graph matrices and outputs are required");
  if (n < 1) return fail(detail, TP_ERR_INVALID_ARGUMENT, "plan_symbolic: the graph has %d nodes", n);
  if (graph.stride < n)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "plan_symbolic: stride %d < n = %d", graph.stride, n);
  if (target < 0 || target >= n)
    return fail(detail, TP_ERR_OUT_OF_RANGE, "target %d, the graph has %d nodes", target, n);
  switch (params.planner) {
    case PlannerKind::Threshold:
      if (!(params.threshold >= 0.f && params.threshold <= 1.f))
        return fail(detail, TP_ERR_INVALID_ARGUMENT, "threshold %g must be in [0, 1]",
                    double(params.threshold));
      break;
    case PlannerKind::CustomCost:
    case PlannerKind::BellmanFord:
      if (!std::isfinite(params.lambda) || params.lambda < 0.f)
        return fail(detail, TP_ERR_INVALID_ARGUMENT, "lambda %g must be finite and >= 0",
                    double(params.lambda));
      break;
    default:
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "planner %d is not a symbolic planner", int(params.planner));
  }
  if (scratch.capacity() < n)
    return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "plan scratch holds %d nodes, the graph has %d",
                scratch.capacity(), n);

  // edge costs (transposed), checking E and D on the way (self loops are no edge)
  float* c = scratch.cost;
  for (int i = 0; i < n; ++i) {
    const float* e = graph.probabilities + std::size_t(i) * graph.stride;
    const float* d = graph.distances + std::size_t(i) * graph.stride;
    for (int j = 0; j < n; ++j) {
      if (!std::isfinite(e[j]))
        return fail(detail, TP_ERR_NOT_FINITE, "E[%d][%d] is not finite", i, j);
      if (e[j] < 0.f || e[j] > 1.f)
        return fail(detail, TP_ERR_PROBABILITY_RANGE, "E[%d][%d] = %g outside [0, 1]", i, j, double(e[j]));
      if (!std::isfinite(d[j])) return fail(detail, TP_ERR_NOT_FINITE, "D[%d][%d] is not finite", i, j);
      if (d[j] < 0.f)
        return fail(detail, TP_ERR_INVALID_ARGUMENT, "D[%d][%d] = %g is negative", i, j, double(d[j]));
      c[std::size_t(j) * n + i] = i == j ? kInfiniteCost : edge_cost(e[j], d[j], params);
    }
  }

  // costs toward the target, then next hops (outputs written only now: nothing can fail)
  if (params.planner == PlannerKind::BellmanFord)
    bellman_ford(c, n, target, cost);
  else
    dijkstra(c, n, target, cost, scratch.visited);
  assign_next_hops(c, n, target, cost, scratch.visited, scratch.candidate, next_hop);
  return TP_OK;
}

Status extract_path(const int* next_hop, int n, int source, int target, int* path, int max_len,
                    int* length, ErrorDetail* detail) {
  if (next_hop == nullptr || length == nullptr || (path == nullptr && max_len > 0))
    return fail(detail, TP_ERR_NULL_ARGUMENT, "extract_path: next_hop, path and length are required");
  *length = 0;
  if (n < 1) return fail(detail, TP_ERR_INVALID_ARGUMENT, "extract_path: %d nodes", n);
  if (source < 0 || source >= n || target < 0 || target >= n)
    return fail(detail, TP_ERR_OUT_OF_RANGE, "extract_path: source %d / target %d outside [0, %d)",
                source, target, n);
  // walk once to measure (a simple path visits at most n nodes), then write
  int count = 1;
  for (int cur = source; cur != target; ++count) {
    const int next = next_hop[cur];
    if (next == kNoNode)
      return fail(detail, TP_ERR_NO_PATH, "no path from %d to %d (node %d has no next hop)", source,
                  target, cur);
    if (next < 0 || next >= n)
      return fail(detail, TP_ERR_OUT_OF_RANGE, "next_hop[%d] = %d outside [-1, %d)", cur, next, n);
    if (count >= n)
      return fail(detail, TP_ERR_NO_PATH, "next hops from %d loop without reaching %d", source, target);
    cur = next;
  }
  if (count > max_len)
    return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "the path has %d nodes, the buffer %d", count, max_len);
  int cur = source;
  for (int k = 0; k < count; ++k) {
    path[k] = cur;
    cur = next_hop[cur];
  }
  *length = count;
  return TP_OK;
}

}  // namespace tp
