// The batched convolution of the tape (Tape::conv2d_rows, one image per row, used by the
// policy's sequence forward) against the per-image Tape::conv2d: same outputs and the same
// gradients for the weights, the bias and the input, with and without a matmul context.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "topoplan/core/rng.h"
#include "train/autograd.h"

namespace tp::train {
namespace {

void check(GemmContext* context) {
  const Conv2dGeom g{3, 11, 11, 5, 4, 2};  // -> 5 x 4 x 4
  const int N = 3, in_floats = 3 * 11 * 11, out_floats = 5 * 16;
  Rng rng(3);
  FloatVec x(std::size_t(N) * in_floats), w(std::size_t(5) * 3 * 16), b(5), up(std::size_t(N) * out_floats);
  for (float& v : x) v = rng.uniform(-1.f, 1.f);
  for (float& v : w) v = rng.uniform(-1.f, 1.f);
  for (float& v : b) v = rng.uniform(-1.f, 1.f);
  for (float& v : up) v = rng.uniform(-1.f, 1.f);
  // per image
  FloatVec gx1(x.size(), 0.f), gw1(w.size(), 0.f), gb1(b.size(), 0.f), y1(up.size());
  {
    Tape t;
    Var W = t.param(w.data(), gw1.data(), 5, 48), B = t.param(b.data(), gb1.data(), 1, 5);
    Var loss = t.zeros(1, 1);
    for (int r = 0; r < N; ++r) {
      Var xi = t.param(x.data() + std::size_t(r) * in_floats, gx1.data() + std::size_t(r) * in_floats, 3, 121);
      Var y = t.conv2d(xi, g, W, B);
      std::copy(t.ref(y).v, t.ref(y).v + out_floats, y1.begin() + long(r) * out_floats);
      Var u = t.constant(up.data() + std::size_t(r) * out_floats, 5, 16);
      loss = t.add(loss, t.sum_all(t.mul(y, u)));
    }
    t.backward(loss);
  }
  // batched
  FloatVec gx2(x.size(), 0.f), gw2(w.size(), 0.f), gb2(b.size(), 0.f);
  Tape t;
  t.set_matmul(context, GemmPrecision::F32);
  Var W = t.param(w.data(), gw2.data(), 5, 48), B = t.param(b.data(), gb2.data(), 1, 5);
  Var X = t.param(x.data(), gx2.data(), N, in_floats);
  Var y = t.conv2d_rows(X, g, W, B);
  ASSERT_EQ(t.ref(y).rows, N);
  ASSERT_EQ(t.ref(y).cols, out_floats);
  for (int i = 0; i < N * out_floats; ++i) EXPECT_NEAR(t.ref(y).v[i], y1[std::size_t(i)], 1e-5) << i;
  t.backward(t.sum_all(t.mul(y, t.constant(up.data(), N, out_floats))));
  for (std::size_t i = 0; i < gw1.size(); ++i) EXPECT_NEAR(gw2[i], gw1[i], 1e-4) << i;
  for (std::size_t i = 0; i < gb1.size(); ++i) EXPECT_NEAR(gb2[i], gb1[i], 1e-4) << i;
  for (std::size_t i = 0; i < gx1.size(); ++i) EXPECT_NEAR(gx2[i], gx1[i], 1e-4) << i;
  double norm = 0;
  for (float v : gx2) norm += std::fabs(v);
  EXPECT_GT(norm, 1.0);  // the input gradient is not trivially zero
}

TEST(Conv2dRows, MatchesPerImageConvolution) {
  check(nullptr);
  GemmContext eigen(GemmBackend::Eigen);
  check(&eigen);
  if (gemm_backend_available(GemmBackend::Dnnl)) {
    GemmContext dnnl(GemmBackend::Dnnl);
    check(&dnnl);
  }
}

}  // namespace
}  // namespace tp::train
