// One world of an exploration data set: determinism, E* as 2D line of sight within range, the
// pairs' kinds and balance, the views as the renderer makes them, the target views.
#include "sim/exploration_data.h"

#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "sim/ground_truth.h"
#include "sim/renderer.h"

namespace tp::sim {
namespace {

ExplorationDataOptions tiny_options() {
  ExplorationDataOptions o;
  o.map.capacity = 12;
  o.map.steps = 300;
  o.image = 16;
  return o;
}

TEST(ExplorationData, SightLineAgreesWithLineOfSight) {
  NavWorld w;
  ASSERT_EQ(make_nav_world(WorldSource(), 4, RobotSpec(), &w, nullptr), TP_OK);
  const Grid& g = w.world.grid;
  Rng rng(9);
  int low = 0;
  for (int k = 0; k < 2000; ++k) {
    const float x0 = rng.uniform(g.origin_x, g.origin_x + g.width * g.resolution);
    const float y0 = rng.uniform(g.origin_y, g.origin_y + g.height * g.resolution);
    const float x1 = rng.uniform(g.origin_x, g.origin_x + g.width * g.resolution);
    const float y1 = rng.uniform(g.origin_y, g.origin_y + g.height * g.resolution);
    const SightLine s = sight_line(g, x0, y0, x1, y1);
    EXPECT_EQ(s != SightLine::Blocked, line_of_sight(g, x0, y0, x1, y1));
    EXPECT_EQ(s, sight_line(g, x1, y1, x0, y0));  // symmetric
    low += s == SightLine::OverLow;
  }
  EXPECT_GT(low, 0);  // the apartment's furniture is crossed by some lines
}

TEST(ExplorationData, WorldIsDeterministicAndConsistent) {
  const ExplorationDataOptions o = tiny_options();
  data::ExplorationWorld a, b;
  ErrorDetail d;
  ASSERT_EQ(generate_exploration_world(WorldSource(), 11, 3, o, &a, &d), TP_OK) << d.text;
  ASSERT_EQ(generate_exploration_world(WorldSource(), 11, 3, o, &b, &d), TP_OK) << d.text;
  EXPECT_TRUE(a == b);
  const data::ExplorationHeader h = exploration_header(o);
  ASSERT_EQ(a.validate(h, &d), TP_OK) << d.text;
  EXPECT_EQ(a.index, 3u);
  EXPECT_EQ(a.seed, 11u);
  ASSERT_EQ(a.n, o.map.capacity);
  ASSERT_EQ(a.targets(), a.n);

  // the nodes are those of build_map on the same world and seed (no E computed)
  NavWorld w;
  ASSERT_EQ(make_nav_world(WorldSource(), 11, o.robot, &w, &d), TP_OK);
  EXPECT_EQ(a.world_hash, w.world.hash());
  FrontierExplorer ex(w);
  BuiltMap m;
  ASSERT_EQ(build_map(w, ex, o.map, 11, nullptr, &m, &d), TP_OK);
  ASSERT_EQ(m.noisy->size(), a.n);
  for (int i = 0; i < a.n; ++i) {
    EXPECT_EQ(a.poses[3 * i], m.noisy->pose(i).x);
    EXPECT_EQ(a.poses[3 * i + 1], m.noisy->pose(i).y);
    EXPECT_EQ(a.poses[3 * i + 2], m.noisy->pose(i).heading);
  }

  // E*: line of sight (walls block, low obstacles do not) and closer than the range
  const Grid& g = w.world.grid;
  auto node = [&](int i) { return NodePose{a.poses[3 * i], a.poses[3 * i + 1], a.poses[3 * i + 2]}; };
  int edges = 0;
  for (int i = 0; i < a.n; ++i)
    for (int j = 0; j < a.n; ++j) {
      if (i == j) continue;
      const NodePose p = node(i), q = node(j);
      const bool expect = std::hypot(p.x - q.x, p.y - q.y) < o.los_range && line_of_sight(g, p.x, p.y, q.x, q.y);
      EXPECT_EQ(a.edge(i, j), expect) << i << " " << j;
      edges += expect;
    }
  EXPECT_GT(edges, 0);

  // pairs: balanced, each of its kind, over low obstacles kept first
  int pos = 0, neg = 0;
  for (const data::LinkPair& p : a.pairs) {
    EXPECT_EQ(p.kind, classify_pair(w, o, node(p.i), node(p.j)));
    (p.positive() ? pos : neg) += 1;
  }
  EXPECT_EQ(pos, neg);
  EXPECT_GT(pos, 0);

  // views: exactly what the renderer makes at the pose; target views near their node
  Renderer r;
  CameraSpec cam;
  cam.width = cam.height = o.image;
  ASSERT_EQ(r.configure(cam, &d), TP_OK);
  const std::size_t px = std::size_t(o.image) * o.image;
  std::vector<float> mine(4 * px), theirs(4 * px);
  for (int v : {0, a.n - 1, a.n, 2 * a.n - 1}) {
    const float* pose = v < a.n ? &a.poses[3 * v] : &a.target_poses[3 * (v - a.n)];
    r.render(w.world, pose[0], pose[1], pose[2]);
    r.pack_observation(theirs.data());
    data::unpack_observation(a, h, v, mine.data());
    EXPECT_EQ(std::memcmp(mine.data(), theirs.data(), mine.size() * 4), 0) << v;
  }
  for (int k = 0; k < a.targets(); ++k) {
    const int i = a.target_node[std::size_t(k)];
    const float dx = a.target_poses[3 * k] - a.poses[3 * i], dy = a.target_poses[3 * k + 1] - a.poses[3 * i + 1];
    EXPECT_LE(std::hypot(dx, dy), o.target_offset_m + 1e-5f);
    EXPECT_LE(std::fabs(a.target_poses[3 * k + 2] - a.poses[3 * i + 2]), o.target_yaw_deg * 3.1416f / 180.f);
  }

  // another seed, another world
  data::ExplorationWorld c;
  ASSERT_EQ(generate_exploration_world(WorldSource(), 12, 3, o, &c, &d), TP_OK);
  EXPECT_NE(c.world_hash, a.world_hash);
}

TEST(ExplorationData, BadOptionsAndFloorPlans) {
  ExplorationDataOptions o = tiny_options();
  data::ExplorationWorld out;
  ErrorDetail d;
  o.los_range = 0.f;
  EXPECT_EQ(generate_exploration_world(WorldSource(), 1, 0, o, &out, &d), TP_ERR_INVALID_ARGUMENT);
  o = tiny_options();
  o.image = 4;
  EXPECT_EQ(generate_exploration_world(WorldSource(), 1, 0, o, &out, &d), TP_ERR_INVALID_ARGUMENT);
  WorldSource s;
  s.floorplan = "/nonexistent/plan.txt";
  EXPECT_NE(generate_exploration_world(s, 1, 0, tiny_options(), &out, &d), TP_OK);
  EXPECT_EQ(out.n, 0);  // untouched
  // a floor plan from the examples
  s.floorplan = std::string(TOPOPLAN_SOURCE_DIR) + "/examples/floorplans/two_rooms.txt";
  ASSERT_EQ(generate_exploration_world(s, 1, 0, tiny_options(), &out, &d), TP_OK) << d.text;
  EXPECT_EQ(out.source, s.floorplan);
  EXPECT_GT(out.n, 1);
}

}  // namespace
}  // namespace tp::sim
