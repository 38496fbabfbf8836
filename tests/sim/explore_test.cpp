#include "sim/explore.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "sim/nav_episode.h"

namespace tp::sim {
namespace {

NavWorld apartment(uint64_t seed) {
  NavWorld w;
  ErrorDetail e;
  EXPECT_EQ(make_nav_world(WorldSource(), seed, RobotSpec(), &w, &e), TP_OK) << e.text;
  return w;
}

MapBuildOptions small_options() {
  MapBuildOptions o;
  o.capacity = 16;
  o.steps = 400;
  return o;
}

TEST(Explore, FrontierMapIsDeterministicAndConsistent) {
  NavWorld w = apartment(2);
  const MapBuildOptions o = small_options();
  BuiltMap a, b;
  ErrorDetail e;
  FrontierExplorer ex(w);
  ASSERT_EQ(build_map(w, ex, o, 2, nullptr, &a, &e), TP_OK) << e.text;
  ASSERT_EQ(build_map(w, ex, o, 2, nullptr, &b, &e), TP_OK) << e.text;
  EXPECT_TRUE(a.noisy->same_state(*b.noisy));
  EXPECT_TRUE(a.truth->same_state(*b.truth));
  ASSERT_EQ(a.walk.size(), std::size_t(o.steps) + 1);
  ASSERT_EQ(a.walk.size(), b.walk.size());
  EXPECT_EQ(std::memcmp(a.walk.data(), b.walk.data(), a.walk.size() * sizeof(Pose2)), 0);
  // the walk stays in free space and moves; nodes fill the map and more were dropped
  for (const Pose2& p : a.walk) EXPECT_TRUE(pose_free(w.world.grid, w.blocked, p.x, p.y));
  EXPECT_NE(a.walk.front().x, a.walk.back().x);
  EXPECT_EQ(a.noisy->size(), o.capacity);
  EXPECT_GT(a.candidates, o.capacity);
  EXPECT_GT(a.coverage, 0.3f);
  EXPECT_LE(a.coverage, 1.0f);
  // E* is the edge rule on the final nodes, E lies in [0.01, 0.99] off the diagonal
  const int n = a.noisy->size();
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      if (i == j) {
        EXPECT_EQ(a.truth->probability(i, i), 1.0f);
        continue;
      }
      const bool t = edge_in_ground_truth(w, o.max_range, a.noisy->pose(i), a.noisy->pose(j));
      EXPECT_EQ(a.truth->probability(i, j), t ? 1.0f : 0.0f);
      EXPECT_EQ(a.noisy->probability(i, j), a.noisy->probability(j, i));
      EXPECT_GE(a.noisy->probability(i, j), 0.01f);
      EXPECT_LE(a.noisy->probability(i, j), 0.99f);
    }
  // another seed, another map
  BuiltMap c;
  ASSERT_EQ(build_map(w, ex, o, 3, nullptr, &c, &e), TP_OK);
  EXPECT_FALSE(a.noisy->same_state(*c.noisy));
}

// An explorer that reads observations: turns left always and checks what it is given.
class LookingExplorer final : public Explorer {
 public:
  LookingExplorer(const NavWorld& w, Renderer& check) : world_(&w), check_(&check) {}
  void begin(const Pose2&, Rng*) override { calls = 0; }
  bool needs_observation() const override { return true; }
  Status act(const Pose2& pose, const float* obs, Action* action, ErrorDetail* detail) override {
    if (obs == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no observation");
    check_->render(world_->world, pose.x, pose.y, pose.yaw);
    std::vector<float> expect(std::size_t(4) * check_->width() * check_->height());
    check_->pack_observation(expect.data());
    if (std::memcmp(expect.data(), obs, expect.size() * sizeof(float)) != 0)
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "observation of another pose");
    *action = ++calls == 5 ? Action::Forward : Action::TurnLeft;
    return TP_OK;
  }
  int calls = 0;

