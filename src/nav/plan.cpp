// The one planning path (include/topoplan/nav/plan.h).
#include "topoplan/nav/plan.h"

#include <cmath>
#include <cstring>
#include <initializer_list>

namespace tp {
namespace {

constexpr int kMaxCapacity = 4096;

// Copies the n x n block of a strided matrix into dense rows, zeroing the diagonal.
void copy_block(const float* src, int stride, int n, bool zero_diagonal, float* dst) {
  for (int i = 0; i < n; ++i) {
    std::memcpy(dst + std::size_t(i) * n, src + std::size_t(i) * stride, sizeof(float) * std::size_t(n));
    if (zero_diagonal) dst[std::size_t(i) * n + i] = 0.0f;
  }
}

bool planner_from_fallback(LoopFallback f, PlannerKind* out) {
  switch (f) {
    case LoopFallback::Threshold: *out = PlannerKind::Threshold; return true;
    case LoopFallback::CustomCost: *out = PlannerKind::CustomCost; return true;
    case LoopFallback::BellmanFord: *out = PlannerKind::BellmanFord; return true;
    case LoopFallback::None:
    case LoopFallback::Sample: break;
  }
  return false;
}

bool same_options(const PlanOptions& a, const PlanOptions& b) {
  return a.planner == b.planner && a.threshold == b.threshold && a.lambda == b.lambda &&
         a.use_ground_truth == b.use_ground_truth && a.sample == b.sample && a.fallback == b.fallback;
}

}  // namespace

// ---- names and options -------------------------------------------------------------------------

const char* loop_fallback_name(LoopFallback f) {
  switch (f) {
    case LoopFallback::None: return "none";
    case LoopFallback::Sample: return "sample";
    case LoopFallback::Threshold: return "threshold";
    case LoopFallback::CustomCost: return "custom-cost";
    case LoopFallback::BellmanFord: return "bellman-ford";
  }
  return "unknown";
}

bool parse_loop_fallback(const char* name, LoopFallback* out) {
  if (name == nullptr || out == nullptr) return false;
  for (LoopFallback f : {LoopFallback::None, LoopFallback::Sample, LoopFallback::Threshold, LoopFallback::CustomCost,
                         LoopFallback::BellmanFord}) {
    if (std::strcmp(name, loop_fallback_name(f)) == 0) {
      *out = f;
      return true;
    }
  }
  return false;
}

Status PlanOptions::validate(ErrorDetail* detail) const {
  const int p = int(planner), f = int(fallback);
  if (p < int(PlannerKind::Neural) || p > int(PlannerKind::BellmanFord))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "unknown planner %d", p);
  if (f < int(LoopFallback::None) || f > int(LoopFallback::BellmanFord))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "unknown loop fallback %d", f);
  // the parameters of the searches this plan runs (the others are not read)
  const bool tau = planner == PlannerKind::Threshold || fallback == LoopFallback::Threshold;
  const bool lam = planner == PlannerKind::CustomCost || planner == PlannerKind::BellmanFord ||
                   fallback == LoopFallback::CustomCost || fallback == LoopFallback::BellmanFord;
  if (tau && !(threshold >= 0.0f && threshold <= 1.0f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "threshold %g must be in [0, 1]", double(threshold));
  if (lam && !(std::isfinite(lambda) && lambda >= 0.0f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "lambda %g must be finite and >= 0", double(lambda));
  if (planner != PlannerKind::Neural && (sample || fallback == LoopFallback::Sample))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "sampling needs the neural planner (symbolic plans are deterministic)");
  return TP_OK;
}

PlanParams PlanOptions::symbolic_params(PlannerKind kind) const {
  PlanParams p;
  p.planner = kind;
  p.threshold = threshold;
  p.lambda = lambda;
  return p;
}

GraphView map_view(const TopoMap& map, bool e_is_ground_truth) {
  GraphView g;
  g.n = map.size();
  g.stride = map.capacity();
  g.probabilities = map.probabilities();
  g.distances = map.distances();
  g.ground_truth = e_is_ground_truth ? map.probabilities() : nullptr;
  g.features = map.feature_dim() > 0 ? map.features() : nullptr;
  g.feature_dim = map.feature_dim();
  return g;
}

// ---- input packing and next hops ---------------------------------------------------------------

