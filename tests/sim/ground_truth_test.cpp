#include "sim/ground_truth.h"

#include <gtest/gtest.h>

#include <cmath>

#include "sim/apartment.h"
#include "topoplan/core/rng.h"

namespace tp::sim {
namespace {

Grid empty_grid(int w, int h) {
  Grid g;
  g.resize(w, h, 0.1f);
  return g;
}

// Independent reference: Bellman-Ford relaxation until nothing changes, same 16 moves.
std::vector<double> reference_distances(const Grid& g, const std::vector<uint8_t>& blocked, int si, int sj) {
  const double inf = 1e300;
  std::vector<double> d(size_t(g.width * g.height), inf);
  d[size_t(g.index(si, sj))] = 0;
  auto free_at = [&](int i, int j) { return g.in_bounds(i, j) && !blocked[size_t(g.index(i, j))]; };
  bool changed = true;
  while (changed) {
    changed = false;
    for (int j = 0; j < g.height; ++j)
      for (int i = 0; i < g.width; ++i) {
        const double di = d[size_t(g.index(i, j))];
        if (di >= inf) continue;
        for (int dj = -2; dj <= 2; ++dj)
          for (int dx = -2; dx <= 2; ++dx) {
            const int a = std::abs(dx), b = std::abs(dj);
            if ((a == 0 && b == 0) || a + b > 3 || (a == 2 && b != 1) || (b == 2 && a != 1)) continue;
            const int ni = i + dx, nj = j + dj;
            if (!free_at(ni, nj)) continue;
            // the cells the move's segment passes through must be free
            bool ok = true;
            if (a == 1 && b == 1) ok = free_at(i + dx, j) && free_at(i, j + dj);
            if (a == 1 && b == 2) ok = free_at(i, j + dj / 2) && free_at(i + dx, j + dj / 2);
            if (a == 2 && b == 1) ok = free_at(i + dx / 2, j) && free_at(i + dx / 2, j + dj);
            if (!ok) continue;
            const double nd = di + 0.1 * std::sqrt(double(dx * dx + dj * dj));
            double& t = d[size_t(g.index(ni, nj))];
            if (nd < t - 1e-9) { t = nd; changed = true; }
          }
      }
  }
  return d;
}

TEST(Geodesic, MatchesIndependentRelaxationOnRandomGrids) {
  Rng rng(42);
  int total_reachable = 0;
  for (int trial = 0; trial < 6; ++trial) {
    Grid g = empty_grid(24, 18);
    for (auto& k : g.kind) k = rng.bernoulli(0.2f) ? kWall : kFree;
    std::vector<uint8_t> blocked(g.kind.size());
    for (size_t k = 0; k < g.kind.size(); ++k) blocked[k] = g.kind[k] != kFree;
    int si = int(rng.below(24)), sj = int(rng.below(18));
    blocked[size_t(g.index(si, sj))] = 0;
    DistanceField f;
    geodesic_field(g, blocked, g.center_x(si), g.center_y(sj), &f);
    const auto ref = reference_distances(g, blocked, si, sj);
    int reachable = 0;
    for (size_t k = 0; k < ref.size(); ++k) {
      if (ref[k] >= 1e300) {
        EXPECT_FALSE(std::isfinite(f.dist[k])) << k;
      } else {
        EXPECT_NEAR(f.dist[k], ref[k], 1e-4) << k;
        ++reachable;
      }
    }
    total_reachable += reachable;
  }
  EXPECT_GT(total_reachable, 300);
}

TEST(Geodesic, CloseToEuclideanInAnEmptyRoom) {
  Grid g = empty_grid(80, 60);
  std::vector<uint8_t> blocked(g.kind.size(), 0);
  DistanceField f;
  const float sx = g.center_x(40), sy = g.center_y(30);
  geodesic_field(g, blocked, sx, sy, &f);
  float worst = 0;
  for (int j = 0; j < 60; ++j)
    for (int i = 0; i < 80; ++i) {
      const float e = std::hypot(g.center_x(i) - sx, g.center_y(j) - sy);
      const float d = f.cell(i, j);
      EXPECT_GE(d, e - 1e-4f);
      if (e > 0.5f) worst = std::max(worst, d / e - 1.0f);
    }
  EXPECT_LT(worst, 0.03f);  // 16-connected moves: within 3 % of Euclidean
  // continuous lookup between cell centres
  EXPECT_NEAR(f.at(sx + 1.03f, sy), 1.03f, 0.02f);
}

TEST(Geodesic, GoesAroundWalls) {
  Grid g = empty_grid(40, 40);
  for (int j = 0; j < 35; ++j) g.kind[size_t(g.index(20, j))] = kWall;  // wall with a gap at the top
  std::vector<uint8_t> blocked;
  inflate(g, 0.1f, &blocked);
  DistanceField f;
  geodesic_field(g, blocked, g.center_x(10), g.center_y(5), &f);
  const float d = f.cell(30, 5);
  EXPECT_GT(d, 2.0f * 3.0f);  // must climb over y = 3.5 m and back
  EXPECT_TRUE(std::isfinite(d));
}

TEST(Inflate, EveryFreeCellKeepsTheRadius) {
  Rng rng(7);
  Grid g = empty_grid(30, 30);
  for (auto& k : g.kind) k = rng.bernoulli(0.05f) ? kLow : kFree;
  for (float r : {0.1f, 0.18f, 0.25f}) {
    std::vector<uint8_t> blocked;
    inflate(g, r, &blocked);
    for (int j = 0; j < 30; ++j)
      for (int i = 0; i < 30; ++i) {
        if (blocked[size_t(g.index(i, j))]) continue;
        // distance from the cell's square to every obstacle square and to the grid border
        for (int q = 0; q < 30 * 30; ++q) {
          if (g.kind[size_t(q)] == kFree) continue;
          const int qi = q % 30, qj = q / 30;
          const float ex = float(std::max(std::abs(qi - i) - 1, 0)) * 0.1f;
          const float ey = float(std::max(std::abs(qj - j) - 1, 0)) * 0.1f;
          ASSERT_GE(std::sqrt(ex * ex + ey * ey), r - 1e-6f);
        }
        ASSERT_GE(std::min({i, j, 29 - i, 29 - j}) * 0.1f, r - 1e-6f);
      }
  }
}

TEST(LineOfSight, BlockedByWallsAndTallNotLowObstacles) {
  Grid g = empty_grid(40, 20);
  for (int j = 0; j < 20; ++j) g.kind[size_t(g.index(20, j))] = kWall;
  const float y = 1.05f;
  EXPECT_TRUE(line_of_sight(g, 0.5f, y, 1.9f, y));
  EXPECT_FALSE(line_of_sight(g, 0.5f, y, 3.5f, y));
  g.kind[size_t(g.index(20, 10))] = kFree;  // a hole
  EXPECT_TRUE(line_of_sight(g, 0.5f, y, 3.5f, y));
  for (int j = 0; j < 20; ++j) g.kind[size_t(g.index(20, j))] = kLow;
  EXPECT_TRUE(line_of_sight(g, 0.5f, 0.3f, 3.5f, 1.7f));
  for (int j = 0; j < 20; ++j) g.kind[size_t(g.index(20, j))] = kTall;
  EXPECT_FALSE(line_of_sight(g, 0.5f, 0.3f, 3.5f, 1.7f));
  // outside the grid counts as blocked
  EXPECT_FALSE(line_of_sight(g, 0.5f, 0.5f, -1.0f, 0.5f));
}

TEST(LineOfSight, IsSymmetric) {
  ApartmentParams p;
  World w;
  ASSERT_EQ(generate_apartment(p, 9, &w, nullptr), TP_OK);
  Rng rng(3);
  const float W = float(w.grid.width) * 0.1f, H = float(w.grid.height) * 0.1f;
  int visible = 0, hidden = 0;
  for (int n = 0; n < 3000; ++n) {
    // include exact cell corners and axis-aligned pairs, where traversal ties happen
    float a[4];
    for (int c = 0; c < 4; ++c) a[c] = n % 3 == 0 ? float(int(rng.uniform(0, c % 2 ? H : W) * 10)) * 0.1f : rng.uniform(0, c % 2 ? H : W);
    const bool ab = line_of_sight(w.grid, a[0], a[1], a[2], a[3]);
    const bool ba = line_of_sight(w.grid, a[2], a[3], a[0], a[1]);
    ASSERT_EQ(ab, ba);
    (ab ? visible : hidden)++;
  }
  EXPECT_GT(visible, 100);
  EXPECT_GT(hidden, 100);
}

TEST(Coverage, CountsFreeCellsInViewOnce) {
  Grid g = empty_grid(60, 60);
  for (int j = 0; j < 60; ++j) g.kind[size_t(g.index(40, j))] = kWall;  // x = 4 m
  g.kind[size_t(g.index(25, 30))] = kLow;
  Coverage c;
  c.reset(g);
  const float hfov = 3.14159265f / 2;
  const int first = c.observe(g, 0.6f, 3.0f, 0.0f, hfov, 3.0f);
  // a quarter disc of radius 3 m: pi * 9 / 4 m^2 = 707 cells; minus the low obstacle cell
  EXPECT_GT(first, 600);
  EXPECT_LT(first, 760);
  EXPECT_EQ(c.observe(g, 0.6f, 3.0f, 0.0f, hfov, 3.0f), 0);  // nothing new
  EXPECT_FALSE(c.seen()[size_t(g.index(25, 30))]);            // obstacles are not free cells
  for (int j = 0; j < 60; ++j)
    for (int i = 41; i < 60; ++i) EXPECT_FALSE(c.seen()[size_t(g.index(i, j))]);  // behind the wall
  for (int j = 0; j < 60; ++j)
    for (int i = 0; i < 5; ++i) EXPECT_FALSE(c.seen()[size_t(g.index(i, j))]);  // behind the camera
  const int turned = c.observe(g, 0.6f, 3.0f, 3.14159265f / 2, hfov, 3.0f);
  EXPECT_GT(turned, 200);
  EXPECT_EQ(c.seen_count(), first + turned);
}

}  // namespace
}  // namespace tp::sim
