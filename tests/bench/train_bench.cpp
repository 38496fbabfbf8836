// Planner training throughput: one optimisation step (forward + backward + Adam) over a batch of
// synthetic graphs with n = 32 nodes, for the embedded and paper configs on 1 and 2 threads, and
// the shipped runs' step (EmbeddedBatch32: 32 graphs of the training sizes, n = 12..32), after 3
// warm-up steps. Counters: graphs/s and achieved GFLOP/s, counting 3x the forward's multiply-adds
// (PlannerConfig::flops of each graph's n: forward; backward ~2x forward), and oneDNN primitive
// creations per step (gemm_misses/step: 0 once every shape is cached). Second argument, the products of the
// step: 0 = fp32 on Eigen (the default), 1 = bf16 (fp32 master weights; AMX through oneDNN where
// present, else emulated — the "bf16_native" counter says which), 2 = fp32 on oneDNN.
//   build/bin/bench_train --benchmark_min_time=2 --benchmark_repetitions=3
#include <benchmark/benchmark.h>

#include "train/planner_trainer.h"

namespace {

using namespace tp::train;

// mixed = false: every graph has n = 32; true: the training distribution (n_min .. n_max of
// SynthConfig), and the FLOPs counted per graph's own n.
void run(benchmark::State& state, const tp::PlannerConfig& base, int batch, bool mixed = false) {
  const int threads = int(state.range(0));
  const bool bf16 = state.range(1) == 1, dnnl = state.range(1) == 2;
  SynthConfig sc;
  if (!mixed) sc.n_min = sc.n_max = 32;
  std::vector<tp::data::Graph> g;
  for (int k = 0; k < batch; ++k) g.push_back(generate_graph(sc, 100 + uint64_t(k)));
  const auto train = prepare_graphs(std::move(g));
  PlannerTrainOptions o;
  o.config = base;
  o.config.use_visual = false;
  o.mode = PlannerInputMode::Adjacency;
  o.batch = batch;
  o.threads = threads;
  o.epochs = 1000000;
  o.matmul_precision = bf16 ? tp::GemmPrecision::Bf16 : tp::GemmPrecision::F32;
  o.matmul_backend = dnnl ? tp::GemmBackend::Dnnl : tp::GemmBackend::Eigen;
  PlannerTrainer trainer(o, &train, nullptr);
  int epoch = 0;
  for (int k = 0; k < 3; ++k) trainer.train_step(epoch++, 0, batch);  // warm-up: tape memory, primitives
  const int64_t misses0 = trainer.gemm_misses();
  for (auto _ : state) benchmark::DoNotOptimize(trainer.train_step(epoch++, 0, batch));
  state.counters["gemm_misses/step"] = double(trainer.gemm_misses() - misses0) / double(state.iterations());
  double fwd = 0.0;
  for (const auto& pg : train) fwd += trainer.params().config().flops(pg.graph.n) / batch;
  state.counters["graphs/s"] = benchmark::Counter(double(batch) * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["GFLOP/s"] =
      benchmark::Counter(3.0 * fwd * batch * state.iterations() / 1e9, benchmark::Counter::kIsRate);
  tp::GemmContext probe(tp::GemmBackend::Dnnl);
  state.counters["bf16_native"] = bf16 && probe.bf16_native() ? 1 : 0;
  state.SetLabel(bf16 ? "bf16 (dnnl)" : dnnl ? "fp32 (dnnl)" : "fp32 (eigen)");
}

void BM_TrainStepEmbedded(benchmark::State& state) { run(state, tp::PlannerConfig::embedded(), 8); }
void BM_TrainStepPaper(benchmark::State& state) { run(state, tp::PlannerConfig::paper(), 2); }
// The shipped runs' step: batch 32 of training-sized graphs.
void BM_TrainStepEmbeddedBatch32(benchmark::State& state) { run(state, tp::PlannerConfig::embedded(), 32, true); }

BENCHMARK(BM_TrainStepEmbedded)
    ->ArgsProduct({{1, 2}, {0, 2, 1}})
    ->ArgNames({"threads", "products"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_TrainStepPaper)
    ->ArgsProduct({{1, 2}, {0, 2, 1}})
    ->ArgNames({"threads", "products"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_TrainStepEmbeddedBatch32)
    ->ArgsProduct({{1, 2}, {0, 2, 1}})
    ->ArgNames({"threads", "products"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