Status pack_planner_input(const PlannerConfig& c, const GraphView& g, int target, bool use_ground_truth,
                          float* probabilities, float* adjacency, float* distances, PlannerInput* out,
                          ErrorDetail* detail) {
  if (out == nullptr || probabilities == nullptr || adjacency == nullptr || distances == nullptr ||
      g.probabilities == nullptr || g.distances == nullptr)
    return fail(detail, TP_ERR_NULL_ARGUMENT, "pack_planner_input: graph matrices and buffers are required");
  const int n = g.n;
  if (n < 1) return fail(detail, TP_ERR_EMPTY_MAP, "the graph has no nodes");
  if (g.stride < n) return fail(detail, TP_ERR_INVALID_ARGUMENT, "row stride %d < %d nodes", g.stride, n);
  if (n > c.N) return fail(detail, TP_ERR_CAPACITY, "the graph has %d nodes, the planner takes at most %d", n, c.N);
  if (target < 0 || target >= n)
    return fail(detail, TP_ERR_OUT_OF_RANGE, "target %d is not a node (the graph has %d)", target, n);
  if (c.use_visual && (g.features == nullptr || g.feature_dim != c.K))
    return fail(detail, TP_ERR_SIZE_MISMATCH, "the planner needs %d-float node features, the graph has %s", c.K,
                g.features == nullptr ? "none" : "another size");
  if (use_ground_truth && !c.input_adjacency)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "ground truth asked, but this planner has no adjacency input");
  if (use_ground_truth && g.ground_truth == nullptr)
    return fail(detail, TP_ERR_MODEL_INPUT, "ground truth asked, but the graph has no ground-truth adjacency");
  if (c.input_adjacency && !c.input_probabilities && !use_ground_truth)
    return fail(detail, TP_ERR_MODEL_INPUT,
                "this planner reads ground-truth adjacency only (a sanity-check model); it cannot plan on "
                "edge probabilities");

  PlannerInput in;
  in.num_nodes = n;
  in.target = target;
  in.features = c.use_visual ? g.features : nullptr;
  copy_block(g.distances, g.stride, n, false, distances);
  in.distances = distances;
  if (c.input_probabilities) {
    copy_block(g.probabilities, g.stride, n, true, probabilities);
    in.probabilities = probabilities;
  }
  // the adjacency input is E* when asked for, else zeros (a mod-drop model deployed on E)
  if (use_ground_truth) {
    copy_block(g.ground_truth, g.stride, n, true, adjacency);
    in.adjacency = adjacency;
  }
  *out = in;
  return TP_OK;
}

int next_hop_argmax(const float* row, int n) {
  int best = 0;
  for (int j = 1; j < n; ++j)
    if (row[j] > row[best]) best = j;
  return best;
}

int next_hop_sample(const float* row, int n, float u) {
  for (int j = 0; j < n; ++j) {
    u -= row[j];
    if (u < 0.0f) return j;
  }
  // rounding left u >= 0: the last node with mass
  for (int j = n - 1; j >= 0; --j)
    if (row[j] > 0.0f) return j;
  return n - 1;
}

// ---- Planner -----------------------------------------------------------------------------------

namespace {

std::size_t round64(std::size_t b) { return (b + 63) & ~std::size_t(63); }

// The layout of a planner's memory: six n x n float blocks, the per-node arrays, the scratch.
struct Layout {
  std::size_t block, vec_f, vec_i, vec_b, scratch, total;
  explicit Layout(int capacity) {
    const std::size_t c = std::size_t(capacity);
    block = round64(c * c * sizeof(float));
    vec_f = round64(c * sizeof(float));
    vec_i = round64(c * sizeof(int));
    vec_b = round64(c);
    scratch = round64(PlanScratch::bytes(capacity));
    total = 5 * block + 2 * vec_f + 2 * vec_i + vec_b + scratch;
  }
};

// The first entry of an n x n strided block that is not finite or outside [lo, hi].
Status check_block(const float* m, int stride, int n, float lo, float hi, Status out_of_range, const char* name,
                   ErrorDetail* detail) {
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const float v = m[std::size_t(i) * stride + j];
      if (!std::isfinite(v)) return fail(detail, TP_ERR_NOT_FINITE, "%s[%d][%d] is not finite", name, i, j);
      if (v < lo || v > hi)
        return fail(detail, out_of_range, "%s[%d][%d] = %g is outside [%g, %g]", name, i, j, double(v), double(lo),
                    double(hi));
    }
  return TP_OK;
}

}  // namespace

std::size_t Planner::bytes(int capacity) { return Layout(capacity < 1 ? 1 : capacity).total; }

