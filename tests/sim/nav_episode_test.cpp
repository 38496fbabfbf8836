#include "sim/nav_episode.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tp::sim {
namespace {

struct Mapped {
  NavWorld world;
  BuiltMap map;
};

void mapped(uint64_t seed, Mapped* m) {
  ErrorDetail e;
  ASSERT_EQ(make_nav_world(WorldSource(), seed, RobotSpec(), &m->world, &e), TP_OK) << e.text;
  FrontierExplorer ex(m->world);
  MapBuildOptions o;
  o.capacity = 24;
  o.steps = 600;
  ASSERT_EQ(build_map(m->world, ex, o, seed, nullptr, &m->map, &e), TP_OK) << e.text;
}

std::vector<NavEpisode> episodes(Mapped& m, int count, uint64_t seed) {
  EpisodeSampling s;
  s.count = count;
  return sample_nav_episodes(m.world, m.map, s, seed);
}

TEST(NavEpisode, SampledEpisodesMeetTheProtocol) {
  Mapped m;
  mapped(1, &m);
  const EpisodeSampling s;
  const std::vector<NavEpisode> a = episodes(m, 8, 1), b = episodes(m, 8, 1);
  ASSERT_EQ(a.size(), 8u);
  ASSERT_EQ(b.size(), a.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].target, b[k].target);
    EXPECT_EQ(a[k].start.yaw, b[k].start.yaw);
    EXPECT_GE(a[k].hops, 2);
    EXPECT_EQ(a[k].hops, truth_hops(*m.map.truth, a[k].start_node, a[k].target));
    EXPECT_GE(a[k].geodesic, s.min_geodesic);
    EXPECT_EQ(a[k].start.x, m.map.noisy->pose(a[k].start_node).x);
  }
  // a map of one node has no episode
  BuiltMap tiny;
  tiny.noisy = std::make_unique<TopoMap>(4, 0);
  tiny.truth = std::make_unique<TopoMap>(4, 0);
  ASSERT_EQ(tiny.noisy->insert(NodePose{1, 1, 0}, nullptr, static_cast<const float*>(nullptr), nullptr, nullptr, nullptr), TP_OK);
  EXPECT_TRUE(sample_nav_episodes(m.world, tiny, s, 1).empty());
}

TEST(NavEpisode, OracleArrivesAndSplFollowsItsDefinition) {
  Mapped m;
  mapped(2, &m);
  const std::vector<NavEpisode> eps = episodes(m, 4, 2);
  ASSERT_FALSE(eps.empty());
  std::vector<NavRun> runs;
  ASSERT_EQ(nav_runs("oracle", false, nullptr, &runs, nullptr), TP_OK);
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_TRUE(runs[0].on_truth);
  std::vector<NavEpisodeResult> results;
  for (const NavEpisode& ep : eps) {
    NavEpisodeResult r;
    NavRecording rec;
    ErrorDetail e;
    ASSERT_EQ(run_nav_episode(m.world, m.map, ep, runs[0], NavRunOptions(), NavAgent(), 7, &r, &rec, &e), TP_OK) << e.text;
    EXPECT_EQ(r.outcome, NavOutcome::Arrived);
    EXPECT_TRUE(r.success);
    EXPECT_LE(r.final_geodesic, 0.2f);
    EXPECT_EQ(r.spl, spl(true, ep.geodesic, r.path_length));
    EXPECT_GT(r.spl, 0.0f);
    EXPECT_LE(r.spl, 1.0f);
    // steps count the final STOP, which does not move the robot
    EXPECT_EQ(rec.trajectory.size(), std::size_t(r.steps));
    EXPECT_EQ(rec.waypoints.size(), std::size_t(r.steps) - 1);
    ASSERT_GE(rec.planned.size(), 3u);  // >= 2 hops
    EXPECT_EQ(rec.planned.back(), ep.target);
    results.push_back(r);
  }
  const NavSummary sum = summarize(results);
  EXPECT_EQ(sum.episodes, results.size());
  EXPECT_EQ(sum.success_rate, 1.0);
  EXPECT_EQ(sum.mean_plans, 1.0);  // one plan per episode: the cache
  EXPECT_EQ(summarize({}).episodes, 0u);
}

