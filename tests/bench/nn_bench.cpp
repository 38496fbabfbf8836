// Kernel benchmarks: the planner's GEMM shapes on each backend, the GRU layer and the element-wise
// kernels. Run: build/bin/bench_nn --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <immintrin.h>

#include <string>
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

// The embedded int8 planner's int16-input products, one call per neighbour and layer: 32 rows
// (nodes) x 192 outputs (3H) x 64 inputs, on the best host path, in each form the loader can
// give them (docs/tpw-format.md "Narrow layers, pre-widened weight tiles and lookups without
// gathers"): 0 a split layer's two packed int8 halves, 1 the same weights narrow and whole (one
// int16 pass, 64-bit epilogue), 2 the same with the 32-bit epilogue (bias + sum certified to fit
// int32), 3 int8 weights packed (the recurrent product before), 4 the same widened to int16 pairs
// at load. Each form computes the same bits.
void BM_PlannerInt16Layer(benchmark::State& state) {
  namespace fx = tp::fixed;
  const int form = int(state.range(0)), rows = 32, out = 192, in = 64;
  tp::Rng rng(21);
  const int limit = fx::narrow_weight_max(in);
  std::vector<int8_t> hi(std::size_t(out) * in), lo(hi.size()), w8(hi.size());
  std::vector<int16_t> whole(hi.size());
  for (std::size_t k = 0; k < hi.size(); ++k) {
    const int32_t w = int32_t(rng.below(uint32_t(2 * limit + 1))) - limit, l = ((w + 128) & 255) - 128;
    lo[k] = int8_t(l);
    hi[k] = int8_t((w - l) / 256);
    whole[k] = int16_t(w);
    w8[k] = int8_t(int(rng.below(256)) - 128);
  }
  std::vector<int16_t> x(std::size_t(rows) * in), y(std::size_t(rows) * out);
  for (auto& v : x) v = int16_t(int(rng.below(16384)) - 8192);
  std::vector<int64_t> bias(std::size_t(out), 1000);
  std::vector<int32_t> bias32(std::size_t(out), 1000);
  std::vector<fx::Requant> requant(static_cast<std::size_t>(out));
  for (auto& r : requant) fx::make_requant(1e-6, &r);
  std::vector<int8_t> packed_hi(fx::packed_weight_pairs_size(out, in)), packed_lo(packed_hi.size()),
      packed8(packed_hi.size());
  fx::pack_weight_pairs(hi.data(), out, in, packed_hi.data());
  fx::pack_weight_pairs(lo.data(), out, in, packed_lo.data());
  fx::pack_weight_pairs(w8.data(), out, in, packed8.data());
  std::vector<int16_t> packed_whole(fx::packed_weight_pairs_s16_size(out, in)), packed16(packed_whole.size());
  fx::pack_weight_pairs_s16(whole.data(), out, in, packed_whole.data());
  fx::pack_weight_pairs_s16(w8.data(), out, in, packed16.data());
  fx::QuantLinearSplit split{hi.data(), lo.data(), bias.data(), requant.data(), out, in};
  if (form == 0) split.packed_hi = packed_hi.data(), split.packed_lo = packed_lo.data();
  if (form >= 1) split.packed_narrow = packed_whole.data();
  if (form == 2) split.narrow_bias32 = bias32.data();
  fx::QuantLinear recurrent{w8.data(), bias32.data(), requant.data(), out, in, packed8.data()};
  if (form == 4) recurrent.packed16 = packed16.data();
  std::vector<int32_t> scratch(std::size_t(2 * fx::kSplitRows) * out);
  for (auto _ : state) {
    if (form <= 2) fx::linear_q12_s16_split(fx::QuantPath::Best, split, x.data(), rows, in, y.data(), out, scratch.data());
    else fx::linear_q12_s16(fx::QuantPath::Best, recurrent, x.data(), rows, in, y.data(), out);
    benchmark::DoNotOptimize(y.data());
  }
  state.counters["GOP/s"] = benchmark::Counter(2.0 * rows * out * in, benchmark::Counter::kIsIterationInvariantRate,
                                               benchmark::Counter::kIs1000);
  const char* names[5] = {"split halves", "narrow, 64-bit epilogue", "narrow, 32-bit epilogue", "int8 packed",
                          "int8 widened"};
  state.SetLabel(std::string(fx::quant_path_name(fx::QuantPath::Best)) + ", " + names[form]);
}
BENCHMARK(BM_PlannerInt16Layer)->DenseRange(0, 4);

// The GRU gates of the embedded int8 planner (32 nodes x 64 units per call): 0 the reference,
// 1 the best host path (its tables read by permutes)
void BM_GruGatesQ15(benchmark::State& state) {
  const auto path = state.range(0) == 0 ? tp::fixed::QuantPath::Reference : tp::fixed::QuantPath::Best;
  const int batch = 32, hidden = 64;
  tp::Rng rng(22);
  std::vector<int16_t> gi(std::size_t(batch) * 3 * hidden), gh(gi.size()), h(std::size_t(batch) * hidden);
  for (auto& v : gi) v = int16_t(int(rng.below(32768)) - 16384);
  for (auto& v : gh) v = int16_t(int(rng.below(32768)) - 16384);
  for (auto& v : h) v = int16_t(int(rng.below(65536)) - 32768);
  for (auto _ : state) {
    tp::fixed::gru_gates_q15(path, gi.data(), gh.data(), h.data(), h.data(), batch, hidden);
    benchmark::DoNotOptimize(h.data());
  }
  state.SetLabel(tp::fixed::quant_path_name(path));
}
BENCHMARK(BM_GruGatesQ15)->Arg(0)->Arg(1);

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