Status Planner::create(int capacity, const PlannerGnn* model, PlannerState* state, std::unique_ptr<Planner>* out,
                       ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "null output");
  if (capacity < 1 || capacity > kMaxCapacity)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "capacity %d outside [1, %d]", capacity, kMaxCapacity);
  AlignedBuffer mem = allocate_aligned(bytes(capacity));
  if (!mem) return fail(detail, TP_ERR_OUT_OF_MEMORY, "cannot allocate %zu bytes of plan memory", bytes(capacity));
  void* base = mem.get();
  TP_RETURN_IF_ERROR(create_in(capacity, model, state, base, bytes(capacity), out, detail));
  (*out)->owned_ = std::move(mem);
  return TP_OK;
}

Status Planner::create_in(int capacity, const PlannerGnn* model, PlannerState* state, void* memory, std::size_t size,
                          std::unique_ptr<Planner>* out, ErrorDetail* detail) {
  if (out == nullptr || memory == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "null output or memory");
  if (capacity < 1 || capacity > kMaxCapacity)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "capacity %d outside [1, %d]", capacity, kMaxCapacity);
  if (reinterpret_cast<uintptr_t>(memory) % 64 != 0)
    return fail(detail, TP_ERR_MISALIGNED, "plan memory must be 64-byte aligned");
  const Layout L(capacity);
  if (size < L.total)
    return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "plan memory of %zu bytes, %zu needed", size, L.total);
  if ((model == nullptr) != (state == nullptr))
    return fail(detail, TP_ERR_NULL_ARGUMENT, "the neural planner needs both a model and its state");
  if (model != nullptr && state->model() != model)
    return fail(detail, TP_ERR_STATE_MISMATCH, "the planner state was made for another model");
  if (model != nullptr && capacity > model->config().N)
    return fail(detail, TP_ERR_CAPACITY, "graphs of up to %d nodes, the planner takes at most %d", capacity,
                model->config().N);
  std::unique_ptr<Planner> p(new Planner());
  p->capacity_ = capacity;
  p->model_ = model;
  p->state_ = state;
  uint8_t* m = static_cast<uint8_t*>(memory);
  auto take = [&](std::size_t bytes) {
    uint8_t* r = m;
    m += bytes;
    return r;
  };
  p->in_probs_ = reinterpret_cast<float*>(take(L.block));
  p->in_adj_ = reinterpret_cast<float*>(take(L.block));
  p->in_dist_ = reinterpret_cast<float*>(take(L.block));
  p->searched_ = reinterpret_cast<float*>(take(L.block));
  p->probs_ = reinterpret_cast<float*>(take(L.block));
  p->costs_ = reinterpret_cast<float*>(take(L.vec_f));
  p->fb_costs_ = reinterpret_cast<float*>(take(L.vec_f));
  p->hops_ = reinterpret_cast<int*>(take(L.vec_i));
  p->fb_hops_ = reinterpret_cast<int*>(take(L.vec_i));
  p->ends_ = take(L.vec_b);
  p->scratch_ = PlanScratch(capacity, take(L.scratch));
  *out = std::move(p);
  return TP_OK;
}

Status Planner::check_graph(const GraphView& g, int target, const PlanOptions& o, ErrorDetail* detail) const {
  TP_RETURN_IF_ERROR(o.validate(detail));
  if (g.probabilities == nullptr || g.distances == nullptr)
    return fail(detail, TP_ERR_NULL_ARGUMENT, "the graph's E and D are required");
  const int n = g.n;
  if (n < 1) return fail(detail, TP_ERR_EMPTY_MAP, "the graph has no nodes");
  if (n > capacity_) return fail(detail, TP_ERR_CAPACITY, "the graph has %d nodes, this planner takes at most %d (its N)", n, capacity_);
  if (g.stride < n) return fail(detail, TP_ERR_INVALID_ARGUMENT, "row stride %d < %d nodes", g.stride, n);
  if (target < 0 || target >= n)
    return fail(detail, TP_ERR_OUT_OF_RANGE, "target %d is not a node (the graph has %d)", target, n);
  if (o.use_ground_truth && g.ground_truth == nullptr)
    return fail(detail, TP_ERR_MODEL_INPUT, "planning on the ground truth, but the graph has no ground-truth adjacency");
  if (o.planner == PlannerKind::Neural && model_ == nullptr)
    return fail(detail, TP_ERR_NULL_ARGUMENT, "the neural planner needs a planner model and state");
  // the values, before anything is written (the network and the searches would refuse them too,
  // but after this plan's buffers had been overwritten)
  TP_RETURN_IF_ERROR(check_block(g.probabilities, g.stride, n, 0.0f, 1.0f, TP_ERR_PROBABILITY_RANGE, "E", detail));
  TP_RETURN_IF_ERROR(check_block(g.distances, g.stride, n, 0.0f, kInfiniteCost, TP_ERR_INVALID_ARGUMENT, "D", detail));
  if (o.use_ground_truth)
    TP_RETURN_IF_ERROR(check_block(g.ground_truth, g.stride, n, 0.0f, 1.0f, TP_ERR_PROBABILITY_RANGE, "E*", detail));
  if (o.planner == PlannerKind::Neural) {
    const PlannerConfig& c = model_->config();
    if (c.use_visual && g.features != nullptr && g.feature_dim == c.K)
      for (std::size_t k = 0; k < std::size_t(n) * std::size_t(c.K); ++k)
        if (!std::isfinite(g.features[k])) return fail(detail, TP_ERR_NOT_FINITE, "feature %zu is not finite", k);
  }
  return TP_OK;
}

