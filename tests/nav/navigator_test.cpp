// Navigator and local controllers: hand-made maps driven by a perfect "teleport" controller,
// the symbolic and neural planners (plan caching, seeded sampling), failure outcomes, bad input,
// no allocation per step, and the pursuit controller in a simulator world (when sim is built).
#include "topoplan/nav/navigator.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "common/alloc_counter.h"
#include "models/model_test_util.h"

#if defined(TOPOPLAN_NAV_WITH_SIM)
#include "sim/ground_truth.h"
#include "sim/robot.h"
#include "sim/world.h"
#endif

namespace tp {
namespace {

constexpr float kPi = 3.14159265358979f;

// Teleports: answers Forward while away from the goal; the test loop then puts the robot on
// the goal. STOP once there.
class TeleportController : public LocalController {
 public:
  void reset() override { resets++; }
  Status act(const NodePose& pose, float gx, float gy, const float*, Action* a, ErrorDetail*) override {
    *a = (std::hypot(gx - pose.x, gy - pose.y) < 1e-4f) ? Action::Stop : Action::Forward;
    return TP_OK;
  }
  int resets = 0;
};

// Always the same action.
class FixedController : public LocalController {
 public:
  explicit FixedController(Action a) : a_(a) {}
  void reset() override {}
  Status act(const NodePose&, float, float, const float*, Action* a, ErrorDetail*) override {
    *a = a_;
    return TP_OK;
  }

