// The C API over the C++ runtime. No exception crosses this boundary (the runtime does not
// throw; allocation failures at init time are caught here), and every entry point validates
// its arguments before touching any state. Built without exceptions (bare metal, platform.h),
// the init calls have no handler and a failed allocation aborts there.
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
#include "topoplan/core/platform.h"
#include "topoplan/core/rng.h"
#include "topoplan/core/tpw.h"
#include "topoplan/map/topo_map.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/policy.h"
#include "topoplan/nav/link_map.h"
#include "topoplan/nav/plan.h"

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
  std::unique_ptr<tp::Planner> planner;  // symbolic plans of requests without a planner state
  tp_map(int capacity, int feature_dim, float sigma, uint64_t id) : map(capacity, feature_dim, sigma), identity(id) {}
};

struct tp_state {
  const tp_model* model = nullptr;
  ErrorDetail detail;
  // planner: the network's state and the planning path over it (plan cache, packed inputs)
  std::unique_ptr<tp::PlannerState> planner_state;
  std::unique_ptr<tp::Planner> planner;
  int64_t network_passes = 0;  // link classifier and policy
  // link classifier and policy: scratch arena and the GEMM context (oneDNN primitives) of this
  // thread, warmed up at creation so that steps never allocate
  tp::GemmContext gemm;
  tp::AlignedBuffer owned;
  tp::Arena arena;
  float* hidden = nullptr;  // the policy's recurrent state, in the state's memory
  float stop_gate = tp::kStopGateMetres;  // tp_policy_set_stop_gate
};

// The C enums and their C++ counterparts are one list of values.
static_assert(int(tp::PlannerKind::Neural) == TP_PLANNER_NEURAL && int(tp::PlannerKind::Threshold) == TP_PLANNER_THRESHOLD &&
                  int(tp::PlannerKind::CustomCost) == TP_PLANNER_CUSTOM_COST &&
                  int(tp::PlannerKind::BellmanFord) == TP_PLANNER_BELLMAN_FORD,
              "tp_planner_kind and tp::PlannerKind differ");
static_assert(int(tp::LoopFallback::None) == TP_FALLBACK_NONE && int(tp::LoopFallback::Sample) == TP_FALLBACK_SAMPLE &&
                  int(tp::LoopFallback::Threshold) == TP_FALLBACK_THRESHOLD &&
                  int(tp::LoopFallback::CustomCost) == TP_FALLBACK_CUSTOM_COST &&
                  int(tp::LoopFallback::BellmanFord) == TP_FALLBACK_BELLMAN_FORD,
              "tp_fallback and tp::LoopFallback differ");

// an init call's body: std::bad_alloc becomes TP_ERR_OUT_OF_MEMORY where there are exceptions
#if TP_HAS_EXCEPTIONS
#define TP_CATCH_OUT_OF_MEMORY_BEGIN try {
#define TP_CATCH_OUT_OF_MEMORY_END \
  }                                \
  catch (const std::bad_alloc&) {  \
    return TP_ERR_OUT_OF_MEMORY;   \
  }
#else
#define TP_CATCH_OUT_OF_MEMORY_BEGIN {
#define TP_CATCH_OUT_OF_MEMORY_END }
#endif

