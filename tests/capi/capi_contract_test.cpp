// The contract capi/topoplan.h writes down, claim by claim where a test can tell: NULL getters,
// messages before any failure, NULL written by failed creations, the status of misaligned
// memory, out-of-range backends and thread counts, a map larger than the planner's N or with
// other features, node slots after an eq. 7 replacement, the request defaults, sampled plans
// repeating while cached, cost units, a path buffer too small, the version check.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "topoplan.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/model_init.h"
#include "topoplan/models/planner_gnn.h"

namespace {

// the embedded planner (N = 32, K = 64, use_visual) with the project's initialiser, in memory
struct Planner {
  std::vector<uint8_t> bytes;
  tp_model* model = nullptr;
  explicit Planner(tp::PlannerConfig c = tp::PlannerConfig::embedded()) {
    tp::WeightWriter w(tp::ModelKind::Planner);
    EXPECT_EQ(tp::init_weights(c.spec(), 3, &w, nullptr), TP_OK);
    const std::vector<uint8_t> b = w.serialize();
    bytes.resize(b.size() + 128);
    std::memcpy(aligned(), b.data(), b.size());
    size = b.size();
    EXPECT_EQ(tp_model_load_buffer(aligned(), size, &model, nullptr, 0), TP_OK);
  }
  ~Planner() { tp_model_free(model); }
  uint8_t* aligned() { return bytes.data() + (64 - reinterpret_cast<uintptr_t>(bytes.data()) % 64) % 64; }
  std::size_t size = 0;
};

TEST(CApiContract, NullHandlesAndMessagesBeforeAnyFailure) {
  EXPECT_EQ(tp_map_size(nullptr), 0);
  EXPECT_EQ(tp_map_capacity(nullptr), 0);
  EXPECT_EQ(tp_map_feature_dim(nullptr), 0);
  EXPECT_EQ(tp_model_state_bytes(nullptr), 0u);
  EXPECT_EQ(tp_state_network_passes(nullptr), 0);
  EXPECT_EQ(tp_model_get_kind(nullptr), TP_MODEL_PLANNER);
  EXPECT_STREQ(tp_map_errmsg(nullptr), "map is NULL");
  EXPECT_STREQ(tp_state_errmsg(nullptr), "state is NULL");
  tp_map* m = nullptr;
  ASSERT_EQ(tp_map_create(4, 0, 1.f, &m), TP_OK);
  EXPECT_STREQ(tp_map_errmsg(m), "");
  EXPECT_EQ(tp_map_set_edge(m, 0, 1, 0.5f, 1), TP_ERR_OUT_OF_RANGE);
  const std::string first = tp_map_errmsg(m);
  EXPECT_FALSE(first.empty());
  EXPECT_EQ(tp_map_insert(m, 0, 0, 0, nullptr, nullptr, nullptr, nullptr), TP_OK);
  EXPECT_EQ(tp_map_errmsg(m), first);  // a success leaves the detail as it was
  tp_map_free(m);
  Planner p;
  tp_state* s = nullptr;
  ASSERT_EQ(tp_state_create(p.model, TP_BACKEND_EIGEN, 1, &s), TP_OK);
  EXPECT_STREQ(tp_state_errmsg(s), "");
  tp_state_free(s);
}

TEST(CApiContract, FailedCreationsWriteNullAndNameTheirStatus) {
  Planner p;
  tp_model* model = reinterpret_cast<tp_model*>(&p);
  char detail[128] = "untouched";
  // misaligned caller buffer
  EXPECT_EQ(tp_model_load_buffer(p.aligned() + 8, p.size, &model, detail, sizeof detail), TP_ERR_MISALIGNED);
  EXPECT_EQ(model, nullptr);
  EXPECT_STRNE(detail, "untouched");
  // a truncated buffer
  model = reinterpret_cast<tp_model*>(&p);
  EXPECT_EQ(tp_model_load_buffer(p.aligned(), 40, &model, detail, sizeof detail), TP_ERR_FILE_TRUNCATED);
  EXPECT_EQ(model, nullptr);
  tp_state* s = reinterpret_cast<tp_state*>(&p);
  EXPECT_EQ(tp_state_create(p.model, TP_BACKEND_EIGEN, 0, &s), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(s, nullptr);
  s = reinterpret_cast<tp_state*>(&p);
  EXPECT_EQ(tp_state_create(p.model, TP_BACKEND_EIGEN, 65, &s), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(s, nullptr);
  alignas(64) static unsigned char memory[1 << 16];
  s = reinterpret_cast<tp_state*>(&p);
  EXPECT_EQ(tp_state_create_in(p.model, TP_BACKEND_EIGEN, memory + 8, sizeof memory - 8, &s), TP_ERR_MISALIGNED);
  EXPECT_EQ(s, nullptr);
  EXPECT_EQ(tp_state_create_in(p.model, TP_BACKEND_EIGEN, memory, 64, &s), TP_ERR_BUFFER_TOO_SMALL);
  EXPECT_EQ(s, nullptr);
  tp_map* m = reinterpret_cast<tp_map*>(&p);
  EXPECT_EQ(tp_map_create(4097, 0, 1.f, &m), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(m, nullptr);
  EXPECT_EQ(tp_map_create(4, 0, 0.f, &m), TP_ERR_INVALID_ARGUMENT);
#if !TOPOPLAN_HAVE_DNNL
  EXPECT_EQ(tp_state_create(p.model, TP_BACKEND_DNNL, 1, &s), TP_ERR_UNSUPPORTED);
#endif
  EXPECT_EQ(tp_version_compatible(), 1);
}

// one map of `capacity` slots with `n` nodes on a line, neighbours linked, features per node
tp_map* line_map(int capacity, int k, int n) {
  tp_map* m = nullptr;
  EXPECT_EQ(tp_map_create(capacity, k, 1.f, &m), TP_OK);
  std::vector<float> f(std::size_t(k), 0.f);
  for (int i = 0; i < n; ++i) {
    if (k) f[std::size_t(i) % std::size_t(k)] = 1.f;
    EXPECT_EQ(tp_map_insert(m, float(i), 0.f, 0.f, k ? f.data() : nullptr, nullptr, nullptr, nullptr), TP_OK);
    if (i) {
      EXPECT_EQ(tp_map_set_edge(m, i - 1, i, 0.9f, 1), TP_OK);
    }
  }
  return m;
}

TEST(CApiContract, MapCapacityAgainstThePlannersN) {
  Planner p;  // N = 32, K = 64
  tp_state* s = nullptr;
  ASSERT_EQ(tp_state_create(p.model, TP_BACKEND_EIGEN, 1, &s), TP_OK);
  tp_plan_request r = tp_plan_request_default();
  tp_waypoint w;
  // a larger map plans while it holds at most N nodes
  tp_map* big = line_map(40, 64, 32);
  r.target_node = 31;
  EXPECT_EQ(tp_plan_next_waypoint(big, s, &r, &w), TP_OK) << tp_map_errmsg(big);
  std::vector<float> f(64, 0.5f);
  ASSERT_EQ(tp_map_insert(big, 40.f, 0.f, 0.f, f.data(), nullptr, nullptr, nullptr), TP_OK);
  EXPECT_EQ(tp_plan_next_waypoint(big, s, &r, &w), TP_ERR_CAPACITY);
  EXPECT_NE(std::string(tp_map_errmsg(big)).find("at most 32"), std::string::npos) << tp_map_errmsg(big);
  r.planner = TP_PLANNER_CUSTOM_COST;  // symbolic planners take any size
  EXPECT_EQ(tp_plan_next_waypoint(big, nullptr, &r, &w), TP_OK);
  tp_map_free(big);
  // other features than the planner's K
  tp_map* other = line_map(32, 16, 4);
  r = tp_plan_request_default();
  r.target_node = 3;
  EXPECT_EQ(tp_plan_next_waypoint(other, s, &r, &w), TP_ERR_SIZE_MISMATCH);
  tp_map_free(other);
  tp_state_free(s);
}

TEST(CApiContract, ASlotReplacedByEq7IsANewPlace) {
  tp_map* m = line_map(3, 0, 3);  // full: nodes at x = 0, 1, 2
  int slot = -2;
  // a node next to node 1 and 2: one of the crowded ones is replaced, in place
  ASSERT_EQ(tp_map_insert(m, 1.5f, 0.f, 0.f, nullptr, nullptr, nullptr, &slot), TP_OK);
  ASSERT_GE(slot, 0);
  EXPECT_EQ(tp_map_size(m), 3);
  float x = 0, y = 0;
  ASSERT_EQ(tp_map_node_position(m, slot, &x, &y), TP_OK);
  EXPECT_EQ(x, 1.5f);  // the id now names the new place
  float e = 0;
  ASSERT_EQ(tp_map_get_edge(m, slot, slot, &e), TP_OK);
  EXPECT_EQ(e, 1.f);
  // a node where the map is dense and it is the most redundant itself: dropped, -1
  tp_map* d = line_map(2, 0, 2);
  ASSERT_EQ(tp_map_insert(d, 0.5f, 0.f, 0.f, nullptr, nullptr, nullptr, &slot), TP_OK);
  EXPECT_EQ(slot, -1);
  tp_map_free(d);
  tp_map_free(m);
}

TEST(CApiContract, RequestDefaultsCostsSamplingAndPaths) {
  const tp_plan_request r0 = tp_plan_request_default();
  EXPECT_EQ(r0.planner, TP_PLANNER_NEURAL);
  EXPECT_EQ(r0.current_node, 0);
  EXPECT_EQ(r0.x, 0.f);
  EXPECT_EQ(r0.y, 0.f);
  EXPECT_EQ(r0.target_node, 0);
  EXPECT_EQ(r0.target_features, nullptr);
  EXPECT_EQ(r0.target_count, 0);
  EXPECT_EQ(r0.threshold, 0.5f);
  EXPECT_EQ(r0.lambda, 1.f);
  EXPECT_EQ(r0.sample, 0);
  EXPECT_EQ(r0.seed, 0u);
  EXPECT_EQ(r0.fallback, TP_FALLBACK_NONE);

  tp_map* m = line_map(8, 0, 5);  // 0 - 1 - 2 - 3 - 4, one metre apart, E = 0.9
  tp_plan_request r = r0;
  tp_waypoint w;
  r.target_node = 4;
  r.planner = TP_PLANNER_THRESHOLD;
  ASSERT_EQ(tp_plan_next_waypoint(m, nullptr, &r, &w), TP_OK);
  EXPECT_FLOAT_EQ(w.cost, 4.f);  // metres
  r.planner = TP_PLANNER_CUSTOM_COST;
  r.lambda = 2.f;
  ASSERT_EQ(tp_plan_next_waypoint(m, nullptr, &r, &w), TP_OK);
  EXPECT_NEAR(w.cost, 4.f * (1.f - 2.f * std::log(0.9f)), 1e-4f);  // metres + lambda nats
  // a path buffer too small, then large enough
  int path[8], len = -1;
  EXPECT_EQ(tp_planner_plan(m, nullptr, &r, nullptr, nullptr, path, 3, &len), TP_ERR_BUFFER_TOO_SMALL);
  EXPECT_EQ(len, 0);
  ASSERT_EQ(tp_planner_plan(m, nullptr, &r, nullptr, nullptr, path, tp_map_size(m), &len), TP_OK);
  EXPECT_EQ(len, 5);
  EXPECT_EQ(path[0], 0);
  EXPECT_EQ(path[4], 4);
  // nodes without a path: next -1, cost infinite
  tp_map* split = line_map(8, 0, 3);
  ASSERT_EQ(tp_map_set_edge(split, 1, 2, 0.f, 1), TP_OK);
  r.target_node = 2;
  int next[3];
  float cost[3];
  tp_plan_request t = r;
  t.planner = TP_PLANNER_THRESHOLD;
  EXPECT_EQ(tp_planner_plan(split, nullptr, &t, next, cost, nullptr, 0, nullptr), TP_OK);
  EXPECT_EQ(next[0], -1);
  EXPECT_TRUE(std::isinf(cost[0]));
  tp_map_free(split);

  // neural sampling: the same seed repeats its node from the cache, another seed draws anew
  Planner p(tp::PlannerConfig::embedded());
  tp_state* s = nullptr;
  ASSERT_EQ(tp_state_create(p.model, TP_BACKEND_EIGEN, 1, &s), TP_OK);
  tp_map* nm = line_map(32, 64, 8);
  r = r0;
  r.target_node = 7;
  r.sample = 1;
  r.seed = 5;
  ASSERT_EQ(tp_plan_next_waypoint(nm, s, &r, &w), TP_OK);
  const int64_t passes = tp_state_network_passes(s);
  const int first = w.next_node;
  for (int k = 0; k < 5; ++k) {
    ASSERT_EQ(tp_plan_next_waypoint(nm, s, &r, &w), TP_OK);
    EXPECT_EQ(w.next_node, first);
  }
  bool other = false;
  for (uint64_t seed = 6; seed < 200 && !other; ++seed) {
    r.seed = seed;
    ASSERT_EQ(tp_plan_next_waypoint(nm, s, &r, &w), TP_OK);
    other = w.next_node != first;
  }
  EXPECT_TRUE(other) << "200 seeds drew the same node";
  EXPECT_EQ(tp_state_network_passes(s), passes);  // all from the one cached pass
  // the neural cost: -log A of the step, >= 0
  r.sample = 0;
  ASSERT_EQ(tp_plan_next_waypoint(nm, s, &r, &w), TP_OK);
  EXPECT_GE(w.cost, 0.f);
  tp_map_free(nm);
  tp_state_free(s);
  tp_map_free(m);
}

}  // namespace