 private:
  const NavWorld* world_;
  Renderer* check_;
};

TEST(Explore, ExplorersThatReadObservationsGetThePosesView) {
  NavWorld w = apartment(4);
  CameraSpec cam;
  Renderer r, check;
  ASSERT_EQ(r.configure(cam, nullptr), TP_OK);
  ASSERT_EQ(check.configure(cam, nullptr), TP_OK);
  LookingExplorer ex(w, check);
  MapBuildOptions o = small_options();
  o.steps = 20;
  BuiltMap m;
  ErrorDetail e;
  EXPECT_EQ(build_map(w, ex, o, 1, nullptr, &m, &e), TP_ERR_NULL_ARGUMENT);
  EXPECT_TRUE(m.noisy == nullptr);  // untouched
  ASSERT_EQ(build_map(w, ex, o, 1, &r, &m, &e), TP_OK) << e.text;
  EXPECT_EQ(ex.calls, 20);
}

// An explorer that gives up: its status ends the walk, the map is not written.
class FailingExplorer final : public Explorer {
 public:
  void begin(const Pose2&, Rng*) override {}
  Status act(const Pose2&, const float*, Action*, ErrorDetail* detail) override {
    return fail(detail, TP_ERR_NO_PATH, "lost");
  }
};

TEST(Explore, AnExplorersErrorEndsTheWalk) {
  NavWorld w = apartment(4);
  FailingExplorer ex;
  BuiltMap m;
  ErrorDetail e;
  EXPECT_EQ(build_map(w, ex, small_options(), 1, nullptr, &m, &e), TP_ERR_NO_PATH);
  EXPECT_STREQ(e.text, "lost");
  EXPECT_TRUE(m.noisy == nullptr);
}

TEST(Explore, MapBecomesAValidTrainingGraph) {
  NavWorld w = apartment(5);
  const MapBuildOptions o = small_options();
  FrontierExplorer ex(w);
  BuiltMap m;
  ASSERT_EQ(build_map(w, ex, o, 5, nullptr, &m, nullptr), TP_OK);
  const data::Graph g = map_to_graph(m, o, WorldSource());
  ErrorDetail e;
  ASSERT_EQ(g.validate(&e), TP_OK) << e.text;
  ASSERT_EQ(g.n, m.noisy->size());
  ASSERT_TRUE(g.has_ground_truth() && g.has_headings());
  int true_edges = 0;
  for (int i = 0; i < g.n; ++i) {
    EXPECT_EQ(g.x(i), m.noisy->pose(i).x);
    EXPECT_EQ(g.probability(i, i), 0.0f);  // no self-edges, as in the synthetic graphs
    EXPECT_EQ(g.adjacency(i, i), 0.0f);
    for (int j = 0; j < g.n; ++j)
      if (i != j) {
        EXPECT_EQ(g.probability(i, j), m.noisy->probability(i, j));
        EXPECT_EQ(g.adjacency(i, j), m.truth->probability(i, j));
        true_edges += g.adjacency(i, j) > 0;
      }
  }
  EXPECT_GT(true_edges, 0);
  EXPECT_EQ(g.metadata["seed"].get<uint64_t>(), 5u);
  EXPECT_EQ(g.metadata["source"], "exploration");
  // round trip through a graph file
  const std::string path = ::testing::TempDir() + "explore_map.json";
  ASSERT_EQ(data::write_graph_json(path, g, &e), TP_OK) << e.text;
  data::Graph back;
  ASSERT_EQ(data::read_graph_json(path, &back, &e), TP_OK) << e.text;
  EXPECT_TRUE(back == g);
}

TEST(Explore, RejectsBadOptions) {
  NavWorld w = apartment(6);
  FrontierExplorer ex(w);
  BuiltMap m;
  for (int k = 0; k < 4; ++k) {
    MapBuildOptions o = small_options();
    if (k == 0) o.capacity = 1;
    if (k == 1) o.node_spacing = 0;
    if (k == 2) o.noise = NAN;
    if (k == 3) o.max_range = -1;
    EXPECT_EQ(build_map(w, ex, o, 1, nullptr, &m, nullptr), TP_ERR_INVALID_ARGUMENT) << k;
  }
  Action a;
  FrontierExplorer fresh(w);
  EXPECT_EQ(fresh.act(Pose2{}, nullptr, &a, nullptr), TP_ERR_INVALID_ARGUMENT);  // before begin()
}

}  // namespace
}  // namespace tp::sim
