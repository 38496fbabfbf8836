// Threads sharing models through the C API: four threads share one tp_model of each kind (planner,
// float and int8, link classifier, policy), each with its own states (two of each planner's
// states with two threads of their own) and its own map, and call
// plan_next_waypoint(), the link classifier and the policy thousands of times; every thread's
// outputs are bit-identical to the same work done on one thread. The `tsan` preset builds this
// suite with ThreadSanitizer and tools/run-tests.sh runs this test there (any data race fails it).
// TOPOPLAN_THREADS_ROUNDS overrides the rounds per thread (default 500: about 4,000 calls per thread-set).
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <thread>
#include <vector>

#include "topoplan.h"
#include "topoplan/core/rng.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/models/model_init.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/planner_quant.h"
#include "topoplan/models/policy.h"

namespace {

// A model of `spec` with the project's initialiser.
std::vector<uint8_t> initialised(const tp::ModelSpec& spec) {
  tp::WeightWriter w(spec.kind);
  EXPECT_EQ(tp::init_weights(spec, 7, &w, nullptr), TP_OK);
  return w.serialize();
}

// An int8 planner of `c` (planner_int8_spec's tensors) with seeded integer weights, one scale
// per row, and biases and activation scales inside what the loader accepts. Its outputs mean
// nothing; the threads' sharing of the integer pass (its state's worker blocks included) is what
// this test checks, and the runtime has no quantizer to make a trained one.
std::vector<uint8_t> seeded_int8_planner(const tp::PlannerConfig& c, uint64_t seed) {
  tp::Rng rng(seed);
  const tp::ModelSpec spec = tp::planner_int8_spec(c);
  tp::WeightWriter w(spec.kind);
  for (const tp::HParam& h : spec.hparams) EXPECT_EQ(w.set_hparam(h.key, h.value), TP_OK);
  for (const tp::TensorSpec& t : spec.tensors) {
    int64_t n = 1;
    for (int64_t d : t.shape) n *= d;
    const std::size_t count = static_cast<std::size_t>(n);
    if (t.name == tp::kPlannerActScaleTensor) {  // x in [0, 1], the rest within +-4
      std::vector<float> scale(count, 4.0f / 32767.0f);
      scale[0] = 1.0f / 32767.0f;
      EXPECT_EQ(w.add_f32(t.name, t.shape, scale.data()), TP_OK);
    } else if (!t.per_channel) {  // biases (and with symbolic inputs the votes)
      std::vector<float> v(count);
      for (float& x : v) x = rng.uniform(-0.1f, 0.1f);
      EXPECT_EQ(w.add_f32(t.name, t.shape, v.data()), TP_OK);
    } else {  // weights: |q| <= 100, so int16 ones are narrow too; real values within 0.1
      const std::vector<float> scale(static_cast<std::size_t>(t.shape[0]), 1e-3f);
      const std::vector<int32_t> zero(scale.size(), 0);
      std::vector<int16_t> q16(count);
      std::vector<int8_t> q8(count);
      for (std::size_t k = 0; k < count; ++k) q8[k] = int8_t(q16[k] = int16_t(int(rng.below(201)) - 100));
      const void* data = t.dtype == tp::DType::I8 ? static_cast<const void*>(q8.data()) : q16.data();
      EXPECT_EQ(w.add_quantized(t.name, t.dtype, t.shape, data, 0, scale.data(), zero.data()), TP_OK);
    }
  }
  return w.serialize();
}

// A model loaded from a 64-byte aligned copy of `bytes` that lives as long as the model.
struct BufferModel {
  std::vector<uint8_t> storage;
  tp_model* model = nullptr;
  explicit BufferModel(const std::vector<uint8_t>& bytes) {
    storage.resize(bytes.size() + 64);
    uint8_t* at = storage.data() + (64 - reinterpret_cast<uintptr_t>(storage.data()) % 64) % 64;
    std::memcpy(at, bytes.data(), bytes.size());
    char detail[256] = "";
    EXPECT_EQ(tp_model_load_buffer(at, bytes.size(), &model, detail, sizeof detail), TP_OK) << detail;
  }
  ~BufferModel() { tp_model_free(model); }
};

// the embedded planner's structure at a small size: the threads share it thousands of times
// (under ThreadSanitizer too), and the sharing, not the size, is what this test checks
tp::PlannerConfig small_planner() {
  tp::PlannerConfig c = tp::PlannerConfig::embedded();
  c.N = 12;
  c.K = 16;
  c.M = c.H = c.R = 16;
  c.steps = 3;
  return c;
}

struct Models {
  BufferModel planner{initialised(small_planner().spec())};
  BufferModel int8_planner{seeded_int8_planner(small_planner(), 11)};
  BufferModel link{initialised(tp::LinkConfig::embedded().spec())};
  BufferModel policy{initialised(tp::PolicyConfig::embedded().spec())};
};

int64_t hparam(const tp_model* m, const char* key) {
  int64_t v = 0;
  EXPECT_EQ(tp_model_hparam(m, key, &v), TP_OK) << key;
  return v;
}

// FNV-1a over the bits of every output, in call order
struct Digest {
  uint64_t h = 1469598103934665603ull;
  int64_t calls = 0;
  void add(const void* p, std::size_t n) {
    const auto* b = static_cast<const uint8_t*>(p);
    for (std::size_t k = 0; k < n; ++k) h = (h ^ b[k]) * 1099511628211ull;
  }
  template <typename T>
  void add(const T& v) { add(&v, sizeof v); }
};

// One worker's run: its own planner (float and int8), link and policy states and its own map,
// driven by `seed`; its planner states run on `state_threads` threads of their own (each state's
// worker pool).
// Fails (returns a message) on the first call that does not return TP_OK.
std::string run_worker(const Models& models, uint64_t seed, int state_threads, int rounds, Digest* out) {
  const tp_model* planner = models.planner.model;
  const int n = int(hparam(planner, "N")), k = int(hparam(planner, "K"));
  const int64_t lc = hparam(models.link.model, "channels"), ls = hparam(models.link.model, "image");
  const int64_t lk = hparam(models.link.model, "K");
  const int64_t pc = hparam(models.policy.model, "channels"), ps = hparam(models.policy.model, "image");
  const int64_t gd = hparam(models.policy.model, "goal_dim");
  tp_state *ps_planner = nullptr, *ps_int8 = nullptr, *ps_link = nullptr, *ps_policy = nullptr;
  tp_map* map = nullptr;
  if (tp_state_create(planner, TP_BACKEND_DEFAULT, state_threads, &ps_planner) != TP_OK ||
      tp_state_create(models.int8_planner.model, TP_BACKEND_DEFAULT, state_threads, &ps_int8) != TP_OK ||
      tp_state_create(models.link.model, TP_BACKEND_DEFAULT, 1, &ps_link) != TP_OK ||
      tp_state_create(models.policy.model, TP_BACKEND_DEFAULT, 1, &ps_policy) != TP_OK ||
      tp_map_create(n, k, 1.5f, &map) != TP_OK)
    return "create failed";
  std::unique_ptr<tp_map, void (*)(tp_map*)> map_owner(map, tp_map_free);
  std::unique_ptr<tp_state, void (*)(tp_state*)> s1(ps_planner, tp_state_free), s2(ps_link, tp_state_free),
      s3(ps_policy, tp_state_free), s4(ps_int8, tp_state_free);
  tp::Rng rng(seed);
  const auto count = [](int64_t n) { return static_cast<std::size_t>(n); };
  std::vector<float> feature(count(k)), obs_link(count(lc * ls * ls)), obs_policy(count(pc * ps * ps));
  std::vector<float> fi(count(lk)), fj(count(lk)), goal(count(gd) + 1);
  Digest d;
  for (int round = 0; round < rounds; ++round) {
    // the map grows (and once full, replaces its most redundant node, eq. 7)
    for (auto& f : feature) f = rng.uniform(-1.f, 1.f);
    int slot = -1;
    if (tp_map_insert(map, rng.uniform(0.f, 10.f), rng.uniform(0.f, 10.f), rng.uniform(-3.f, 3.f), feature.data(),
                      nullptr, nullptr, &slot) != TP_OK)
      return std::string("insert: ") + tp_map_errmsg(map);
    const int size = tp_map_size(map);
    for (int e = 0; e < 3 && size > 1; ++e)
      tp_map_set_edge(map, int(rng.below(uint32_t(size))), int(rng.below(uint32_t(size))), rng.uniform(), 1);
    // a plan: neural, argmax or sampled, loops answered by the custom-cost planner
    tp_plan_request r = tp_plan_request_default();
    r.current_node = int(rng.below(uint32_t(size)));
    r.target_node = int(rng.below(uint32_t(size)));
    r.sample = round % 3 == 0;
    r.seed = rng.next_u64();
    r.fallback = TP_FALLBACK_CUSTOM_COST;
    tp_waypoint w;
    if (plan_next_waypoint(map, ps_planner, &r, &w) != TP_OK) return std::string("plan: ") + tp_map_errmsg(map);
    d.add(w.next_node);
    d.add(w.cost);
    d.add(w.loop);
    ++d.calls;
    // the same request to the int8 planner
    if (plan_next_waypoint(map, ps_int8, &r, &w) != TP_OK) return std::string("int8 plan: ") + tp_map_errmsg(map);
    d.add(w.next_node);
    d.add(w.cost);
    d.add(w.loop);
    ++d.calls;
    // the link classifier on two random feature vectors and poses; an encode now and then
    for (auto& f : fi) f = rng.uniform(-1.f, 1.f);
    for (auto& f : fj) f = rng.uniform(-1.f, 1.f);
    const float pi[3] = {rng.uniform(0.f, 5.f), rng.uniform(0.f, 5.f), rng.uniform(-3.f, 3.f)};
    const float pj[3] = {rng.uniform(0.f, 5.f), rng.uniform(0.f, 5.f), rng.uniform(-3.f, 3.f)};
    float p = 0.f;
    if (tp_link_probability(ps_link, fi.data(), pi, fj.data(), pj, &p) != TP_OK)
      return std::string("link: ") + tp_state_errmsg(ps_link);
    d.add(p);
    ++d.calls;
    if (round % 32 == 0) {  // (the encoder and the policy are CNNs: the costly calls)
      for (auto& v : obs_link) v = rng.uniform();
      if (tp_link_encode(ps_link, obs_link.data(), fi.data()) != TP_OK) return "encode failed";
      d.add(fi.data(), fi.size() * sizeof(float));
      ++d.calls;
    }
    // the policy, its recurrent state reset every 6 steps
    if (round % 16 == 0) {
      if (round % 96 == 0) tp_policy_reset(ps_policy);
      for (auto& v : obs_policy) v = rng.uniform();
      for (auto& v : goal) v = rng.uniform(-1.f, 1.f);
      tp_action a;
      float logits[4], value;
      if (tp_policy_step(ps_policy, obs_policy.data(), gd ? goal.data() : nullptr, &a, logits, &value) != TP_OK)
        return std::string("policy: ") + tp_state_errmsg(ps_policy);
      d.add(int(a));
      d.add(logits);
      d.add(value);
      ++d.calls;
    }
  }
  *out = d;
  return "";
}

TEST(CApiThreads, FourThreadsSharingModelsMatchOneThread) {
  const char* env = std::getenv("TOPOPLAN_THREADS_ROUNDS");
  const int rounds = env ? std::atoi(env) : 500;
  ASSERT_GT(rounds, 0);
  const Models models;
  ASSERT_NE(models.planner.model, nullptr);
  ASSERT_NE(models.int8_planner.model, nullptr);
  ASSERT_EQ(hparam(models.int8_planner.model, tp::kPlannerQuantKey), tp::kPlannerQuantScheme);
  ASSERT_NE(models.link.model, nullptr);
  ASSERT_NE(models.policy.model, nullptr);
  constexpr int kThreads = 4;
  // workers 1 and 3 give their planner state two threads of its own (a worker pool inside the state)
  const auto state_threads = [](int t) { return 1 + t % 2; };
  // one thread, every seed in turn
  std::vector<Digest> alone(kThreads), together(kThreads);
  for (int t = 0; t < kThreads; ++t)
    ASSERT_EQ(run_worker(models, 100 + uint64_t(t), state_threads(t), rounds, &alone[std::size_t(t)]), "");
  // the same work on four threads at once
  std::vector<std::string> errors(kThreads);
  std::vector<std::thread> pool;
  for (int t = 0; t < kThreads; ++t)
    pool.emplace_back([&, t] {
      errors[std::size_t(t)] = run_worker(models, 100 + uint64_t(t), state_threads(t), rounds, &together[std::size_t(t)]);
    });
  for (auto& th : pool) th.join();
  int64_t calls = 0;
  for (int t = 0; t < kThreads; ++t) {
    EXPECT_EQ(errors[std::size_t(t)], "") << "thread " << t;
    EXPECT_EQ(together[std::size_t(t)].calls, alone[std::size_t(t)].calls) << "thread " << t;
    EXPECT_EQ(together[std::size_t(t)].h, alone[std::size_t(t)].h) << "thread " << t << " computed other bits";
    calls += together[std::size_t(t)].calls;
  }
  // the seeds give different work: equal digests are not an accident of empty runs
  EXPECT_NE(alone[0].h, alone[1].h);
  EXPECT_GE(calls, int64_t(kThreads) * rounds * 3);
}

}  // namespace
