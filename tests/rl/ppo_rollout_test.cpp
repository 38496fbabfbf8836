// PPO's returns (GAE, advantage normalisation) on hand-computed cases, and the simulator's
// replay that lets a checkpoint restore environments mid-episode.
#include "train/ppo_rollout.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "sim/env.h"

namespace tp::train {
namespace {

TEST(Gae, MatchesTheRecursionWrittenOut) {
  // 3 steps, 2 envs (step-major); env 1's episode ends with step 1
  const float r[6] = {1.f, 0.5f, -0.2f, 10.f, 0.3f, 0.1f};
  const float v[6] = {0.4f, -0.1f, 0.2f, 0.6f, -0.3f, 0.0f};
  const uint8_t d[6] = {0, 0, 0, 1, 0, 0};
  const float last[2] = {0.7f, -0.5f};
  const float g = 0.9f, l = 0.8f;
  float adv[6], ret[6];
  compute_gae(r, v, d, last, 3, 2, g, l, adv, ret);
  // index t * 2 + e. env 0: t = 2, 1, 0
  const double a02 = 0.3 + g * 0.7 - (-0.3);
  const double a01 = -0.2 + g * (-0.3) - 0.2 + g * l * a02;
  const double a00 = 1.0 + g * 0.2 - 0.4 + g * l * a01;
  EXPECT_NEAR(adv[4], a02, 1e-6);
  EXPECT_NEAR(adv[2], a01, 1e-6);
  EXPECT_NEAR(adv[0], a00, 1e-6);
  // env 1: the terminal step 1 does not bootstrap, and step 0 sees only it
  const double a12 = 0.1 + g * (-0.5) - 0.0;
  const double a11 = 10.0 - 0.6;
  const double a10 = 0.5 + g * 0.6 - (-0.1) + g * l * a11;
  EXPECT_NEAR(adv[5], a12, 1e-6);
  EXPECT_NEAR(adv[3], a11, 1e-5);
  EXPECT_NEAR(adv[1], a10, 1e-5);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(ret[i], adv[i] + v[i], 1e-6);
}

TEST(Gae, NormalisationGivesZeroMeanUnitUnbiasedStd) {
  std::vector<float> a = {1.f, 2.f, 4.f, 8.f, -3.f};
  normalize_advantages(a.data(), a.size());
  double m = 0, ss = 0;
  for (float x : a) m += x;
  m /= a.size();
  for (float x : a) ss += (x - m) * (x - m);
  EXPECT_NEAR(m, 0.0, 1e-6);
  EXPECT_NEAR(std::sqrt(ss / (a.size() - 1)), 1.0, 1e-4);  // (std + 1e-5) in the denominator
  std::vector<float> one = {3.f};
  normalize_advantages(one.data(), 1);
  EXPECT_EQ(one[0], 0.f);
}

sim::EnvConfig small_env() {
  sim::EnvConfig c;
  c.apartment.min_size = 5.f;
  c.apartment.max_size = 6.f;
  c.apartment.min_rooms = 2;
  c.apartment.max_rooms = 3;
  c.robot.image_width = c.robot.image_height = 36;
  c.episodes_per_world = 2;
  c.noise.forward_sigma = 0.05f;  // the replay also repeats the actuation noise
  return c;
}

TEST(EnvReplay, RestoresAnEpisodeMidWayExactly) {
  sim::Env a, b;
  ASSERT_EQ(a.init(small_env(), 7, nullptr), TP_OK);
  ASSERT_EQ(b.init(small_env(), 7, nullptr), TP_OK);
  // a runs two episodes (a new world on the third), then 5 steps into episode 3
  const Action script[5] = {Action::Forward, Action::TurnLeft, Action::Forward, Action::TurnRight, Action::Forward};
  for (int e = 0; e < 3; ++e) ASSERT_EQ(a.reset(nullptr), TP_OK);
  for (Action x : script) a.step(x);
  ASSERT_EQ(a.episode(), 3);
  ASSERT_EQ(b.replay(3, script, 5, nullptr), TP_OK);
  EXPECT_EQ(b.episode(), 3);
  EXPECT_EQ(a.pose().x, b.pose().x);
  EXPECT_EQ(a.pose().y, b.pose().y);
  EXPECT_EQ(a.pose().yaw, b.pose().yaw);
  EXPECT_EQ(a.goal().x, b.goal().x);
  EXPECT_EQ(a.stats().steps, b.stats().steps);
  EXPECT_EQ(a.stats().path_length, b.stats().path_length);
  const int px = a.width() * a.height();
  EXPECT_TRUE(std::equal(a.depth(), a.depth() + px, b.depth()));
  // and both go on identically (noise stream included)
  for (int k = 0; k < 20; ++k) {
    const sim::StepResult ra = a.step(Action::Forward), rb = b.step(Action::Forward);
    EXPECT_EQ(ra.reward, rb.reward);
    EXPECT_EQ(a.pose().x, b.pose().x);
  }
  // a script that ends the episode early is refused
  const Action stop_first[2] = {Action::Stop, Action::Forward};
  ErrorDetail d;
  EXPECT_EQ(b.replay(1, stop_first, 2, &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(d.text).find("ended"), std::string::npos) << d.text;
  EXPECT_EQ(b.replay(-1, nullptr, 0, nullptr), TP_ERR_INVALID_ARGUMENT);
}

}  // namespace
}  // namespace tp::train
