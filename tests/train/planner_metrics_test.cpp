#include "topoplan/core/rng.h"
#include "train/bootstrap.h"
#include "train/planner_metrics.h"

#include <gtest/gtest.h>

namespace tp::train {
namespace {

// a path graph 0 - 1 - 2 - 3 (unit spacing) plus a shortcut-free chord
data::Graph line_graph() {
  data::Graph g = data::Graph::zeros(4);
  for (int i = 0; i < 4; ++i) g.positions[2 * i] = float(i);
  g.ground_truth_adjacency.assign(16, 0.f);
  for (int i = 0; i + 1 < 4; ++i) g.ground_truth_adjacency[i * 4 + i + 1] = g.ground_truth_adjacency[(i + 1) * 4 + i] = 1.f;
  return g;
}

TEST(PlannerMetrics, PerfectPredictionsScoreOne) {
  const GraphTruth t = compute_truth(line_graph());
  const GraphScores s = score_graph(t, t.next.data(), 32);
  ASSERT_TRUE(s.has_pairs);
  EXPECT_EQ(s.pairs, 6);  // ordered pairs with >= 2 hops: (0,2) (0,3) (1,3) and reverses
  EXPECT_DOUBLE_EQ(s.acc, 1.0);
  EXPECT_DOUBLE_EQ(s.hspl, 1.0);
  EXPECT_TRUE(s.pacc_has[2]);
  EXPECT_TRUE(s.pacc_has[3]);
  EXPECT_FALSE(s.pacc_has[4]);
}

TEST(PlannerMetrics, NonEdgeStepFailsHsplButWrongFirstStepCanStillSucceed) {
  const GraphTruth t = compute_truth(line_graph());
  std::vector<int> pred = t.next;
  // target 3: from 0 jump straight to 3 (not an edge of E*): Acc miss and H-SPL failure
  pred[3 * 4 + 0] = 3;
  const GraphScores s = score_graph(t, pred.data(), 32);
  EXPECT_NEAR(s.acc, 5.0 / 6.0, 1e-12);
  // pair (0,3) fails; pair (1,3) still follows 1 -> 2 -> 3
  EXPECT_NEAR(s.hspl, 5.0 / 6.0, 1e-12);
  // a detour: target 0, from 2 go to 3 first, then 3 -> 2 -> 1 -> 0: success with p = 4, l = 2
  std::vector<int> pred2 = t.next;
  pred2[0 * 4 + 2] = 3;
  pred2[0 * 4 + 3] = 2;  // loop 2 <-> 3: never reaches 0 within 2N hops
  const GraphScores s2 = score_graph(t, pred2.data(), 4);
  EXPECT_LT(s2.hspl, 1.0);
  EXPECT_EQ(s2.success, 4.0 / 6.0);
}

TEST(PlannerMetrics, NearShortestHopsAndRivals) {
  // two routes from 0 to 3: via 1 (2.010) and via 2 (2.088, 3.9 % longer); edges 0-1 1-3 0-2 2-3
  data::Graph g = data::Graph::zeros(4);
  const float xy[8] = {0, 0, 1, 0.1f, 1, -0.3f, 2, 0};
  std::copy(xy, xy + 8, g.positions.begin());
  g.ground_truth_adjacency.assign(16, 0.f);
  for (auto [i, j] : {std::pair{0, 1}, {1, 3}, {0, 2}, {2, 3}}) g.ground_truth_adjacency[i * 4 + j] = g.ground_truth_adjacency[j * 4 + i] = 1.f;
  const GraphTruth t = compute_truth(g);
  ASSERT_EQ(t.next[3 * 4 + 0], 1);
  const GraphScores exact = score_graph(t, t.next.data(), 32);
  EXPECT_EQ(exact.pairs, 4);  // (0,3) (3,0) (1,2) (2,1)
  EXPECT_DOUBLE_EQ(exact.acc_near, 1.0);
  EXPECT_DOUBLE_EQ(exact.rivals, 1.0);  // every pair has two routes within 5 %
  std::vector<int> pred = t.next;
  pred[3 * 4 + 0] = 2;  // the longer route: an Acc miss, still near-shortest
  const GraphScores other = score_graph(t, pred.data(), 32);
  EXPECT_DOUBLE_EQ(other.acc, 0.75);
  EXPECT_DOUBLE_EQ(other.acc_near, 1.0);
  pred[3 * 4 + 0] = 3;  // not an edge
  EXPECT_DOUBLE_EQ(score_graph(t, pred.data(), 32).acc_near, 0.75);
  pred[3 * 4 + 0] = -1;  // no prediction
  EXPECT_DOUBLE_EQ(score_graph(t, pred.data(), 32).acc_near, 0.75);
  // 0 - 1 - 3 only: no rival anywhere
  g.ground_truth_adjacency[0 * 4 + 2] = g.ground_truth_adjacency[2 * 4 + 0] = 0.f;
  EXPECT_DOUBLE_EQ(score_graph(compute_truth(g), compute_truth(g).next.data(), 32).rivals, 0.0);
}

TEST(PlannerMetrics, BootstrapIntervalBracketsTheMean) {
  std::vector<GraphScores> g(50);
  for (int k = 0; k < 50; ++k) {
    g[k].has_pairs = true;
    g[k].acc = (k % 2) ? 1.0 : 0.5;
    g[k].hspl = 0.8;
  }
  const SetScores s = aggregate_scores(g, 500, 3);
  EXPECT_EQ(s.graphs, 50);
  EXPECT_NEAR(s.acc.mean, 0.75, 1e-12);
  EXPECT_LT(s.acc.lo, 0.75);
  EXPECT_GT(s.acc.hi, 0.75);
  EXPECT_GT(s.acc.lo, 0.6);
  EXPECT_DOUBLE_EQ(s.hspl.lo, 0.8);
  // graphs without pairs are skipped
  g.push_back(GraphScores{});
  EXPECT_EQ(aggregate_scores(g, 0).graphs, 50);
}

// The bootstrap by brute force: two values {0, 1} resample to a mean of 0, 1/2 or 1 with
// probabilities 1/4, 1/2, 1/4, so the 2.5 % and 97.5 % percentiles are 0 and 1; four values
// {0, 0, 0, 1} give a mean of 0 with probability (3/4)^4 = 0.32, so lo = 0; 3/4 or more with
// probability 13/256 = 0.051 and 1 with 1/256 = 0.004, so hi = 3/4.
TEST(Bootstrap, PercentilesOfTheResampledMeans) {
  const Interval two = bootstrap_mean({0.0, 1.0}, 4000, 7);
  EXPECT_DOUBLE_EQ(two.mean, 0.5);
  EXPECT_DOUBLE_EQ(two.lo, 0.0);
  EXPECT_DOUBLE_EQ(two.hi, 1.0);
  const Interval four = bootstrap_mean({0.0, 0.0, 0.0, 1.0}, 4000, 7);
  EXPECT_DOUBLE_EQ(four.mean, 0.25);
  EXPECT_DOUBLE_EQ(four.lo, 0.0);
  EXPECT_DOUBLE_EQ(four.hi, 0.75);
  // a constant, one value, no resamples, nothing
  const Interval c = bootstrap_mean(std::vector<double>(30, 0.4), 200, 1);
  EXPECT_DOUBLE_EQ(c.lo, 0.4);
  EXPECT_DOUBLE_EQ(c.hi, 0.4);
  EXPECT_DOUBLE_EQ(bootstrap_mean({0.9}, 200, 1).lo, 0.9);
  const Interval none = bootstrap_mean({0.0, 1.0, 1.0}, 0, 1);
  EXPECT_DOUBLE_EQ(none.lo, none.mean);
  EXPECT_DOUBLE_EQ(bootstrap_mean({}, 200, 1).mean, 0.0);
  // seeded: the same seed, the same interval; 100 coin flips: about +-0.1
  std::vector<double> flips;
  Rng rng(3);
  for (int k = 0; k < 100; ++k) flips.push_back(rng.uniform() < 0.5f ? 1.0 : 0.0);
  const Interval a = bootstrap_mean(flips, 1000, 11), b = bootstrap_mean(flips, 1000, 11);
  EXPECT_EQ(a.lo, b.lo);
  EXPECT_EQ(a.hi, b.hi);
  EXPECT_GT(a.hi - a.lo, 0.15);
  EXPECT_LT(a.hi - a.lo, 0.25);
}

}  // namespace
}  // namespace tp::train