namespace {

// (threads share it; a build without threads has no 64-bit atomics on 32-bit Cortex-M)
#if TP_HAS_THREADS
std::atomic<uint64_t> next_map_identity{1};
#else
uint64_t next_map_identity = 1;
#endif

void copy_detail(char* out, size_t size, const ErrorDetail& d) {
  if (out != nullptr && size > 0) std::snprintf(out, size, "%s", d.text);
}

tp_status state_fail(tp_state* s, tp_status code, const char* what) {
  std::snprintf(s->detail.text, ErrorDetail::kCapacity, "%s", what);
  return code;
}

using tp::enum_value;

// A tp_backend's raw value (enum_value) as the GEMM backend and the GRU's precision:
// TP_ERR_INVALID_ARGUMENT for a value that is not a tp_backend, TP_ERR_UNSUPPORTED for one this
// build or CPU lacks.
tp_status backend_from_c(int b, tp::GemmBackend* out, tp::GemmPrecision* gru) {
  *gru = tp::GemmPrecision::F32;
  if (b == TP_BACKEND_DEFAULT) {
    *out = tp::default_gemm_backend();
    return TP_OK;
  }
  if (b == TP_BACKEND_EIGEN) *out = tp::GemmBackend::Eigen;
  else if (b == TP_BACKEND_DNNL || b == TP_BACKEND_DNNL_BF16) *out = tp::GemmBackend::Dnnl;
  else return TP_ERR_INVALID_ARGUMENT;
  if (!tp::gemm_backend_available(*out)) return TP_ERR_UNSUPPORTED;
  if (b == TP_BACKEND_DNNL_BF16) {
    *gru = tp::GemmPrecision::Bf16;
    tp::GemmContext probe(*out);
    probe.set_gru_precision(*gru);
    if (!probe.gru_bf16_active()) return TP_ERR_UNSUPPORTED;
  }
  return TP_OK;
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

namespace {

// Opens a weight file with `open` (a path or a buffer) and loads its model; no exception leaves.
template <typename Open>
tp_status open_and_load(Open open, tp_model** out, char* detail, size_t detail_size) {
  TP_CATCH_OUT_OF_MEMORY_BEGIN
    ErrorDetail d;
    tp::WeightFile f;
    const Status s = open(&f, &d);
    if (s != TP_OK) {
      copy_detail(detail, detail_size, d);
      return s;
    }
    return load_model(std::move(f), out, detail, detail_size);
  TP_CATCH_OUT_OF_MEMORY_END
}

}  // namespace

extern "C" {

int tp_version_number(void) { return TOPOPLAN_VERSION_NUMBER; }
const char* tp_version_string(void) { return TOPOPLAN_VERSION_STRING; }

tp_status tp_model_load_file(const char* path, tp_model** out, char* detail, size_t detail_size) {
  if (out == nullptr) return TP_ERR_NULL_ARGUMENT;
  *out = nullptr;
  if (path == nullptr) return TP_ERR_NULL_ARGUMENT;
  return open_and_load([&](tp::WeightFile* f, ErrorDetail* d) { return tp::WeightFile::open(path, f, d); }, out,
                       detail, detail_size);
}

tp_status tp_model_load_buffer(const void* data, size_t size, tp_model** out, char* detail, size_t detail_size) {
  if (out == nullptr) return TP_ERR_NULL_ARGUMENT;
  *out = nullptr;
  if (data == nullptr) return TP_ERR_NULL_ARGUMENT;
  return open_and_load([&](tp::WeightFile* f, ErrorDetail* d) { return tp::WeightFile::from_buffer(data, size, f, d); },
                       out, detail, detail_size);
}

void tp_model_free(tp_model* model) { delete model; }

tp_model_kind tp_model_get_kind(const tp_model* model) { return model ? model->kind : TP_MODEL_PLANNER; }

tp_status tp_model_hparam(const tp_model* model, const char* key, int64_t* value) {
  if (model == nullptr || key == nullptr || value == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (model->file.hparam(key, value)) return TP_OK;
  // an optional key the file leaves out has its default (docs/tpw-format.md)
  int64_t v = 0;
  bool known = false;
  switch (model->kind) {
    case TP_MODEL_PLANNER: known = tp::optional_hparam_default<tp::PlannerConfig>(key, &v); break;
    case TP_MODEL_LINK: known = tp::optional_hparam_default<tp::LinkConfig>(key, &v); break;
    case TP_MODEL_POLICY: known = tp::optional_hparam_default<tp::PolicyConfig>(key, &v); break;
  }
  if (!known) return TP_ERR_BAD_HYPERPARAMETER;
  *value = v;
  return TP_OK;
}

}  // extern "C"

namespace {

std::size_t round64(std::size_t b) { return (b + 63) & ~std::size_t(63); }

// The layout of a state's memory: a planner's network scratch then its plan memory; a policy's
// recurrent state then its scratch; a link classifier's scratch.
std::size_t planner_plan_offset(const tp::PlannerGnn& p) { return round64(p.workspace_bytes()); }
std::size_t policy_hidden_bytes(const tp::Policy& p) { return round64(std::size_t(p.config().hidden) * sizeof(float)); }

}  // namespace

extern "C" {

size_t tp_model_state_bytes(const tp_model* model) {
  if (model == nullptr) return 0;
  if (model->planner) return planner_plan_offset(*model->planner) + tp::Planner::bytes(model->planner->config().N);
  if (model->link) return model->link->workspace_bytes();
  if (model->policy) return policy_hidden_bytes(*model->policy) + model->policy->workspace_bytes();
  return 0;
}

// ---- states ------------------------------------------------------------------------------------

// `backend` is the tp_backend's raw value (enum_value)
static tp_status create_state(const tp_model* model, int backend, int threads, void* memory, size_t bytes,
                              tp_state** out) {
  if (out == nullptr) return TP_ERR_NULL_ARGUMENT;
  *out = nullptr;
  if (model == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (threads < 1 || threads > 64) return TP_ERR_INVALID_ARGUMENT;
  tp::GemmBackend be;
  tp::GemmPrecision gru;
  TP_RETURN_IF_ERROR(backend_from_c(backend, &be, &gru));
  if (memory != nullptr && reinterpret_cast<uintptr_t>(memory) % tp::Arena::kAlignment != 0) return TP_ERR_MISALIGNED;
  if (memory != nullptr && bytes < tp_model_state_bytes(model)) return TP_ERR_BUFFER_TOO_SMALL;
  TP_CATCH_OUT_OF_MEMORY_BEGIN
    std::unique_ptr<tp_state> s(new tp_state);
    s->model = model;
    ErrorDetail d;
    if (model->planner) {
      const tp::PlannerGnn& net = *model->planner;
      tp::ExecOptions opt;
      opt.backend = be;
      opt.threads = threads;
      opt.gru_precision = gru;
      uint8_t* m = static_cast<uint8_t*>(memory);
      const std::size_t plan_at = planner_plan_offset(net);
      Status st = memory ? tp::PlannerState::create_in(net, opt, m, plan_at, &s->planner_state, &d)
                         : tp::PlannerState::create(net, opt, &s->planner_state, &d);
      if (st != TP_OK) return st;
      st = memory ? tp::Planner::create_in(net.config().N, &net, s->planner_state.get(), m + plan_at, bytes - plan_at,
                                           &s->planner, &d)
                  : tp::Planner::create(net.config().N, &net, s->planner_state.get(), &s->planner, &d);
      if (st != TP_OK) return st;
    } else {
      const size_t need = tp_model_state_bytes(model);
      if (memory == nullptr) {
        s->owned = tp::allocate_aligned(need);
        if (!s->owned) return TP_ERR_OUT_OF_MEMORY;
        memory = s->owned.get();
        bytes = need;
      }
      uint8_t* m = static_cast<uint8_t*>(memory);
      const std::size_t hidden_bytes = model->policy ? policy_hidden_bytes(*model->policy) : 0;
      s->arena = tp::Arena(m + hidden_bytes, bytes - hidden_bytes);
      s->gemm = tp::GemmContext(be);
      s->gemm.set_gru_precision(gru);
      // one pass on zeros creates every backend primitive now rather than on the first step
      if (model->policy) {
        const tp::PolicyConfig& c = model->policy->config();
        s->hidden = reinterpret_cast<float*>(m);
        std::fill(s->hidden, s->hidden + c.hidden, 0.f);
        std::vector<float> obs(std::size_t(c.channels) * c.image * c.image, 0.f), goal(std::size_t(c.goal_dim) + 1, 0.f);
        tp::PolicyOutput o;
        const Status st = model->policy->step(obs.data(), c.goal_dim ? goal.data() : nullptr, s->hidden, s->arena,
                                              s->gemm, &o, &d);
        std::fill(s->hidden, s->hidden + c.hidden, 0.f);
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
  TP_CATCH_OUT_OF_MEMORY_END
}

tp_status tp_state_create(const tp_model* model, tp_backend backend, int threads, tp_state** out) {
  return create_state(model, enum_value(backend), threads, nullptr, 0, out);
}

tp_status tp_state_create_in(const tp_model* model, tp_backend backend, void* memory, size_t bytes, tp_state** out) {
  if (memory == nullptr) {
    if (out) *out = nullptr;
    return TP_ERR_NULL_ARGUMENT;
  }
  return create_state(model, enum_value(backend), 1, memory, bytes, out);
}

void tp_state_free(tp_state* state) { delete state; }

const char* tp_state_errmsg(const tp_state* state) { return state ? state->detail.text : "state is NULL"; }

int64_t tp_state_network_passes(const tp_state* state) {
  if (state == nullptr) return 0;
  return state->planner ? state->planner->plans_computed() : state->network_passes;
}

// ---- maps --------------------------------------------------------------------------------------

tp_status tp_map_create(int capacity, int feature_dim, float sigma, tp_map** out) {
  if (out == nullptr) return TP_ERR_NULL_ARGUMENT;
  *out = nullptr;
  if (capacity < 1 || capacity > 4096 || feature_dim < 0 || feature_dim > 65536) return TP_ERR_INVALID_ARGUMENT;
  if (!(sigma > 0.0f) || !finite(sigma)) return TP_ERR_INVALID_ARGUMENT;
  TP_CATCH_OUT_OF_MEMORY_BEGIN
    std::unique_ptr<tp_map> m(new tp_map(capacity, feature_dim, sigma, next_map_identity++));
    ErrorDetail d;
    const Status st = tp::Planner::create(capacity, nullptr, nullptr, &m->planner, &d);
    if (st != TP_OK) return st;
    *out = m.release();
    return TP_OK;
  TP_CATCH_OUT_OF_MEMORY_END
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
    return tp::link_rows(*lc, pose, f, m, skip, link_state->arena, link_state->gemm, to, from, &map->detail);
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
  r.fallback = TP_FALLBACK_NONE;
  return r;
}

namespace {

// Resolves current and target nodes of a request against the map.
static tp_status resolve_nodes(tp_map* map, const tp_plan_request* r, int* current, int* target) {
  const tp::TopoMap& m = map->map;
  if (m.size() == 0) return tp::fail(&map->detail, TP_ERR_EMPTY_MAP, "the map has no nodes");
  if (r->current_node >= 0) {
    if (r->current_node >= m.size())
      return tp::fail(&map->detail, TP_ERR_OUT_OF_RANGE, "current node %d, the map has %d nodes", r->current_node, m.size());
    *current = r->current_node;
  } else if (r->current_node == -1) {
    if (!finite(r->x) || !finite(r->y)) return tp::fail(&map->detail, TP_ERR_NOT_FINITE, "current position is not finite");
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

// The request as the planning path's options (enum fields read as raw ints: a C caller may have
// stored any value, which validate() refuses).
static tp::PlanOptions plan_options(const tp_plan_request* r) {
  tp::PlanOptions o;
  o.planner = tp::PlannerKind(enum_value(r->planner));
  o.fallback = tp::LoopFallback(enum_value(r->fallback));
  o.threshold = r->threshold;
  o.lambda = r->lambda;
  o.sample = r->sample != 0;
  return o;
}

// Validates the request, resolves its nodes and plans: the planner that holds the plan in *out.
static tp_status plan_request(tp_map* map, tp_state* state, const tp_plan_request* r, int* current, int* target,
                       tp::Planner** out) {
  const tp::PlanOptions o = plan_options(r);
  TP_RETURN_IF_ERROR(o.validate(&map->detail));
  tp::Planner* planner = map->planner.get();
  if (o.planner == tp::PlannerKind::Neural) {
    if (state == nullptr) return tp::fail(&map->detail, TP_ERR_NULL_ARGUMENT, "the neural planner needs a planner state");
    if (!state->planner) return tp::fail(&map->detail, TP_ERR_WRONG_MODEL_KIND, "the state is not a planner state");
    planner = state->planner.get();
  }
  TP_RETURN_IF_ERROR(resolve_nodes(map, r, current, target));
  tp::PlanKey key;
  key.identity = map->identity;
  key.version = map->map.version();
  key.cacheable = true;
  TP_RETURN_IF_ERROR(planner->plan(tp::map_view(map->map), key, *target, o, &map->detail));
  *out = planner;
  return TP_OK;
}

}  // namespace

tp_status tp_plan_next_waypoint(tp_map* map, tp_state* state, const tp_plan_request* request, tp_waypoint* out) {
  if (map == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (request == nullptr || out == nullptr)
    return tp::fail(&map->detail, TP_ERR_NULL_ARGUMENT, "request and output are required");
  int current = 0, target = 0;
  tp::Planner* planner = nullptr;
  TP_RETURN_IF_ERROR(plan_request(map, state, request, &current, &target, &planner));
  tp::Rng rng(request->seed);
  tp::PlanDecision d;
  TP_RETURN_IF_ERROR(planner->decide(current, &rng, &d, &map->detail));
  tp_waypoint w;
  w.current_node = current;
  w.target_node = target;
  w.next_node = d.next;
  w.x = map->map.pose(d.next).x;
  w.y = map->map.pose(d.next).y;
  w.cost = d.cost;
  w.loop = d.loop ? 1 : 0;
  w.fallback_used = tp_fallback(int(d.fallback_used));
  *out = w;
  return TP_OK;
}

tp_status tp_planner_plan(tp_map* map, tp_state* state, const tp_plan_request* request, int* next_hop, float* cost,
                          int* path, int path_capacity, int* path_length) {
  if (map == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (request == nullptr) return tp::fail(&map->detail, TP_ERR_NULL_ARGUMENT, "request is required");
  if (path != nullptr && (path_length == nullptr || path_capacity < 1))
    return tp::fail(&map->detail, TP_ERR_INVALID_ARGUMENT, "a path needs path_length and path_capacity >= 1");
  int current = 0, target = 0;
  tp::Planner* planner = nullptr;
  TP_RETURN_IF_ERROR(plan_request(map, state, request, &current, &target, &planner));
  const int n = planner->size();
  tp::Rng rng(request->seed);
  for (int i = 0; i < n; ++i) {
    const tp::PlanDecision d = planner->decision(i, &rng);
    if (next_hop != nullptr) next_hop[i] = d.next;
    if (cost != nullptr) cost[i] = d.next == tp::kNoNode ? tp::kInfiniteCost : d.cost;
  }
  if (path == nullptr) return TP_OK;
  *path_length = 0;
  int len = 0;
  tp::ChainEnd end = tp::ChainEnd::Loop;
  TP_RETURN_IF_ERROR(planner->path(current, path, path_capacity, &len, &end, nullptr, nullptr, &map->detail));
  if (end == tp::ChainEnd::Loop)
    return tp::fail(&map->detail, TP_ERR_NO_PATH, "the next hops from %d loop without reaching %d", current, target);
  if (end == tp::ChainEnd::NoPath)
    return tp::fail(&map->detail, TP_ERR_NO_PATH, "no path from %d to %d", current, target);
  *path_length = len;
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
  std::fill(s->hidden, s->hidden + s->model->policy->config().hidden, 0.f);
  return TP_OK;
}

tp_status tp_policy_set_stop_gate(tp_state* s, float metres) {
  if (s == nullptr) return TP_ERR_NULL_ARGUMENT;
  if (!s->model->policy) return state_fail(s, TP_ERR_WRONG_MODEL_KIND, "not a policy state");
  if (!finite(metres)) return state_fail(s, TP_ERR_NOT_FINITE, "the STOP gate is not finite");
  if (metres < 0.0f) return state_fail(s, TP_ERR_INVALID_ARGUMENT, "the STOP gate must be >= 0 metres");
  s->stop_gate = metres;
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
  const Status st = p.step(observation, p.config().goal_dim > 0 ? goal : nullptr, s->hidden, s->arena, s->gemm,
                           &o, &s->detail);
  if (st != TP_OK) return st;
  s->network_passes++;
  *action = tp_action(tp::controller_action(o, p.config().goal_dim == 3 ? goal : nullptr, s->stop_gate, false, 0.0));
  if (logits != nullptr) std::memcpy(logits, o.logits, sizeof o.logits);
  if (value != nullptr) *value = o.value;
  return TP_OK;
}

}  // extern "C"
