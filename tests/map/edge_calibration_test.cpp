// The planner's edge calibration (src/map/edge_calibration.cpp): every feature of a handmade
// graph worked out by hand, and E' against an independent double-precision sum.
#include "topoplan/map/edge_calibration.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include "common/alloc_counter.h"
#include "topoplan/core/rng.h"

namespace tp {
namespace {

double logit(double p) {
  p = std::min(std::max(p, 1e-4), 1.0 - 1e-4);
  return std::log(p / (1.0 - p));
}

struct Graph {
  int n = 0;
  std::vector<float> e, d;  // n x n
  float& E(int i, int j) { return e[std::size_t(i) * n + j]; }
};

// Nodes on the x axis at these positions (metres); E off the diagonal from `rng`, uniform in
// (0, 1), a few entries exactly 0 or 1; E_ii = 1 (TopoMap's convention).
Graph line_graph(const std::vector<float>& x, Rng& rng) {
  Graph g;
  g.n = int(x.size());
  g.e.assign(std::size_t(g.n) * g.n, 0.f);
  g.d.assign(std::size_t(g.n) * g.n, 0.f);
  for (int i = 0; i < g.n; ++i) {
    for (int j = 0; j < g.n; ++j) {
      g.d[std::size_t(i) * g.n + j] = std::fabs(x[std::size_t(i)] - x[std::size_t(j)]);
      g.E(i, j) = i == j ? 1.f : float(rng.uniform(0.02, 0.98));
    }
  }
  return g;
}

TEST(EdgeCalibration, FeaturesOfALineOfNodesWorkedOutByHand) {
  Rng rng(7);
  // nodes 0..3 at 0, 1, 2 and 5 m: node 1 lies on the segment 0-2; 1 and 2 on the segment 0-3
  Graph g = line_graph({0.f, 1.f, 2.f, 5.f}, rng);
  auto S = [&](int p, int q) { return 0.5 * (double(g.E(p, q)) + double(g.E(q, p))); };
  float phi[kEdgeCalibrationFeatures], back[kEdgeCalibrationFeatures];
  edge_calibration_features(g.n, g.e.data(), g.d.data(), 0, 2, phi);
  edge_calibration_features(g.n, g.e.data(), g.d.data(), 2, 0, back);
  for (int k = 0; k < kEdgeCalibrationFeatures; ++k) EXPECT_EQ(phi[k], back[k]) << "phi_02 != phi_20 at " << k;
  const double ab = logit(g.E(0, 2)) + logit(g.E(2, 0));
  EXPECT_FLOAT_EQ(phi[0], 1.f);
  EXPECT_NEAR(phi[1], ab, 1e-5);
  EXPECT_NEAR(phi[2], std::fabs(logit(g.E(0, 2)) - logit(g.E(2, 0))), 1e-5);
  for (int s = 1; s <= 12; ++s) EXPECT_EQ(phi[2 + s], 0.5 * s <= 2.0 ? 1.f : 0.f) << "step " << 0.5 * s << " m";
  // the corridor of 0-2 is node 1 alone (node 3 is 3 m off it: 5 + 3 - 2)
  const double c1 = std::min(S(0, 1), S(1, 2));
  EXPECT_EQ(phi[15], 1.f);
  EXPECT_NEAR(phi[16], logit(c1), 1e-5);
  EXPECT_NEAR(phi[17], c1, 1e-6);
  EXPECT_NEAR(phi[18], 1.0 / 5.0, 1e-7);
  EXPECT_NEAR(phi[19], (S(0, 1) + S(0, 3)) / 2.0 + (S(2, 1) + S(2, 3)) / 2.0, 1e-6);
  EXPECT_NEAR(phi[20], ab, 1e-5);  // d = 2 m: at least 1 m
  EXPECT_NEAR(phi[21], ab, 1e-5);  // and at least 2 m
  EXPECT_EQ(phi[22], 0.f);         // but not 3 m

  // 0-3 (5 m): nodes 1 and 2 in its corridor
  edge_calibration_features(g.n, g.e.data(), g.d.data(), 3, 0, phi);
  for (int s = 1; s <= 12; ++s) EXPECT_EQ(phi[2 + s], 0.5 * s <= 5.0 ? 1.f : 0.f) << "step " << 0.5 * s << " m";
  const double k1 = std::min(S(0, 1), S(1, 3)), k2 = std::min(S(0, 2), S(2, 3));
  EXPECT_NEAR(phi[16], logit(std::min(k1, k2)), 1e-5);
  EXPECT_NEAR(phi[17], (k1 + k2) / 2.0, 1e-6);
  EXPECT_NEAR(phi[18], 2.0 / 5.0, 1e-7);
  const double ab03 = logit(g.E(0, 3)) + logit(g.E(3, 0));
  EXPECT_NEAR(phi[22], ab03, 1e-5);

  // 0-1 (1 m): nothing lies between them
  edge_calibration_features(g.n, g.e.data(), g.d.data(), 0, 1, phi);
  EXPECT_EQ(phi[15], 0.f);
  EXPECT_EQ(phi[16], 0.f);
  EXPECT_EQ(phi[17], 0.f);
  EXPECT_EQ(phi[18], 0.f);
  EXPECT_NEAR(phi[20], logit(g.E(0, 1)) + logit(g.E(1, 0)), 1e-5);
  EXPECT_EQ(phi[21], 0.f);
}

TEST(EdgeCalibration, EntriesOfZeroAndOneAreClampedAndTwoNodesHaveNoNeighbourhood) {
  Graph g;
  g.n = 2;
  g.e = {1.f, 1.f, 0.f, 1.f};  // E_01 = 1, E_10 = 0
  g.d = {0.f, 3.f, 3.f, 0.f};
  float phi[kEdgeCalibrationFeatures];
  edge_calibration_features(g.n, g.e.data(), g.d.data(), 0, 1, phi);
  EXPECT_NEAR(phi[1], logit(1.0) + logit(0.0), 1e-3);  // clamped at 1e-4 (in float): about 0 in sum
  EXPECT_NEAR(phi[2], 2.0 * logit(1.0 - 1e-4), 1e-3);
  EXPECT_EQ(phi[19], 0.f);
  for (int k = 0; k < kEdgeCalibrationFeatures; ++k) EXPECT_TRUE(std::isfinite(phi[k])) << k;
}

TEST(EdgeCalibration, CalibratedEIsTheLogisticModelSymmetricWithTheDiagonalKept) {
  Rng rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 2 + int(rng.below(30));
    std::vector<float> x(static_cast<std::size_t>(n));
    for (float& v : x) v = float(rng.uniform(0.0, 8.0));
    Graph g = line_graph(x, rng);
    // distances of points in the plane instead of a line, for most trials
    if (trial % 4 != 0) {
      std::vector<float> y(static_cast<std::size_t>(n));
      for (float& v : y) v = float(rng.uniform(0.0, 8.0));
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) g.d[std::size_t(i) * n + j] = std::hypot(x[i] - x[j], y[i] - y[j]);
    }
    std::vector<float> w(kEdgeCalibrationFeatures);
    for (float& v : w) v = float(rng.uniform(-1.5, 1.5));
    std::vector<float> out(std::size_t(n) * n, -1.f);
    const int64_t before = test::allocations();
    calibrate_edges(n, g.e.data(), g.d.data(), w.data(), out.data());
    EXPECT_EQ(test::allocations(), before);
    for (int i = 0; i < n; ++i) {
      EXPECT_EQ(out[std::size_t(i) * n + i], g.E(i, i));
      for (int j = 0; j < n; ++j) {
        if (i == j) continue;
        float phi[kEdgeCalibrationFeatures];
        edge_calibration_features(n, g.e.data(), g.d.data(), i, j, phi);
        double z = 0.0;
        for (int k = 0; k < kEdgeCalibrationFeatures; ++k) z += double(w[std::size_t(k)]) * phi[k];
        const double p = 1.0 / (1.0 + std::exp(-z));
        ASSERT_NEAR(out[std::size_t(i) * n + j], p, 2e-6 + 1e-5 * p) << "trial " << trial << " pair " << i << "," << j;
        ASSERT_EQ(out[std::size_t(i) * n + j], out[std::size_t(j) * n + i]);
      }
    }
  }
}

