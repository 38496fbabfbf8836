// The learned explorer's plumbing (sim/policy_explorer.h) and the exploration evaluation that
// compares it with the frontier explorer and a random walk (sim/exploration_eval.h).
#include "sim/exploration_eval.h"

#include <gtest/gtest.h>

#include <cstring>

#include "models/model_test_util.h"
#include "sim/exploration_data.h"
#include "sim/learned_map.h"
#include "sim/policy_explorer.h"

namespace tp::sim {
namespace {

// A random exploration policy: the embedded shape with no goal vector.
struct ExplorationPolicy {
  PolicyConfig config = PolicyConfig::embedded();
  test::WeightImage image;
  std::unique_ptr<Policy> policy;
  explicit ExplorationPolicy(uint64_t seed, int goal_dim = 0) {
    config.goal_dim = goal_dim;
    EXPECT_TRUE(test::make_weights(config.spec(), seed, 0.05f, &image));
    EXPECT_EQ(Policy::load(image.file, &policy, nullptr), TP_OK);
  }
};

ExplorationEvalOptions small_eval(int threads) {
  ExplorationEvalOptions o;
  o.data.map.steps = 150;
  o.data.map.capacity = 12;
  o.worlds = 3;
  o.seed = 40;
  o.threads = threads;
  return o;
}

TEST(PolicyExplorer, WalksTheSameForASeedAndRefusesGoalPolicies) {
  const ExplorationPolicy p(1);
  NavWorld w;
  ErrorDetail d;
  ASSERT_EQ(make_nav_world(WorldSource(), 7, RobotSpec(), &w, &d), TP_OK) << d.text;
  Renderer renderer;
  ASSERT_EQ(renderer.configure(node_camera(RobotSpec(), p.config.image), &d), TP_OK) << d.text;
  MapBuildOptions o;
  o.steps = 60;
  o.edges = MapEdges::None;
  for (bool sample : {false, true}) {
    std::unique_ptr<PolicyExplorer> a, b;
    ASSERT_EQ(PolicyExplorer::create(*p.policy, sample, &a, &d), TP_OK) << d.text;
    ASSERT_EQ(PolicyExplorer::create(*p.policy, sample, &b, &d), TP_OK) << d.text;
    EXPECT_TRUE(a->needs_observation());
    BuiltMap ma, mb;
    ASSERT_EQ(build_map(w, *a, o, 3, &renderer, &ma, &d), TP_OK) << d.text;
    ASSERT_EQ(build_map(w, *b, o, 3, &renderer, &mb, &d), TP_OK) << d.text;
    ASSERT_EQ(ma.walk.size(), mb.walk.size());
    EXPECT_EQ(std::memcmp(ma.walk.data(), mb.walk.data(), ma.walk.size() * sizeof(Pose2)), 0) << "sample " << sample;
    // no renderer: refused, since the policy reads its view
    EXPECT_EQ(build_map(w, *a, o, 3, nullptr, &ma, &d), TP_ERR_NULL_ARGUMENT);
  }
  Pose2 pose{0, 0, 0};
  Action act;
  std::unique_ptr<PolicyExplorer> e;
  ASSERT_EQ(PolicyExplorer::create(*p.policy, false, &e, &d), TP_OK);
  std::vector<float> obs(std::size_t(4) * p.config.image * p.config.image, 0.5f);
  EXPECT_EQ(e->act(pose, obs.data(), &act, &d), TP_ERR_INVALID_ARGUMENT);  // before begin()
  Rng rng(1);
  e->begin(pose, &rng);
  EXPECT_EQ(e->act(pose, nullptr, &act, &d), TP_ERR_NULL_ARGUMENT);
  EXPECT_EQ(e->act(pose, obs.data(), &act, &d), TP_OK) << d.text;
  // a point-goal policy is not an explorer
  const ExplorationPolicy goal_policy(2, 3);
  EXPECT_EQ(PolicyExplorer::create(*goal_policy.policy, false, &e, &d), TP_ERR_UNSUPPORTED);
  EXPECT_NE(std::string(d.text).find("train-explore"), std::string::npos) << d.text;
}

TEST(ExplorationEval, EveryExplorerOnTheSameWorldsWhateverTheThreads) {
  const ExplorationPolicy p(1);
  ErrorDetail d;
  ExplorationEvaluation frontier, random, policy1, policy2, sampled;
  ASSERT_EQ(evaluate_explorer(ExplorerKind::Frontier, nullptr, small_eval(2), &frontier, &d), TP_OK) << d.text;
  ASSERT_EQ(evaluate_explorer(ExplorerKind::Random, nullptr, small_eval(1), &random, &d), TP_OK) << d.text;
  ASSERT_EQ(evaluate_explorer(ExplorerKind::Policy, p.policy.get(), small_eval(1), &policy1, &d), TP_OK) << d.text;
  ASSERT_EQ(evaluate_explorer(ExplorerKind::Policy, p.policy.get(), small_eval(2), &policy2, &d), TP_OK) << d.text;
  ASSERT_EQ(evaluate_explorer(ExplorerKind::PolicySampled, p.policy.get(), small_eval(2), &sampled, &d), TP_OK) << d.text;
  ASSERT_EQ(frontier.per_world.size(), 3u);
  ASSERT_EQ(policy1.per_world.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(policy1.per_world[i].coverage, policy2.per_world[i].coverage) << i;  // threads change nothing
    EXPECT_EQ(policy1.per_world[i].nodes, policy2.per_world[i].nodes) << i;
    for (const ExplorationEvaluation* e : {&frontier, &random, &policy1, &sampled}) {
      EXPECT_GT(e->per_world[i].coverage, 0.0f);
      EXPECT_LE(e->per_world[i].coverage, 1.0f);
      EXPECT_GE(e->per_world[i].nodes, 1);
    }
  }
  // the frontier explorer heads for what it has not seen: more than a random walk sees
  EXPECT_GT(frontier.coverage, random.coverage);
  double mean = 0;
  for (const ExploredWorld& w : frontier.per_world) mean += w.coverage / 3.0;
  EXPECT_NEAR(frontier.coverage, mean, 1e-6);
  // the same world and start as a data set's map of that seed: the frontier walk's coverage
  // there is the evaluation's
  ExplorationDataOptions data;
  data.map.steps = 150;
  data.map.capacity = 12;
  data::ExplorationWorld world;
  ASSERT_EQ(generate_exploration_world(WorldSource(), 40, 0, data, &world, &d), TP_OK) << d.text;
  EXPECT_EQ(world.coverage, frontier.per_world[0].coverage);
  EXPECT_EQ(int(world.n), frontier.per_world[0].nodes);
  int edges = 0;
  for (int i = 0; i < int(world.n); ++i)
    for (int j = i + 1; j < int(world.n); ++j) edges += world.edge(i, j) ? 1 : 0;
  EXPECT_EQ(edges, frontier.per_world[0].truth_edges);  // gen-data's E*
  ASSERT_EQ(generate_exploration_world(WorldSource(), 40, 0, data, &world, &d, p.policy.get()), TP_OK) << d.text;
  EXPECT_EQ(world.coverage, sampled.per_world[0].coverage);  // gen-data's learned explorer samples
}

TEST(ExplorationEval, RefusesMissingOrWrongPolicies) {
  ErrorDetail d;
  ExplorationEvaluation e;
  e.coverage = 7;
  EXPECT_EQ(evaluate_explorer(ExplorerKind::Policy, nullptr, small_eval(1), &e, &d), TP_ERR_NULL_ARGUMENT);
  const ExplorationPolicy goal_policy(2, 3);
  EXPECT_EQ(evaluate_explorer(ExplorerKind::PolicySampled, goal_policy.policy.get(), small_eval(1), &e, &d),
            TP_ERR_UNSUPPORTED);
  ExplorationEvalOptions o = small_eval(1);
  o.worlds = 0;
  EXPECT_EQ(evaluate_explorer(ExplorerKind::Frontier, nullptr, o, &e, &d), TP_ERR_INVALID_ARGUMENT);
  o = small_eval(1);
  o.data.map.steps = 0;
  EXPECT_EQ(evaluate_explorer(ExplorerKind::Frontier, nullptr, o, &e, &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(evaluate_explorer(ExplorerKind(9), nullptr, small_eval(1), &e, &d), TP_ERR_INVALID_ARGUMENT);
  const ExplorationPolicy p(1);
  o = small_eval(1);
  o.data.image = 48;  // the policy reads 64 x 64
  EXPECT_EQ(evaluate_explorer(ExplorerKind::Policy, p.policy.get(), o, &e, &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(e.coverage, 7);  // untouched
  EXPECT_EQ(evaluate_explorer(ExplorerKind::Frontier, nullptr, small_eval(1), nullptr, &d), TP_ERR_NULL_ARGUMENT);
  // a data set's world refuses a policy of another image size
  PolicyConfig c = PolicyConfig::embedded();
  c.goal_dim = 0;
  c.image = 48;
  test::WeightImage image;
  ASSERT_TRUE(test::make_weights(c.spec(), 3, 0.05f, &image));
  std::unique_ptr<Policy> small;
  ASSERT_EQ(Policy::load(image.file, &small, &d), TP_OK) << d.text;
  data::ExplorationWorld world;
  EXPECT_EQ(generate_exploration_world(WorldSource(), 40, 0, ExplorationDataOptions(), &world, &d, small.get()),
            TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(d.text).find("48 x 48"), std::string::npos) << d.text;
}

}  // namespace
}  // namespace tp::sim
