// The C API over the C++ runtime. No exception crosses this boundary (the runtime does not
// throw; allocation failures at init time are caught here), and every entry point validates
// its arguments before touching any state.
#include "topoplan.h"

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <new>
#include <vector>

#include "topoplan/core/arena.h"
#include "topoplan/core/error.h"
#include "topoplan/core/rng.h"
#include "topoplan/core/tpw.h"
#include "topoplan/map/symbolic_planners.h"
#include "topoplan/map/topo_map.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/policy.h"

using tp::ErrorDetail;
using tp::Status;

struct tp_model {
  tp::WeightFile file;
  tp_model_kind kind = TP_MODEL_PLANNER;
  std::unique_ptr<tp::PlannerGnn> planner;
  std::unique_ptr<tp::LinkClassifier> link;
  std::unique_ptr<tp::Policy> policy;
};

struct tp_map {
  tp::TopoMap map;
  uint64_t identity;  // distinguishes maps that reuse an address, for the planner cache
  ErrorDetail detail;
  tp::PlanScratch scratch;
  std::vector<int> hops;     // capacity: next hops of the last plan
  std::vector<float> costs;  // capacity: costs of the last plan
  tp_map(int capacity, int feature_dim, float sigma, uint64_t id)
      : map(capacity, feature_dim, sigma), identity(id), scratch(capacity),
        hops(std::size_t(capacity)), costs(std::size_t(capacity)) {}
};

struct tp_state {
  const tp_model* model = nullptr;
  ErrorDetail detail;
  // planner
  std::unique_ptr<tp::PlannerState> planner_state;
  std::vector<float> features, probabilities, distances;  // packed n x K, n x n inputs
  std::vector<float> plan;                                // n x n output A
  bool plan_valid = false;
  uint64_t plan_map_identity = 0, plan_map_version = 0;
  int plan_target = -1, plan_nodes = 0;
  int64_t network_passes = 0;
  // link classifier and policy: scratch arena and the GEMM context (oneDNN primitives) of this
  // thread, warmed up at creation so that steps never allocate
  tp::GemmContext gemm;
  tp::AlignedBuffer owned;
  tp::Arena arena;
  std::vector<float> hidden;
};

namespace {

std::atomic<uint64_t> next_map_identity{1};

void copy_detail(char* out, size_t size, const ErrorDetail& d) {
  if (out != nullptr && size > 0) std::snprintf(out, size, "%s", d.text);
}

tp_status state_fail(tp_state* s, tp_status code, const char* what) {
  std::snprintf(s->detail.text, ErrorDetail::kCapacity, "%s", what);
  return code;
}

// The raw value of a C enum field: a C caller may store any int there, and loading an
// out-of-range value as the C++ enum type would be undefined behaviour.
template <typename Enum>
int enum_value(const Enum& e) {
  static_assert(sizeof(Enum) == sizeof(int), "C enums are int-sized here");
  int v;
  std::memcpy(&v, &e, sizeof v);
  return v;
}

bool backend_from_c(const tp_backend& backend, tp::GemmBackend* out) {
  const int b = enum_value(backend);
  if (b == TP_BACKEND_DEFAULT) {
    *out = tp::default_gemm_backend();
    return true;
  }
  if (b == TP_BACKEND_EIGEN) *out = tp::GemmBackend::Eigen;
  else if (b == TP_BACKEND_DNNL) *out = tp::GemmBackend::Dnnl;
  else return false;
  return tp::gemm_backend_available(*out);
}

tp_status load_model(tp::WeightFile&& file, tp_model** out, char* detail, size_t detail_size) {
  ErrorDetail d;
  std::unique_ptr<tp_model> m(new (std::nothrow) tp_model);
  if (!m) return TP_ERR_OUT_OF_MEMORY;
  m->file = std::move(file);
  Status s = TP_OK;
  switch (m->file.kind()) {
    case tp::ModelKind::Planner:
      m->kind = TP_MODEL_PLANNER;
      s = tp::PlannerGnn::load(m->file, &m->planner, &d);
      break;
    case tp::ModelKind::LinkClassifier:
      m->kind = TP_MODEL_LINK;
      s = tp::LinkClassifier::load(m->file, &m->link, &d);
      break;
    case tp::ModelKind::Policy:
      m->kind = TP_MODEL_POLICY;
      s = tp::Policy::load(m->file, &m->policy, &d);
      break;
  }
  if (s != TP_OK) {
    copy_detail(detail, detail_size, d);
    return s;
  }
  *out = m.release();
  return TP_OK;
}

bool finite(float v) { return std::isfinite(v); }

}  // namespace