TEST(EdgeCalibration, DefaultWeightsAverageTheTwoDirectionsInLogitSpace) {
  Rng rng(3);
  Graph g = line_graph({0.f, 0.5f, 3.f, 4.5f, 9.f}, rng);
  std::vector<float> w(kEdgeCalibrationFeatures, 0.f), out(g.e.size());
  w[kEdgeCalibrationLogitSum] = 0.5f;
  calibrate_edges(g.n, g.e.data(), g.d.data(), w.data(), out.data());
  for (int i = 0; i < g.n; ++i)
    for (int j = 0; j < g.n; ++j) {
      if (i == j) continue;
      const double m = 0.5 * (logit(g.E(i, j)) + logit(g.E(j, i)));
      EXPECT_NEAR(out[std::size_t(i) * g.n + j], 1.0 / (1.0 + std::exp(-m)), 1e-6);
    }
}

TEST(EdgeCalibration, HugeWeightsGiveProbabilitiesNotOverflow) {
  Rng rng(5);
  Graph g = line_graph({0.f, 1.f, 2.f, 3.f}, rng);
  g.E(0, 1) = 0.f;
  g.E(2, 3) = 1.f;
  std::vector<float> w(kEdgeCalibrationFeatures), out(g.e.size());
  for (int sign : {-1, 1, 0}) {
    // sign 0: +-3e38 alternating, whose sum is inf - inf
    for (std::size_t k = 0; k < w.size(); ++k) w[k] = sign != 0 ? sign * 1e30f : (k % 2 ? 3e38f : -3e38f);
    calibrate_edges(g.n, g.e.data(), g.d.data(), w.data(), out.data());
    for (float p : out) {
      EXPECT_TRUE(p >= 0.f && p <= 1.f) << p;
    }
  }
}

