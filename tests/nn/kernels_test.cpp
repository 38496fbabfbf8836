#include "topoplan/nn/kernels.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "nn/test_util.h"

namespace tp {
namespace {

double sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

TEST(Activations, MatchStdLibrary) {
  auto x = test::random_floats(1003, 1, -20.0f, 20.0f);  // odd length: the vector tail too
  x[0] = 0.0f;
  x[1] = -90.0f;
  x[2] = 90.0f;
  auto r = x, s = x, t = x;
  relu_inplace(r.data(), int64_t(r.size()));
  sigmoid_inplace(s.data(), int64_t(s.size()));
  tanh_inplace(t.data(), int64_t(t.size()));
  for (std::size_t i = 0; i < x.size(); ++i) {
    EXPECT_EQ(r[i], x[i] > 0 ? x[i] : 0.0f);
    EXPECT_NEAR(s[i], sigmoid(x[i]), 2e-7 + 2e-6 * sigmoid(x[i])) << x[i];
    EXPECT_NEAR(t[i], std::tanh(double(x[i])), 2e-6) << x[i];
  }
  relu_inplace(nullptr, 0);  // empty is fine
}

TEST(SoftmaxRows, NormalisesValidColumnsAndZeroesTheRest) {
  auto x = test::random_floats(3 * 6, 2, -5.0f, 5.0f);
  x[0] = 80.0f;  // large values must not overflow
  auto y = x;
  softmax_rows({y.data(), 3, 6}, 4);
  for (int r = 0; r < 3; ++r) {
    double peak = -1e30, sum = 0.0;
    for (int c = 0; c < 4; ++c) peak = std::max(peak, double(x[r * 6 + c]));
    for (int c = 0; c < 4; ++c) sum += std::exp(x[r * 6 + c] - peak);
    for (int c = 0; c < 4; ++c) EXPECT_NEAR(y[r * 6 + c], std::exp(x[r * 6 + c] - peak) / sum, 1e-6);
    EXPECT_EQ(y[r * 6 + 4], 0.0f);
    EXPECT_EQ(y[r * 6 + 5], 0.0f);
  }
}

TEST(GatedPairMessages, IsEquationOneWithThePairSplit) {
  const int ni = 3, nj = 5, m = 19;
  auto s1 = test::random_floats(ni * m, 3), s2 = test::random_floats(ni * m, 4);
  auto d1 = test::random_floats(nj * m, 5), d2 = test::random_floats(nj * m, 6);
  std::vector<float> out(std::size_t(ni) * nj * m);
  gated_pair_messages({s1.data(), ni, m}, {d1.data(), nj, m}, {s2.data(), ni, m}, {d2.data(), nj, m},
                      {out.data(), ni * nj, m});
  for (int j = 0; j < nj; ++j)
    for (int i = 0; i < ni; ++i)
      for (int c = 0; c < m; ++c) {
        const double want = (double(s1[i * m + c]) + d1[j * m + c]) * sigmoid(double(s2[i * m + c]) + d2[j * m + c]);
        EXPECT_NEAR(out[(std::size_t(j) * ni + i) * m + c], want, 1e-6);
      }
}

// PyTorch GRU semantics, double precision, one step for one row. bf16: the products' factors
// (weights, x and the state) rounded to bf16 first, as bf16 inference does; the blend reads the
// state as it is.
void reference_gru_step(const std::vector<float>& wih, const std::vector<float>& whh, const std::vector<float>& bih,
                        const std::vector<float>& bhh, int in, int H, const float* x, std::vector<double>* h,
                        bool bf16 = false) {
  auto f = [bf16](double v) { return bf16 ? double(round_to_bf16(float(v))) : v; };
  std::vector<double> gi(3 * H), gh(3 * H);
  for (int o = 0; o < 3 * H; ++o) {
    double a = bih[o], b = bhh[o];
    for (int p = 0; p < in; ++p) a += f(wih[o * in + p]) * f(x[p]);
    for (int p = 0; p < H; ++p) b += f(whh[o * H + p]) * f((*h)[p]);
    gi[o] = a;
    gh[o] = b;
  }
  for (int u = 0; u < H; ++u) {
    const double r = sigmoid(gi[u] + gh[u]);
    const double z = sigmoid(gi[H + u] + gh[H + u]);
    const double n = std::tanh(gi[2 * H + u] + r * gh[2 * H + u]);
    (*h)[u] = (1.0 - z) * n + z * (*h)[u];
  }
}

class KernelTest : public ::testing::TestWithParam<GemmBackend> {};

TEST_P(KernelTest, SequenceMatchesPyTorchSemantics) {
  for (int chunk : {0, 1, 3}) {
    for (bool alias : {false, true}) {
      const int H = 11, in = alias ? H : 7, steps = 5, batch = 3;
      auto wih = test::random_floats(3 * H * in, 10), whh = test::random_floats(3 * H * H, 11);
      auto bih = test::random_floats(3 * H, 12), bhh = test::random_floats(3 * H, 13);
      auto x = test::random_floats(std::size_t(steps) * batch * in, 14);
      auto h0 = test::random_floats(std::size_t(batch) * H, 15);
      GruLayerWeights w{{wih.data(), 3 * H, in}, {whh.data(), 3 * H, H}, bih.data(), bhh.data()};
      std::vector<float> h = h0, ybuf(std::size_t(steps) * batch * H);
      std::vector<float> xin = x;
      float* y = alias ? xin.data() : ybuf.data();  // y may overwrite x when in == H
      std::vector<uint8_t> mem(gru_sequence_scratch_floats(H, steps, batch, chunk) * 4 + 128);
      Arena arena(mem.data(), mem.size());
      GemmContext context(GetParam());
      gru_layer_sequence(context, w, {xin.data(), steps * batch, in}, steps, batch, {h.data(), batch, H},
                         {y, steps * batch, H}, arena, chunk);
      EXPECT_EQ(arena.used(), 0u);
      for (int b = 0; b < batch; ++b) {
        std::vector<double> ref(h0.begin() + b * H, h0.begin() + (b + 1) * H);
        for (int s = 0; s < steps; ++s) {
          reference_gru_step(wih, whh, bih, bhh, in, H, &x[(std::size_t(s) * batch + b) * in], &ref);
          for (int u = 0; u < H; ++u) {
            EXPECT_NEAR(y[(std::size_t(s) * batch + b) * H + u], ref[u], 2e-5) << "chunk " << chunk << " step " << s;
          }
        }
        for (int u = 0; u < H; ++u) EXPECT_NEAR(h[b * H + u], ref[u], 2e-5);
      }
    }
  }
}

// A layer's random weights, inputs and buffers for the fused-step tests: x in [-3, 3] (saturating
// gates), W_hh in [-0.3, 0.3]; y overwrites x (in == H) with `alias`
struct FusedCase {
  std::vector<float> wih, whh, bih, bhh, x, h0, h, xin, ybuf;
  std::vector<uint8_t> mem;
  float* y;
  int H, in;
  FusedCase(int hidden, int input, int steps, int batch, bool alias)
      : wih(test::random_floats(3 * hidden * input, 40)),
        whh(test::random_floats(3 * hidden * hidden, 41, -0.3f, 0.3f)),
        bih(test::random_floats(3 * hidden, 42)),
        bhh(test::random_floats(3 * hidden, 43)),
        x(test::random_floats(std::size_t(steps) * batch * input, 44, -3.0f, 3.0f)),
        h0(test::random_floats(std::size_t(batch) * hidden, 45)),
        h(h0),
        xin(x),
        ybuf(std::size_t(steps) * batch * hidden),
        mem(gru_sequence_scratch_floats(hidden, steps, batch) * 4 + 128),
        y(alias ? xin.data() : ybuf.data()),
        H(hidden),
        in(input) {}
  GruLayerWeights weights() const { return {{wih.data(), 3 * H, in}, {whh.data(), 3 * H, H}, bih.data(), bhh.data()}; }
};

// hidden sizes that are multiples of 16 take the fused AVX-512 step on the host backend (where
// the CPU has it); batches of 1..19 rows cover the 8-row blocks and every tail
TEST_P(KernelTest, FusedRecurrenceMatchesPyTorchSemantics) {
  for (int fused : {2, 1, 0}) {
    for (int batch : {1, 3, 8, 19}) {
      // 0: with y, 1: without y, 2: y overwrites x (in == H); 3, 4: input sizes where the
      // 128-input passes of the fused step start inside the input and right at its end
      for (int mode : {0, 1, 2, 3, 4}) {
        const int H = mode == 3 ? 144 : 32, in = mode == 2 ? H : mode == 3 ? 150 : mode == 4 ? 128 : 20, steps = 4;
        FusedCase f(H, in, steps, batch, mode == 2);
        const auto &wih = f.wih, &whh = f.whh, &bih = f.bih, &bhh = f.bhh, &x = f.x, &h0 = f.h0;
        const GruLayerWeights w = f.weights();
        std::vector<float>& h = f.h;
        std::vector<float>& xin = f.xin;
        float* y = f.y;
        Arena arena(f.mem.data(), f.mem.size());
        GemmContext context(GetParam());
        context.set_fused_gru(fused > 0);
        context.set_fused_gru_input(fused == 2);
        gru_layer_sequence(context, w, {xin.data(), steps * batch, in}, steps, batch, {h.data(), batch, H},
                           mode != 1 ? MutMatView{y, steps * batch, H} : MutMatView{}, arena);
        for (int b = 0; b < batch; ++b) {
          std::vector<double> ref(h0.begin() + b * H, h0.begin() + (b + 1) * H);
          for (int s = 0; s < steps; ++s) {
            reference_gru_step(wih, whh, bih, bhh, in, H, &x[(std::size_t(s) * batch + b) * in], &ref);
            if (mode != 1) {
              for (int u = 0; u < H; ++u) ASSERT_NEAR(y[(std::size_t(s) * batch + b) * H + u], ref[u], 2e-5);
            }
          }
          for (int u = 0; u < H; ++u) {
            ASSERT_NEAR(h[b * H + u], ref[u], 2e-5) << "batch " << batch << " fused " << fused << " mode " << mode;
          }
        }
      }
    }
  }
  GemmContext context(GetParam());
  EXPECT_EQ(context.packed_gru_hidden(nullptr, 32), nullptr);
  std::vector<float> whh(3 * 17 * 17, 0.0f);
  EXPECT_EQ(context.packed_gru_hidden(whh.data(), 17), nullptr);  // not a multiple of 16
  if (GetParam() == GemmBackend::Eigen) {
    EXPECT_FALSE(context.fused_gru());
  }
}

// bf16 inference of the fused step against reference_gru_step(..., bf16 = true): every product of bf16
// values is exact in fp32, so only the fp32 summation is left (the fp32 test's tolerance). And
// it must differ from the fp32 GRU by more than that, or the bf16 kernel did not run.
TEST(KernelBf16, FusedStepMatchesTheGruOfRoundedInputs) {
  GemmContext probe(GemmBackend::Dnnl);
  probe.set_gru_precision(GemmPrecision::Bf16);
  if (!probe.gru_bf16_active()) GTEST_SKIP() << "no AVX512-BF16 on this CPU (or no dnnl backend)";
  for (int batch : {1, 3, 8, 19}) {
    // 1: in == H and y overwrites x; 2, 3: 128-input passes that start inside the input and at its end
    for (int mode : {0, 1, 2, 3}) {
      const int H = mode == 2 ? 144 : 32, in = mode == 1 ? H : mode == 2 ? 150 : mode == 3 ? 128 : 20, steps = 4;
      FusedCase f(H, in, steps, batch, mode == 1);
      Arena arena(f.mem.data(), f.mem.size());
      GemmContext context(GemmBackend::Dnnl);
      context.set_gru_precision(GemmPrecision::Bf16);
      ASSERT_NE(context.packed_gru_bf16(f.wih.data(), f.whh.data(), H, in), nullptr);
      gru_layer_sequence(context, f.weights(), {f.xin.data(), steps * batch, in}, steps, batch,
                         {f.h.data(), batch, H}, {f.y, steps * batch, H}, arena);
      double off_fp32 = 0;
      for (int b = 0; b < batch; ++b) {
        std::vector<double> ref(f.h0.begin() + b * H, f.h0.begin() + (b + 1) * H), plain = ref;
        for (int s = 0; s < steps; ++s) {
          const float* xs = &f.x[(std::size_t(s) * batch + b) * in];
          reference_gru_step(f.wih, f.whh, f.bih, f.bhh, in, H, xs, &ref, true);
          reference_gru_step(f.wih, f.whh, f.bih, f.bhh, in, H, xs, &plain);
          for (int u = 0; u < H; ++u) {
            const float got = f.y[(std::size_t(s) * batch + b) * H + u];
            ASSERT_NEAR(got, ref[u], 2e-5) << "batch " << batch << " mode " << mode << " step " << s;
            off_fp32 = std::max(off_fp32, std::fabs(got - plain[u]));
          }
        }
        for (int u = 0; u < H; ++u) ASSERT_NEAR(f.h[b * H + u], ref[u], 2e-5);
      }
      EXPECT_GT(off_fp32, 1e-3) << "batch " << batch << " mode " << mode << ": bf16 looks like fp32";
    }
  }
  // where the bf16 step does not apply: an odd input size, a hidden size not a multiple of 16
  std::vector<float> wih(3 * 32 * 21), whh(3 * 32 * 32), whh17(3 * 17 * 17);
  EXPECT_EQ(probe.packed_gru_bf16(wih.data(), whh.data(), 32, 21), nullptr);
  EXPECT_EQ(probe.packed_gru_bf16(wih.data(), whh17.data(), 17, 20), nullptr);
  GemmContext fp32(GemmBackend::Dnnl);
  EXPECT_EQ(fp32.packed_gru_bf16(wih.data(), whh.data(), 32, 20), nullptr) << "fp32 is the default";
}

TEST_P(KernelTest, CellIsOneStepAndShortArenaLeavesStateAlone) {
  const int H = 9, in = 4, batch = 2;
  auto wih = test::random_floats(3 * H * in, 20), whh = test::random_floats(3 * H * H, 21);
  auto bih = test::random_floats(3 * H, 22), bhh = test::random_floats(3 * H, 23);
  auto x = test::random_floats(batch * in, 24);
  auto h0 = test::random_floats(batch * H, 25);
  GruLayerWeights w{{wih.data(), 3 * H, in}, {whh.data(), 3 * H, H}, bih.data(), bhh.data()};
  EXPECT_EQ(w.hidden(), H);
  EXPECT_EQ(w.input(), in);
  std::vector<float> h = h0;
  std::vector<uint8_t> small(64);
  Arena tiny(small.data(), small.size());
  gru_cell(GetParam(), w, {x.data(), batch, in}, {h.data(), batch, H}, tiny);
  EXPECT_EQ(h, h0);
  std::vector<uint8_t> mem(4096);
  Arena arena(mem.data(), mem.size());
  gru_cell(GetParam(), w, {x.data(), batch, in}, {h.data(), batch, H}, arena);
  for (int b = 0; b < batch; ++b) {
    std::vector<double> ref(h0.begin() + b * H, h0.begin() + (b + 1) * H);
    reference_gru_step(wih, whh, bih, bhh, in, H, &x[b * in], &ref);
    for (int u = 0; u < H; ++u) EXPECT_NEAR(h[b * H + u], ref[u], 2e-5);
  }
}

TEST_P(KernelTest, Conv2dMatchesDirectLoops) {
  const Conv2dShape shapes[] = {{4, 64, 64, 32, 8, 4}, {3, 9, 11, 5, 3, 2}, {2, 6, 6, 3, 3, 1}, {1, 5, 5, 2, 5, 1}};
  uint64_t seed = 30;
  for (const Conv2dShape& s : shapes) {
    auto in = test::random_floats(std::size_t(s.in_c) * s.in_h * s.in_w, seed++);
    auto w = test::random_floats(std::size_t(s.out_c) * s.in_c * s.kernel * s.kernel, seed++);
    auto bias = test::random_floats(s.out_c, seed++);
    std::vector<float> out(std::size_t(s.out_c) * s.out_h() * s.out_w());
    std::vector<uint8_t> mem(conv2d_scratch_floats(s) * 4 + 64);
    Arena arena(mem.data(), mem.size());
    conv2d(GetParam(), s, in.data(), w.data(), bias.data(), out.data(), arena);
    for (int o = 0; o < s.out_c; ++o)
      for (int oy = 0; oy < s.out_h(); ++oy)
        for (int ox = 0; ox < s.out_w(); ++ox) {
          double acc = bias[o];
          for (int c = 0; c < s.in_c; ++c)
            for (int ky = 0; ky < s.kernel; ++ky)
              for (int kx = 0; kx < s.kernel; ++kx)
                acc += double(w[((std::size_t(o) * s.in_c + c) * s.kernel + ky) * s.kernel + kx]) *
                       in[(std::size_t(c) * s.in_h + oy * s.stride + ky) * s.in_w + ox * s.stride + kx];
          EXPECT_NEAR(out[(std::size_t(o) * s.out_h() + oy) * s.out_w() + ox], acc, 1e-4);
        }
  }
}

TEST_P(KernelTest, Conv2dWithoutRoomWritesNothing) {
  const Conv2dShape s{2, 6, 6, 3, 3, 1};
  auto in = test::random_floats(72, 1), w = test::random_floats(54, 2);
  std::vector<float> out(48, -7.0f);
  Arena counting;
  conv2d(GetParam(), s, in.data(), w.data(), nullptr, out.data(), counting);
  for (float v : out) EXPECT_EQ(v, -7.0f);
}

INSTANTIATE_TEST_SUITE_P(Backends, KernelTest, ::testing::ValuesIn(test::built_backends()),
                         [](const auto& info) { return std::string(gemm_backend_name(info.param)); });

}  // namespace
}  // namespace tp