extern "C" {

int tp_version_number(void) { return TOPOPLAN_VERSION_NUMBER; }
const char* tp_version_string(void) { return TOPOPLAN_VERSION_STRING; }

tp_status tp_model_load_file(const char* path, tp_model** out, char* detail, size_t detail_size) {
  if (out == nullptr) return TP_ERR_NULL_ARGUMENT;
  *out = nullptr;
  if (path == nullptr) return TP_ERR_NULL_ARGUMENT;
  try {
    ErrorDetail d;
    tp::WeightFile f;
    const Status s = tp::WeightFile::open(path, &f, &d);
    if (s != TP_OK) {
      copy_detail(detail, detail_size, d);
      return s;
    }
    return load_model(std::move(f), out, detail, detail_size);
  } catch (const std::bad_alloc&) {
    return TP_ERR_OUT_OF_MEMORY;
  }
}

tp_status tp_model_load_buffer(const void* data, size_t size, tp_model** out, char* detail, size_t detail_size) {
  if (out == nullptr) return TP_ERR_NULL_ARGUMENT;
  *out = nullptr;
  if (data == nullptr) return TP_ERR_NULL_ARGUMENT;
  try {
    ErrorDetail d;
    tp::WeightFile f;
    const Status s = tp::WeightFile::from_buffer(data, size, &f, &d);
    if (s != TP_OK) {
      copy_detail(detail, detail_size, d);
      return s;
    }
    return load_model(std::move(f), out, detail, detail_size);
  } catch (const std::bad_alloc&) {
    return TP_ERR_OUT_OF_MEMORY;
  }
}

void tp_model_free(tp_model* model) { delete model; }

tp_model_kind tp_model_get_kind(const tp_model* model) { return model ? model->kind : TP_MODEL_PLANNER; }

tp_status tp_model_hparam(const tp_model* model, const char* key, int64_t* value) {
  if (model == nullptr || key == nullptr || value == nullptr) return TP_ERR_NULL_ARGUMENT;
  return model->file.hparam(key, value) ? TP_OK : TP_ERR_BAD_HYPERPARAMETER;
}

size_t tp_model_state_bytes(const tp_model* model) {
  if (model == nullptr) return 0;
  if (model->planner) return model->planner->workspace_bytes();
  if (model->link) return model->link->workspace_bytes();
  if (model->policy) return model->policy->workspace_bytes();
  return 0;
}

// ---- states ------------------------------------------------------------------------------------

static tp_status create_state(const tp_model* model, tp_backend backend, int threads, void* memory, size_t bytes,
                              tp_state** out) {
  if (out == nullptr) return TP_ERR_NULL_ARGUMENT;
  *out = nullptr;
  if (model == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (threads < 1 || threads > 64) return TP_ERR_INVALID_ARGUMENT;
  tp::GemmBackend be;
  if (!backend_from_c(backend, &be)) return TP_ERR_UNSUPPORTED;
  if (memory != nullptr && reinterpret_cast<uintptr_t>(memory) % tp::Arena::kAlignment != 0) return TP_ERR_MISALIGNED;
  if (memory != nullptr && bytes < tp_model_state_bytes(model)) return TP_ERR_BUFFER_TOO_SMALL;
  try {
    std::unique_ptr<tp_state> s(new tp_state);
    s->model = model;
    ErrorDetail d;
    if (model->planner) {
      const tp::PlannerConfig& c = model->planner->config();
      tp::ExecOptions opt;
      opt.backend = be;
      opt.threads = threads;
      const Status st = memory ? tp::PlannerState::create_in(*model->planner, opt, memory, bytes, &s->planner_state, &d)
                               : tp::PlannerState::create(*model->planner, opt, &s->planner_state, &d);
      if (st != TP_OK) return st;
      s->features.assign(std::size_t(c.N) * std::size_t(c.K), 0.f);
      s->probabilities.assign(std::size_t(c.N) * c.N, 0.f);
      s->distances.assign(std::size_t(c.N) * c.N, 0.f);
      s->plan.assign(std::size_t(c.N) * c.N, 0.f);
    } else {
      const size_t need = tp_model_state_bytes(model);
      if (memory == nullptr) {
        s->owned = tp::allocate_aligned(need);
        if (!s->owned) return TP_ERR_OUT_OF_MEMORY;
        memory = s->owned.get();
        bytes = need;
      }
      s->arena = tp::Arena(memory, bytes);
      s->gemm = tp::GemmContext(be);
      // one pass on zeros creates every backend primitive now rather than on the first step
      if (model->policy) {
        const tp::PolicyConfig& c = model->policy->config();
        s->hidden.assign(std::size_t(c.hidden), 0.f);
        std::vector<float> obs(std::size_t(c.channels) * c.image * c.image, 0.f), goal(std::size_t(c.goal_dim) + 1, 0.f);
        tp::PolicyOutput o;
        const Status st = model->policy->step(obs.data(), c.goal_dim ? goal.data() : nullptr, s->hidden.data(), s->arena,
                                              s->gemm, &o, &d);
        std::fill(s->hidden.begin(), s->hidden.end(), 0.f);
        if (st != TP_OK) return st;
      } else {
        const tp::LinkConfig& c = model->link->config();
        std::vector<float> obs(std::size_t(c.channels) * c.image * c.image, 0.f), f(std::size_t(c.K), 0.f);
        const float rel[tp::kRelativePoseDim] = {1.f, 0.f, 1.f, 0.f};
        float p = 0.f;
        Status st = model->link->encode(obs.data(), s->arena, s->gemm, f.data(), &d);
        if (st == TP_OK) st = model->link->link_probability(f.data(), f.data(), rel, s->arena, s->gemm, &p, &d);
        s->arena.reset();
        if (st != TP_OK) return st;
      }
    }
    *out = s.release();
    return TP_OK;
  } catch (const std::bad_alloc&) {
    return TP_ERR_OUT_OF_MEMORY;
  }
}

tp_status tp_state_create(const tp_model* model, tp_backend backend, int threads, tp_state** out) {
  return create_state(model, backend, threads, nullptr, 0, out);
}

tp_status tp_state_create_in(const tp_model* model, tp_backend backend, void* memory, size_t bytes, tp_state** out) {
  if (memory == nullptr) {
    if (out) *out = nullptr;
    return TP_ERR_NULL_ARGUMENT;
  }
  return create_state(model, backend, 1, memory, bytes, out);
}

void tp_state_free(tp_state* state) { delete state; }

const char* tp_state_errmsg(const tp_state* state) { return state ? state->detail.text : "state is NULL"; }

int64_t tp_state_network_passes(const tp_state* state) { return state ? state->network_passes : 0; }

// ---- maps --------------------------------------------------------------------------------------

tp_status tp_map_create(int capacity, int feature_dim, float sigma, tp_map** out) {
  if (out == nullptr) return TP_ERR_NULL_ARGUMENT;
  *out = nullptr;
  if (capacity < 1 || capacity > 4096 || feature_dim < 0 || feature_dim > 65536) return TP_ERR_INVALID_ARGUMENT;
  if (!(sigma > 0.0f) || !finite(sigma)) return TP_ERR_INVALID_ARGUMENT;
  try {
    *out = new tp_map(capacity, feature_dim, sigma, next_map_identity.fetch_add(1));
    return TP_OK;
  } catch (const std::bad_alloc&) {
    return TP_ERR_OUT_OF_MEMORY;
  }
}

void tp_map_free(tp_map* map) { delete map; }
const char* tp_map_errmsg(const tp_map* map) { return map ? map->detail.text : "map is NULL"; }
int tp_map_size(const tp_map* map) { return map ? map->map.size() : 0; }
int tp_map_capacity(const tp_map* map) { return map ? map->map.capacity() : 0; }
int tp_map_feature_dim(const tp_map* map) { return map ? map->map.feature_dim() : 0; }

tp_status tp_map_insert(tp_map* map, float x, float y, float heading, const float* feature, const float* probs_to,
                        const float* probs_from, int* slot) {
  if (map == nullptr) return TP_ERR_NULL_ARGUMENT;
  int s = -1;
  const Status st = map->map.insert(tp::NodePose{x, y, heading}, feature, probs_to, probs_from, &s, &map->detail);
  if (st == TP_OK && slot != nullptr) *slot = s;
  return st;
}

tp_status tp_map_insert_linked(tp_map* map, float x, float y, float heading, const float* feature,
                               tp_state* link_state, int* slot) {
  if (map == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (link_state == nullptr || feature == nullptr)
    return tp::fail(&map->detail, TP_ERR_NULL_ARGUMENT, "link state and feature are required");
  const tp::LinkClassifier* lc = link_state->model ? link_state->model->link.get() : nullptr;
  if (lc == nullptr) return tp::fail(&map->detail, TP_ERR_WRONG_MODEL_KIND, "the state is not a link-classifier state");
  if (lc->config().K != map->map.feature_dim())
    return tp::fail(&map->detail, TP_ERR_SIZE_MISMATCH, "link classifier features are %d floats, the map stores %d",
                    lc->config().K, map->map.feature_dim());
  tp::TopoMap::LinkFunction link = [&](const tp::NodePose& pose, const float* f, const tp::TopoMap& m, int skip,
                                       float* to, float* from) -> Status {
    const float pn[3] = {pose.x, pose.y, pose.heading};
    for (int j = 0; j < m.size(); ++j) {
      if (j == skip) {
        to[j] = from[j] = 0.f;
        continue;
      }
      const tp::NodePose& q = m.pose(j);
      const float pj[3] = {q.x, q.y, q.heading};
      float rel[tp::kRelativePoseDim];
      tp::relative_pose(pn, pj, rel);
      TP_RETURN_IF_ERROR(lc->link_probability(f, m.feature(j), rel, link_state->arena, link_state->gemm, &to[j],
                                              &map->detail));
      tp::relative_pose(pj, pn, rel);
      TP_RETURN_IF_ERROR(lc->link_probability(m.feature(j), f, rel, link_state->arena, link_state->gemm, &from[j],
                                              &map->detail));
    }
    return TP_OK;
  };
  int s = -1;
  const Status st = map->map.insert(tp::NodePose{x, y, heading}, feature, link, &s, &map->detail);
  if (st == TP_OK && slot != nullptr) *slot = s;
  return st;
}

tp_status tp_map_set_edge(tp_map* map, int i, int j, float p, int symmetric) {
  if (map == nullptr) return TP_ERR_NULL_ARGUMENT;
  return map->map.set_edge(i, j, p, symmetric != 0, &map->detail);
}

tp_status tp_map_get_edge(const tp_map* map, int i, int j, float* p) {
  if (map == nullptr || p == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (i < 0 || j < 0 || i >= map->map.size() || j >= map->map.size()) return TP_ERR_OUT_OF_RANGE;
  *p = map->map.probability(i, j);
  return TP_OK;
}

tp_status tp_map_node_position(const tp_map* map, int node, float* x, float* y) {
  if (map == nullptr || x == nullptr || y == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (node < 0 || node >= map->map.size()) return TP_ERR_OUT_OF_RANGE;
  *x = map->map.pose(node).x;
  *y = map->map.pose(node).y;
  return TP_OK;
}

tp_status tp_map_nearest_node(const tp_map* map, float x, float y, int* node) {
  if (map == nullptr || node == nullptr) return TP_ERR_NULL_ARGUMENT;
  return map->map.nearest_node(x, y, node, const_cast<ErrorDetail*>(&map->detail));
}

tp_status tp_map_find_target(const tp_map* map, const float* target_features, int count, int* node, float* similarity) {
  if (map == nullptr || node == nullptr || target_features == nullptr) return TP_ERR_NULL_ARGUMENT;
  return map->map.find_target(target_features, count, node, similarity, const_cast<ErrorDetail*>(&map->detail));
}

// ---- planning ----------------------------------------------------------------------------------

tp_plan_request tp_plan_request_default(void) {
  tp_plan_request r;
  std::memset(&r, 0, sizeof r);
  r.planner = TP_PLANNER_NEURAL;
  r.current_node = 0;
  r.target_node = 0;
  r.target_count = 0;
  r.threshold = 0.5f;
  r.lambda = 1.0f;
  r.sample = 0;
  r.seed = 0;
  return r;
}

namespace {

// Resolves current and target nodes of a request against the map.
tp_status resolve_nodes(tp_map* map, const tp_plan_request* r, int* current, int* target) {
  const tp::TopoMap& m = map->map;
  if (m.size() == 0) return tp::fail(&map->detail, TP_ERR_EMPTY_MAP, "the map has no nodes");
  if (r->current_node >= 0) {
    if (r->current_node >= m.size())
      return tp::fail(&map->detail, TP_ERR_OUT_OF_RANGE, "current node %d, the map has %d nodes", r->current_node, m.size());
    *current = r->current_node;
  } else if (r->current_node == -1) {
    TP_RETURN_IF_ERROR(m.nearest_node(r->x, r->y, current, &map->detail));
  } else {
    return tp::fail(&map->detail, TP_ERR_OUT_OF_RANGE, "current node %d (use -1 for a position)", r->current_node);
  }
  if (r->target_node >= 0) {
    if (r->target_node >= m.size())
      return tp::fail(&map->detail, TP_ERR_OUT_OF_RANGE, "target node %d, the map has %d nodes", r->target_node, m.size());
    *target = r->target_node;
  } else if (r->target_node == -1) {
    if (r->target_features == nullptr)
      return tp::fail(&map->detail, TP_ERR_NULL_ARGUMENT, "target_node is -1 but target_features is NULL");
    float sim = 0;
    TP_RETURN_IF_ERROR(m.find_target(r->target_features, r->target_count, target, &sim, &map->detail));
  } else {
    return tp::fail(&map->detail, TP_ERR_OUT_OF_RANGE, "target node %d (use -1 for target features)", r->target_node);
  }
  return TP_OK;
}

// Runs the planner network for (map, target) unless the state already holds that plan.
tp_status neural_plan(tp_map* map, tp_state* state, int target) {
  const tp::TopoMap& m = map->map;
  if (state->plan_valid && state->plan_map_identity == map->identity && state->plan_map_version == m.version() &&
      state->plan_target == target)
    return TP_OK;
  const tp::PlannerGnn& net = *state->model->planner;
  const tp::PlannerConfig& c = net.config();
  const int n = m.size();
  if (n > c.N)
    return tp::fail(&map->detail, TP_ERR_CAPACITY, "the map has %d nodes, the planner takes at most %d", n, c.N);
  if (c.use_visual && m.feature_dim() != c.K)
    return tp::fail(&map->detail, TP_ERR_SIZE_MISMATCH, "the planner needs %d-float features, the map stores %d",
                    c.K, m.feature_dim());
  // pack the n x n blocks of the map's capacity-strided storage
  const int cap = m.capacity();
  for (int i = 0; i < n; ++i) {
    std::memcpy(&state->probabilities[std::size_t(i) * n], m.probabilities() + std::size_t(i) * cap, sizeof(float) * n);
    std::memcpy(&state->distances[std::size_t(i) * n], m.distances() + std::size_t(i) * cap, sizeof(float) * n);
    // planners are trained on graphs without self-edges (E_ii = 0); the map keeps E_ii = 1
    state->probabilities[std::size_t(i) * n + i] = 0.f;
  }
  tp::PlannerInput in;
  in.num_nodes = n;
  in.features = c.use_visual ? m.features() : nullptr;
  in.probabilities = state->probabilities.data();
  in.adjacency = nullptr;
  in.distances = state->distances.data();
  in.target = target;
  state->plan_valid = false;
  const Status s = net.forward(in, *state->planner_state, state->plan.data(), nullptr, &state->detail);
  if (s != TP_OK) {
    std::snprintf(map->detail.text, ErrorDetail::kCapacity, "%s", state->detail.text);
    return s;
  }
  state->plan_valid = true;
  state->plan_map_identity = map->identity;
  state->plan_map_version = m.version();
  state->plan_target = target;
  state->plan_nodes = n;
  state->network_passes++;
  return TP_OK;
}

// Next hop of node i under the neural plan (argmax or a seeded sample of A_i).
int neural_next(const tp_state* state, int i, int target, const tp_plan_request* r, tp::Rng* rng) {
  if (i == target) return target;
  const int n = state->plan_nodes;
  const float* row = &state->plan[std::size_t(i) * n];
  if (r->sample && rng != nullptr) {
    float u = rng->uniform();
    for (int j = 0; j < n; ++j) {
      u -= row[j];
      if (u < 0.f) return j;
    }
    return n - 1;
  }
  int best = 0;
  for (int j = 1; j < n; ++j)
    if (row[j] > row[best]) best = j;
  return best;
}

tp_status validate_request(tp_map* map, tp_state* state, const tp_plan_request* r) {
  const int planner = enum_value(r->planner);
  if (planner == TP_PLANNER_NEURAL) {
    if (state == nullptr) return tp::fail(&map->detail, TP_ERR_NULL_ARGUMENT, "the neural planner needs a planner state");
    if (state->model == nullptr || !state->model->planner)
      return tp::fail(&map->detail, TP_ERR_WRONG_MODEL_KIND, "the state is not a planner state");
  } else if (planner == TP_PLANNER_THRESHOLD) {
    if (!(r->threshold >= 0.f && r->threshold <= 1.f))
      return tp::fail(&map->detail, TP_ERR_INVALID_ARGUMENT, "threshold must be in [0, 1]");
  } else if (planner == TP_PLANNER_CUSTOM_COST || planner == TP_PLANNER_BELLMAN_FORD) {
    if (!(r->lambda >= 0.f) || !finite(r->lambda))
      return tp::fail(&map->detail, TP_ERR_INVALID_ARGUMENT, "lambda must be finite and >= 0");
  } else {
    return tp::fail(&map->detail, TP_ERR_INVALID_ARGUMENT, "unknown planner %d", planner);
  }
  if (r->current_node == -1 && (!finite(r->x) || !finite(r->y)))
    return tp::fail(&map->detail, TP_ERR_NOT_FINITE, "current position is not finite");
  return TP_OK;
}

// Symbolic plan into the map's scratch arrays (next hop and cost per node).
tp_status symbolic_plan(tp_map* map, const tp_plan_request* r, int target, int* next_hop, float* cost) {
  tp::GraphView g;
  g.n = map->map.size();
  g.stride = map->map.capacity();
  g.probabilities = map->map.probabilities();
  g.distances = map->map.distances();
  tp::PlanParams p;
  p.planner = r->planner == TP_PLANNER_THRESHOLD     ? tp::SymbolicPlanner::Threshold
              : r->planner == TP_PLANNER_CUSTOM_COST ? tp::SymbolicPlanner::CustomCost
                                                     : tp::SymbolicPlanner::BellmanFord;
  p.threshold = r->threshold;
  p.lambda = r->lambda;
  return tp::plan_symbolic(g, target, p, map->scratch, next_hop, cost, &map->detail);
}

}  // namespace

tp_status plan_next_waypoint(tp_map* map, tp_state* state, const tp_plan_request* request, tp_waypoint* out) {
  if (map == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (request == nullptr || out == nullptr)
    return tp::fail(&map->detail, TP_ERR_NULL_ARGUMENT, "request and output are required");
  TP_RETURN_IF_ERROR(validate_request(map, state, request));
  int current = 0, target = 0;
  TP_RETURN_IF_ERROR(resolve_nodes(map, request, &current, &target));
  tp_waypoint w;
  w.current_node = current;
  w.target_node = target;
  if (request->planner == TP_PLANNER_NEURAL) {
    TP_RETURN_IF_ERROR(neural_plan(map, state, target));
    tp::Rng rng(request->seed);
    w.next_node = neural_next(state, current, target, request, &rng);
    const float p = current == target ? 1.f : state->plan[std::size_t(current) * state->plan_nodes + w.next_node];
    w.cost = p > 0.f ? -std::log(p) : tp::kInfiniteCost;
  } else {
    int* hops = map->hops.data();
    float* costs = map->costs.data();
    TP_RETURN_IF_ERROR(symbolic_plan(map, request, target, hops, costs));
    if (hops[current] == tp::kNoNode)
      return tp::fail(&map->detail, TP_ERR_NO_PATH, "no path from node %d to node %d", current, target);
    w.next_node = hops[current];
    w.cost = costs[current];
  }
  w.x = map->map.pose(w.next_node).x;
  w.y = map->map.pose(w.next_node).y;
  *out = w;
  return TP_OK;
}

tp_status tp_planner_plan(tp_map* map, tp_state* state, const tp_plan_request* request, int* next_hop, float* cost,
                          int* path, int path_capacity, int* path_length) {
  if (map == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (request == nullptr) return tp::fail(&map->detail, TP_ERR_NULL_ARGUMENT, "request is required");
  if (path != nullptr && (path_length == nullptr || path_capacity < 1))
    return tp::fail(&map->detail, TP_ERR_INVALID_ARGUMENT, "a path needs path_length and path_capacity >= 1");
  TP_RETURN_IF_ERROR(validate_request(map, state, request));
  int current = 0, target = 0;
  TP_RETURN_IF_ERROR(resolve_nodes(map, request, &current, &target));
  const int n = map->map.size();
  int* hops = map->hops.data();
  float* costs = map->costs.data();
  if (request->planner == TP_PLANNER_NEURAL) {
    TP_RETURN_IF_ERROR(neural_plan(map, state, target));
    tp::Rng rng(request->seed);
    for (int i = 0; i < n; ++i) {
      hops[i] = neural_next(state, i, target, request, &rng);
      const float p = i == target ? 1.f : state->plan[std::size_t(i) * n + hops[i]];
      costs[i] = p > 0.f ? -std::log(p) : tp::kInfiniteCost;
    }
  } else {
    TP_RETURN_IF_ERROR(symbolic_plan(map, request, target, hops, costs));
  }
  if (next_hop != nullptr) std::memcpy(next_hop, hops, sizeof(int) * n);
  if (cost != nullptr) std::memcpy(cost, costs, sizeof(float) * n);
  if (path != nullptr) {
    *path_length = 0;
    return tp::extract_path(hops, n, current, target, path, path_capacity, path_length, &map->detail);
  }
  return TP_OK;
}

// ---- link classifier ---------------------------------------------------------------------------

tp_status tp_link_encode(tp_state* s, const float* observation, float* feature) {
  if (s == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (observation == nullptr || feature == nullptr) return state_fail(s, TP_ERR_NULL_ARGUMENT, "observation and feature are required");
  if (!s->model->link) return state_fail(s, TP_ERR_WRONG_MODEL_KIND, "not a link-classifier state");
  s->arena.reset();
  const Status st = s->model->link->encode(observation, s->arena, s->gemm, feature, &s->detail);
  if (st == TP_OK) s->network_passes++;
  return st;
}

tp_status tp_link_probability(tp_state* s, const float* feature_i, const float* pose_i, const float* feature_j,
                              const float* pose_j, float* probability) {
  if (s == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (!feature_i || !pose_i || !feature_j || !pose_j || !probability)
    return state_fail(s, TP_ERR_NULL_ARGUMENT, "features, poses and output are required");
  if (!s->model->link) return state_fail(s, TP_ERR_WRONG_MODEL_KIND, "not a link-classifier state");
  for (int k = 0; k < 3; ++k)
    if (!finite(pose_i[k]) || !finite(pose_j[k])) return state_fail(s, TP_ERR_NOT_FINITE, "pose is not finite");
  float rel[tp::kRelativePoseDim];
  tp::relative_pose(pose_i, pose_j, rel);
  s->arena.reset();
  return s->model->link->link_probability(feature_i, feature_j, rel, s->arena, s->gemm, probability, &s->detail);
}

// ---- policy ------------------------------------------------------------------------------------

tp_status tp_policy_reset(tp_state* s) {
  if (s == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (!s->model->policy) return state_fail(s, TP_ERR_WRONG_MODEL_KIND, "not a policy state");
  std::fill(s->hidden.begin(), s->hidden.end(), 0.f);
  return TP_OK;
}

tp_status tp_policy_step(tp_state* s, const float* observation, const float* goal, tp_action* action, float* logits,
                         float* value) {
  if (s == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (!s->model->policy) return state_fail(s, TP_ERR_WRONG_MODEL_KIND, "not a policy state");
  const tp::Policy& p = *s->model->policy;
  if (observation == nullptr || action == nullptr) return state_fail(s, TP_ERR_NULL_ARGUMENT, "observation and action are required");
  if (p.config().goal_dim > 0 && goal == nullptr) return state_fail(s, TP_ERR_NULL_ARGUMENT, "this policy needs a goal");
  if (goal != nullptr)
    for (int k = 0; k < p.config().goal_dim; ++k)
      if (!finite(goal[k])) return state_fail(s, TP_ERR_NOT_FINITE, "goal is not finite");
  tp::PolicyOutput o;
  s->arena.reset();
  // Policy::step leaves the hidden state unchanged when it fails
  const Status st = p.step(observation, p.config().goal_dim > 0 ? goal : nullptr, s->hidden.data(), s->arena, s->gemm,
                           &o, &s->detail);
  if (st != TP_OK) return st;
  s->network_passes++;
  int best = 0;
  for (int a = 1; a < tp::kNumActions; ++a)
    if (o.logits[a] > o.logits[best]) best = a;
  *action = tp_action(best);
  if (logits != nullptr) std::memcpy(logits, o.logits, sizeof o.logits);
  if (value != nullptr) *value = o.value;
  return TP_OK;
}

}  // extern "C"
