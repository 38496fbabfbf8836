#include "topoplan/nn/gemm.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "nn/test_util.h"

namespace tp {
namespace {

// plain-loop reference in double; `round` applies round_to_bf16 to every input first
void reference_gemm(const GemmArgs& g, std::vector<double>* c, bool round = false) {
  auto in = [&](float x) { return double(round ? round_to_bf16(x) : x); };
  for (int i = 0; i < g.m; ++i) {
    for (int j = 0; j < g.n; ++j) {
      double acc = g.beta != 0.0f ? double(g.c[std::size_t(i) * g.ldc + j]) : 0.0;
      for (int p = 0; p < g.k; ++p) {
        const double b = in(g.trans_b ? g.b[std::size_t(j) * g.ldb + p] : g.b[std::size_t(p) * g.ldb + j]);
        const double a = in(g.trans_a ? g.a[std::size_t(p) * g.lda + i] : g.a[std::size_t(i) * g.lda + p]);
        acc += a * b;
      }
      if (g.bias) acc += g.bias[j];
      (*c)[std::size_t(i) * g.ldc + j] = acc;
    }
  }
}

struct Case {
  int m, n, k;
  bool trans_b;
  float beta;
  bool bias;
  int pad;  // extra elements per row of every operand (strided views)
  bool constant;
  bool trans_a = false;
};

// Fills g (and the buffers) for a case: random operands, strided by cs.pad.
struct Operands {
  std::vector<float> a, b, bias, c;
};
Operands make_case(const Case& cs, uint64_t* seed, GemmArgs* g) {
  g->m = cs.m;
  g->n = cs.n;
  g->k = cs.k;
  g->trans_a = cs.trans_a;
  g->trans_b = cs.trans_b;
  g->beta = cs.beta;
  g->lda = (cs.trans_a ? cs.m : cs.k) + cs.pad;
  g->ldb = (cs.trans_b ? cs.k : cs.n) + cs.pad;
  g->ldc = cs.n + cs.pad;
  g->b_constant = cs.constant;
  Operands o;
  o.a = test::random_floats(std::size_t(cs.trans_a ? g->k : g->m) * g->lda, (*seed)++);
  o.b = test::random_floats(std::size_t(cs.trans_b ? g->n : g->k) * g->ldb, (*seed)++);
  o.bias = test::random_floats(g->n, (*seed)++);
  o.c = test::random_floats(std::size_t(g->m) * g->ldc, (*seed)++);
  g->a = o.a.data();
  g->b = o.b.data();
  g->c = o.c.data();
  g->bias = cs.bias ? o.bias.data() : nullptr;
  return o;
}

class GemmTest : public ::testing::TestWithParam<GemmBackend> {};

TEST_P(GemmTest, MatchesLoopReference) {
  const Case cases[] = {{1, 1, 1, true, 0.0f, false, 0, false},  {5, 7, 3, true, 0.0f, true, 0, false},
                        {17, 33, 65, true, 1.0f, true, 3, true}, {32, 96, 48, false, 0.0f, true, 5, false},
                        {64, 24, 200, false, 1.0f, false, 0, true}, {1, 200, 130, true, 0.0f, true, 0, true},
                        {3, 1, 40, true, 1.0f, true, 2, false},  {9, 13, 70, true, 0.0f, false, 1, false, true},
                        {40, 24, 33, false, 1.0f, true, 0, false, true}};
  uint64_t seed = 1;
  for (const Case& cs : cases) {
    GemmArgs g;
    Operands o = make_case(cs, &seed, &g);
    std::vector<float>& c = o.c;
    std::vector<double> want(c.begin(), c.end());
    reference_gemm(g, &want);
    GemmContext context(GetParam());
    context.run(g);
    for (int i = 0; i < g.m; ++i) {
      for (int j = 0; j < g.ldc; ++j) {
        const std::size_t at = std::size_t(i) * g.ldc + j;
        // padding columns of C are never written
        EXPECT_NEAR(c[at], want[at], 1e-4 * (1 + std::abs(want[at])))
            << "m=" << g.m << " n=" << g.n << " k=" << g.k << " at " << i << "," << j;
      }
    }
  }
}

// bf16: the inputs are rounded to bfloat16 and the products summed in float, on every backend
// (native on AMX / AVX512-BF16 hosts, emulated elsewhere); every transpose combination.
TEST_P(GemmTest, Bf16RoundsTheInputsAndSumsInFloat) {
  const Case cases[] = {{17, 33, 65, true, 0.0f, true, 3, false},    {32, 96, 48, false, 1.0f, false, 5, false},
                        {64, 24, 200, true, 1.0f, false, 0, false, true}, {40, 48, 700, false, 0.0f, true, 2, false, true},
                        {2, 5, 7, false, 0.0f, false, 0, false}};
  uint64_t seed = 100;
  for (const Case& cs : cases) {
    GemmArgs g;
    Operands o = make_case(cs, &seed, &g);
    g.precision = GemmPrecision::Bf16;
    std::vector<double> rounded(o.c.begin(), o.c.end()), exact(o.c.begin(), o.c.end());
    reference_gemm(g, &rounded, true);
    reference_gemm(g, &exact, false);
    GemmContext context(GetParam());
    context.run(g);
    // a native bf16 kernel goes through oneDNN's primitive cache; emulation does not
    if (context.backend() == GemmBackend::Dnnl && context.bf16_native() && g.m > 1) {
      EXPECT_EQ(context.misses(), 1);
    }
    if (context.backend() == GemmBackend::Eigen) {
      EXPECT_FALSE(context.bf16_native());
    }
    double worst_vs_rounded = 0, worst_vs_exact = 0;
    for (int i = 0; i < g.m; ++i) {
      for (int j = 0; j < g.n; ++j) {
        const std::size_t at = std::size_t(i) * g.ldc + j;
        worst_vs_rounded = std::max(worst_vs_rounded, std::abs(o.c[at] - rounded[at]) / (1 + std::abs(rounded[at])));
        worst_vs_exact = std::max(worst_vs_exact, std::abs(o.c[at] - exact[at]) / (1 + std::abs(exact[at])));
      }
    }
    EXPECT_LT(worst_vs_rounded, 2e-5) << "m=" << g.m << " n=" << g.n << " k=" << g.k;
    // bf16 keeps 8 significant bits: against the unrounded inputs the error is visible but small
    EXPECT_GT(worst_vs_exact, 1e-4) << "the inputs were not rounded";
    EXPECT_LT(worst_vs_exact, 0.01 * std::sqrt(double(g.k)));
  }
}

TEST(GemmPrecision, RoundToBf16IsNearestEven) {
  EXPECT_EQ(round_to_bf16(1.0f), 1.0f);
  EXPECT_EQ(round_to_bf16(-2.5f), -2.5f);
  EXPECT_EQ(round_to_bf16(1.0f + 1.0f / 256), 1.0f);                    // tie: to even (down)
  EXPECT_EQ(round_to_bf16(1.0f + 3.0f / 256), 1.0f + 4.0f / 256);        // tie: to even (up)
  EXPECT_EQ(round_to_bf16(1.0f + 1.0f / 256 + 1.0f / 4096), 1.0f + 2.0f / 256);  // above the tie
  EXPECT_EQ(round_to_bf16(0.0f), 0.0f);
  EXPECT_TRUE(std::isnan(round_to_bf16(std::nanf(""))));
  EXPECT_TRUE(std::isinf(round_to_bf16(INFINITY)));
  EXPECT_STREQ(gemm_precision_name(GemmPrecision::F32), "fp32");
  EXPECT_STREQ(gemm_precision_name(GemmPrecision::Bf16), "bf16");
}

TEST_P(GemmTest, OneOffCallMatchesContext) {
  auto a = test::random_floats(6 * 10, 7), b = test::random_floats(4 * 10, 8);
  std::vector<float> c1(24), c2(24);
  GemmArgs g;
  g.m = 6, g.n = 4, g.k = 10, g.a = a.data(), g.lda = 10, g.b = b.data(), g.ldb = 10, g.c = c1.data(), g.ldc = 4;
  gemm(GetParam(), g);
  g.c = c2.data();
  GemmContext context(GetParam());
  gemm(context, g);
  for (int i = 0; i < 24; ++i) EXPECT_NEAR(c1[i], c2[i], 1e-5);
}

TEST_P(GemmTest, LinearIsXTimesWeightTransposedPlusBias) {
  auto x = test::random_floats(3 * 5, 9), w = test::random_floats(2 * 5, 10), bias = test::random_floats(2, 11);
  std::vector<float> y(6);
  linear(GetParam(), {x.data(), 3, 5}, {w.data(), 2, 5}, bias.data(), {y.data(), 3, 2});
  for (int i = 0; i < 3; ++i) {
    for (int o = 0; o < 2; ++o) {
      double acc = bias[o];
      for (int p = 0; p < 5; ++p) acc += double(x[i * 5 + p]) * w[o * 5 + p];
      EXPECT_NEAR(y[i * 2 + o], acc, 1e-5);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Backends, GemmTest, ::testing::ValuesIn(test::built_backends()),
                         [](const auto& info) { return std::string(gemm_backend_name(info.param)); });

TEST(GemmContext, DnnlCachesOnePrimitivePerShape) {
  if (!gemm_backend_available(GemmBackend::Dnnl)) GTEST_SKIP() << "oneDNN not built";
  GemmContext context(GemmBackend::Dnnl);
  context.set_host_gemm(false);  // every product through oneDNN
  ASSERT_EQ(context.backend(), GemmBackend::Dnnl);
  auto a = test::random_floats(8 * 16, 1), b = test::random_floats(12 * 16, 2);
  std::vector<float> c(8 * 12);
  GemmArgs g;
  g.m = 8, g.n = 12, g.k = 16, g.a = a.data(), g.lda = 16, g.b = b.data(), g.ldb = 16, g.c = c.data(), g.ldc = 12;
  for (int i = 0; i < 5; ++i) context.run(g);
  EXPECT_EQ(context.misses(), 1);
  EXPECT_EQ(context.cached_shapes(), 1);
  g.m = 4;  // a new shape
  context.run(g);
  context.run(g);
  EXPECT_EQ(context.misses(), 2);
  // a constant weight is packed once per weight pointer
  g.b_constant = true;
  context.run(g);
  context.run(g);
  EXPECT_EQ(context.misses(), 3);
  GemmContext moved = std::move(context);
  EXPECT_EQ(moved.cached_shapes(), 3);
  EXPECT_EQ(context.cached_shapes(), 0);
}

// A trainer meets a few hundred shapes (graphs of 12..32 nodes, about 15 products each): all of
// them stay cached, so a second round over the same shapes creates nothing (the old 128-entry
// FIFO re-created ~290 primitives per training step).
TEST(GemmContext, DnnlKeepsHundredsOfShapes) {
  if (!gemm_backend_available(GemmBackend::Dnnl)) GTEST_SKIP() << "oneDNN not built";
  GemmContext context(GemmBackend::Dnnl);
  context.set_host_gemm(false);
  auto a = test::random_floats(401 * 8, 1), b = test::random_floats(8 * 8, 2);
  std::vector<float> c(401 * 8);
  GemmArgs g;
  g.n = 8, g.k = 8, g.a = a.data(), g.lda = 8, g.b = b.data(), g.ldb = 8, g.c = c.data(), g.ldc = 8;
  for (int round = 0; round < 2; ++round)
    for (int m = 2; m < 402; ++m) {
      g.m = m;
      context.run(g);
    }
  EXPECT_EQ(context.misses(), 400);
  EXPECT_EQ(context.cached_shapes(), 400);
}

// The host backend's own kernel (AVX-512 hosts): products with a constant weight or an untransposed
// B never reach oneDNN, so they allocate nothing after the weight's first (packing) use; the rest
// goes to oneDNN. Results: MatchesLoopReference covers every shape on this path.
TEST(GemmContext, HostKernelTakesConstantAndUntransposedProducts) {
  if (!gemm_backend_available(GemmBackend::Dnnl)) GTEST_SKIP() << "oneDNN not built";
  GemmContext context(GemmBackend::Dnnl);
  if (!context.host_gemm()) GTEST_SKIP() << "no AVX-512 here: every product goes to oneDNN";
  auto a = test::random_floats(20 * 40, 1), b = test::random_floats(40 * 70, 2);
  std::vector<float> c(20 * 70);
  GemmArgs g;
  g.m = 20, g.n = 70, g.k = 40, g.a = a.data(), g.lda = 40, g.b = b.data(), g.ldb = 40, g.c = c.data(), g.ldc = 70;
  g.b_constant = true;
  context.run(g);  // packs the weight
  g.trans_b = false;  // B read in place as [k x n]
  g.ldb = 70;
  context.run(g);
  EXPECT_EQ(context.misses(), 0);
  g.trans_a = true;  // not this kernel's: oneDNN
  g.lda = 20;
  context.run(g);
  EXPECT_EQ(context.misses(), 1);
  context.set_host_gemm(false);
  EXPECT_FALSE(context.host_gemm());
}

TEST(GemmContext, EigenKeepsNothing) {
  GemmContext context(GemmBackend::Eigen);
  EXPECT_EQ(context.backend(), GemmBackend::Eigen);
  EXPECT_EQ(context.cached_shapes(), 0);
  EXPECT_EQ(context.misses(), 0);
}

TEST(GemmBackend, NamesAndAvailability) {
  EXPECT_STREQ(gemm_backend_name(GemmBackend::Eigen), "eigen");
  EXPECT_STREQ(gemm_backend_name(GemmBackend::Dnnl), "dnnl");
  EXPECT_TRUE(gemm_backend_available(GemmBackend::Eigen));
  EXPECT_FALSE(gemm_backend_available(static_cast<GemmBackend>(7)));
  EXPECT_TRUE(gemm_backend_available(default_gemm_backend()));
#if defined(TOPOPLAN_HAVE_DNNL)
  EXPECT_EQ(default_gemm_backend(), GemmBackend::Dnnl);
#else
  EXPECT_EQ(default_gemm_backend(), GemmBackend::Eigen);
#endif
}

}  // namespace
}  // namespace tp
