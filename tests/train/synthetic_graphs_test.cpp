#include "train/synthetic_graphs.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace tp::train {
namespace {

TEST(SyntheticGraphs, DeterministicValidAndConnected) {
  SynthConfig c;
  const data::Graph a = generate_graph(c, 5), b = generate_graph(c, 5), other = generate_graph(c, 6);
  EXPECT_TRUE(a == b);
  EXPECT_FALSE(a == other);
  ErrorDetail d;
  EXPECT_EQ(a.validate(&d), TP_OK) << d.text;
  EXPECT_GE(a.n, c.n_min);
  EXPECT_LE(a.n, c.n_max);
  const GraphTruth t = compute_truth(a);
  for (int i = 0; i < a.n; ++i) EXPECT_GE(t.hops[i], 0) << "node " << i << " unreachable from 0";
}

TEST(SyntheticGraphs, GroundTruthEdgesRespectRangeAndWalls) {
  SynthConfig c;
  for (uint64_t seed = 1; seed < 6; ++seed) {
    std::vector<Wall> walls;
    const data::Graph g = generate_graph(c, seed, &walls);
    ASSERT_FALSE(walls.empty());
    for (int i = 0; i < g.n; ++i)
      for (int j = 0; j < g.n; ++j) {
        EXPECT_EQ(g.adjacency(i, j), g.adjacency(j, i));
        EXPECT_EQ(g.probability(i, j), g.probability(j, i));
        if (i == j) continue;
        bool blocked = false;
        for (const Wall& w : walls) blocked |= segment_hits_wall(g.x(i), g.y(i), g.x(j), g.y(j), w);
        const bool expect = !blocked && g.distance(i, j) < c.max_range;
        EXPECT_EQ(g.adjacency(i, j) > 0.f, expect);
      }
  }
}

TEST(SyntheticGraphs, NoiseModelSeparatesButOverlaps) {
  // true edges have higher mean probability than absent in-range edges, yet the two overlap
  SynthConfig c;
  double pt = 0, pa = 0;
  int nt = 0, na = 0, overlap = 0;
  for (uint64_t seed = 1; seed < 30; ++seed) {
    const data::Graph g = generate_graph(c, seed);
    for (int i = 0; i < g.n; ++i)
      for (int j = 0; j < g.n; ++j) {
        if (i == j || g.distance(i, j) >= c.max_range) continue;
        if (g.adjacency(i, j) > 0) {
          pt += g.probability(i, j);
          ++nt;
        } else {
          pa += g.probability(i, j);
          ++na;
          overlap += g.probability(i, j) > 0.5f;
        }
      }
  }
  ASSERT_GT(nt, 100);
  ASSERT_GT(na, 100);
  EXPECT_GT(pt / nt, pa / na + 0.3);
  EXPECT_GT(overlap, 0);
}

TEST(SyntheticGraphs, SegmentWallIntersection) {
  const Wall w{5.f, 0.f, 5.f, 4.f};
  EXPECT_TRUE(segment_hits_wall(4.f, 1.f, 6.f, 1.f, w));
  EXPECT_FALSE(segment_hits_wall(4.f, 5.f, 6.f, 5.f, w));  // through the gap above
  EXPECT_TRUE(segment_hits_wall(4.f, 4.f, 6.f, 4.f, w));   // touching the end counts
  EXPECT_FALSE(segment_hits_wall(1.f, 1.f, 4.f, 3.f, w));
}

TEST(SyntheticGraphs, DijkstraAgreesWithFloydWarshall) {
  SynthConfig c;
  for (uint64_t seed = 10; seed < 15; ++seed) {
    const data::Graph g = generate_graph(c, seed);
    const GraphTruth t = compute_truth(g);
    const int n = g.n;
    std::vector<double> fw(std::size_t(n) * n, std::numeric_limits<double>::infinity());
    for (int i = 0; i < n; ++i) {
      fw[i * n + i] = 0;
      for (int j = 0; j < n; ++j)
        if (g.adjacency(i, j) > 0) fw[i * n + j] = g.distance(i, j);
    }
    for (int k = 0; k < n; ++k)
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) fw[i * n + j] = std::min(fw[i * n + j], fw[i * n + k] + fw[k * n + j]);
    for (int tg = 0; tg < n; ++tg)
      for (int i = 0; i < n; ++i) {
        if (!std::isfinite(fw[i * n + tg])) {  // another component
          EXPECT_EQ(t.next[tg * n + i], -1);
          EXPECT_FALSE(std::isfinite(t.cost[tg * n + i]));
          continue;
        }
        EXPECT_NEAR(t.cost[tg * n + i], fw[i * n + tg], 1e-4);
        if (i != tg) {
          const int nx = t.next[tg * n + i];
          ASSERT_GE(nx, 0);
          EXPECT_GT(g.adjacency(i, nx), 0.f);
          EXPECT_NEAR(g.distance(i, nx) + fw[nx * n + tg], fw[i * n + tg], 1e-4);
        }
      }
  }
}

TEST(SyntheticGraphs, HopWeightsBalanceAndClip) {
  std::vector<data::Graph> gs;
  SynthConfig c;
  for (uint64_t s = 1; s < 20; ++s) gs.push_back(generate_graph(c, s));
  const auto prepared = prepare_graphs(gs);
  const auto w = hop_weights(prepared, 1000.f);
  ASSERT_GT(w.size(), 3u);
  EXPECT_EQ(w[0], 0.f);
  // rarer (longer) paths weigh more than one-hop pairs
  EXPECT_GT(w[w.size() - 1], w[1]);
  const auto clipped = hop_weights(prepared, 1.5f);
  for (float v : clipped) EXPECT_LE(v, 1.5f);
}

}  // namespace
}  // namespace tp::train
