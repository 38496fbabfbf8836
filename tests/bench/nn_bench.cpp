// Kernel benchmarks: the planner's GEMM shapes on each backend, the GRU layer and the element-wise
// kernels. Run: build/bin/bench_nn --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <immintrin.h>

#include <vector>

#include "topoplan/core/rng.h"
#include "topoplan/nn/gemm.h"
#include "topoplan/nn/kernels.h"
#include "topoplan/nn/qkernels.h"

namespace {

std::vector<float> random_vector(std::size_t n, uint64_t seed) {
  tp::Rng rng(seed);
  std::vector<float> v(n);
  for (auto& x : v) x = rng.uniform(-0.5f, 0.5f);
  return v;
}

// C[m x n] = A[m x k] B[n x k]^T + bias, the Linear / GRU projection shape
void BM_Gemm(benchmark::State& state) {
  const auto backend = static_cast<tp::GemmBackend>(state.range(0));
  const int m = int(state.range(1)), n = int(state.range(2)), k = int(state.range(3));
  if (!tp::gemm_backend_available(backend)) {
    state.SkipWithError("backend not built");
    return;
  }
  auto a = random_vector(std::size_t(m) * k, 1), b = random_vector(std::size_t(n) * k, 2);
  auto bias = random_vector(n, 3);
  std::vector<float> c(std::size_t(m) * n);
  tp::GemmContext context(backend);
  tp::GemmArgs g;
  g.m = m; g.n = n; g.k = k; g.a = a.data(); g.lda = k; g.b = b.data(); g.ldb = k;
  g.c = c.data(); g.ldc = n; g.bias = bias.data(); g.b_constant = state.range(4) != 0;
  context.run(g);
  for (auto _ : state) {
    context.run(g);
    benchmark::DoNotOptimize(c.data());
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * m * n * k, benchmark::Counter::kIsIterationInvariantRate,
                                                 benchmark::Counter::kIs1000);
  state.SetLabel(tp::gemm_backend_name(backend));
}
// paper planner: GRU input projection over all pairs, recurrence per neighbour, pair split;
// 64-wide planner; policy fc and GRU cell (m = 1)
// (last argument: B constant, so oneDNN may pack it once)
#define GEMM_SHAPES(B, P)                                                                    \
  ->Args({B, 1024, 768, 256, P})->Args({B, 32, 768, 256, P})->Args({B, 32, 256, 865, P})    \
  ->Args({B, 1024, 192, 64, P})->Args({B, 32, 192, 64, P})->Args({B, 1, 512, 1024, P})       \
  ->Args({B, 1, 1536, 515, P})
BENCHMARK(BM_Gemm) GEMM_SHAPES(0, 0) GEMM_SHAPES(1, 0) GEMM_SHAPES(1, 1);

// The integer linear layer on the same shapes as BM_Gemm (y[m x n] = x[m x k] W[n x k]^T + b,
// int8 in and out, per-row requantization): path 0 the reference, 1 the best host path. Compare
// with BM_Gemm's rows of the same m, n, k in the same run.
void BM_LinearS8(benchmark::State& state) {
  const auto path = state.range(0) == 0 ? tp::fixed::QuantPath::Reference : tp::fixed::QuantPath::Best;
  const int m = int(state.range(1)), n = int(state.range(2)), k = int(state.range(3));
  tp::Rng rng(5);
  std::vector<int8_t> x(std::size_t(m) * k), w(std::size_t(n) * k), y(std::size_t(m) * n);
  for (auto& v : x) v = int8_t(int(rng.below(256)) - 128);
  for (auto& v : w) v = int8_t(int(rng.below(256)) - 128);
  std::vector<int32_t> bias(std::size_t(n), 1000);
  std::vector<tp::fixed::Requant> requant(static_cast<std::size_t>(n));
  for (auto& r : requant) tp::fixed::make_requant(1e-4, &r);
  const tp::fixed::QuantLinear layer{w.data(), bias.data(), requant.data(), n, k};
  for (auto _ : state) {
    tp::fixed::linear_s8(path, layer, x.data(), m, k, 3, tp::fixed::QuantOutput{}, y.data(), n);
    benchmark::DoNotOptimize(y.data());
  }
  state.counters["GOP/s"] = benchmark::Counter(2.0 * m * n * k, benchmark::Counter::kIsIterationInvariantRate,
                                               benchmark::Counter::kIs1000);
  state.SetLabel(tp::fixed::quant_path_name(path));
}
BENCHMARK(BM_LinearS8)->Args({1, 32, 768, 256})->Args({1, 32, 192, 64})->Args({0, 1, 512, 1024})
    ->Args({1, 1, 512, 1024})->Args({0, 1, 1536, 515})->Args({1, 1, 1536, 515});

// The host backend's products done by oneDNN (last argument 0) or by its own AVX-512 kernel (1),
// which allocates nothing: C[m x n] = W[m x k] B[k x n], B untransposed (the im2col shape of the
// policy's three convs) and, with a constant B^T weight (last argument +2), the planner's pair
// projections and MLP.
void BM_HostGemm(benchmark::State& state) {
  const int m = int(state.range(0)), n = int(state.range(1)), k = int(state.range(2));
  const bool host = (state.range(3) & 1) != 0, linear = (state.range(3) & 2) != 0;
  if (!tp::gemm_backend_available(tp::GemmBackend::Dnnl)) {
    state.SkipWithError("oneDNN not built");
    return;
  }
  auto a = random_vector(std::size_t(m) * k, 1), b = random_vector(std::size_t(n) * k, 2);
  std::vector<float> c(std::size_t(m) * n);
  tp::GemmContext context(tp::GemmBackend::Dnnl);
  context.set_host_gemm(host);
  tp::GemmArgs g;
  g.m = m; g.n = n; g.k = k; g.a = a.data(); g.lda = k; g.b = b.data();
  g.trans_b = linear; g.ldb = linear ? k : n; g.b_constant = linear;
  g.c = c.data(); g.ldc = n;
  context.run(g);
  for (auto _ : state) {
    context.run(g);
    benchmark::DoNotOptimize(c.data());
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * m * n * k, benchmark::Counter::kIsIterationInvariantRate,
                                                 benchmark::Counter::kIs1000);
  state.SetLabel(context.host_gemm() ? "host kernel" : "oneDNN");
}
#define HOST_SHAPES(H)                                                                          \
  ->Args({32, 225, 256, H})->Args({64, 36, 512, H})->Args({64, 16, 576, H})                     \
  ->Args({32, 512, 865, H + 2})->Args({32, 256, 256, H + 2})->Args({32, 128, 161, H + 2})
BENCHMARK(BM_HostGemm) HOST_SHAPES(0) HOST_SHAPES(1);

void BM_GruLayer(benchmark::State& state) {
  const auto backend = static_cast<tp::GemmBackend>(state.range(0));
  const int H = int(state.range(1)), steps = 32, batch = 32;
  auto wih = random_vector(3 * H * H, 4), whh = random_vector(3 * H * H, 5);
  auto bih = random_vector(3 * H, 6), bhh = random_vector(3 * H, 7);
  auto x = random_vector(std::size_t(steps) * batch * H, 8);
  std::vector<float> h(std::size_t(batch) * H, 0.0f), y(std::size_t(steps) * batch * H);
  tp::GruLayerWeights w{{wih.data(), 3 * H, H}, {whh.data(), 3 * H, H}, bih.data(), bhh.data()};
  tp::AlignedBuffer mem = tp::allocate_aligned(tp::gru_sequence_scratch_floats(H, steps, batch) * 4 + 256);
  tp::Arena arena(mem.get(), tp::gru_sequence_scratch_floats(H, steps, batch) * 4 + 256);
  tp::GemmContext context(backend);
  context.set_fused_gru(state.range(2) != 0);
  context.set_fused_gru_input(state.range(2) == 2);
  for (auto _ : state) {
    tp::gru_layer_sequence(context, w, {x.data(), steps * batch, H}, steps, batch, {h.data(), batch, H},
                           {y.data(), steps * batch, H}, arena);
    benchmark::DoNotOptimize(h.data());
  }
  const double flops = 2.0 * 2 * steps * batch * H * 3.0 * H;
  state.counters["GFLOP/s"] = benchmark::Counter(flops, benchmark::Counter::kIsIterationInvariantRate,
                                                 benchmark::Counter::kIs1000);
  state.SetLabel(std::string(tp::gemm_backend_name(backend)) +
                 (context.fused_gru() ? state.range(2) == 2 ? " fused step" : " fused recurrence" : ""));
}
// args: backend, H, fused AVX-512 kernel (0 off, 1 recurrence, 2 whole step)
BENCHMARK(BM_GruLayer)->Args({0, 256, 0})->Args({1, 256, 0})->Args({1, 256, 1})->Args({1, 256, 2})
    ->Args({0, 64, 0})->Args({1, 64, 0})->Args({1, 64, 1})->Args({1, 64, 2});

void BM_PairMessages(benchmark::State& state) {
  const int n = 32, m = int(state.range(0));
  auto a = random_vector(n * m, 9), b = random_vector(n * m, 10), c = random_vector(n * m, 11),
       d = random_vector(n * m, 12);
  std::vector<float> out(std::size_t(n) * n * m);
  for (auto _ : state) {
    tp::gated_pair_messages({a.data(), n, m}, {b.data(), n, m}, {c.data(), n, m}, {d.data(), n, m},
                            {out.data(), n * n, m});
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_PairMessages)->Arg(64)->Arg(256);

}  // namespace

// The memory roofline of a batch-1 step: one core reading a buffer of the given size (KiB) over
// and over with AVX-512 loads (sum kept live). A policy step streams its dense weights once, so
// its time cannot go below weight bytes / this bandwidth: 8.3 MB of fp32 policy weights do not
// fit a 2 MB L2 and come from L3.
__attribute__((target("avx512f"))) float read_all(const float* p, std::size_t n) {
  __m512 a0 = _mm512_setzero_ps(), a1 = a0, a2 = a0, a3 = a0;
  for (std::size_t i = 0; i + 64 <= n; i += 64) {
    a0 = _mm512_add_ps(a0, _mm512_load_ps(p + i));
    a1 = _mm512_add_ps(a1, _mm512_load_ps(p + i + 16));
    a2 = _mm512_add_ps(a2, _mm512_load_ps(p + i + 32));
    a3 = _mm512_add_ps(a3, _mm512_load_ps(p + i + 48));
  }
  alignas(64) float lanes[16];
  _mm512_store_ps(lanes, _mm512_add_ps(_mm512_add_ps(a0, a1), _mm512_add_ps(a2, a3)));
  float sum = 0.f;
  for (float v : lanes) sum += v;
  return sum;
}

void BM_StreamRead(benchmark::State& state) {
  if (!__builtin_cpu_supports("avx512f")) {
    state.SkipWithError("needs AVX-512");
    return;
  }
  const std::size_t bytes = std::size_t(state.range(0)) * 1024, n = bytes / sizeof(float);
  tp::AlignedBuffer buf = tp::allocate_aligned(bytes);
  float* p = reinterpret_cast<float*>(buf.get());
  for (std::size_t i = 0; i < n; ++i) p[i] = float(i % 7);
  for (auto _ : state) benchmark::DoNotOptimize(read_all(p, n));
  state.SetBytesProcessed(int64_t(state.iterations()) * int64_t(bytes));
}
BENCHMARK(BM_StreamRead)->Arg(256)->Arg(1024)->Arg(4096)->Arg(8448)->Arg(32768)->UseRealTime();

BENCHMARK_MAIN();
