#include "sim/edge_noise.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tp::sim {
namespace {

// the same Rng advanced by one normal draw
bool same_after_one_normal(const Rng& used, uint64_t seed) {
  Rng ref(seed);
  ref.normal();
  uint64_t a[4], b[4];
  used.get_state(a);
  ref.get_state(b);
  return std::equal(a, a + 4, b);
}

TEST(EdgeNoise, EveryBranchDrawsExactlyOneNormal) {
  for (int branch = 0; branch < 3; ++branch) {
    Rng rng(42);
    const bool truth = branch == 0;
    const float d = branch == 2 ? 5.0f : 2.0f;
    noisy_edge_probability(truth, d, 0.3f, 4.0f, 0.08f, rng);
    EXPECT_TRUE(same_after_one_normal(rng, 42)) << "branch " << branch;
  }
}

TEST(EdgeNoise, WithoutNoiseTheMeansOfTheModel) {
  Rng rng(1);
  const float r = 4.0f;
  // true edge: 0.92 - 0.30 d/r - 0.45 exp(-c/0.35)
  EXPECT_NEAR(noisy_edge_probability(true, 2.0f, 0.35f, r, 0.0f, rng), 0.92f - 0.15f - 0.45f * std::exp(-1.0f), 1e-6f);
  // a far clearance: the distance term only
  EXPECT_NEAR(noisy_edge_probability(true, 0.0f, 100.0f, r, 0.0f, rng), 0.92f, 1e-6f);
  // blocked in range: 0.06 + 0.55 exp(-c/0.35); a wall crossing far from any door stays low
  EXPECT_NEAR(noisy_edge_probability(false, 2.0f, 0.0f, r, 0.0f, rng), 0.61f, 1e-6f);
  EXPECT_NEAR(noisy_edge_probability(false, 2.0f, 100.0f, r, 0.0f, rng), 0.06f, 1e-6f);
  // out of range: 0.02
  EXPECT_NEAR(noisy_edge_probability(false, 4.0f, 0.0f, r, 0.0f, rng), 0.02f, 1e-7f);
}

TEST(EdgeNoise, ClippedToTheOpenUnitInterval) {
  Rng rng(3);
  for (int k = 0; k < 2000; ++k) {
    const float p = noisy_edge_probability(k % 2 == 0, float(k % 7), 0.05f * float(k % 5), 4.0f, 1.0f, rng);
    EXPECT_GE(p, 0.01f);
    EXPECT_LE(p, 0.99f);
  }
}

TEST(EdgeNoise, OutOfRangeNoiseIsNonNegativeAndSmall) {
  Rng rng(5);
  for (int k = 0; k < 1000; ++k) {
    const float p = noisy_edge_probability(false, 6.0f, 0.0f, 4.0f, 0.08f, rng);
    EXPECT_GE(p, 0.02f);
    EXPECT_LT(p, 0.2f);
  }
}

TEST(EdgeNoise, SameSeedSameBits) {
  Rng a(9), b(9);
  for (int k = 0; k < 100; ++k) {
    const float pa = noisy_edge_probability(k % 3 == 0, 0.05f * float(k), 0.01f * float(k), 4.0f, 0.08f, a);
    const float pb = noisy_edge_probability(k % 3 == 0, 0.05f * float(k), 0.01f * float(k), 4.0f, 0.08f, b);
    EXPECT_EQ(pa, pb);
  }
}

}  // namespace
}  // namespace tp::sim
