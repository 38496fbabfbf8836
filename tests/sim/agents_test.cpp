#include "sim/agents.h"

#include <gtest/gtest.h>

#include <cmath>

#include "sim/throughput.h"

namespace tp::sim {
namespace {

TEST(Agents, ScriptLettersAndRandomWalk) {
  Action a;
  const char* letters = "FLRS";
  const Action expect[4] = {Action::Forward, Action::TurnLeft, Action::TurnRight, Action::Stop};
  for (int k = 0; k < 4; ++k) {
    ASSERT_TRUE(action_from_letter(letters[k], &a));
    EXPECT_EQ(a, expect[k]);
  }
  a = Action::Forward;
  EXPECT_FALSE(action_from_letter('X', &a));
  EXPECT_EQ(a, Action::Forward);
  Rng rng(1);
  int counts[kNumActions] = {0};
  for (int k = 0; k < 10000; ++k) counts[int(random_action(rng))]++;
  EXPECT_NEAR(counts[int(Action::Forward)], 6000, 300);
  EXPECT_NEAR(counts[int(Action::TurnLeft)], 2000, 200);
  EXPECT_NEAR(counts[int(Action::TurnRight)], 2000, 200);
  EXPECT_EQ(counts[int(Action::Stop)], 0);
}

TEST(Agents, DescendFieldTurnsTowardTheLowSide) {
  // distance to (9.5, 2.5) on 1 m cells: exact along the row of cell centres through the goal,
  // so from (5.5, 2.5) heading +x is the one best step
  DistanceField f;
  f.width = f.height = 10;
  f.resolution = 1.0f;
  f.dist.resize(100);
  for (int j = 0; j < 10; ++j)
    for (int i = 0; i < 10; ++i) f.dist[std::size_t(j * 10 + i)] = std::hypot(float(i) + 0.5f - 9.5f, float(j) + 0.5f - 2.5f);
  auto open = [](const Pose2& p, float yaw, float* x, float* y) {
    *x = p.x + 0.25f * std::cos(yaw);
    *y = p.y + 0.25f * std::sin(yaw);
    return true;
  };
  const float half_pi = 1.5707963f;
  EXPECT_EQ(descend_field(f, Pose2{5.5f, 2.5f, 0}, open), Action::Forward);
  EXPECT_EQ(descend_field(f, Pose2{5.5f, 2.5f, half_pi}, open), Action::TurnRight);
  EXPECT_EQ(descend_field(f, Pose2{5.5f, 2.5f, -half_pi}, open), Action::TurnLeft);
  // nothing allowed: keep the heading (forward)
  auto closed = [](const Pose2&, float, float*, float*) { return false; };
  EXPECT_EQ(descend_field(f, Pose2{5.5f, 2.5f, half_pi}, closed), Action::Forward);
  // the cone: 10 degrees off the best heading still descends by 98 % of its step, 40 degrees by
  // 77 %; the exact rule turns in both
  const float ten = 10.0f * half_pi / 90.0f;
  EXPECT_EQ(descend_field(f, Pose2{5.5f, 2.5f, ten}, open), Action::TurnRight);
  EXPECT_EQ(descend_field(f, Pose2{5.5f, 2.5f, ten}, open, 0.95f), Action::Forward);
  EXPECT_EQ(descend_field(f, Pose2{5.5f, 2.5f, -ten}, open, 0.95f), Action::Forward);
  EXPECT_EQ(descend_field(f, Pose2{5.5f, 2.5f, 4 * ten}, open, 0.95f), Action::TurnRight);
  EXPECT_EQ(descend_field(f, Pose2{5.5f, 2.5f, -4 * ten}, open, 0.95f), Action::TurnLeft);
  // no descent ahead (facing away): never forward, whatever the share
  EXPECT_NE(descend_field(f, Pose2{5.5f, 2.5f, 2 * half_pi}, open, 0.0f), Action::Forward);
}

TEST(Agents, OracleReachesThePointGoal) {
  EnvConfig c;
  Env env;
  ASSERT_EQ(env.init(c, 11, nullptr), TP_OK);
  StepResult r;
  do r = env.step(oracle_action(env));
  while (!r.done);
  EXPECT_TRUE(r.success);
  EXPECT_GT(env.stats().spl, 0.5f);
}

// The image-goal oracle reaches the goal place and, before its STOP, turns to the goal view's
// heading (within half a turn step), where its view is the goal view; the point-goal oracle
// STOPs on arrival whatever its heading.
TEST(Agents, ImageGoalOracleFacesTheGoalViewBeforeItStops) {
  for (uint64_t seed : {11u, 12u, 13u, 14u}) {
    EnvConfig c;
    c.task = Task::kImageGoal;
    Env env;
    ASSERT_EQ(env.init(c, seed, nullptr), TP_OK);
    StepResult r;
    Action last = Action::Forward;
    do r = env.step(last = oracle_action(env));
    while (!r.done);
    EXPECT_TRUE(r.success) << seed;
    EXPECT_EQ(last, Action::Stop);
    float d = env.goal().yaw - env.pose().yaw;
    d = std::atan2(std::sin(d), std::cos(d));
    EXPECT_LE(std::fabs(d), 0.5f * c.robot.turn_deg * 3.14159265f / 180.0f + 1e-4f) << seed;
  }
  // at the goal place facing the other way: the image-goal oracle turns, the point-goal one stops
  EnvConfig c;
  c.task = Task::kImageGoal;
  Env env;
  ASSERT_EQ(env.init(c, 11, nullptr), TP_OK);
  Pose2 away = env.goal();
  away.yaw += 3.0f;
  ASSERT_TRUE(env.set_pose(away));
  EXPECT_NE(oracle_action(env), Action::Stop);
  c.task = Task::kPointGoal;
  ASSERT_EQ(env.init(c, 11, nullptr), TP_OK);
  away = env.goal();
  away.yaw += 3.0f;
  ASSERT_TRUE(env.set_pose(away));
  EXPECT_EQ(oracle_action(env), Action::Stop);
}

TEST(Throughput, MeasuresAndRejectsBadOptions) {
  ThroughputOptions o;
  o.seconds = 0.2;
  Throughput t;
  ErrorDetail e;
  ASSERT_EQ(measure_throughput(o, &t, &e), TP_OK) << e.text;
  EXPECT_GT(t.frames_per_second, 0);
  EXPECT_GT(t.step_only_steps_per_second, 0);
  EXPECT_EQ(t.envs, 8);
  EXPECT_EQ(t.width, 64);
  o.threads = 0;
  EXPECT_EQ(measure_throughput(o, &t, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(t.envs, 8);  // unchanged
}

}  // namespace
}  // namespace tp::sim
