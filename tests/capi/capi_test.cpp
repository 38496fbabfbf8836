// Runs the C-compiled checks of capi_c_helpers.c and the checks that need C++ around them:
// no allocation inside plan_next_waypoint() and tp_policy_step(), and same inputs -> same bits.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "common/alloc_counter.h"
#include "topoplan.h"
#include "topoplan/core/rng.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/policy.h"

extern "C" {
const char* capi_c_versions(void);
const char* capi_c_map_bad_arguments(void);
const char* capi_c_out_of_range_enums(const char* planner_path);
const char* capi_c_symbolic_planning(void);
const char* capi_c_neural_planning(const char* planner_path, const char* policy_path, int K);
const char* capi_c_policy(const char* policy_path, int channels, int image, int goal_dim);
}

namespace {

// Allocations and frees during a scope (tests/common/alloc_counter.h counts the malloc family).
struct CountAllocations {
  CountAllocations() : allocations0(tp::test::allocations()), frees0(tp::test::frees()) {}
  long count() const { return tp::test::allocations() - allocations0; }
  long frees() const { return tp::test::frees() - frees0; }
  long allocations0, frees0;
  tp::test::TrapAllocations trap;
};

// Random weights for a model spec (independent of the project's initialiser).
// `stop_bias` is added to a policy's STOP logit bias (actor.bias[3]).
std::string write_random_model(const tp::ModelSpec& spec, uint64_t seed, const std::string& name, float stop_bias = 0.0f) {
  tp::WeightWriter w(spec.kind);
  for (const auto& h : spec.hparams) EXPECT_EQ(w.set_hparam(h.key, h.value), TP_OK);
  tp::Rng rng(seed);
  for (const auto& t : spec.tensors) {
    int64_t n = 1;
    for (int64_t d : t.shape) n *= d;
    const int64_t fan_in = t.shape.size() > 1 ? n / t.shape[0] : 1;
    const float scale = 1.5f / std::sqrt(float(fan_in));
    std::vector<float> v(static_cast<std::size_t>(n));
    for (auto& x : v) x = rng.uniform(-scale, scale);
    if (t.name == "actor.bias") v[std::size_t(tp::Action::Stop)] += stop_bias;
    EXPECT_EQ(w.add_f32(t.name, t.shape, v.data()), TP_OK);
  }
  const std::string path = ::testing::TempDir() + name;
  EXPECT_EQ(w.write(path), TP_OK);
  return path;
}

std::string embedded_planner_path() {
  static const std::string p = write_random_model(tp::PlannerConfig::embedded().spec(), 1, "capi_planner.tpw");
  return p;
}
std::string embedded_policy_path() {
  static const std::string p = write_random_model(tp::PolicyConfig::embedded().spec(), 2, "capi_policy.tpw");
  return p;
}

#define EXPECT_C_OK(call)                  \
  do {                                     \
    const char* err_ = (call);             \
    EXPECT_EQ(err_, nullptr) << (err_ ? err_ : ""); \
  } while (0)

TEST(CApi, VersionsFromC) { EXPECT_C_OK(capi_c_versions()); }
TEST(CApi, MapBadArgumentsFromC) { EXPECT_C_OK(capi_c_map_bad_arguments()); }
TEST(CApi, SymbolicPlanningFromC) { EXPECT_C_OK(capi_c_symbolic_planning()); }

TEST(CApi, NeuralPlanningFromC) {
  EXPECT_C_OK(capi_c_neural_planning(embedded_planner_path().c_str(), embedded_policy_path().c_str(),
                                     tp::PlannerConfig::embedded().K));
}

// (fails under clang's UBSan before the C API read its enums as raw ints: the sanitizer build of
// tools/run-tests.sh runs this suite)
TEST(CApi, OutOfRangeEnumsFromC) { EXPECT_C_OK(capi_c_out_of_range_enums(embedded_planner_path().c_str())); }

TEST(CApi, PolicyFromC) {
  const tp::PolicyConfig c = tp::PolicyConfig::embedded();
  EXPECT_C_OK(capi_c_policy(embedded_policy_path().c_str(), c.channels, c.image, c.goal_dim));
}

// a key in the header reads from it; the planner's optional "pair_inputs", which files of the
// paper's model leave out, reads as its default 0; a key the model does not have is an error
TEST(CApi, HyperParametersIncludingOptionalOnes) {
  tp_model* planner = nullptr;
  ASSERT_EQ(tp_model_load_file(embedded_planner_path().c_str(), &planner, nullptr, 0), TP_OK);
  int64_t v = -1;
  EXPECT_EQ(tp_model_hparam(planner, "N", &v), TP_OK);
  EXPECT_EQ(v, 32);
  v = -1;
  EXPECT_EQ(tp_model_hparam(planner, "pair_inputs", &v), TP_OK);
  EXPECT_EQ(v, 0);
  v = -1;
  EXPECT_EQ(tp_model_hparam(planner, "no_such_key", &v), TP_ERR_BAD_HYPERPARAMETER);
  EXPECT_EQ(v, -1);
  EXPECT_EQ(tp_model_hparam(planner, nullptr, &v), TP_ERR_NULL_ARGUMENT);
  tp_model* policy = nullptr;
  ASSERT_EQ(tp_model_load_file(embedded_policy_path().c_str(), &policy, nullptr, 0), TP_OK);
  EXPECT_EQ(tp_model_hparam(policy, "pair_inputs", &v), TP_ERR_BAD_HYPERPARAMETER);
  tp_model_free(policy);
  tp_model_free(planner);
}

TEST(CApi, StatusStringsAreDistinct) {
  for (int a = 0; a < TP_STATUS_COUNT_; ++a) {
    const char* sa = tp_status_string(tp_status(a));
    ASSERT_NE(sa, nullptr);
    if (std::strcmp(sa, "unknown status code") == 0) continue;  // unused numbers between groups
    for (int b = a + 1; b < TP_STATUS_COUNT_; ++b) EXPECT_STRNE(sa, tp_status_string(tp_status(b))) << a << " " << b;
  }
}

TEST(CApi, CorruptBuffersGetSpecificStatus) {
  std::vector<uint8_t> bytes;
  ASSERT_EQ(tp::read_file(embedded_policy_path(), &bytes, nullptr), TP_OK);
  void* mem = std::aligned_alloc(64, (bytes.size() + 63) / 64 * 64);
  std::memcpy(mem, bytes.data(), bytes.size());
  tp_model* m = nullptr;
  char detail[256] = {0};
  ASSERT_EQ(tp_model_load_buffer(mem, bytes.size(), &m, detail, sizeof detail), TP_OK);
  tp_model_free(m);
  static_cast<uint8_t*>(mem)[bytes.size() / 2] ^= 0x40;  // one flipped bit in the data
  EXPECT_EQ(tp_model_load_buffer(mem, bytes.size(), &m, detail, sizeof detail), TP_ERR_BAD_CHECKSUM);
  EXPECT_EQ(m, nullptr);
  EXPECT_GT(std::strlen(detail), 0u);
  EXPECT_EQ(tp_model_load_buffer(mem, bytes.size() - 1, &m, detail, sizeof detail), TP_ERR_FILE_TRUNCATED);
  EXPECT_EQ(tp_model_load_buffer(static_cast<uint8_t*>(mem) + 1, 100, &m, detail, sizeof detail), TP_ERR_MISALIGNED);
  std::free(mem);
}

// A map with n nodes on a grid, random symmetric probabilities and features.
tp_map* random_map(int capacity, int n, int K, uint64_t seed) {
  tp_map* m = nullptr;
  EXPECT_EQ(tp_map_create(capacity, K, 1.0f, &m), TP_OK);
  tp::Rng rng(seed);
  std::vector<float> f(static_cast<std::size_t>(K)), probs(static_cast<std::size_t>(capacity));
  for (int i = 0; i < n; ++i) {
    for (auto& x : f) x = rng.uniform(-1, 1);
    for (int j = 0; j < i; ++j) probs[std::size_t(j)] = rng.uniform();
    EXPECT_EQ(tp_map_insert(m, float(i % 6) * 1.5f, float(i / 6) * 1.5f, 0, K ? f.data() : nullptr, probs.data(),
                            probs.data(), nullptr),
              TP_OK);
  }
  return m;
}

// Eigen (the embedded path) must not allocate at all. oneDNN's primitive execution makes small
// transient allocations of its own (argument maps); for it we check that every one is freed
// within the call, so nothing accumulates however long the robot runs.
// On an AVX-512 host the oneDNN backend runs every product of a pass itself (fused GRU step,
// host GEMM): nothing may allocate then either. Elsewhere oneDNN allocates and frees its own
// argument maps per call, and only "nothing retained" can be asked.
bool host_kernels_only() {
  tp::GemmContext context(tp::GemmBackend::Dnnl);
  return context.backend() == tp::GemmBackend::Dnnl && context.host_gemm() && context.fused_gru();
}

void no_allocation_planning(tp_backend backend) {
  const bool host_only = host_kernels_only();
  tp_model* model = nullptr;
  ASSERT_EQ(tp_model_load_file(embedded_planner_path().c_str(), &model, nullptr, 0), TP_OK);
  tp_state* state = nullptr;
  ASSERT_EQ(tp_state_create(model, backend, 1, &state), TP_OK);
  const int K = tp::PlannerConfig::embedded().K;
  tp_map* m = random_map(32, 20, K, 5);
  tp_map* small = random_map(32, 7, K, 6);
  tp_map* full = random_map(32, 32, K, 7);
  tp_plan_request r = tp_plan_request_default();
  r.current_node = 3;
  r.target_node = 17;
  tp_waypoint w;
  const std::vector<float> feature(std::size_t(K), 0.5f);
  // one pass after init, on one graph size; then no allocation on any size
  ASSERT_EQ(plan_next_waypoint(m, state, &r, &w), TP_OK);
  ASSERT_EQ(tp_map_set_edge(m, 1, 2, 0.5f, 1), TP_OK);
  {
    CountAllocations count;
    for (int target = 0; target < 20; ++target) {
      r.target_node = target;
      ASSERT_EQ(plan_next_waypoint(m, state, &r, &w), TP_OK);  // a network pass each
    }
    r.target_node = 4;
    ASSERT_EQ(plan_next_waypoint(small, state, &r, &w), TP_OK);
    ASSERT_EQ(plan_next_waypoint(full, state, &r, &w), TP_OK);
    ASSERT_EQ(tp_map_insert(small, 9.f, 9.f, 0.f, feature.data(), nullptr, nullptr, nullptr), TP_OK);
    ASSERT_EQ(plan_next_waypoint(small, state, &r, &w), TP_OK);
    r.planner = TP_PLANNER_CUSTOM_COST;
    ASSERT_EQ(plan_next_waypoint(m, nullptr, &r, &w), TP_OK);
    r.planner = TP_PLANNER_THRESHOLD;
    r.threshold = 0.2f;
    ASSERT_EQ(plan_next_waypoint(m, nullptr, &r, &w), TP_OK);
    r.planner = TP_PLANNER_BELLMAN_FORD;
    ASSERT_EQ(plan_next_waypoint(m, nullptr, &r, &w), TP_OK);
    if (backend == TP_BACKEND_EIGEN || host_only) {
      EXPECT_EQ(count.count(), 0) << "allocations inside plan_next_waypoint()";
    } else {
      const long allocated = count.count(), freed = count.frees();
      EXPECT_EQ(allocated, freed) << "memory retained by plan_next_waypoint()";
      ::testing::Test::RecordProperty("transient_allocations", int(allocated));
    }
  }
  EXPECT_GE(tp_state_network_passes(state), 23);
  tp_map_free(full);
  tp_map_free(small);
  tp_map_free(m);
  tp_state_free(state);
  tp_model_free(model);
}

TEST(CApi, NoAllocationInPlanNextWaypointEigen) {
  if (!tp::test::allocation_counting_available()) GTEST_SKIP() << "allocation counting is disabled under AddressSanitizer";
  no_allocation_planning(TP_BACKEND_EIGEN);
}

TEST(CApi, NoAllocationInPlanNextWaypointDnnl) {
  if (!tp::test::allocation_counting_available()) GTEST_SKIP() << "allocation counting is disabled under AddressSanitizer";
  if (!tp::gemm_backend_available(tp::GemmBackend::Dnnl)) GTEST_SKIP() << "oneDNN not compiled in";
  no_allocation_planning(TP_BACKEND_DNNL);
}

void no_allocation_policy(tp_backend backend) {
  const bool host_only = host_kernels_only();
  tp_model* model = nullptr;
  ASSERT_EQ(tp_model_load_file(embedded_policy_path().c_str(), &model, nullptr, 0), TP_OK);
  const tp::PolicyConfig c = tp::PolicyConfig::embedded();
  tp_state* s = nullptr;
  ASSERT_EQ(tp_state_create(model, backend, 1, &s), TP_OK);
  std::vector<float> obs(std::size_t(c.channels) * c.image * c.image, 0.25f);
  const float goal[3] = {1.0f, 0.0f, 1.0f};
  tp_action a;
  float logits[4], value;
  {
    CountAllocations count;
    for (int i = 0; i < 10; ++i) ASSERT_EQ(tp_policy_step(s, obs.data(), goal, &a, logits, &value), TP_OK);
    ASSERT_EQ(tp_policy_reset(s), TP_OK);
    if (backend == TP_BACKEND_EIGEN || host_only) {
      EXPECT_EQ(count.count(), 0) << "allocations inside tp_policy_step()";
    } else {
      const long allocated = count.count(), freed = count.frees();
      EXPECT_EQ(allocated, freed) << "memory retained by tp_policy_step()";
    }
  }
  tp_state_free(s);
  tp_model_free(model);
}

// tp_policy_step's STOP gate: off (0), the action is the argmax of the logits it returns; at the
// default 0.18 m it is controller_action's rule on the same logits, with masked STOPs seen; refused
// values leave the gate as it was; a planner state has no gate.
TEST(CApi, PolicyStopGateVetoesFarStopsOnly) {
  tp_model* model = nullptr;
  // random weights with a STOP bias, so that the network STOPs often
  const std::string path = write_random_model(tp::PolicyConfig::embedded().spec(), 2, "capi_stop_policy.tpw", 3.0f);
  ASSERT_EQ(tp_model_load_file(path.c_str(), &model, nullptr, 0), TP_OK);
  const tp::PolicyConfig c = tp::PolicyConfig::embedded();
  tp_state *off = nullptr, *gated = nullptr;
  ASSERT_EQ(tp_state_create(model, TP_BACKEND_EIGEN, 1, &off), TP_OK);
  ASSERT_EQ(tp_state_create(model, TP_BACKEND_EIGEN, 1, &gated), TP_OK);
  ASSERT_EQ(tp_policy_set_stop_gate(off, 0.0f), TP_OK);
  EXPECT_EQ(tp_policy_set_stop_gate(gated, -0.1f), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(tp_policy_set_stop_gate(gated, std::nanf("")), TP_ERR_NOT_FINITE);
  EXPECT_EQ(tp_policy_set_stop_gate(nullptr, 0.1f), TP_ERR_NULL_ARGUMENT);
  tp::Rng rng(7);
  std::vector<float> obs(std::size_t(c.channels) * c.image * c.image);
  int vetoed = 0, kept = 0;
  for (int i = 0; i < 200; ++i) {
    for (float& v : obs) v = float(rng.uniform_double());
    const float angle = float(0.2 * rng.uniform_double() - 0.1);  // about straight ahead
    const float goal[3] = {i % 2 ? 0.1f : float(0.19 + 0.1 * rng.uniform_double()), std::cos(angle), std::sin(angle)};
    tp_action a_off, a_gated;
    float l_off[4], l_gated[4], value;
    ASSERT_EQ(tp_policy_reset(off), TP_OK);
    ASSERT_EQ(tp_policy_reset(gated), TP_OK);
    ASSERT_EQ(tp_policy_step(off, obs.data(), goal, &a_off, l_off, &value), TP_OK);
    ASSERT_EQ(tp_policy_step(gated, obs.data(), goal, &a_gated, l_gated, &value), TP_OK);
    tp::PolicyOutput o{};
    for (int k = 0; k < 4; ++k) {
      ASSERT_EQ(l_off[k], l_gated[k]);  // the gate changes the action, never the network
      o.logits[k] = l_off[k];
    }
    EXPECT_EQ(int(a_off), int(tp::greedy_action(o)));
    EXPECT_EQ(int(a_gated), int(tp::controller_action(o, goal, tp::kStopGateMetres, false, 0.0)));
    if (a_off == TP_ACTION_STOP) (a_gated == TP_ACTION_STOP ? kept : vetoed) += 1;
  }
  EXPECT_GT(vetoed, 0);  // STOPs at 0.19-0.29 m are masked
  EXPECT_GT(kept, 0);    // and at 0.1 m they stand
  tp_model* planner = nullptr;
  tp_state* ps = nullptr;
  ASSERT_EQ(tp_model_load_file(embedded_planner_path().c_str(), &planner, nullptr, 0), TP_OK);
  ASSERT_EQ(tp_state_create(planner, TP_BACKEND_EIGEN, 1, &ps), TP_OK);
  EXPECT_EQ(tp_policy_set_stop_gate(ps, 0.1f), TP_ERR_WRONG_MODEL_KIND);
  tp_state_free(ps);
  tp_model_free(planner);
  tp_state_free(off);
  tp_state_free(gated);
  tp_model_free(model);
}

TEST(CApi, NoAllocationInPolicyStepEigen) {
  if (!tp::test::allocation_counting_available()) GTEST_SKIP() << "allocation counting is disabled under AddressSanitizer";
  no_allocation_policy(TP_BACKEND_EIGEN);
}

TEST(CApi, NoAllocationInPolicyStepDnnl) {
  if (!tp::test::allocation_counting_available()) GTEST_SKIP() << "allocation counting is disabled under AddressSanitizer";
  if (!tp::gemm_backend_available(tp::GemmBackend::Dnnl)) GTEST_SKIP() << "oneDNN not compiled in";
  no_allocation_policy(TP_BACKEND_DNNL);
}

// whether TP_BACKEND_DNNL_BF16 runs here (oneDNN built in, AVX512-BF16)
bool bf16_backend_here() {
  if (!tp::gemm_backend_available(tp::GemmBackend::Dnnl)) return false;
  tp::GemmContext probe(tp::GemmBackend::Dnnl);
  probe.set_gru_precision(tp::GemmPrecision::Bf16);
  return probe.gru_bf16_active();
}

TEST(CApi, NoAllocationInPlanNextWaypointDnnlBf16) {
  if (!tp::test::allocation_counting_available()) GTEST_SKIP() << "allocation counting is disabled under AddressSanitizer";
  if (!bf16_backend_here()) GTEST_SKIP() << "no AVX512-BF16 here (CApi.Bf16BackendPlansLikeFp32 checks the refusal)";
  no_allocation_planning(TP_BACKEND_DNNL_BF16);
}

TEST(CApi, NoAllocationInPolicyStepDnnlBf16) {
  if (!tp::test::allocation_counting_available()) GTEST_SKIP() << "allocation counting is disabled under AddressSanitizer";
  if (!bf16_backend_here()) GTEST_SKIP() << "no AVX512-BF16 here (CApi.Bf16BackendPlansLikeFp32 checks the refusal)";
  no_allocation_policy(TP_BACKEND_DNNL_BF16);
}

// bf16 inference through the same calls: where the CPU has it, a bf16 state plans like the fp32
// one (the same next hop on nearly every node, costs close but not the same bits); elsewhere the
// backend is refused with its own status and no state is made.
TEST(CApi, Bf16BackendPlansLikeFp32) {
  tp_model* model = nullptr;
  ASSERT_EQ(tp_model_load_file(embedded_planner_path().c_str(), &model, nullptr, 0), TP_OK);
  tp_state* bf = reinterpret_cast<tp_state*>(model);
  const tp_status st = tp_state_create(model, TP_BACKEND_DNNL_BF16, 1, &bf);
  if (!bf16_backend_here()) {
    EXPECT_EQ(st, TP_ERR_UNSUPPORTED);
    EXPECT_EQ(bf, nullptr);
    tp_model_free(model);
    return;
  }
  ASSERT_EQ(st, TP_OK);
  tp_state* fp = nullptr;
  ASSERT_EQ(tp_state_create(model, TP_BACKEND_DNNL, 1, &fp), TP_OK);
  const int K = tp::PlannerConfig::embedded().K, n = 25;
  tp_map* m = random_map(32, n, K, 9);
  int same = 0, total = 0, bits_differ = 0;
  double worst = 0;
  for (int target = 0; target < n; ++target) {
    tp_plan_request r = tp_plan_request_default();
    r.target_node = target;
    std::vector<int> hops_fp(n), hops_bf(n);
    std::vector<float> cost_fp(n), cost_bf(n);
    ASSERT_EQ(tp_planner_plan(m, fp, &r, hops_fp.data(), cost_fp.data(), nullptr, 0, nullptr), TP_OK);
    ASSERT_EQ(tp_planner_plan(m, bf, &r, hops_bf.data(), cost_bf.data(), nullptr, 0, nullptr), TP_OK);
    for (int i = 0; i < n; ++i) {
      if (i == target) continue;
      ++total;
      same += hops_fp[std::size_t(i)] == hops_bf[std::size_t(i)];
      bits_differ += std::memcmp(&cost_fp[std::size_t(i)], &cost_bf[std::size_t(i)], sizeof(float)) != 0;
      worst = std::max(worst, double(std::fabs(cost_fp[std::size_t(i)] - cost_bf[std::size_t(i)])) /
                                  std::max(1.0, double(std::fabs(cost_fp[std::size_t(i)]))));
    }
  }
  EXPECT_GE(same, total * 95 / 100) << "next hops that bf16 changed: " << total - same << " of " << total;
  EXPECT_GT(bits_differ, 0) << "the bf16 state computed the fp32 bits";
  EXPECT_LT(worst, 0.05);
  tp_map_free(m);
  tp_state_free(fp);
  tp_state_free(bf);
  tp_model_free(model);
}

TEST(CApi, SameInputsSameBits) {
  tp_model* model = nullptr;
  ASSERT_EQ(tp_model_load_file(embedded_planner_path().c_str(), &model, nullptr, 0), TP_OK);
  const int K = tp::PlannerConfig::embedded().K;
  std::vector<float> first;
  for (int run = 0; run < 3; ++run) {
    tp_state* state = nullptr;
    ASSERT_EQ(tp_state_create(model, TP_BACKEND_DEFAULT, 1, &state), TP_OK);
    tp_map* m = random_map(32, 25, K, 9);
    tp_plan_request r = tp_plan_request_default();
    r.target_node = 11;
    std::vector<int> hops(25);
    std::vector<float> cost(25);
    ASSERT_EQ(tp_planner_plan(m, state, &r, hops.data(), cost.data(), nullptr, 0, nullptr), TP_OK);
    if (run == 0) {
      first = cost;
    } else {
      EXPECT_EQ(std::memcmp(first.data(), cost.data(), sizeof(float) * 25), 0) << "run " << run;
    }
    tp_map_free(m);
    tp_state_free(state);
  }
  tp_model_free(model);
}

TEST(CApi, CallerMemoryState) {
  tp_model* model = nullptr;
  ASSERT_EQ(tp_model_load_file(embedded_planner_path().c_str(), &model, nullptr, 0), TP_OK);
  const size_t need = tp_model_state_bytes(model);
  ASSERT_GT(need, 0u);
  void* mem = std::aligned_alloc(64, (need + 63) / 64 * 64);
  tp_state* s = nullptr;
  EXPECT_EQ(tp_state_create_in(model, TP_BACKEND_EIGEN, mem, need - 64, &s), TP_ERR_BUFFER_TOO_SMALL);
  EXPECT_EQ(s, nullptr);
  EXPECT_EQ(tp_state_create_in(model, TP_BACKEND_EIGEN, static_cast<char*>(mem) + 8, need, &s), TP_ERR_MISALIGNED);
  ASSERT_EQ(tp_state_create_in(model, TP_BACKEND_EIGEN, mem, need, &s), TP_OK);
  tp_map* m = random_map(32, 12, tp::PlannerConfig::embedded().K, 3);
  tp_plan_request r = tp_plan_request_default();
  r.target_node = 5;
  tp_waypoint w;
  EXPECT_EQ(plan_next_waypoint(m, s, &r, &w), TP_OK);
  tp_map_free(m);
  tp_state_free(s);
  std::free(mem);
  tp_model_free(model);
}

// A planner file that reads ground-truth adjacency only cannot plan on a map's E: refused with
// its own status, nothing run on zeros; a request that changes nothing else still works after.
TEST(CApi, AGroundTruthPlannerIsRefused) {
  tp::PlannerConfig c = tp::PlannerConfig::embedded();
  c.input_probabilities = false;
  c.input_adjacency = true;
  c.use_visual = false;
  const std::string path = write_random_model(c.spec(), 4, "capi_gt_planner.tpw");
  tp_model* model = nullptr;
  ASSERT_EQ(tp_model_load_file(path.c_str(), &model, nullptr, 0), TP_OK);
  tp_state* s = nullptr;
  ASSERT_EQ(tp_state_create(model, TP_BACKEND_EIGEN, 1, &s), TP_OK);
  tp_map* m = random_map(32, 10, 0, 12);
  tp_plan_request r = tp_plan_request_default();
  r.target_node = 3;
  tp_waypoint w;
  w.next_node = -7;
  EXPECT_EQ(plan_next_waypoint(m, s, &r, &w), TP_ERR_MODEL_INPUT);
  EXPECT_NE(std::string(tp_map_errmsg(m)).find("ground-truth adjacency only"), std::string::npos) << tp_map_errmsg(m);
  EXPECT_EQ(w.next_node, -7);
  int hops[10];
  EXPECT_EQ(tp_planner_plan(m, s, &r, hops, nullptr, nullptr, 0, nullptr), TP_ERR_MODEL_INPUT);
  EXPECT_EQ(tp_state_network_passes(s), 0);
  r.planner = TP_PLANNER_CUSTOM_COST;
  EXPECT_EQ(plan_next_waypoint(m, nullptr, &r, &w), TP_OK);
  tp_map_free(m);
  tp_state_free(s);
  tp_model_free(model);
}

// Caller memory holds every buffer that grows with the model: what a state keeps on the heap
// (the handle, the network state's bookkeeping; the warm-up's temporaries are freed) is the same
// (within an allocator size class) for the 64-wide embedded planner and the paper's 256-wide one.
TEST(CApi, CallerMemoryHoldsEverythingThatGrowsWithTheModel) {
  if (!tp::test::allocation_counting_available()) GTEST_SKIP() << "allocation counting is disabled under AddressSanitizer";
  long kept[2] = {0, 0};
  const std::string paths[2] = {embedded_planner_path(),
                                write_random_model(tp::PlannerConfig::paper().spec(), 2, "capi_paper_planner.tpw")};
  for (int k = 0; k < 2; ++k) {
    tp_model* model = nullptr;
    ASSERT_EQ(tp_model_load_file(paths[k].c_str(), &model, nullptr, 0), TP_OK);
    const size_t need = tp_model_state_bytes(model);
    void* mem = std::aligned_alloc(64, (need + 63) / 64 * 64);
    tp_state* s = nullptr;
    const long before = tp::test::live_bytes();
    ASSERT_EQ(tp_state_create_in(model, TP_BACKEND_EIGEN, mem, need, &s), TP_OK);
    kept[k] = tp::test::live_bytes() - before;
    tp_state_free(s);
    std::free(mem);
    tp_model_free(model);
  }
  // (a buffer of the paper model's size would differ by tens of kilobytes; small bookkeeping
  // blocks may differ by an allocator size class)
  EXPECT_NEAR(double(kept[0]), double(kept[1]), 256.0)
      << "heap bytes kept by tp_state_create_in: embedded " << kept[0] << ", paper " << kept[1];
  EXPECT_LT(kept[0], 8192);
}

}  // namespace
