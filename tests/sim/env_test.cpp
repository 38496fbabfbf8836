#include "sim/env.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "topoplan/models/model_init.h"
#include "topoplan/models/observation.h"
#include "topoplan/models/policy.h"

namespace tp::sim {
namespace {

TEST(Env, PointGoalEpisodeRewardsAndSuccess) {
  EnvConfig c;
  Env env;
  ErrorDetail e;
  ASSERT_EQ(env.init(c, 7, &e), TP_OK) << e.text;
  const float d0 = env.geodesic_to_goal();
  EXPECT_GE(d0, c.goal_min_geodesic - 0.15f);
  EXPECT_LE(d0, c.goal_max_geodesic + 0.15f);
  Rng rng(1);
  for (int k = 0; k < 20; ++k) {
    const float before = env.geodesic_to_goal();
    const Action a = Action(rng.below(3));  // forward, left or right
    const StepResult r = env.step(a);
    EXPECT_NEAR(r.reward, before - env.geodesic_to_goal() - 0.01f, 1e-5f);
    EXPECT_FALSE(r.done);
  }
  // stand on the goal and STOP
  Pose2 g = env.goal();
  ASSERT_TRUE(env.set_pose(g));
  const StepResult r = env.step(Action::Stop);
  EXPECT_TRUE(r.done);
  EXPECT_TRUE(r.success);
  EXPECT_NEAR(r.reward, 10.0f - 0.01f, 1e-4f);
  EXPECT_TRUE(env.stats().success);
  EXPECT_GT(env.stats().spl, 0.0f);
  EXPECT_LE(env.stats().spl, 1.0f);
  EXPECT_TRUE(env.step(Action::Forward).done);  // finished until reset
  ASSERT_EQ(env.reset(&e), TP_OK);
  EXPECT_FALSE(env.done());
}

TEST(Env, StopAwayFromGoalFailsAndStepLimitEnds) {
  EnvConfig c;
  c.max_steps = 5;
  Env env;
  ASSERT_EQ(env.init(c, 8, nullptr), TP_OK);
  for (int k = 0; k < 4; ++k) EXPECT_FALSE(env.step(Action::TurnLeft).done);
  const StepResult r = env.step(Action::TurnLeft);
  EXPECT_TRUE(r.done);
  EXPECT_FALSE(r.success);
  ASSERT_EQ(env.reset(), TP_OK);
  const StepResult s = env.step(Action::Stop);  // start is >= 1 m away
  EXPECT_TRUE(s.done);
  EXPECT_FALSE(s.success);
  EXPECT_EQ(env.stats().spl, 0.0f);
}

TEST(Env, SameSeedSameEpisodesDifferentSeedsDiffer) {
  EnvConfig c;
  c.noise.forward_sigma = 0.1f;
  c.noise.turn_sigma_deg = 2.0f;
  Env a, b, d;
  ASSERT_EQ(a.init(c, 21, nullptr), TP_OK);
  ASSERT_EQ(b.init(c, 21, nullptr), TP_OK);
  ASSERT_EQ(d.init(c, 22, nullptr), TP_OK);
  EXPECT_NE(a.world().hash(), d.world().hash());
  Rng rng(4);
  for (int k = 0; k < 60; ++k) {
    const Action act = rng.below(4) == 0 ? Action::TurnLeft : Action::Forward;
    const StepResult ra = a.step(act), rb = b.step(act);
    ASSERT_EQ(ra.reward, rb.reward);
    ASSERT_EQ(std::memcmp(a.rgb(), b.rgb(), 64 * 64 * 3), 0);
    ASSERT_EQ(std::memcmp(a.depth(), b.depth(), 64 * 64 * 4), 0);
    if (ra.done) { ASSERT_EQ(a.reset(), TP_OK); ASSERT_EQ(b.reset(), TP_OK); }
  }
}

TEST(Env, ExplorationRewardsNewCells) {
  EnvConfig c;
  c.task = Task::kExploration;
  c.max_steps = 40;
  Env env;
  ASSERT_EQ(env.init(c, 3, nullptr), TP_OK);
  const int seen0 = env.coverage().seen_count();
  EXPECT_GT(seen0, 0);
  float total = 0;
  int prev = seen0;
  for (int k = 0; k < 40; ++k) {
    const StepResult r = env.step(k % 4 == 0 ? Action::Forward : Action::TurnLeft);
    EXPECT_NEAR(r.reward, 0.1f * float(env.coverage().seen_count() - prev), 1e-4f);
    prev = env.coverage().seen_count();
    total += r.reward;
    EXPECT_EQ(r.done, k == 39);
  }
  EXPECT_GT(total, 1.0f);
}

TEST(Env, ImageGoalViewsShowTheGoal) {
  EnvConfig c;
  c.task = Task::kImageGoal;
  c.image_goal_views = 4;
  Env env;
  ASSERT_EQ(env.init(c, 5, nullptr), TP_OK);
  Renderer r;
  ASSERT_EQ(r.configure(CameraSpec{}, nullptr), TP_OK);
  for (int v = 0; v < 4; ++v) {
    r.render(env.world(), env.goal().x, env.goal().y, env.goal().yaw + 2.0f * 3.14159265f * float(v) / 4.0f);
    EXPECT_EQ(std::memcmp(r.rgb(), env.goal_rgb(v), 64 * 64 * 3), 0) << v;
    EXPECT_EQ(std::memcmp(r.depth(), env.goal_depth(v), 64 * 64 * 4), 0) << v;
  }
  EXPECT_NE(std::memcmp(env.goal_rgb(0), env.goal_rgb(2), 64 * 64 * 3), 0);
}

// A random link classifier file of K features over `channels`-channel 64 x 64 views.
std::string write_link_file(const char* name, int channels, int K) {
  LinkConfig c;
  c.channels = channels;
  c.K = K;
  c.link_hidden = 8;
  WeightWriter w(ModelKind::LinkClassifier);
  EXPECT_EQ(init_weights(c.spec(), 3, &w, nullptr), TP_OK);
  const std::string path = std::string(::testing::TempDir()) + name;
  EXPECT_EQ(w.write(path), TP_OK);
  return path;
}

std::vector<float> encode_view(const LinkClassifier& model, const float* obs) {
  AlignedBuffer memory = allocate_aligned(model.workspace_bytes());
  Arena arena(memory.get(), model.workspace_bytes());
  std::vector<float> z(std::size_t(model.config().K));
  EXPECT_EQ(model.encode(obs, arena, GemmBackend::Eigen, z.data(), nullptr), TP_OK);
  return z;
}

// The image-goal task through a goal encoder: the policy reads its own view (4 channels) and
// [z_goal, z_view, |z_goal - z_view|, cos], z_goal the encoder's features of the goal view and z_view those of the
// current view (each checked against the encoder run on the packed view directly), kept up to
// date by every step and carried by a copy of the env.
TEST(Env, ImageGoalThroughAnEncoderReadsTheFeaturesOfBothViews) {
  const int K = 8;
  std::shared_ptr<const GoalEncoderFile> encoder;
  ErrorDetail e;
  ASSERT_EQ(load_goal_encoder(write_link_file("env_goal_encoder.tpw", 4, K), &encoder, &e), TP_OK) << e.text;
  EnvConfig c;
  c.task = Task::kImageGoal;
  c.goal_encoder = encoder;
  EXPECT_EQ(observation_channels(c), 4);
  EXPECT_EQ(task_goal_dim(c), 3 * K + 1);
  Env env;
  ASSERT_EQ(env.init(c, 5, &e), TP_OK) << e.text;
  const std::size_t pixels = 64 * 64;
  std::vector<float> obs(4 * pixels), goal_obs(4 * pixels), goal(std::size_t(3 * K + 1));
  pack_rgbd_observation(env.goal_rgb(0), env.goal_depth(0), 64, 64, goal_obs.data());
  const std::vector<float> z_goal = encode_view(*encoder->model, goal_obs.data());
  auto expect_features = [&](const char* where) {
    env.pack_policy_observation(obs.data());
    env.pack_goal(goal.data());
    const std::vector<float> z_view = encode_view(*encoder->model, obs.data());
    double dot = 0, gg = 0, vv = 0;
    for (int k = 0; k < K; ++k) {
      // the env's encoder runs on the default backend, the reference on Eigen: rounding apart
      EXPECT_NEAR(goal[std::size_t(k)], z_goal[std::size_t(k)], 1e-4f * (1 + std::fabs(z_goal[std::size_t(k)])))
          << where << " z_goal " << k;
      EXPECT_NEAR(goal[std::size_t(K + k)], z_view[std::size_t(k)], 1e-4f * (1 + std::fabs(z_view[std::size_t(k)])))
          << where << " z_view " << k;
      EXPECT_EQ(goal[std::size_t(2 * K + k)], std::fabs(goal[std::size_t(k)] - goal[std::size_t(K + k)])) << where;
      dot += double(z_goal[std::size_t(k)]) * z_view[std::size_t(k)];
      gg += double(z_goal[std::size_t(k)]) * z_goal[std::size_t(k)];
      vv += double(z_view[std::size_t(k)]) * z_view[std::size_t(k)];
    }
    EXPECT_NEAR(goal[std::size_t(3 * K)], dot / std::sqrt(gg * vv), 1e-4) << where;
    return z_view;
  };
  const std::vector<float> at_start = expect_features("start");
  EXPECT_LT(goal[std::size_t(3 * K)], 0.9999f);  // the start is not the goal place
  env.step(Action::TurnLeft);
  EXPECT_NE(expect_features("after a turn"), at_start);
  const Env copy = env;
  std::vector<float> copied(goal.size());
  copy.pack_goal(copied.data());
  env.pack_goal(goal.data());
  EXPECT_EQ(copied, goal);
  // at the goal place, facing as its view does: the two views and their features are the same
  ASSERT_TRUE(env.set_pose(env.goal()));
  expect_features("at the goal");
  EXPECT_NEAR(goal[std::size_t(3 * K)], 1.0f, 1e-5f);
  for (int k = 0; k < K; ++k) {
    EXPECT_EQ(goal[std::size_t(k)], goal[std::size_t(K + k)]);
    EXPECT_EQ(goal[std::size_t(2 * K + k)], 0.0f);
  }

  // a goal encoder belongs to the image-goal task, over RGB-D views of the policy's size
  EnvConfig point = c;
  point.task = Task::kPointGoal;
  EXPECT_EQ(validate(point, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(e.text).find("image-goal"), std::string::npos) << e.text;
  EnvConfig small = c;
  small.robot.image_width = small.robot.image_height = 48;
  EXPECT_EQ(Env().init(small, 5, &e), TP_ERR_UNSUPPORTED);
  std::shared_ptr<const GoalEncoderFile> rgb_only;
  EXPECT_EQ(load_goal_encoder(write_link_file("env_goal_encoder_rgb.tpw", 3, K), &rgb_only, &e), TP_ERR_UNSUPPORTED);
  EXPECT_EQ(rgb_only, nullptr);
  EXPECT_EQ(load_goal_encoder("/nonexistent/link.tpw", &rgb_only, &e), TP_ERR_IO);
}

TEST(Env, FloorplanWorldAndBadConfig) {
  EnvConfig c;
  c.floorplan = std::string(TOPOPLAN_SOURCE_DIR) + "/examples/floorplans/two_rooms.txt";
  c.goal_max_geodesic = 3.0f;
  Env env;
  ErrorDetail e;
  ASSERT_EQ(env.init(c, 1, &e), TP_OK) << e.text;
  EXPECT_EQ(env.world().grid.width, 36);
  EnvConfig bad;
  bad.max_steps = 0;
  EXPECT_EQ(env.init(bad, 1, &e), TP_ERR_INVALID_ARGUMENT);
  bad = EnvConfig{};
  bad.goal_min_geodesic = 6.0f;
  EXPECT_EQ(env.init(bad, 1, &e), TP_ERR_INVALID_ARGUMENT);
  bad = EnvConfig{};
  bad.floorplan = "/nonexistent.txt";
  EXPECT_EQ(env.init(bad, 1, &e), TP_ERR_IO);
}

TEST(BatchEnv, MatchesSequentialEnvsWithAutoReset) {
  EnvConfig c;
  c.max_steps = 15;
  c.episodes_per_world = 2;
  BatchEnv batch;
  ErrorDetail e;
  ASSERT_EQ(batch.init(c, 4, 2, 100, &e), TP_OK) << e.text;
  std::vector<Env> ref(4);
  for (int k = 0; k < 4; ++k) ASSERT_EQ(ref[size_t(k)].init(c, 100 + uint64_t(k), nullptr), TP_OK);
  Rng rng(9);
  std::vector<Action> acts(4);
  std::vector<StepResult> res(4);
  int dones = 0;
  for (int t = 0; t < 40; ++t) {
    for (auto& a : acts) a = Action(rng.below(3));  // forward, left or right
    batch.step(acts.data(), res.data());
    for (int k = 0; k < 4; ++k) {
      const StepResult r = ref[size_t(k)].step(acts[size_t(k)]);
      if (r.done) { ASSERT_EQ(ref[size_t(k)].reset(), TP_OK); ++dones; }
      ASSERT_EQ(r.reward, res[size_t(k)].reward);
      ASSERT_EQ(r.done, res[size_t(k)].done);
      ASSERT_EQ(std::memcmp(ref[size_t(k)].rgb(), batch.env(k).rgb(), 64 * 64 * 3), 0);
    }
  }
  EXPECT_EQ(dones, 8);  // 40 steps, 15-step episodes: 2 per env
  EXPECT_EQ(int(batch.take_finished().size()), dones);
  EXPECT_TRUE(batch.take_finished().empty());
  BatchEnv bad;
  EXPECT_EQ(bad.init(c, 0, 1, 1, &e), TP_ERR_INVALID_ARGUMENT);
}

TEST(Env, SplIsOneDefinition) {
  EXPECT_EQ(spl(false, 3.0f, 3.0f), 0.0f);
  EXPECT_EQ(spl(true, 3.0f, 6.0f), 0.5f);
  EXPECT_EQ(spl(true, 3.0f, 2.0f), 1.0f);  // driven less than the geodesic (cell rounding): capped at 1
}

}  // namespace
}  // namespace tp::sim