Status Planner::plan(const GraphView& g, const PlanKey& key, int target, const PlanOptions& o, ErrorDetail* detail) {
  if (valid_ && key.cacheable && key_.cacheable && key.identity == key_.identity && key.version == key_.version &&
      target == target_ && g.n == n_ && same_options(o, options_))
    return TP_OK;
  TP_RETURN_IF_ERROR(check_graph(g, target, o, detail));
  const int n = g.n;
  PlannerInput in;
  if (o.planner == PlannerKind::Neural)
    TP_RETURN_IF_ERROR(pack_planner_input(model_->config(), g, target, o.use_ground_truth, in_probs_, in_adj_,
                                          in_dist_, &in, detail));
  // below, only a network pass whose huge weights overflow fails (TP_ERR_NOT_FINITE); the plan
  // is then dropped rather than mixed, and the next call plans afresh
  valid_ = false;
  // the symbolic searches read E* in place of E when planning on the ground truth
  GraphView searched = g;
  if (o.use_ground_truth) searched.probabilities = g.ground_truth;
  copy_block(searched.probabilities, g.stride, n, false, searched_);
  copy_block(g.distances, g.stride, n, false, in_dist_);
  if (o.planner == PlannerKind::Neural) {
    TP_RETURN_IF_ERROR(model_->forward(in, *state_, probs_, nullptr, detail));
    // one pass answers every node: argmax of its row, cost = -log A (the target stays put)
    for (int i = 0; i < n; ++i) {
      hops_[i] = i == target ? target : next_hop_argmax(probs_ + std::size_t(i) * n, n);
      costs_[i] = i == target ? 0.0f : -std::log(probs_[std::size_t(i) * n + hops_[i]]);
    }
  } else {
    TP_RETURN_IF_ERROR(plan_symbolic(searched, target, o.symbolic_params(o.planner), scratch_, hops_, costs_, detail));
  }
  PlannerKind fallback_kind = PlannerKind::Neural;
  fallback_planned_ = planner_from_fallback(o.fallback, &fallback_kind);
  if (fallback_planned_)
    TP_RETURN_IF_ERROR(plan_symbolic(searched, target, o.symbolic_params(fallback_kind), scratch_, fb_hops_, fb_costs_,
                                     detail));
  neural_ = o.planner == PlannerKind::Neural;
  n_ = n;
  target_ = target;
  options_ = o;
  key_ = key;
  valid_ = true;
  ++plans_;
  mark_chain_ends();
  return TP_OK;
}

void Planner::mark_chain_ends() {
  // ends_: 0 unknown, 255 on the walk in progress (meeting such a node closes a cycle), else
  // 1 + ChainEnd; every node is walked once, so O(n) for the whole plan
  constexpr unsigned char kUnknown = 0, kOpen = 255;
  std::memset(ends_, kUnknown, std::size_t(n_));
  ends_[target_] = 1 + unsigned(ChainEnd::Target);
  for (int s = 0; s < n_; ++s) {
    if (ends_[s] != kUnknown) continue;
    unsigned char end = kUnknown;
    for (int u = s;; u = hops_[u]) {
      if (u == kNoNode) {
        end = 1 + unsigned(ChainEnd::NoPath);
        break;
      }
      if (ends_[u] == kOpen) {
        end = 1 + unsigned(ChainEnd::Loop);
        break;
      }
      if (ends_[u] != kUnknown) {
        end = ends_[u];
        break;
      }
      ends_[u] = kOpen;
    }
    for (int u = s; u != kNoNode && ends_[u] == kOpen; u = hops_[u]) ends_[u] = end;
  }
  for (int i = 0; i < n_; ++i) ends_[i] = static_cast<unsigned char>(ends_[i] - 1);
}

