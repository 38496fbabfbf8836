// The batched convolution of the tape (Tape::conv2d_rows, one image per row, used by the
// policy's sequence forward) against the per-image Tape::conv2d: same outputs and the same
// gradients for the weights, the bias and the input, with and without a matmul context.
#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "topoplan/core/rng.h"
#include "train/autograd.h"

namespace tp::train {
namespace {

void check(GemmContext* context, const Conv2dGeom& g) {
  SCOPED_TRACE(testing::Message() << g.in_c << "x" << g.in_h << "x" << g.in_w << " -> " << g.out_c << ", kernel "
                                  << g.kernel << ", stride " << g.stride);
  const int N = 3, in_floats = g.in_c * g.in_h * g.in_w, out_floats = g.out_c * g.out_h() * g.out_w();
  const int ckk = g.in_c * g.kernel * g.kernel, in_hw = g.in_h * g.in_w, out_hw = g.out_h() * g.out_w();
  Rng rng(3);
  FloatVec x(std::size_t(N) * in_floats), w(std::size_t(g.out_c) * ckk), b(std::size_t(g.out_c)),
      up(std::size_t(N) * out_floats);
  for (float& v : x) v = rng.uniform(-1.f, 1.f);
  for (float& v : w) v = rng.uniform(-1.f, 1.f);
  for (float& v : b) v = rng.uniform(-1.f, 1.f);
  for (float& v : up) v = rng.uniform(-1.f, 1.f);
  // per image
  FloatVec gx1(x.size(), 0.f), gw1(w.size(), 0.f), gb1(b.size(), 0.f), y1(up.size());
  {
    Tape t;
    Var W = t.param(w.data(), gw1.data(), g.out_c, ckk), B = t.param(b.data(), gb1.data(), 1, g.out_c);
    Var loss = t.zeros(1, 1);
    for (int r = 0; r < N; ++r) {
      Var xi = t.param(x.data() + std::size_t(r) * in_floats, gx1.data() + std::size_t(r) * in_floats, g.in_c, in_hw);
      Var y = t.conv2d(xi, g, W, B);
      std::copy(t.ref(y).v, t.ref(y).v + out_floats, y1.begin() + long(r) * out_floats);
      Var u = t.constant(up.data() + std::size_t(r) * out_floats, g.out_c, out_hw);
      loss = t.add(loss, t.sum_all(t.mul(y, u)));
    }
    t.backward(loss);
  }
  // batched
  FloatVec gx2(x.size(), 0.f), gw2(w.size(), 0.f), gb2(b.size(), 0.f);
  Tape t;
  t.set_matmul(context, GemmPrecision::F32);
  Var W = t.param(w.data(), gw2.data(), g.out_c, ckk), B = t.param(b.data(), gb2.data(), 1, g.out_c);
  Var X = t.param(x.data(), gx2.data(), N, in_floats);
  Var y = t.conv2d_rows(X, g, W, B);
  ASSERT_EQ(t.ref(y).rows, N);
  ASSERT_EQ(t.ref(y).cols, out_floats);
  for (int i = 0; i < N * out_floats; ++i) EXPECT_NEAR(t.ref(y).v[i], y1[std::size_t(i)], 1e-5 + 2e-7 * ckk) << i;
  t.backward(t.sum_all(t.mul(y, t.constant(up.data(), N, out_floats))));
  const double tol = std::max(1e-4, 1e-6 * (ckk + N * out_hw));  // sums over ckk or N*out_hw products
  for (std::size_t i = 0; i < gw1.size(); ++i) EXPECT_NEAR(gw2[i], gw1[i], tol) << i;
  for (std::size_t i = 0; i < gb1.size(); ++i) EXPECT_NEAR(gb2[i], gb1[i], tol) << i;
  for (std::size_t i = 0; i < gx1.size(); ++i) EXPECT_NEAR(gx2[i], gx1[i], tol) << i;
  double norm = 0;
  for (float v : gx2) norm += std::fabs(v);
  EXPECT_GT(norm, 1.0);  // the input gradient is not trivially zero
}

// Sides that the stride does not divide (11 by 2 and by 3), and the embedded policy's three
// layers: 8x8/4 on 64 x 64 RGB-D, 4x4/2 on 15 x 15, 3x3/1 on 6 x 6.
const Conv2dGeom kShapes[] = {{3, 11, 11, 5, 4, 2}, {2, 11, 10, 3, 5, 3}, {4, 64, 64, 6, 8, 4},
                              {5, 15, 15, 4, 4, 2}, {6, 6, 6, 3, 3, 1}};

TEST(Conv2dRows, MatchesPerImageConvolution) {
  for (const Conv2dGeom& g : kShapes) {
    check(nullptr, g);
    GemmContext eigen(GemmBackend::Eigen);
    check(&eigen, g);
    if (gemm_backend_available(GemmBackend::Dnnl)) {
      GemmContext dnnl(GemmBackend::Dnnl);
      check(&dnnl, g);
    }
  }
}

}  // namespace
}  // namespace tp::train