 private:
  Action a_;
};

// A map of n nodes on a line 1 m apart (x = i), E = p between neighbours.
void line_map(TopoMap* map, int n, float p = 0.9f) {
  std::vector<NodePose> poses(static_cast<std::size_t>(n));
  std::vector<float> e(std::size_t(n) * n, 0.0f);
  for (int i = 0; i < n; ++i) {
    poses[std::size_t(i)].x = float(i);
    e[std::size_t(i) * n + i] = 1.0f;
    if (i + 1 < n) e[std::size_t(i) * n + i + 1] = e[std::size_t(i + 1) * n + i] = p;
  }
  ASSERT_EQ(map->assign(n, poses.data(), nullptr, e.data(), nullptr), TP_OK);
}

// Runs an episode with teleporting; returns the waypoints in order and the last step.
NavStep run_teleport(Navigator& nav, NodePose pose, std::vector<int>* waypoints, int max_calls = 1000) {
  NavStep s;
  for (int k = 0; k < max_calls; ++k) {
    EXPECT_EQ(nav.step(pose, nullptr, &s, nullptr), TP_OK);
    if (s.done) break;
    if (waypoints && (waypoints->empty() || waypoints->back() != s.next_node)) waypoints->push_back(s.next_node);
    if (s.action == Action::Forward) {
      pose.x = s.goal_x;
      pose.y = s.goal_y;
    }
  }
  return s;
}

// A small random planner (no visual features) as a test::WeightImage + model + state.
struct SmallPlanner {
  test::WeightImage image;
  std::unique_ptr<PlannerGnn> model;
  std::unique_ptr<PlannerState> state;
  explicit SmallPlanner(int N = 8, uint64_t seed = 1, float scale = 0.3f) {
    PlannerConfig c;
    c.N = N;
    c.use_visual = false;
    c.K = 0;
    c.M = c.H = c.R = 16;
    c.steps = 2;
    EXPECT_TRUE(test::make_weights(c.spec(), seed, scale, &image));
    EXPECT_EQ(PlannerGnn::load(image.file, &model, nullptr), TP_OK);
    EXPECT_EQ(PlannerState::create(*model, ExecOptions{GemmBackend::Eigen, 1}, &state, nullptr), TP_OK);
  }
};

// A random embedded-size local policy as a test::WeightImage + model, its controllers and a
// random observation.
struct SmallPolicy {
  PolicyConfig config = PolicyConfig::embedded();
  test::WeightImage image;
  std::unique_ptr<Policy> policy;
  SmallPolicy(uint64_t seed, float scale) {
    EXPECT_TRUE(test::make_weights(config.spec(), seed, scale, &image));
    EXPECT_EQ(Policy::load(image.file, &policy, nullptr), TP_OK);
  }
  std::unique_ptr<PolicyController> controller() const {
    std::unique_ptr<PolicyController> c;
    EXPECT_EQ(PolicyController::create(*policy, GemmBackend::Eigen, &c, nullptr), TP_OK);
    return c;
  }
  std::vector<float> observation(uint64_t seed) const {
    std::vector<float> obs(std::size_t(config.channels) * config.image * config.image);
    Rng rng(seed);
    for (float& v : obs) v = rng.uniform();
    return obs;
  }
};

TEST(Navigator, TeleportFollowsTheChainToTheTarget) {
  TopoMap map(8, 0);
  line_map(&map, 5);
  NavigatorOptions o;
  o.plan.planner = PlannerKind::CustomCost;
  o.success_radius = 0.0f;  // the controller's STOP at the target ends the episode
  std::unique_ptr<Navigator> nav;
  ASSERT_EQ(Navigator::create(map, o, nullptr, nullptr, &nav, nullptr), TP_OK);
  TeleportController ctl;
  ASSERT_EQ(nav->begin(4, ctl, nullptr), TP_OK);
  EXPECT_EQ(ctl.resets, 1);
  std::vector<int> wp;
  const NavStep s = run_teleport(*nav, NodePose{0.1f, 0.0f, 0.0f}, &wp);
  EXPECT_TRUE(s.done);
  EXPECT_EQ(s.outcome, NavOutcome::Arrived);
  // nearest node 0 -> first waypoint 1, then 2, 3, 4
  EXPECT_EQ(wp, (std::vector<int>{1, 2, 3, 4}));
  EXPECT_EQ(nav->steps(), 5);  // four moves and the STOP
  EXPECT_EQ(nav->plans_computed(), 1);  // one Dijkstra answers every node
  EXPECT_TRUE(nav->done());
}

TEST(Navigator, SuccessRadiusStopsNearTheTarget) {
  TopoMap map(8, 0);
  line_map(&map, 3);
  NavigatorOptions o;
  o.success_radius = 0.5f;
  std::unique_ptr<Navigator> nav;
  ASSERT_EQ(Navigator::create(map, o, nullptr, nullptr, &nav, nullptr), TP_OK);
  FixedController ctl(Action::Forward);
  ASSERT_EQ(nav->begin(2, ctl, nullptr), TP_OK);
  NavStep s;
  ASSERT_EQ(nav->step(NodePose{1.6f, 0.0f, 0.0f}, nullptr, &s, nullptr), TP_OK);
  EXPECT_TRUE(s.done);
  EXPECT_EQ(s.outcome, NavOutcome::Arrived);
  EXPECT_EQ(s.action, Action::Stop);
  // a finished episode refuses further steps
  EXPECT_EQ(nav->step(NodePose{1.6f, 0.0f, 0.0f}, nullptr, &s, nullptr), TP_ERR_INVALID_ARGUMENT);
}

TEST(Navigator, CustomCostAvoidsAnImprobableShortcut) {
  // 0 -> 3 directly (2 m, E = 0.05) or 0 -> 1 -> 2 -> 3 (about 3.2 m, E = 0.95)
  TopoMap map(8, 0);
  const NodePose poses[4] = {{0, 0, 0}, {0.6f, 1.0f, 0}, {1.4f, 1.0f, 0}, {2, 0, 0}};
  float e[16] = {0};
  auto set = [&](int i, int j, float p) { e[i * 4 + j] = e[j * 4 + i] = p; };
  set(0, 3, 0.05f);
  set(0, 1, 0.95f);
  set(1, 2, 0.95f);
  set(2, 3, 0.95f);
  ASSERT_EQ(map.assign(4, poses, nullptr, e, nullptr), TP_OK);
  for (float lambda : {0.0f, 2.0f}) {
    NavigatorOptions o;
    o.plan.lambda = lambda;
    o.success_radius = 0.0f;
    std::unique_ptr<Navigator> nav;
    ASSERT_EQ(Navigator::create(map, o, nullptr, nullptr, &nav, nullptr), TP_OK);
    TeleportController ctl;
    ASSERT_EQ(nav->begin(3, ctl, nullptr), TP_OK);
    std::vector<int> wp;
    EXPECT_EQ(run_teleport(*nav, poses[0], &wp).outcome, NavOutcome::Arrived);
    if (lambda == 0.0f) {
      EXPECT_EQ(wp, (std::vector<int>{3}));  // pure distance takes the shortcut
    } else {
      EXPECT_EQ(wp, (std::vector<int>{1, 2, 3}));
    }
    int path[8], len = 0;
    ASSERT_EQ(nav->planned_path(0, path, 8, &len, nullptr), TP_OK);
    EXPECT_EQ(len, int(wp.size()) + 1);
  }
}

TEST(Navigator, ThresholdPlannerReportsNoPath) {
  TopoMap map(8, 0);
  line_map(&map, 4, 0.3f);  // every edge below the threshold
  NavigatorOptions o;
  o.plan.planner = PlannerKind::Threshold;
  o.plan.threshold = 0.5f;
  std::unique_ptr<Navigator> nav;
  ASSERT_EQ(Navigator::create(map, o, nullptr, nullptr, &nav, nullptr), TP_OK);
  TeleportController ctl;
  ASSERT_EQ(nav->begin(3, ctl, nullptr), TP_OK);
  NavStep s;
  ASSERT_EQ(nav->step(NodePose{0, 0, 0}, nullptr, &s, nullptr), TP_OK);
  EXPECT_TRUE(s.done);
  EXPECT_EQ(s.outcome, NavOutcome::NoPath);
  int path[8], len = 7;
  EXPECT_EQ(nav->planned_path(0, path, 8, &len, nullptr), TP_ERR_NO_PATH);
}

TEST(Navigator, ControllerThatNeverMovesIsStuck) {
  TopoMap map(8, 0);
  line_map(&map, 4);
  std::unique_ptr<Navigator> nav;
  ASSERT_EQ(Navigator::create(map, NavigatorOptions(), nullptr, nullptr, &nav, nullptr), TP_OK);
  FixedController ctl(Action::Stop);
  ASSERT_EQ(nav->begin(3, ctl, nullptr), TP_OK);
  NavStep s;
  ASSERT_EQ(nav->step(NodePose{0, 0, 0}, nullptr, &s, nullptr), TP_OK);
  EXPECT_TRUE(s.done);
  EXPECT_EQ(s.outcome, NavOutcome::Stuck);
}

TEST(Navigator, AStopFarFromTheWaypointDoesNotAdvanceThePlan) {
  // a controller that STOPs at once, 0.1 m or 1 m short of every waypoint
  TopoMap map(8, 0);
  line_map(&map, 4);
  for (float shortfall : {0.1f, 1.0f}) {
    NavigatorOptions o;
    o.success_radius = 0.0f;
    std::unique_ptr<Navigator> nav;
    ASSERT_EQ(Navigator::create(map, o, nullptr, nullptr, &nav, nullptr), TP_OK);
    FixedController ctl(Action::Stop);
    ASSERT_EQ(nav->begin(1, ctl, nullptr), TP_OK);
    NavStep s;
    ASSERT_EQ(nav->step(NodePose{1.0f - shortfall, 0, 0}, nullptr, &s, nullptr), TP_OK);
    EXPECT_TRUE(s.done);
    // within arrival_radius (0.5 m) the STOP at the target counts, 1 m short it does not
    EXPECT_EQ(s.outcome, shortfall < 0.5f ? NavOutcome::Arrived : NavOutcome::Stuck) << shortfall;
  }
  NavigatorOptions bad;
  bad.arrival_radius = -1.0f;
  std::unique_ptr<Navigator> nav;
  EXPECT_EQ(Navigator::create(map, bad, nullptr, nullptr, &nav, nullptr), TP_ERR_INVALID_ARGUMENT);
}

TEST(Navigator, ReplansEveryMStepsAndStopsAtMaxSteps) {
  TopoMap map(8, 0);
  line_map(&map, 4);
  NavigatorOptions o;
  o.replan_steps = 3;
  o.max_steps = 10;
  std::unique_ptr<Navigator> nav;
  ASSERT_EQ(Navigator::create(map, o, nullptr, nullptr, &nav, nullptr), TP_OK);
  FixedController ctl(Action::TurnLeft);
  ASSERT_EQ(nav->begin(3, ctl, nullptr), TP_OK);
  NavStep s;
  int replanned = 0, calls = 0;
  while (true) {
    ASSERT_EQ(nav->step(NodePose{0, 0, 0}, nullptr, &s, nullptr), TP_OK);
    ++calls;
    if (s.done) break;
    EXPECT_EQ(s.action, Action::TurnLeft);
    replanned += s.replanned ? 1 : 0;
  }
  EXPECT_EQ(s.outcome, NavOutcome::MaxSteps);
  EXPECT_EQ(nav->steps(), 10);
  EXPECT_EQ(calls, 11);
  EXPECT_EQ(replanned, 4);  // steps 1, 4, 7, 10
  EXPECT_EQ(nav->replans(), 4);
}

TEST(Navigator, BadInputGetsSpecificStatusesAndChangesNothing) {
  TopoMap map(8, 0);
  line_map(&map, 4);
  std::unique_ptr<Navigator> nav;
  NavigatorOptions bad;
  bad.replan_steps = 0;
  EXPECT_EQ(Navigator::create(map, bad, nullptr, nullptr, &nav, nullptr), TP_ERR_INVALID_ARGUMENT);
  bad = NavigatorOptions();
  bad.plan.sample = true;  // symbolic plans cannot be sampled
  EXPECT_EQ(Navigator::create(map, bad, nullptr, nullptr, &nav, nullptr), TP_ERR_INVALID_ARGUMENT);
  bad = NavigatorOptions();
  bad.plan.lambda = NAN;
  EXPECT_EQ(Navigator::create(map, bad, nullptr, nullptr, &nav, nullptr), TP_ERR_INVALID_ARGUMENT);
  bad = NavigatorOptions();
  bad.plan.planner = PlannerKind::Neural;
  ErrorDetail d;
  EXPECT_EQ(Navigator::create(map, bad, nullptr, nullptr, &nav, &d), TP_ERR_NULL_ARGUMENT);
  EXPECT_NE(std::string(d.text).find("planner"), std::string::npos);
  EXPECT_EQ(nav, nullptr);

  ASSERT_EQ(Navigator::create(map, NavigatorOptions(), nullptr, nullptr, &nav, nullptr), TP_OK);
  TeleportController ctl;
  NavStep s;
  EXPECT_EQ(nav->step(NodePose{0, 0, 0}, nullptr, &s, nullptr), TP_ERR_INVALID_ARGUMENT);  // before begin
  EXPECT_EQ(nav->begin(4, ctl, &d), TP_ERR_OUT_OF_RANGE);
  EXPECT_EQ(nav->begin(-1, ctl, &d), TP_ERR_OUT_OF_RANGE);
  EXPECT_EQ(ctl.resets, 0);  // a refused begin touches nothing
  ASSERT_EQ(nav->begin(3, ctl, nullptr), TP_OK);
  ASSERT_EQ(nav->step(NodePose{0, 0, 0}, nullptr, &s, nullptr), TP_OK);
  const int steps = nav->steps(), replans = nav->replans();
  EXPECT_EQ(nav->step(NodePose{NAN, 0, 0}, nullptr, &s, &d), TP_ERR_NOT_FINITE);
  EXPECT_EQ(nav->step(NodePose{0, INFINITY, 0}, nullptr, &s, &d), TP_ERR_NOT_FINITE);
  EXPECT_EQ(nav->step(NodePose{0, 0, NAN}, nullptr, &s, &d), TP_ERR_NOT_FINITE);
  EXPECT_EQ(nav->step(NodePose{0, 0, 0}, nullptr, nullptr, &d), TP_ERR_NULL_ARGUMENT);
  EXPECT_EQ(nav->steps(), steps);
  EXPECT_EQ(nav->replans(), replans);
  // the episode continues as if the bad calls never happened
  std::vector<int> wp;
  EXPECT_EQ(run_teleport(*nav, NodePose{1, 0, 0}, &wp).outcome, NavOutcome::Arrived);
  int path[2], len = 0;
  EXPECT_EQ(nav->planned_path(9, path, 2, &len, nullptr), TP_ERR_OUT_OF_RANGE);
  EXPECT_EQ(nav->planned_path(0, path, 2, &len, nullptr), TP_ERR_BUFFER_TOO_SMALL);

  TopoMap empty(8, 0);
  std::unique_ptr<Navigator> nav2;
  ASSERT_EQ(Navigator::create(empty, NavigatorOptions(), nullptr, nullptr, &nav2, nullptr), TP_OK);
  EXPECT_EQ(nav2->begin(0, ctl, nullptr), TP_ERR_EMPTY_MAP);
}

TEST(Navigator, TargetFromFeaturesFollowsMapChanges) {
  TopoMap map(8, 2);
  const NodePose poses[3] = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  const float feats[6] = {1, 0, 0.5f, 1, 1, 1};
  const float e[9] = {1, 0.9f, 0, 0.9f, 1, 0.9f, 0, 0.9f, 1};
  ASSERT_EQ(map.assign(3, poses, feats, e, nullptr), TP_OK);
  std::unique_ptr<Navigator> nav;
  NavigatorOptions o;
  o.max_target_views = 1;
  ASSERT_EQ(Navigator::create(map, o, nullptr, nullptr, &nav, nullptr), TP_OK);
  TeleportController ctl;
  const float goal[4] = {0, 1, 0, 1};
  EXPECT_EQ(nav->begin_features(goal, 2, ctl, nullptr), TP_ERR_CAPACITY);
  EXPECT_EQ(nav->begin_features(nullptr, 1, ctl, nullptr), TP_ERR_NULL_ARGUMENT);
  ASSERT_EQ(nav->begin_features(goal, 1, ctl, nullptr), TP_OK);
  EXPECT_EQ(nav->target(), 1);
  // a new node that matches better becomes the target at the next step
  const float better[2] = {0, 1};
  const float to[3] = {0, 0, 0.9f};
  int slot = -1;
  ASSERT_EQ(map.insert(NodePose{3, 0, 0}, better, to, to, &slot, nullptr), TP_OK);
  NavStep s;
  ASSERT_EQ(nav->step(NodePose{0, 0, 0}, nullptr, &s, nullptr), TP_OK);
  EXPECT_EQ(s.target_node, 3);
  EXPECT_EQ(nav->target(), 3);
}

TEST(Navigator, NeuralPlannerRunsOneNetworkPassPerMapVersionAndTarget) {
  SmallPlanner p;
  TopoMap map(8, 0);
  line_map(&map, 6);
  NavigatorOptions o;
  o.plan.planner = PlannerKind::Neural;
  o.replan_steps = 1;  // plan at every step: the cache must answer
  o.max_steps = 30;
  std::unique_ptr<Navigator> nav;
  ASSERT_EQ(Navigator::create(map, o, p.model.get(), p.state.get(), &nav, nullptr), TP_OK);
  FixedController ctl(Action::TurnRight);
  ASSERT_EQ(nav->begin(5, ctl, nullptr), TP_OK);
  NavStep s;
  for (int k = 0; k < 20; ++k) ASSERT_EQ(nav->step(NodePose{float(k % 5), 0, 0}, nullptr, &s, nullptr), TP_OK);
  EXPECT_GE(nav->replans(), 20);
  EXPECT_EQ(nav->plans_computed(), 1);
  ASSERT_NE(nav->plan_probabilities(), nullptr);
  // rows of A are distributions
  for (int i = 0; i < 6; ++i) {
    float sum = 0;
    for (int j = 0; j < 6; ++j) sum += nav->plan_probabilities()[i * 6 + j];
    EXPECT_NEAR(sum, 1.0f, 1e-4f);
  }
  // a map edit: one more pass, then cached again
  ASSERT_EQ(map.set_edge(0, 1, 0.5f, true, nullptr), TP_OK);
  for (int k = 0; k < 3; ++k) ASSERT_EQ(nav->step(NodePose{0, 0, 0}, nullptr, &s, nullptr), TP_OK);
  EXPECT_EQ(nav->plans_computed(), 2);
  // a new target: one more pass
  ASSERT_EQ(nav->begin(2, ctl, nullptr), TP_OK);
  for (int k = 0; k < 3; ++k) ASSERT_EQ(nav->step(NodePose{0, 0, 0}, nullptr, &s, nullptr), TP_OK);
  EXPECT_EQ(nav->plans_computed(), 3);
}

TEST(Navigator, NeuralStateOfAnotherModelIsRefused) {
  SmallPlanner a(8, 1), b(8, 2), big(4, 3);
  TopoMap map(8, 0);
  line_map(&map, 4);
  NavigatorOptions o;
  o.plan.planner = PlannerKind::Neural;
  std::unique_ptr<Navigator> nav;
  EXPECT_EQ(Navigator::create(map, o, a.model.get(), b.state.get(), &nav, nullptr), TP_ERR_STATE_MISMATCH);
  // map capacity 8 above the planner's N = 4
  EXPECT_EQ(Navigator::create(map, o, big.model.get(), big.state.get(), &nav, nullptr), TP_ERR_CAPACITY);
}

std::vector<int> sampled_waypoints(SmallPlanner& p, const TopoMap& map, uint64_t seed) {
  NavigatorOptions o;
  o.plan.planner = PlannerKind::Neural;
  o.plan.sample = true;
  o.seed = seed;
  o.replan_steps = 1;
  o.max_steps = 40;
  std::unique_ptr<Navigator> nav;
  EXPECT_EQ(Navigator::create(map, o, p.model.get(), p.state.get(), &nav, nullptr), TP_OK);
  FixedController ctl(Action::TurnLeft);
  EXPECT_EQ(nav->begin(7, ctl, nullptr), TP_OK);
  std::vector<int> out;
  NavStep s;
  for (int k = 0; k < 40; ++k) {
    EXPECT_EQ(nav->step(NodePose{0, 0, 0}, nullptr, &s, nullptr), TP_OK);
    out.push_back(s.next_node);
  }
  return out;
}

TEST(Navigator, SamplingIsDeterministicForASeed) {
  SmallPlanner p(8, 5, 0.05f);  // small weights: a flat A, so samples vary
  TopoMap map(8, 0);
  line_map(&map, 8);
  const std::vector<int> a = sampled_waypoints(p, map, 11);
  const std::vector<int> b = sampled_waypoints(p, map, 11);
  const std::vector<int> c = sampled_waypoints(p, map, 12);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  // more than one distinct waypoint from the same node: it really samples
  std::vector<int> sorted = a;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_GT(std::unique(sorted.begin(), sorted.end()) - sorted.begin(), 2);
  // argmax (no sampling) always picks the same waypoint from node 0
  NavigatorOptions o;
  o.plan.planner = PlannerKind::Neural;
  o.replan_steps = 1;
  std::unique_ptr<Navigator> nav;
  ASSERT_EQ(Navigator::create(map, o, p.model.get(), p.state.get(), &nav, nullptr), TP_OK);
  FixedController ctl(Action::TurnLeft);
  ASSERT_EQ(nav->begin(7, ctl, nullptr), TP_OK);
  NavStep s;
  ASSERT_EQ(nav->step(NodePose{0, 0, 0}, nullptr, &s, nullptr), TP_OK);
  const int first = s.next_node;
  for (int k = 0; k < 10; ++k) {
    ASSERT_EQ(nav->step(NodePose{0, 0, 0}, nullptr, &s, nullptr), TP_OK);
    EXPECT_EQ(s.next_node, first);
  }
}

TEST(Navigator, StepsDoNotAllocate) {
  if (!test::allocation_counting_available()) GTEST_SKIP() << "allocation counting is unavailable under AddressSanitizer";
  SmallPlanner p;
  TopoMap map(8, 0);
  line_map(&map, 6);
  for (PlannerKind planner : {PlannerKind::CustomCost, PlannerKind::Threshold, PlannerKind::Neural}) {
    NavigatorOptions o;
    o.plan.planner = planner;
    o.replan_steps = 2;
    o.success_radius = 0.0f;
    std::unique_ptr<Navigator> nav;
    ASSERT_EQ(Navigator::create(map, o, p.model.get(), p.state.get(), &nav, nullptr), TP_OK);
    TeleportController ctl;
    const long before = test::allocations();
    ASSERT_EQ(nav->begin(5, ctl, nullptr), TP_OK);
    NodePose pose{0, 0, 0};
    NavStep s;
    for (int k = 0; k < 20 && !s.done; ++k) {
      ASSERT_EQ(nav->step(pose, nullptr, &s, nullptr), TP_OK);
      if (s.action == Action::Forward) pose = NodePose{s.goal_x, s.goal_y, 0};
      ASSERT_EQ(map.set_edge(0, 1, 0.9f, true, nullptr), TP_OK);  // new version: re-plan
    }
    EXPECT_EQ(test::allocations(), before) << planner_kind_name(planner);
  }
}

TEST(Navigator, PlannerNamesRoundTrip) {
  for (PlannerKind p : {PlannerKind::Neural, PlannerKind::Threshold, PlannerKind::CustomCost, PlannerKind::BellmanFord}) {
    PlannerKind back;
    ASSERT_TRUE(parse_planner_kind(planner_kind_name(p), &back));
    EXPECT_EQ(back, p);
  }
  PlannerKind x;
  EXPECT_FALSE(parse_planner_kind("dijkstra", &x));
  EXPECT_STREQ(nav_outcome_name(NavOutcome::Stuck), "stuck");
}

// Drives 0.25 m straight toward the point-goal per Forward (the test loop moves it), STOP within
// 0.2 m: a kinematic robot without obstacles.
class StepController : public LocalController {
 public:
  void reset() override {}
  Status act(const NodePose& pose, float gx, float gy, const float*, Action* a, ErrorDetail*) override {
    *a = std::hypot(gx - pose.x, gy - pose.y) <= 0.2f ? Action::Stop : Action::Forward;
    return TP_OK;
  }
};

NavStep run_stepping(Navigator& nav, NodePose pose, std::vector<NodePose>* trail, int max_calls = 2000) {
  NavStep s;
  for (int k = 0; k < max_calls; ++k) {
    EXPECT_EQ(nav.step(pose, nullptr, &s, nullptr), TP_OK);
    if (s.done) break;
    if (s.action == Action::Forward) {
      const float dx = s.goal_x - pose.x, dy = s.goal_y - pose.y, d = std::hypot(dx, dy);
      const float t = std::min(1.0f, 0.25f / d);
      pose.x += t * dx;
      pose.y += t * dy;
    }
    if (trail) trail->push_back(pose);
  }
  return s;
}

TEST(Navigator, KeepWaypointStopsTheOscillationBetweenTwoNodes) {
  // A (0) -> B (1) is the plan; C (2) lies next to the middle of the edge and reaches B only
  // through A, so an m-step re-plan from C sends the robot back to A, again and again
  TopoMap map(8, 0);
  const NodePose poses[3] = {{0, 0, 0}, {4, 0, 0}, {2.5f, 0.3f, 0}};
  float e[9] = {0};
  e[0 * 3 + 1] = e[1 * 3 + 0] = 0.9f;
  e[0 * 3 + 2] = e[2 * 3 + 0] = 0.9f;
  ASSERT_EQ(map.assign(3, poses, nullptr, e, nullptr), TP_OK);
  for (bool keep : {false, true}) {
    NavigatorOptions o;
    o.keep_waypoint = keep;
    o.max_steps = 200;
    std::unique_ptr<Navigator> nav;
    ASSERT_EQ(Navigator::create(map, o, nullptr, nullptr, &nav, nullptr), TP_OK);
    StepController ctl;
    ASSERT_EQ(nav->begin(1, ctl, nullptr), TP_OK);
    const NavStep s = run_stepping(*nav, poses[0], nullptr);
    EXPECT_EQ(s.outcome, keep ? NavOutcome::Arrived : NavOutcome::MaxSteps) << "keep_waypoint " << keep;
    if (keep) {
      EXPECT_LE(nav->steps(), 18);  // 16 moves and the STOP
    }
  }
}

TEST(Navigator, KeepWaypointDoesNotCutTheCornerAtAnUnreachedWaypoint) {
  // 0 -> 1 -> 2 around a corner at node 1; an m-step re-plan 0.5 m before node 1 finds node 1
  // nearest, and its next hop would send the robot diagonally across the corner
  TopoMap map(8, 0);
  const NodePose poses[3] = {{0, 0, 0}, {3, 0, 0}, {3, 3, 0}};
  float e[9] = {0};
  e[0 * 3 + 1] = e[1 * 3 + 0] = 0.9f;
  e[1 * 3 + 2] = e[2 * 3 + 1] = 0.9f;
  ASSERT_EQ(map.assign(3, poses, nullptr, e, nullptr), TP_OK);
  for (bool keep : {false, true}) {
    NavigatorOptions o;
    o.keep_waypoint = keep;
    std::unique_ptr<Navigator> nav;
    ASSERT_EQ(Navigator::create(map, o, nullptr, nullptr, &nav, nullptr), TP_OK);
    StepController ctl;
    ASSERT_EQ(nav->begin(2, ctl, nullptr), TP_OK);
    std::vector<NodePose> trail;
    EXPECT_EQ(run_stepping(*nav, poses[0], &trail).outcome, NavOutcome::Arrived);
    float closest = 1e9f;
    for (const NodePose& p : trail) closest = std::min(closest, std::hypot(p.x - 3.0f, p.y));
    if (keep) {
      EXPECT_LE(closest, 0.2f);
    } else {
      EXPECT_GT(closest, 0.3f);  // the paper's rule turns toward node 2 from 0.5 m before node 1
    }
  }
}

TEST(Navigator, NodeFilterChoosesTheCurrentNode) {
  TopoMap map(8, 0);
  line_map(&map, 3);
  std::unique_ptr<Navigator> nav;
  ASSERT_EQ(Navigator::create(map, NavigatorOptions(), nullptr, nullptr, &nav, nullptr), TP_OK);
  int node = -1;
  ASSERT_EQ(nav->localize(NodePose{0.1f, 0, 0}, &node, nullptr), TP_OK);
  EXPECT_EQ(node, 0);
  auto not_zero = [](const NodePose&, const NodePose& q) { return q.x != 0.0f; };
  nav->set_node_filter(not_zero);
  ASSERT_EQ(nav->localize(NodePose{0.1f, 0, 0}, &node, nullptr), TP_OK);
  EXPECT_EQ(node, 1);
  auto none = [](const NodePose&, const NodePose&) { return false; };
  nav->set_node_filter(none);
  ASSERT_EQ(nav->localize(NodePose{0.1f, 0, 0}, &node, nullptr), TP_OK);
  EXPECT_EQ(node, 0);  // nothing accepted: the plain nearest node
  EXPECT_EQ(nav->localize(NodePose{NAN, 0, 0}, &node, nullptr), TP_ERR_NOT_FINITE);
  nav->set_node_filter(Navigator::NodeFilter());
  ASSERT_EQ(nav->localize(NodePose{1.9f, 0, 0}, &node, nullptr), TP_OK);
  EXPECT_EQ(node, 2);
}

// The navigator's network input is the map's n x n block with E_ii = 0 (no self-edges, as in
// training), as probabilities, or as adjacency for a ground-truth-input planner.
TEST(Navigator, NeuralInputIsTheMapWithoutSelfEdges) {
  for (bool gt_input : {false, true}) {
    PlannerConfig c;
    c.N = 8;
    c.use_visual = false;
    c.K = 0;
    c.M = c.H = c.R = 16;
    c.steps = 2;
    c.input_probabilities = !gt_input;
    c.input_adjacency = gt_input;
    test::WeightImage image;
    ASSERT_TRUE(test::make_weights(c.spec(), 9, 0.3f, &image));
    std::unique_ptr<PlannerGnn> model;
    ASSERT_EQ(PlannerGnn::load(image.file, &model, nullptr), TP_OK);
    std::unique_ptr<PlannerState> state;
    ASSERT_EQ(PlannerState::create(*model, ExecOptions{GemmBackend::Eigen, 1}, &state, nullptr), TP_OK);
    TopoMap map(8, 0);
    line_map(&map, 5, 0.7f);
    NavigatorOptions o;
    o.plan.planner = PlannerKind::Neural;
    std::unique_ptr<Navigator> nav;
    FixedController ctl(Action::TurnLeft);
    NavStep s;
    if (gt_input) {
      // a planner that reads ground truth only is refused on a map not declared ground truth
      ASSERT_EQ(Navigator::create(map, o, model.get(), state.get(), &nav, nullptr), TP_OK);
      ASSERT_EQ(nav->begin(4, ctl, nullptr), TP_OK);
      EXPECT_EQ(nav->step(NodePose{0, 0, 0}, nullptr, &s, nullptr), TP_ERR_MODEL_INPUT);
      o.plan.use_ground_truth = true;  // the map's E is E*
    }
    ASSERT_EQ(Navigator::create(map, o, model.get(), state.get(), &nav, nullptr), TP_OK);
    ASSERT_EQ(nav->begin(4, ctl, nullptr), TP_OK);
    ASSERT_EQ(nav->step(NodePose{0, 0, 0}, nullptr, &s, nullptr), TP_OK);
    // the same pass by hand
    const int n = 5;
    std::vector<float> e(std::size_t(n) * n), d(std::size_t(n) * n), ref(std::size_t(n) * n);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        e[std::size_t(i) * n + j] = i == j ? 0.0f : map.probability(i, j);
        d[std::size_t(i) * n + j] = map.distance(i, j);
      }
    PlannerInput in;
    in.num_nodes = n;
    in.probabilities = gt_input ? nullptr : e.data();
    in.adjacency = gt_input ? e.data() : nullptr;
    in.distances = d.data();
    in.target = 4;
    ASSERT_EQ(model->forward(in, *state, ref.data(), nullptr, nullptr), TP_OK);
    for (int k = 0; k < n * n; ++k) ASSERT_EQ(nav->plan_probabilities()[k], ref[std::size_t(k)]) << k;
    // and not the same as with self-edges
    for (int i = 0; i < n; ++i) e[std::size_t(i) * n + i] = 1.0f;
    ASSERT_EQ(model->forward(in, *state, ref.data(), nullptr, nullptr), TP_OK);
    float diff = 0;
    for (int k = 0; k < n * n; ++k) diff = std::max(diff, std::abs(nav->plan_probabilities()[k] - ref[std::size_t(k)]));
    EXPECT_GT(diff, 1e-6f);
  }
}

// ---- controllers -------------------------------------------------------------------------------

TEST(PointGoal, VectorInTheRobotFrame) {
  float g[3];
  point_goal_vector(NodePose{1, 1, kPi / 2}, 1, 3, g);  // straight ahead, 2 m
  EXPECT_NEAR(g[0], 2.0f, 1e-6f);
  EXPECT_NEAR(g[1], 1.0f, 1e-6f);
  EXPECT_NEAR(g[2], 0.0f, 1e-6f);
  point_goal_vector(NodePose{0, 0, 0}, 0, -1, g);  // to the right: bearing -90 degrees
  EXPECT_NEAR(g[1], 0.0f, 1e-6f);
  EXPECT_NEAR(g[2], -1.0f, 1e-6f);
  point_goal_vector(NodePose{0, 0, 3.0f}, 0, 0, g);  // on the goal
  EXPECT_EQ(g[0], 0.0f);
}

TEST(PursuitController, TurnsTowardTheGoalThenDrivesAndStops) {
  PursuitController c;
  Action a;
  ASSERT_EQ(c.act(NodePose{0, 0, 0}, 2, 0, nullptr, &a, nullptr), TP_OK);
  EXPECT_EQ(a, Action::Forward);
  ASSERT_EQ(c.act(NodePose{0, 0, 0}, 0, 2, nullptr, &a, nullptr), TP_OK);
  EXPECT_EQ(a, Action::TurnLeft);
  ASSERT_EQ(c.act(NodePose{0, 0, 0}, 0, -2, nullptr, &a, nullptr), TP_OK);
  EXPECT_EQ(a, Action::TurnRight);
  ASSERT_EQ(c.act(NodePose{0, 0, 0}, 2 * std::cos(0.07f), 2 * std::sin(0.07f), nullptr, &a, nullptr), TP_OK);
  EXPECT_EQ(a, Action::Forward);  // 4 degrees off: within half a turn step
  ASSERT_EQ(c.act(NodePose{0, 0, 0}, 2 * std::cos(0.12f), 2 * std::sin(0.12f), nullptr, &a, nullptr), TP_OK);
  EXPECT_EQ(a, Action::TurnLeft);  // 7 degrees off
  ASSERT_EQ(c.act(NodePose{0, 0, 2.0f}, 0.1f, -0.1f, nullptr, &a, nullptr), TP_OK);
  EXPECT_EQ(a, Action::Stop);
  EXPECT_EQ(c.act(NodePose{0, 0, 0}, NAN, 0, nullptr, &a, nullptr), TP_ERR_NOT_FINITE);
  EXPECT_EQ(c.act(NodePose{0, 0, 0}, 1, 0, nullptr, nullptr, nullptr), TP_ERR_NULL_ARGUMENT);
}

TEST(PolicyController, ArgmaxOfThePolicyWithTheRobotFrameGoal) {
  const SmallPolicy sp(3, 0.05f);
  const PolicyConfig& c = sp.config;
  const Policy* policy = sp.policy.get();
  std::unique_ptr<PolicyController> ctl = sp.controller();
  ASSERT_TRUE(ctl);
  std::vector<float> obs = sp.observation(4);
  // the same two steps by hand
  AlignedBuffer mem = allocate_aligned(policy->workspace_bytes());
  Arena arena(mem.get(), policy->workspace_bytes());
  std::vector<float> h(std::size_t(c.hidden), 0.0f);
  const NodePose pose{0.5f, -1.0f, 0.3f};
  float goal[3];
  point_goal_vector(pose, 2.0f, 1.0f, goal);
  for (int k = 0; k < 2; ++k) {
    PolicyOutput ref;
    ASSERT_EQ(policy->step(obs.data(), goal, h.data(), arena, GemmBackend::Eigen, &ref, nullptr), TP_OK);
    Action a;
    ASSERT_EQ(ctl->act(pose, 2.0f, 1.0f, obs.data(), &a, nullptr), TP_OK);
    int best = 0;
    for (int i = 1; i < kNumActions; ++i)
      if (ref.logits[i] > ref.logits[best]) best = i;
    EXPECT_EQ(int(a), best);
    for (int i = 0; i < kNumActions; ++i) EXPECT_NEAR(ctl->last_output().logits[i], ref.logits[i], 1e-5f);
    for (int i = 0; i < c.hidden; ++i) ASSERT_NEAR(ctl->hidden()[i], h[std::size_t(i)], 1e-5f);
  }
  ctl->reset();
  for (int i = 0; i < c.hidden; ++i) ASSERT_EQ(ctl->hidden()[i], 0.0f);
  Action a;
  EXPECT_EQ(ctl->act(pose, 2.0f, 1.0f, nullptr, &a, nullptr), TP_ERR_NULL_ARGUMENT);
  obs[7] = NAN;
  EXPECT_EQ(ctl->act(pose, 2.0f, 1.0f, obs.data(), &a, nullptr), TP_ERR_NOT_FINITE);
  for (int i = 0; i < c.hidden; ++i) ASSERT_EQ(ctl->hidden()[i], 0.0f);  // unchanged by the bad call

  PolicyConfig explore = PolicyConfig::embedded();
  explore.goal_dim = 0;
  test::WeightImage img2;
  ASSERT_TRUE(test::make_weights(explore.spec(), 3, 0.05f, &img2));
  std::unique_ptr<Policy> p2;
  ASSERT_EQ(Policy::load(img2.file, &p2, nullptr), TP_OK);
  std::unique_ptr<PolicyController> ctl2;
  EXPECT_EQ(PolicyController::create(*p2, GemmBackend::Eigen, &ctl2, nullptr), TP_ERR_INVALID_ARGUMENT);
}

// The inverse CDF of softmax(logits): equal logits split [0, 1) in quarters; a dominant logit
// takes (almost) all of it; huge logits do not overflow (max-shifted).
TEST(PolicySampling, InverseCdfOfTheSoftmax) {
  PolicyOutput o{{0, 0, 0, 0}, 0};
  EXPECT_EQ(sampled_action(o, 0.0), Action(0));
  EXPECT_EQ(sampled_action(o, 0.24), Action(0));
  EXPECT_EQ(sampled_action(o, 0.26), Action(1));
  EXPECT_EQ(sampled_action(o, 0.74), Action(2));
  EXPECT_EQ(sampled_action(o, 0.76), Action(3));
  EXPECT_EQ(sampled_action(o, 0.999999), Action(3));
  PolicyOutput big{{1000.f, 990.f, 0, 0}, 0};
  EXPECT_EQ(sampled_action(big, 0.9999), Action(0));  // p(1) = e^-10 = 4.5e-5
  EXPECT_EQ(sampled_action(big, 0.99999), Action(1));
}

// With sampling on, the controller draws its actions from the policy's softmax with a stream it
// is seeded with; the same seed replays, reset() keeps the sampling. Beyond the STOP gate the
// draw is from the other three actions; with the gate off it is the network's own.
TEST(PolicyController, SamplesTheSoftmaxWithItsSeed) {
  const SmallPolicy sp(5, 0.3f);
  const PolicyConfig& c = sp.config;
  const Policy* policy = sp.policy.get();
  std::unique_ptr<PolicyController> ctl = sp.controller();
  ASSERT_TRUE(ctl);
  EXPECT_FALSE(ctl->sampling());
  EXPECT_EQ(ctl->stop_gate(), kStopGateMetres);
  EXPECT_FALSE(ctl->set_stop_gate(-0.1f));
  EXPECT_FALSE(ctl->set_stop_gate(std::nanf("")));
  EXPECT_EQ(ctl->stop_gate(), kStopGateMetres);  // refused values change nothing
  ctl->set_sampling(true);
  const std::vector<float> obs = sp.observation(8);
  AlignedBuffer mem = allocate_aligned(policy->workspace_bytes());
  Arena arena(mem.get(), policy->workspace_bytes());
  std::vector<float> h(std::size_t(c.hidden), 0.0f);
  const NodePose pose{0.0f, 0.0f, 0.0f};
  float goal[3];
  point_goal_vector(pose, 1.0f, 0.0f, goal);
  ctl->seed(42);
  Rng draws(42);
  std::vector<Action> first;
  for (int k = 0; k < 40; ++k) {
    PolicyOutput ref;
    ASSERT_EQ(policy->step(obs.data(), goal, h.data(), arena, GemmBackend::Eigen, &ref, nullptr), TP_OK);
    Action a;
    ASSERT_EQ(ctl->act(pose, 1.0f, 0.0f, obs.data(), &a, nullptr), TP_OK);
    // the goal is 1 m away: beyond the STOP gate, so the draw is from the other three actions
    EXPECT_EQ(a, controller_action(ref, goal, kStopGateMetres, true, draws.uniform_double())) << k;
    EXPECT_NE(a, Action::Stop);
    first.push_back(a);
  }
  ctl->reset();
  ctl->seed(42);
  EXPECT_TRUE(ctl->sampling());
  for (int k = 0; k < 40; ++k) {
    Action a;
    ASSERT_EQ(ctl->act(pose, 1.0f, 0.0f, obs.data(), &a, nullptr), TP_OK);
    ASSERT_EQ(a, first[std::size_t(k)]) << k;
  }
  // with the gate off, the network's own draws: sampled_action's, STOP included
  ASSERT_TRUE(ctl->set_stop_gate(0.0f));
  ctl->reset();
  ctl->seed(42);
  std::fill(h.begin(), h.end(), 0.0f);
  Rng again(42);
  int differs_from_argmax = 0;
  for (int k = 0; k < 40; ++k) {
    PolicyOutput ref;
    ASSERT_EQ(policy->step(obs.data(), goal, h.data(), arena, GemmBackend::Eigen, &ref, nullptr), TP_OK);
    Action a;
    ASSERT_EQ(ctl->act(pose, 1.0f, 0.0f, obs.data(), &a, nullptr), TP_OK);
    EXPECT_EQ(a, sampled_action(ref, again.uniform_double())) << k;
    differs_from_argmax += a != greedy_action(ref);
  }
  EXPECT_GT(differs_from_argmax, 0);  // not the argmax in disguise
}

// The recurrent state belongs to one point-goal: when the goal moves, the step runs from a zero
// state (the same output as a fresh controller's first step toward the new goal); the same goal
// carries the state on; with fresh_per_goal off the state carries across goals; a failed call
// with a moved goal changes nothing.
TEST(PolicyController, StateStartsAfreshWhenTheGoalMoves) {
  const SmallPolicy sp(6, 0.2f);
  const PolicyConfig& c = sp.config;
  std::unique_ptr<PolicyController> a = sp.controller(), fresh = sp.controller(), carry = sp.controller();
  ASSERT_TRUE(a && fresh && carry);
  EXPECT_TRUE(a->fresh_per_goal());  // the default
  carry->set_fresh_per_goal(false);
  const std::vector<float> obs = sp.observation(9);
  const NodePose pose{0.2f, 0.1f, 0.4f};
  Action act;
  for (int k = 0; k < 3; ++k) {
    ASSERT_EQ(a->act(pose, 2.0f, 0.0f, obs.data(), &act, nullptr), TP_OK);
    ASSERT_EQ(carry->act(pose, 2.0f, 0.0f, obs.data(), &act, nullptr), TP_OK);
  }
  const std::vector<float> before(a->hidden(), a->hidden() + c.hidden);
  bool nonzero = false;
  for (float v : before) nonzero = nonzero || v != 0.0f;
  ASSERT_TRUE(nonzero);
  // a failed call toward a moved goal leaves the state as it was
  std::vector<float> bad = obs;
  bad[3] = NAN;
  EXPECT_EQ(a->act(pose, -1.0f, 1.5f, bad.data(), &act, nullptr), TP_ERR_NOT_FINITE);
  for (int i = 0; i < c.hidden; ++i) ASSERT_EQ(a->hidden()[i], before[std::size_t(i)]);
  // the goal moves: a's step equals a fresh controller's first step toward it
  ASSERT_EQ(a->act(pose, -1.0f, 1.5f, obs.data(), &act, nullptr), TP_OK);
  ASSERT_EQ(fresh->act(pose, -1.0f, 1.5f, obs.data(), &act, nullptr), TP_OK);
  ASSERT_EQ(carry->act(pose, -1.0f, 1.5f, obs.data(), &act, nullptr), TP_OK);
  int differs = 0;
  for (int i = 0; i < c.hidden; ++i) {
    ASSERT_EQ(a->hidden()[i], fresh->hidden()[i]) << i;
    differs += carry->hidden()[i] != fresh->hidden()[i];
  }
  EXPECT_GT(differs, 0);  // carried across the goal change, the state is another
  for (int k = 0; k < kNumActions; ++k) EXPECT_EQ(a->last_output().logits[k], fresh->last_output().logits[k]);
  // the same goal again: the state runs on (not reset)
  ASSERT_EQ(a->act(pose, -1.0f, 1.5f, obs.data(), &act, nullptr), TP_OK);
  std::unique_ptr<PolicyController> once = sp.controller();
  ASSERT_TRUE(once);
  ASSERT_EQ(once->act(pose, -1.0f, 1.5f, obs.data(), &act, nullptr), TP_OK);
  differs = 0;
  for (int i = 0; i < c.hidden; ++i) differs += a->hidden()[i] != once->hidden()[i];
  EXPECT_GT(differs, 0);
}

#if defined(TOPOPLAN_NAV_WITH_SIM)
// Pursuit + navigator drive the simulator's robot around a wall: an 8 x 6 m room split by a
// wall with a gap at its top; nodes on both sides and in the gap.
TEST(NavigatorSim, PursuitReachesTheTargetAroundAWall) {
  sim::Grid g;
  g.resize(80, 60, 0.1f);
  for (int j = 0; j < 60; ++j)
    for (int i = 0; i < 80; ++i)
      if (i == 0 || j == 0 || i == 79 || j == 59 || (i == 40 && j < 45)) g.kind[std::size_t(g.index(i, j))] = sim::kWall;
  std::vector<uint8_t> blocked;
  sim::inflate(g, 0.1f, &blocked);
  const NodePose nodes[5] = {{2, 1, 0}, {2.5f, 5, 0}, {4.05f, 5.2f, 0}, {5.5f, 5, 0}, {6, 1, 0}};
  float e[25] = {0};
  auto set = [&](int i, int j, float p) { e[i * 5 + j] = e[j * 5 + i] = p; };
  for (int i = 0; i < 4; ++i) set(i, i + 1, 0.9f);
  set(0, 4, 0.01f);  // through the wall: an improbable shortcut
  TopoMap map(8, 0);
  ASSERT_EQ(map.assign(5, nodes, nullptr, e, nullptr), TP_OK);
  NavigatorOptions o;
  o.plan.lambda = 3.0f;  // 0-1-2-3-4 costs about 12.4, the shortcut 4 + 3 * 4.6
  std::unique_ptr<Navigator> nav;
  ASSERT_EQ(Navigator::create(map, o, nullptr, nullptr, &nav, nullptr), TP_OK);
  PursuitController ctl;
  ASSERT_EQ(nav->begin(4, ctl, nullptr), TP_OK);
  sim::RobotSpec robot;
  sim::Pose2 pose{1.5f, 1.0f, 0.0f};
  NavStep s;
  int collisions = 0;
  while (true) {
    ASSERT_EQ(nav->step(NodePose{pose.x, pose.y, pose.yaw}, nullptr, &s, nullptr), TP_OK);
    if (s.done) break;
    collisions += sim::apply_action(g, blocked, robot, sim::ActuationNoise(), nullptr, s.action, &pose).collided;
  }
  EXPECT_EQ(s.outcome, NavOutcome::Arrived);
  EXPECT_LT(std::hypot(pose.x - 6.0f, pose.y - 1.0f), 0.2f + 1e-4f);
  EXPECT_EQ(collisions, 0);
  EXPECT_LT(nav->steps(), 150);  // about 13 m of driving at 0.25 m per step plus turns
  // with lambda = 0 the pure-distance plan takes the wrong shortcut and never gets through
  o.plan.lambda = 0.0f;
  o.max_steps = 100;
  ASSERT_EQ(Navigator::create(map, o, nullptr, nullptr, &nav, nullptr), TP_OK);
  ASSERT_EQ(nav->begin(4, ctl, nullptr), TP_OK);
  pose = sim::Pose2{1.5f, 1.0f, 0.0f};
  while (true) {
    ASSERT_EQ(nav->step(NodePose{pose.x, pose.y, pose.yaw}, nullptr, &s, nullptr), TP_OK);
    if (s.done) break;
    sim::apply_action(g, blocked, robot, sim::ActuationNoise(), nullptr, s.action, &pose);
  }
  EXPECT_EQ(s.outcome, NavOutcome::MaxSteps);
  EXPECT_LT(pose.x, 4.0f);
}
#endif

}  // namespace
}  // namespace tp