// The random agent: random actions until it is within the success radius (an oracle STOP) or
// the step limit; its draws come from the episode's seed.
TEST(NavEpisode, RandomAgentStopsOnlyWithinTheRadius) {
  Mapped m;
  mapped(2, &m);
  const std::vector<NavEpisode> eps = episodes(m, 6, 2);
  ASSERT_FALSE(eps.empty());
  std::vector<NavRun> runs;
  ASSERT_EQ(nav_runs("random", false, nullptr, &runs, nullptr), TP_OK);
  NavRunOptions o;
  o.navigator.max_steps = 3000;
  for (std::size_t k = 0; k < eps.size(); ++k) {
    NavEpisodeResult r, again, other;
    NavRecording rec;
    ASSERT_EQ(run_nav_episode(m.world, m.map, eps[k], runs[0], o, NavAgent(), 10 + k, &r, &rec, nullptr), TP_OK);
    ASSERT_EQ(run_nav_episode(m.world, m.map, eps[k], runs[0], o, NavAgent(), 10 + k, &again, nullptr, nullptr), TP_OK);
    ASSERT_EQ(run_nav_episode(m.world, m.map, eps[k], runs[0], o, NavAgent(), 99 + k, &other, nullptr, nullptr), TP_OK);
    EXPECT_EQ(r.steps, again.steps);
    EXPECT_EQ(r.path_length, again.path_length);
    EXPECT_NE(r.path_length, other.path_length);  // another seed, another walk
    EXPECT_EQ(r.success, r.final_geodesic <= o.success_radius);
    EXPECT_EQ(r.success, r.outcome == NavOutcome::Arrived);
    if (r.success) {
      EXPECT_EQ(r.spl, spl(true, eps[k].geodesic, r.path_length));
      EXPECT_EQ(rec.trajectory.size(), std::size_t(r.steps));  // + the STOP, which does not move
    } else {
      EXPECT_EQ(r.steps, o.navigator.max_steps);
      EXPECT_EQ(r.spl, 0.0f);
      EXPECT_EQ(rec.trajectory.size(), std::size_t(r.steps) + 1);
    }
    // every pose before the last is outside the radius: it stops the first time it is inside
    DistanceField f;
    const NodePose& t = m.map.noisy->pose(eps[k].target);
    m.world.solver.solve(t.x, t.y, &f);
    for (std::size_t i = 0; i + 1 < rec.trajectory.size(); ++i)
      ASSERT_GT(f.at(rec.trajectory[i].x, rec.trajectory[i].y), o.success_radius);
  }
}

TEST(NavEpisode, RunsByNameAndBadRequests) {
  std::vector<NavRun> runs;
  ASSERT_EQ(nav_runs("all", false, nullptr, &runs, nullptr), TP_OK);
  ASSERT_EQ(runs.size(), 3u);  // no model: no neural rows
  EXPECT_EQ(runs[0].name, "oracle");
  EXPECT_EQ(runs[1].name, "threshold");
  EXPECT_EQ(runs[2].name, "custom-cost");
  ASSERT_EQ(nav_runs("bellman-ford", false, nullptr, &runs, nullptr), TP_OK);
  EXPECT_EQ(runs[0].planner, PlannerKind::BellmanFord);
  // the paper's Table 3 order: random first, the graph oracle last
  ASSERT_EQ(nav_runs("table3", false, nullptr, &runs, nullptr), TP_OK);
  ASSERT_EQ(runs.size(), 4u);
  EXPECT_EQ(runs[0].name, "random");
  EXPECT_TRUE(runs[0].random);
  EXPECT_EQ(runs[1].name, "threshold");
  EXPECT_EQ(runs[2].name, "custom-cost");
  EXPECT_EQ(runs[3].name, "oracle");
  EXPECT_TRUE(runs[3].on_truth);
  ASSERT_EQ(nav_runs("random", false, nullptr, &runs, nullptr), TP_OK);
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_TRUE(runs[0].random);
  ErrorDetail e;
  EXPECT_EQ(nav_runs("table3", true, nullptr, &runs, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(runs.size(), 1u);  // unchanged
  EXPECT_TRUE(runs[0].random);
  EXPECT_EQ(nav_runs("dijkstra", false, nullptr, &runs, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(runs.size(), 1u);  // unchanged
  EXPECT_EQ(nav_runs("threshold", true, nullptr, &runs, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(nav_runs("all", true, nullptr, &runs, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(nav_runs("neural", false, nullptr, &runs, &e), TP_ERR_INVALID_ARGUMENT);
  // a learned controller needs its renderer
  Mapped m;
  mapped(3, &m);
  PursuitController pursuit;
  NavAgent agent;
  agent.controller = &pursuit;
  NavEpisode ep;
  NavEpisodeResult r;
  EXPECT_EQ(run_nav_episode(m.world, m.map, ep, NavRun{}, NavRunOptions(), agent, 1, &r, nullptr, &e),
            TP_ERR_NULL_ARGUMENT);
}

}  // namespace
}  // namespace tp::sim
