#include "train/optim.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace tp::train {
namespace {

TEST(Optim, AdamMatchesTheClosedFormFirstSteps) {
  // PyTorch Adam: after one step every coordinate moves by lr * sign(g) (bias-corrected)
  AdamConfig c;
  c.lr = 0.1f;
  c.weight_decay = 0.f;
  Adam adam(3, c);
  std::vector<float> p = {1.f, -2.f, 0.5f}, g = {0.3f, -4.f, 0.f};
  adam.step(p.data(), g.data(), c.lr);
  EXPECT_NEAR(p[0], 0.9f, 1e-6);
  EXPECT_NEAR(p[1], -1.9f, 1e-6);
  EXPECT_NEAR(p[2], 0.5f, 1e-6);
  // second step by hand
  const double m = 0.9 * 0.1 * 0.3 + 0.1 * 0.3, v = 0.999 * 0.001 * 0.09 + 0.001 * 0.09;
  const double mh = m / (1 - 0.81), vh = v / (1 - 0.999 * 0.999);
  const double expect = 0.9 - 0.1 * mh / (std::sqrt(vh) + 1e-8);
  adam.step(p.data(), g.data(), c.lr);
  EXPECT_NEAR(p[0], expect, 1e-5);
  EXPECT_EQ(adam.steps(), 2);
}

TEST(Optim, WeightDecayAndAmsgrad) {
  AdamConfig c;
  c.lr = 0.01f;
  c.weight_decay = 0.5f;
  c.amsgrad = true;
  Adam adam(1, c);
  std::vector<float> p = {2.f}, g = {0.f};
  adam.step(p.data(), g.data(), c.lr);
  EXPECT_NEAR(p[0], 1.99f, 1e-6);  // the decay alone is a gradient of +1
  // amsgrad keeps the max of v: a later small gradient moves less than plain Adam would
  c.weight_decay = 0.f;
  AdamConfig plain = c;
  plain.amsgrad = false;
  Adam a2(1, plain), a3(1, c);
  std::vector<float> q2 = {0.f}, q3 = {0.f};
  std::vector<float> big = {10.f}, small = {0.01f};
  a2.step(q2.data(), big.data(), 0.01f);
  a3.step(q3.data(), big.data(), 0.01f);
  for (int k = 0; k < 2000; ++k) {
    a2.step(q2.data(), small.data(), 0.01f);
    a3.step(q3.data(), small.data(), 0.01f);
  }
  EXPECT_GT(q3[0], q2[0]);  // moved down less
  EXPECT_GE(a3.vmax()[0], a3.v()[0]);
}

TEST(Optim, ClipGradNorm) {
  std::vector<float> g = {3.f, 4.f};
  EXPECT_NEAR(clip_grad_norm(g.data(), 2, 2.0), 5.0, 1e-9);
  EXPECT_NEAR(std::sqrt(g[0] * g[0] + g[1] * g[1]), 2.0, 1e-5);
  std::vector<float> s = {0.3f, 0.4f};
  clip_grad_norm(s.data(), 2, 2.0);
  EXPECT_EQ(s[0], 0.3f);  // below the bound: untouched
}

TEST(Optim, StepLr) {
  StepLr s{1e-3f, 120, 0.1f};
  EXPECT_FLOAT_EQ(s.at(0), 1e-3f);
  EXPECT_FLOAT_EQ(s.at(119), 1e-3f);
  EXPECT_NEAR(s.at(120), 1e-4f, 1e-10);
  EXPECT_NEAR(s.at(250), 1e-5f, 1e-10);
}

}  // namespace
}  // namespace tp::train
