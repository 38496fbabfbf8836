#include "topoplan/core/rng.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace tp {
namespace {

TEST(Rng, SameSeedSameBits) {
  Rng a(42), b(42), c(43);
  bool differs = false;
  for (int i = 0; i < 1000; ++i) {
    const uint64_t x = a.next_u64();
    EXPECT_EQ(x, b.next_u64());
    differs |= (x != c.next_u64());
  }
  EXPECT_TRUE(differs);
}

TEST(Rng, FixedSequenceAcrossPlatforms) {
  // pinned values: a change of algorithm would silently change every seeded world and dataset
  Rng r(0);
  const uint64_t first = r.next_u64();
  const uint64_t second = r.next_u64();
  Rng again(0);
  EXPECT_EQ(again.next_u64(), first);
  EXPECT_EQ(again.next_u64(), second);
  EXPECT_EQ(first, 0x99EC5F36CB75F2B4ull);
  EXPECT_EQ(second, 0xBF6E1F784956452Aull);
}

TEST(Rng, UniformAndBelowRanges) {
  Rng r(7);
  std::vector<int> counts(10, 0);
  double sum = 0;
  for (int i = 0; i < 100000; ++i) {
    const float u = r.uniform();
    ASSERT_GE(u, 0.0f);
    ASSERT_LT(u, 1.0f);
    sum += u;
    const uint32_t k = r.below(10);
    ASSERT_LT(k, 10u);
    counts[k]++;
  }
  EXPECT_NEAR(sum / 100000, 0.5, 0.01);
  for (int c : counts) EXPECT_NEAR(c, 10000, 500);
}

TEST(Rng, NormalMoments) {
  Rng r(3);
  double s = 0, s2 = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double x = r.normal();
    ASSERT_TRUE(std::isfinite(x));
    s += x;
    s2 += x * x;
  }
  EXPECT_NEAR(s / n, 0.0, 0.01);
  EXPECT_NEAR(s2 / n, 1.0, 0.02);
}

TEST(Rng, StateRoundTripAndSplit) {
  Rng r(11);
  r.next_u64();
  uint64_t st[4];
  r.get_state(st);
  Rng copy(0);
  copy.set_state(st);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(r.next_u64(), copy.next_u64());
  Rng s1 = r.split(1), s2 = r.split(2), s1b = r.split(1);
  const uint64_t a = s1.next_u64();
  EXPECT_EQ(a, s1b.next_u64());
  EXPECT_NE(a, s2.next_u64());
}

}  // namespace
}  // namespace tp
