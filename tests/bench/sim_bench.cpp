// Simulator throughput: 64x64 RGB-D render + step on a generated apartment (the RL inner loop),
// render alone (AVX2 and scalar, with and without culling), batched envs, apartment generation
// and geodesic fields.
//   build/bin/bench_sim --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include "sim/agents.h"
#include "sim/apartment.h"
#include "sim/env.h"
#include "sim/ground_truth.h"
#include "sim/renderer.h"

namespace {

using namespace tp::sim;
using tp::Action;


void BM_RenderAndStep(benchmark::State& state) {
  EnvConfig c;
  c.episodes_per_world = 0;
  Env env;
  if (env.init(c, 1, nullptr) != TP_OK) { state.SkipWithError("env init failed"); return; }
  env.renderer().set_simd(state.range(0) != 0);
  tp::Rng rng(7);
  for (auto _ : state) {
    if (env.step(random_action(rng)).done) env.reset();
    benchmark::DoNotOptimize(env.rgb());
  }
  state.counters["frames_per_second"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderAndStep)->Arg(1)->Arg(0)->ArgName("simd")->MinTime(2.0);

void BM_Render(benchmark::State& state) {
  World w;
  if (generate_apartment(ApartmentParams{}, 3, &w, nullptr) != TP_OK) { state.SkipWithError("generate failed"); return; }
  std::vector<uint8_t> blocked;
  inflate(w.grid, 0.1f, &blocked);
  std::vector<std::pair<float, float>> spots;
  for (size_t k = 0; k < blocked.size(); k += 7)
    if (!blocked[k]) spots.emplace_back(w.grid.center_x(int(k) % w.grid.width), w.grid.center_y(int(k) / w.grid.width));
  Renderer r;
  CameraSpec cam;
  cam.width = cam.height = int(state.range(0));
  r.configure(cam, nullptr);
  r.set_simd(state.range(1) != 0);
  r.set_culling(state.range(2) != 0);
  size_t n = 0;
  int64_t faces = 0;
  for (auto _ : state) {
    const auto& p = spots[n % spots.size()];
    r.render(w, p.first, p.second, float(n) * 0.37f);
    faces += r.stats().faces_drawn;
    ++n;
  }
  state.counters["frames_per_second"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["faces_drawn"] = double(faces) / double(std::max<size_t>(1, n));
}
BENCHMARK(BM_Render)->ArgNames({"size", "simd", "cull"})
    ->Args({64, 1, 1})->Args({64, 0, 1})->Args({64, 1, 0})->Args({64, 0, 0})->Args({128, 1, 1})->Args({256, 1, 1});

void BM_BatchStep(benchmark::State& state) {
  EnvConfig c;
  c.episodes_per_world = 0;
  const int threads = int(state.range(0)), B = 8 * threads;
  BatchEnv batch;
  if (batch.init(c, B, threads, 1, nullptr) != TP_OK) { state.SkipWithError("batch init failed"); return; }
  tp::Rng rng(3);
  std::vector<Action> a(static_cast<size_t>(B));
  std::vector<StepResult> res(static_cast<size_t>(B));
  for (auto _ : state) {
    for (auto& x : a) x = random_action(rng);
    batch.step(a.data(), res.data());
  }
  state.counters["frames_per_second"] = benchmark::Counter(double(state.iterations()) * B, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_BatchStep)->Arg(1)->Arg(2)->ArgName("threads")->UseRealTime();

void BM_GenerateApartment(benchmark::State& state) {
  uint64_t seed = 0;
  World w;
  for (auto _ : state) {
    generate_apartment(ApartmentParams{}, seed++, &w, nullptr);
    benchmark::DoNotOptimize(w.faces.data());
  }
}
BENCHMARK(BM_GenerateApartment)->Unit(benchmark::kMillisecond);

void BM_GeodesicField(benchmark::State& state) {
  World w;
  generate_apartment(ApartmentParams{}, 5, &w, nullptr);
  std::vector<uint8_t> blocked;
  inflate(w.grid, 0.1f, &blocked);
  size_t k = 0;
  while (blocked[k]) ++k;
  DistanceField f;
  GeodesicSolver solver;
  solver.init(w.grid, blocked);
  for (auto _ : state) {
    solver.solve(w.grid.center_x(int(k) % w.grid.width), w.grid.center_y(int(k) / w.grid.width), &f);
    benchmark::DoNotOptimize(f.dist.data());
  }
}
BENCHMARK(BM_GeodesicField)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
