// The one planning path. Every caller that turns a map or a graph into next hops goes through
// here: plan_next_waypoint() and tp_planner_plan() (capi), the Navigator, `topoplan plan`,
// `eval-planner`, the demo and the plan_cpp example. What is decided here, once:
//
//   inputs     which matrix feeds which input slot of a planner network (from the model file's
//              flags): E to the probability input; the ground-truth adjacency E* to the adjacency
//              input only when the caller asks for ground truth and has it; a model that reads
//              E* alone (the Table 2b sanity check) is refused (TP_ERR_MODEL_INPUT) when the
//              caller has no E*, never run on zeros. The diagonal rule: planners see no
//              self-edges, E_ii and E*_ii are fed as 0 whatever the map or file holds (TopoMap
//              keeps E_ii = 1, training graphs have 0: both plan the same). D goes in raw
//              (metres; the network normalises it by its max).
//   next hop   argmax of the node's row of A (lowest index on ties); seeded sampling walks the
//              row with one uniform draw, and a draw that rounding leaves past the last entry
//              takes the last node with mass. The target's own next hop is the target.
//   loops      one network pass gives every node's next hop, so whether the chain from node i
//              reaches the target is known for every node in O(n). A node whose chain loops
//              gets the request's fallback (none, a sampled hop, or a symbolic planner's hop).
//              With a symbolic fallback the combined next hops never loop where the fallback has
//              a path: fallback hops lower the fallback's cost until they meet a node whose own
//              chain reaches the target.
//   symbolic   threshold, custom cost, Bellman-Ford (include/topoplan/map/symbolic_planners.h)
//              with their parameters; on the ground truth instead of E when asked.
//   cache      a plan is kept per (graph identity, version, target, options): asking again from
//              another node, or after the robot moved, costs no new pass.
//
// Memory: every buffer is sized at create (owned, or caller memory of bytes() bytes); plan() and
// the queries never allocate.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>

#include "topoplan/core/arena.h"
#include "topoplan/core/error.h"
#include "topoplan/core/rng.h"
#include "topoplan/map/planner_kind.h"
#include "topoplan/map/symbolic_planners.h"
#include "topoplan/map/topo_map.h"
#include "topoplan/models/planner_gnn.h"

namespace tp {

// What a node whose next-hop chain loops is given instead (values = tp_fallback).
enum class LoopFallback : int {
  None = 0,         // keep the planner's own next hop; the loop is only reported
  Sample = 1,       // a hop sampled from the node's row of A (neural planner only)
  Threshold = 2,    // the threshold planner's next hop (PlanOptions::threshold)
  CustomCost = 3,   // the custom-cost planner's next hop (PlanOptions::lambda)
  BellmanFord = 4,  // the Bellman-Ford planner's next hop (PlanOptions::lambda)
};
// "none", "sample", "threshold", "custom-cost", "bellman-ford", and the inverse.
const char* loop_fallback_name(LoopFallback fallback);
bool parse_loop_fallback(const char* name, LoopFallback* out);

struct PlanOptions {
  PlannerKind planner = PlannerKind::CustomCost;
  float threshold = 0.5f;  // the threshold planner, as planner or as fallback; in [0, 1]
  float lambda = 1.0f;     // custom cost and Bellman-Ford, as planner or as fallback; >= 0
  // Plan on the ground truth: the symbolic planners search E* instead of E, and the neural
  // planner gets E* in its adjacency input (a model without one is refused). The graph must
  // have E* (GraphView::ground_truth).
  bool use_ground_truth = false;
  // Neural only: decisions sample the next node from A (seeded by the caller's Rng) instead of
  // taking its argmax. The plan's next_hops() stay the argmax.
  bool sample = false;
  LoopFallback fallback = LoopFallback::None;

  // TP_ERR_INVALID_ARGUMENT with the reason for values outside the documented ranges (also
  // enum values a C caller may have stored out of range).
  Status validate(ErrorDetail* detail) const;
  // The parameters of the symbolic search this plan (or its fallback) runs.
  PlanParams symbolic_params(PlannerKind kind) const;
};

// Identity of the graph a plan was made on, for the cache. A caller that cannot tell whether
// the graph changed passes cacheable = false and every plan() runs anew.
struct PlanKey {
  uint64_t identity = 0;
  uint64_t version = 0;
  bool cacheable = false;
};

// Where the chain of next hops from a node ends.
enum class ChainEnd : int { Target = 0, Loop = 1, NoPath = 2 };

// One decision: where a robot at `current` drives next.
struct PlanDecision {
  int current = kNoNode;
  int target = kNoNode;
  int next = kNoNode;
  // Symbolic: cost to the target along the plan; neural: -log A[current][next] (0 at the
  // target), the confidence of one step; a symbolic fallback's hop carries its cost.
  float cost = kInfiniteCost;
  bool loop = false;  // the planner's own chain from `current` does not reach the target
  LoopFallback fallback_used = LoopFallback::None;  // what chose `next` instead, when loop
};

// A TopoMap as planners read it (capacity-strided E, D and features). With
// `e_is_ground_truth` the map's E also serves as the ground-truth adjacency (a map built from
// E*, e.g. the oracle's).
GraphView map_view(const TopoMap& map, bool e_is_ground_truth = false);

// The planner network's inputs for target `target` on graph `g` under the rules above: copies
// the n x n blocks of E (and E* when it is fed) with zero diagonals into `probabilities` and
// `adjacency`, D into `distances` (each n * n floats), and points `out` at them. Errors:
// TP_ERR_CAPACITY (n > N), TP_ERR_SIZE_MISMATCH (features), TP_ERR_MODEL_INPUT (an input the
// caller cannot supply), TP_ERR_INVALID_ARGUMENT (ground truth asked of a model without an
// adjacency input), TP_ERR_OUT_OF_RANGE (target), TP_ERR_NULL_ARGUMENT.
Status pack_planner_input(const PlannerConfig& config, const GraphView& g, int target, bool use_ground_truth,
                          float* probabilities, float* adjacency, float* distances, PlannerInput* out,
                          ErrorDetail* detail);

// argmax of row[0..n) (lowest index on ties).
int next_hop_argmax(const float* row, int n);
// The node that `u` in [0, 1) picks when walking row[0..n) (a distribution).
int next_hop_sample(const float* row, int n, float u);

class Planner {
 public:
  // A planner for graphs of up to `capacity` nodes. `model` and `state` (a state of that model)
  // may be null: then only the symbolic planners are available. Both are borrowed and must
  // outlive the planner. Errors: TP_ERR_INVALID_ARGUMENT (capacity outside [1, 4096]),
  // TP_ERR_STATE_MISMATCH, TP_ERR_CAPACITY (capacity above the model's N), TP_ERR_NULL_ARGUMENT
  // (a model without a state or the reverse), TP_ERR_BUFFER_TOO_SMALL / TP_ERR_MISALIGNED
  // (caller memory).
  static Status create(int capacity, const PlannerGnn* model, PlannerState* state, std::unique_ptr<Planner>* out,
                       ErrorDetail* detail);
  // The same with every buffer in caller memory (64-byte aligned, >= bytes(capacity) bytes).
  static Status create_in(int capacity, const PlannerGnn* model, PlannerState* state, void* memory,
                          std::size_t size, std::unique_ptr<Planner>* out, ErrorDetail* detail);
  static std::size_t bytes(int capacity);

