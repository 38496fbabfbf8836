// Forward passes of the three networks at batch 1, float, per backend and thread count, with
// the paper and the embedded configurations (random authors' init). Reports real-time medians
// and GFLOP/s. Run:
//   build/bin/bench_models --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <cstring>
#include <memory>
#include <vector>

#include "topoplan/core/rng.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/models/model_init.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/policy.h"
#include "topoplan/nav/plan.h"

namespace {

struct Weights {
  tp::AlignedBuffer bytes;
  tp::WeightFile file;
  explicit Weights(const tp::ModelSpec& spec) {
    tp::WeightWriter writer(spec.kind);
    tp::init_weights(spec, 0, &writer, nullptr);
    const auto image = writer.serialize();
    bytes = tp::allocate_aligned(image.size());
    std::memcpy(bytes.get(), image.data(), image.size());
    tp::WeightFile::from_buffer(bytes.get(), image.size(), &file, nullptr);
  }
};

std::vector<float> random_vector(std::size_t n, uint64_t seed, float lo, float hi) {
  tp::Rng rng(seed);
  std::vector<float> v(n);
  for (auto& x : v) x = rng.uniform(lo, hi);
  return v;
}

const char* kConfigs[] = {"paper", "embedded"};

// args: config (0 paper, 1 embedded), backend, threads
void BM_Planner(benchmark::State& state) {
  tp::PlannerConfig c;
  tp::PlannerConfig::named(kConfigs[state.range(0)], &c);
  const auto backend = static_cast<tp::GemmBackend>(state.range(1));
  if (!tp::gemm_backend_available(backend)) {
    state.SkipWithError("backend not built");
    return;
  }
  Weights w(c.spec());
  std::unique_ptr<tp::PlannerGnn> net;
  std::unique_ptr<tp::PlannerState> st;
  if (tp::PlannerGnn::load(w.file, &net, nullptr) != TP_OK ||
      tp::PlannerState::create(*net, {backend, int(state.range(2))}, &st, nullptr) != TP_OK) {
    state.SkipWithError("could not load the planner");
    return;
  }
  const int n = c.N;
  auto features = random_vector(std::size_t(n) * c.K, 1, 0, 1), probs = random_vector(std::size_t(n) * n, 2, 0, 1),
       dist = random_vector(std::size_t(n) * n, 3, 0, 10);
  std::vector<float> out(std::size_t(n) * n);
  tp::PlannerInput in;
  in.num_nodes = n;
  in.features = features.data();
  in.probabilities = probs.data();
  in.distances = dist.data();
  in.target = n / 3;
  for (auto _ : state) net->forward(in, *st, out.data(), nullptr, nullptr);
  state.counters["GFLOP/s"] = benchmark::Counter(c.flops(n), benchmark::Counter::kIsIterationInvariantRate,
                                                 benchmark::Counter::kIs1000);
  state.SetLabel(std::string(kConfigs[state.range(0)]) + " " + tp::gemm_backend_name(backend));
}
BENCHMARK(BM_Planner)
    ->ArgsProduct({{0, 1}, {0, 1}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(0.5);

void BM_PolicyStep(benchmark::State& state) {
  tp::PolicyConfig c;
  tp::PolicyConfig::named(kConfigs[state.range(0)], &c);
  const auto backend = static_cast<tp::GemmBackend>(state.range(1));
  if (!tp::gemm_backend_available(backend)) {
    state.SkipWithError("backend not built");
    return;
  }
  Weights w(c.spec());
  std::unique_ptr<tp::Policy> net;
  tp::Policy::load(w.file, &net, nullptr);
  tp::AlignedBuffer mem = tp::allocate_aligned(net->workspace_bytes());
  tp::Arena arena(mem.get(), net->workspace_bytes());
  tp::GemmContext gemm(backend);
  auto obs = random_vector(std::size_t(c.channels) * c.image * c.image, 4, 0, 1);
  std::vector<float> hidden(c.hidden, 0.0f), goal(c.goal_dim, 0.5f);
  tp::PolicyOutput out;
  for (auto _ : state) {
    std::fill(hidden.begin(), hidden.end(), 0.0f);
    net->step(obs.data(), goal.data(), hidden.data(), arena, gemm, &out, nullptr);
  }
  state.counters["GFLOP/s"] = benchmark::Counter(c.flops(), benchmark::Counter::kIsIterationInvariantRate,
                                                 benchmark::Counter::kIs1000);
  state.SetLabel(std::string(kConfigs[state.range(0)]) + " " + tp::gemm_backend_name(backend));
}
// The planning path around the network (topoplan/nav/plan.h): one uncached Planner::plan (input
// checks and packing, the pass, every node's argmax and loop verdict, a custom-cost fallback
// search) on the embedded planner and a full graph of N nodes, beside BM_Planner's pass alone.
// arg: backend
void BM_PlannerPath(benchmark::State& state) {
  const tp::PlannerConfig c = tp::PlannerConfig::embedded();
  const auto backend = static_cast<tp::GemmBackend>(state.range(0));
  if (!tp::gemm_backend_available(backend)) {
    state.SkipWithError("backend not built");
    return;
  }
  Weights w(c.spec());
  std::unique_ptr<tp::PlannerGnn> net;
  std::unique_ptr<tp::PlannerState> st;
  std::unique_ptr<tp::Planner> planner;
  if (tp::PlannerGnn::load(w.file, &net, nullptr) != TP_OK ||
      tp::PlannerState::create(*net, {backend, 1}, &st, nullptr) != TP_OK ||
      tp::Planner::create(c.N, net.get(), st.get(), &planner, nullptr) != TP_OK) {
    state.SkipWithError("could not load the planner");
    return;
  }
  const int n = c.N;
  auto features = random_vector(std::size_t(n) * c.K, 1, 0, 1), probs = random_vector(std::size_t(n) * n, 2, 0, 1),
       dist = random_vector(std::size_t(n) * n, 3, 0, 10);
  const tp::GraphView g{n, n, probs.data(), dist.data(), nullptr, features.data(), c.K};
  tp::PlanOptions o;
  o.planner = tp::PlannerKind::Neural;
  o.fallback = tp::LoopFallback::CustomCost;
  for (auto _ : state)
    if (planner->plan(g, tp::PlanKey{}, n / 3, o, nullptr) != TP_OK) state.SkipWithError("plan failed");
  state.SetLabel(std::string("embedded ") + tp::gemm_backend_name(backend));
}
BENCHMARK(BM_PlannerPath)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

BENCHMARK(BM_PolicyStep)->ArgsProduct({{0, 1}, {0, 1}})->Unit(benchmark::kMicrosecond)->UseRealTime();

void BM_LinkEncode(benchmark::State& state) {
  tp::LinkConfig c;
  tp::LinkConfig::named(kConfigs[state.range(0)], &c);
  const auto backend = static_cast<tp::GemmBackend>(state.range(1));
  if (!tp::gemm_backend_available(backend)) {
    state.SkipWithError("backend not built");
    return;
  }
  Weights w(c.spec());
  std::unique_ptr<tp::LinkClassifier> net;
  tp::LinkClassifier::load(w.file, &net, nullptr);
  tp::AlignedBuffer mem = tp::allocate_aligned(net->workspace_bytes());
  tp::Arena arena(mem.get(), net->workspace_bytes());
  tp::GemmContext gemm(backend);
  auto obs = random_vector(std::size_t(c.channels) * c.image * c.image, 5, 0, 1);
  std::vector<float> f(c.K);
  for (auto _ : state) net->encode(obs.data(), arena, gemm, f.data(), nullptr);
  state.counters["GFLOP/s"] = benchmark::Counter(c.encoder_flops(), benchmark::Counter::kIsIterationInvariantRate,
                                                 benchmark::Counter::kIs1000);
  state.SetLabel(std::string(kConfigs[state.range(0)]) + " " + tp::gemm_backend_name(backend));
}
BENCHMARK(BM_LinkEncode)->ArgsProduct({{0, 1}, {0, 1}})->Unit(benchmark::kMicrosecond)->UseRealTime();

// Loading a policy from a parsed file: the tensor checks, the read of every weight for NaN and
// infinity (validate_tensors), the binding; bytes/s over the file's weights.
void BM_PolicyLoad(benchmark::State& state) {
  tp::PolicyConfig c;
  tp::PolicyConfig::named(kConfigs[state.range(0)], &c);
  Weights w(c.spec());
  std::unique_ptr<tp::Policy> net;
  for (auto _ : state) {
    if (tp::Policy::load(w.file, &net, nullptr) != TP_OK) state.SkipWithError("load failed");
  }
  state.SetBytesProcessed(int64_t(state.iterations()) * c.spec().parameter_count() * int64_t(sizeof(float)));
  state.SetLabel(kConfigs[state.range(0)]);
}
BENCHMARK(BM_PolicyLoad)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