// E' feeds the int8 planner, whose promise is the same bits on every CPU: a hash of E' on seeded
// maps, recorded on x86-64; the aarch64 build (under qemu) checks the same constant.
TEST(EdgeCalibration, SameBitsOnEveryPlatform) {
  uint64_t h = 14695981039346656037ull;
  Rng rng(2024);
  std::vector<float> w(kEdgeCalibrationFeatures);
  for (float& v : w) v = float(rng.uniform(-2.0, 2.0));
  for (int trial = 0; trial < 8; ++trial) {
    const int n = 8 + 3 * trial;
    std::vector<float> x(static_cast<std::size_t>(n)), y(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) {
      x[std::size_t(i)] = float(rng.uniform(0.0, 7.0));
      y[std::size_t(i)] = float(rng.uniform(0.0, 7.0));
    }
    Graph g = line_graph(x, rng);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) g.d[std::size_t(i) * n + j] = std::hypot(x[i] - x[j], y[i] - y[j]);
    std::vector<float> out(g.e.size());
    calibrate_edges(n, g.e.data(), g.d.data(), w.data(), out.data());
    const auto* p = reinterpret_cast<const unsigned char*>(out.data());
    for (std::size_t b = 0; b < out.size() * sizeof(float); ++b) h = (h ^ p[b]) * 1099511628211ull;
  }
  std::printf("hash %016llx\n", (unsigned long long)h);
  EXPECT_EQ(h, 0x97a32c280d1ce685ull);
}

}  // namespace
}  // namespace tp