  // Plans toward `target` on `g` (n <= capacity) with `options`; reuses the cached plan when
  // key, target and options match the last successful plan. Every input is checked before
  // anything is written (E, E* and D finite, E and E* in [0, 1], D >= 0, features finite): on
  // error the previous plan stays the current one.
  Status plan(const GraphView& g, const PlanKey& key, int target, const PlanOptions& options,
              ErrorDetail* detail);

  // The current plan (valid after a successful plan()).
  bool has_plan() const { return valid_; }
  int size() const { return n_; }
  int target() const { return target_; }
  const PlanOptions& options() const { return options_; }
  // Per node: the planner's own next hop (argmax for the neural planner; kNoNode = no path).
  const int* next_hops() const { return hops_; }
  // Per node: symbolic cost to the target, or neural -log A[i][next hop] (0 at the target).
  const float* costs() const { return costs_; }
  // Per node: where the planner's own chain ends.
  ChainEnd chain_end(int node) const { return ChainEnd(ends_[node]); }
  // The neural plan's A (n x n, row i = node i's next-hop distribution) or null.
  const float* probabilities() const { return neural_ ? probs_ : nullptr; }

  // The decision for a robot at `node`: the planner's own hop where its chain reaches the target
  // (sampled from A when options.sample), the fallback's hop where it does not (when one is set
  // and has a path), else the planner's own hop; next = kNoNode when there is none. `rng` feeds
  // sampling and may be null (then argmax). Requires a plan and 0 <= node < size().
  PlanDecision decision(int node, Rng* rng) const;
  // The same with its checks: TP_ERR_INVALID_ARGUMENT (no plan), TP_ERR_OUT_OF_RANGE, and
  // TP_ERR_NO_PATH when no hop leads on (a symbolic planner without a path, and no fallback).
  Status decide(int current, Rng* rng, PlanDecision* out, ErrorDetail* detail) const;
  // The path from `source` along decisions without sampling (a Sample fallback then keeps the
  // argmax): nodes into path (source first), where it ends, its length in metres (sum of D) and
  // its cost: the sum over its hops of each hop's cost under the planner that chose it (symbolic:
  // the edge cost it searched, so a path of one symbolic planner costs cost[source] to the bit;
  // neural: -log A), kInfiniteCost unless it reaches the target. A path that loops stops before
  // its first repeated node. Uses the planner's scratch: not concurrently with plan().
  Status path(int source, int* nodes, int max_len, int* length, ChainEnd* end, float* metres, float* cost,
              ErrorDetail* detail);

  // Plans computed (network passes for the neural planner, searches otherwise) since create().
  int64_t plans_computed() const { return plans_; }

 private:
  Planner() = default;
  Status check_graph(const GraphView& g, int target, const PlanOptions& o, ErrorDetail* detail) const;
  void mark_chain_ends();
  bool by_fallback(int node) const;
  float hop_cost(int from, int to, bool by_fallback) const;

  int capacity_ = 0;
  const PlannerGnn* model_ = nullptr;
  PlannerState* state_ = nullptr;
  AlignedBuffer owned_;
  PlanScratch scratch_;
  // the planned graph's dense n x n blocks: E and E* as the network reads them, D, and the matrix
  // the symbolic searches read (E, or E* on the ground truth), kept for path lengths and costs
  float* in_probs_ = nullptr;
  float* in_adj_ = nullptr;
  float* in_dist_ = nullptr;
  float* searched_ = nullptr;
  // the current plan
  float* probs_ = nullptr;  // A, n x n
  int* hops_ = nullptr;
  float* costs_ = nullptr;
  unsigned char* ends_ = nullptr;
  int* fb_hops_ = nullptr;  // the symbolic fallback's plan
  float* fb_costs_ = nullptr;
  bool valid_ = false;
  bool neural_ = false;
  bool fallback_planned_ = false;
  int n_ = 0;
  int target_ = kNoNode;
  PlanOptions options_;
  PlanKey key_;
  int64_t plans_ = 0;
};

}  // namespace tp
