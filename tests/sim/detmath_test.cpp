#include "sim/detmath.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tp::sim {
namespace {

TEST(DetMath, SinCosMatchLibmClosely) {
  double worst = 0;
  for (int k = -200000; k <= 200000; ++k) {
    const double x = double(k) * 1e-3;  // -200 .. 200 rad
    double s, c;
    det_sincos(x, &s, &c);
    worst = std::max({worst, std::abs(s - std::sin(x)), std::abs(c - std::cos(x))});
  }
  EXPECT_LT(worst, 1e-12);
  EXPECT_EQ(det_sin(0.0f), 0.0f);
  EXPECT_EQ(det_cos(0.0f), 1.0f);
  EXPECT_NEAR(det_sin(1.5707964f), 1.0f, 1e-7f);
}

}  // namespace
}  // namespace tp::sim
