// Planner training throughput: one optimisation step (forward + backward + Adam) over a batch of
// synthetic graphs with n = 32 nodes, for the embedded and paper configs on 1 and 2 threads.
// Counters: graphs/s and achieved GFLOP/s, counting 3x the forward's multiply-adds
// (PlannerConfig::flops: forward; backward ~2x forward). fp32 only (bf16 is not implemented).
//   build-train/bin/bench_train --benchmark_min_time=2
#include <benchmark/benchmark.h>

#include "train/planner_trainer.h"

namespace {

using namespace tp::train;

void run(benchmark::State& state, const tp::PlannerConfig& base, int batch) {
  const int threads = int(state.range(0));
  SynthConfig sc;
  sc.n_min = sc.n_max = 32;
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
  PlannerTrainer trainer(o, &train, nullptr);
  int epoch = 0;
  for (auto _ : state) benchmark::DoNotOptimize(trainer.train_step(epoch++, 0, batch));
  const double fwd = trainer.params().config().flops(32);
  state.counters["graphs/s"] = benchmark::Counter(double(batch) * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["GFLOP/s"] =
      benchmark::Counter(3.0 * fwd * batch * state.iterations() / 1e9, benchmark::Counter::kIsRate);
}

void BM_TrainStepEmbedded(benchmark::State& state) { run(state, tp::PlannerConfig::embedded(), 8); }
void BM_TrainStepPaper(benchmark::State& state) { run(state, tp::PlannerConfig::paper(), 2); }

BENCHMARK(BM_TrainStepEmbedded)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_TrainStepPaper)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