bool Planner::by_fallback(int node) const {
  return chain_end(node) != ChainEnd::Target && fallback_planned_ && fb_hops_[node] != kNoNode;
}

float Planner::hop_cost(int from, int to, bool fallback) const {
  const std::size_t k = std::size_t(from) * n_ + to;
  if (neural_ && !fallback) return -std::log(probs_[k]);
  // the edge cost the choosing search used, recomputed exactly as it computed it
  PlannerKind kind = options_.planner;
  if (fallback) planner_from_fallback(options_.fallback, &kind);
  return edge_cost(searched_[k], in_dist_[k], options_.symbolic_params(kind));
}

PlanDecision Planner::decision(int node, Rng* rng) const {
  PlanDecision d;
  d.current = node;
  d.target = target_;
  d.loop = chain_end(node) == ChainEnd::Loop;
  const float* row = neural_ ? probs_ + std::size_t(node) * n_ : nullptr;
  if (node == target_) {
    d.next = target_;
    d.cost = 0.0f;
  } else if (by_fallback(node)) {
    d.next = fb_hops_[node];
    d.cost = fb_costs_[node];
    d.fallback_used = options_.fallback;
  } else if (neural_ && rng != nullptr &&
             (options_.sample || (d.loop && options_.fallback == LoopFallback::Sample))) {
    d.next = next_hop_sample(row, n_, rng->uniform());
    d.cost = -std::log(row[d.next]);
    if (!options_.sample) d.fallback_used = LoopFallback::Sample;
  } else {
    d.next = hops_[node];
    d.cost = costs_[node];
  }
  return d;
}

Status Planner::decide(int current, Rng* rng, PlanDecision* out, ErrorDetail* detail) const {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "null decision");
  if (!valid_) return fail(detail, TP_ERR_INVALID_ARGUMENT, "no plan: call plan() first");
  if (current < 0 || current >= n_)
    return fail(detail, TP_ERR_OUT_OF_RANGE, "node %d is not a node (the graph has %d)", current, n_);
  const PlanDecision d = decision(current, rng);
  if (d.next == kNoNode) return fail(detail, TP_ERR_NO_PATH, "no path from node %d to node %d", current, target_);
  *out = d;
  return TP_OK;
}

Status Planner::path(int source, int* nodes, int max_len, int* length, ChainEnd* end, float* metres, float* cost,
                     ErrorDetail* detail) {
  if (nodes == nullptr || length == nullptr || max_len < 1)
    return fail(detail, TP_ERR_NULL_ARGUMENT, "path: a node buffer and its length are required");
  if (!valid_) return fail(detail, TP_ERR_INVALID_ARGUMENT, "no plan: call plan() first");
  if (source < 0 || source >= n_)
    return fail(detail, TP_ERR_OUT_OF_RANGE, "source %d is not a node (the graph has %d)", source, n_);
  unsigned char* seen = scratch_.visited;  // free between searches
  std::memset(seen, 0, std::size_t(n_));
  int count = 0;
  ChainEnd e = ChainEnd::Loop;
  for (int u = source;;) {
    if (count >= max_len) return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "the path has more than %d nodes", max_len);
    nodes[count++] = u;
    seen[u] = 1;
    if (u == target_) {
      e = ChainEnd::Target;
      break;
    }
    const int v = decision(u, nullptr).next;
    if (v == kNoNode) {
      e = ChainEnd::NoPath;
      break;
    }
    if (seen[v]) break;  // a loop: stop before the repeated node
    u = v;
  }
  // summed from the target end, as the searches accumulate costs
  float m = 0.0f, c = 0.0f;
  for (int k = count - 1; k >= 1; --k) {
    const int a = nodes[k - 1], b = nodes[k];
    m = in_dist_[std::size_t(a) * n_ + b] + m;
    c = hop_cost(a, b, by_fallback(a)) + c;
  }
  *length = count;
  if (end != nullptr) *end = e;
  if (metres != nullptr) *metres = m;
  if (cost != nullptr) *cost = e == ChainEnd::Target ? c : kInfiniteCost;
  return TP_OK;
}

}  // namespace tp
