// Graphs with learned links: learned_graph() against the runtime's encoder and f_link called
// directly, the graph-file conventions (E_ii = 0, E* from the world, V optional), and the one E
// path: the whole-map function, the rows the C API's incremental insertion uses, and a TopoMap
// built node by node through them hold the same E.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "topoplan/core/arena.h"
#include "topoplan/core/rng.h"
#include "topoplan/nav/link_map.h"
#include "train/learned_graphs.h"
#include "train/link_train.h"

namespace tp::train {
namespace {

LinkConfig tiny_link() {
  LinkConfig c;
  c.image = 36;
  c.K = 6;
  c.link_hidden = 5;
  return c;
}

data::ExplorationWorld tiny_world(int side, uint64_t seed) {
  data::ExplorationWorld w;
  w.index = 7;
  w.seed = seed;
  w.n = 3;
  w.poses = {0.f, 0.f, 0.3f, 1.5f, -0.5f, 2.f, -2.f, 1.f, -1.f};
  w.los = {0, 1, 0, 1, 0, 0, 0, 0, 0};
  const std::size_t px = std::size_t(side) * side, views = 3;
  Rng rng(seed);
  w.rgb.resize(views * px * 3);
  w.depth.resize(views * px);
  for (auto& v : w.rgb) v = uint8_t(rng.below(256));
  for (auto& v : w.depth) v = rng.uniform(0.f, 5.f);
  return w;
}

struct Fixture {
  LinkConfig c = tiny_link();
  LinkParams p{c};
  std::unique_ptr<LinkClassifier> model;
  AlignedBuffer mem;
  std::unique_ptr<Arena> arena;
  GemmContext gemm{GemmBackend::Eigen};
  Fixture() {
    p.init(3);
    model.reset(new LinkClassifier(c, p.views()));
    mem = allocate_aligned(model->workspace_bytes());
    arena.reset(new Arena(mem.get(), model->workspace_bytes()));
  }
};

TEST(LearnedGraphs, EAndVComeFromTheRuntimeModel) {
  Fixture f;
  data::ExplorationHeader h;
  h.image_width = h.image_height = f.c.image;
  const data::ExplorationWorld w = tiny_world(f.c.image, 5);
  data::Graph g;
  ErrorDetail d;
  ASSERT_EQ(learned_graph(*f.model, h, w, true, *f.arena, f.gemm, &g, &d), TP_OK) << d.text;
  ASSERT_EQ(g.validate(&d), TP_OK) << d.text;
  ASSERT_EQ(g.n, 3);
  ASSERT_EQ(g.feature_dim, f.c.K);
  EXPECT_EQ(g.metadata["edges"], "f_link");
  std::vector<float> obs(std::size_t(4) * f.c.image * f.c.image), v(std::size_t(3) * f.c.K);
  for (int i = 0; i < 3; ++i) {
    data::unpack_observation(w, h, i, obs.data());
    ASSERT_EQ(f.model->encode(obs.data(), *f.arena, f.gemm, v.data() + i * f.c.K, &d), TP_OK);
    for (int k = 0; k < f.c.K; ++k) EXPECT_EQ(g.feature(i)[k], v[std::size_t(i) * f.c.K + k]);
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      EXPECT_EQ(g.adjacency(i, j), w.edge(i, j) ? 1.f : 0.f);
      if (i == j) {
        EXPECT_EQ(g.probability(i, i), 0.f);
        continue;
      }
      float rel[kRelativePoseDim], p = -1.f;
      relative_pose(&w.poses[3 * i], &w.poses[3 * j], rel);
      ASSERT_EQ(f.model->link_probability(v.data() + i * f.c.K, v.data() + j * f.c.K, rel, *f.arena, f.gemm, &p, &d),
                TP_OK);
      EXPECT_EQ(g.probability(i, j), p) << i << " " << j;
    }
  data::Graph bare;
  ASSERT_EQ(learned_graph(*f.model, h, w, false, *f.arena, f.gemm, &bare, &d), TP_OK);
  EXPECT_EQ(bare.feature_dim, 0);
  EXPECT_EQ(bare.edge_probabilities, g.edge_probabilities);
  h.image_width = h.image_height = 40;
  EXPECT_EQ(learned_graph(*f.model, h, w, true, *f.arena, f.gemm, &g, &d), TP_ERR_SIZE_MISMATCH);
}

TEST(LearnedGraphs, OneEPathForWholeMapsAndInsertion) {
  Fixture f;
  data::ExplorationHeader h;
  h.image_width = h.image_height = f.c.image;
  const data::ExplorationWorld w = tiny_world(f.c.image, 9);
  const std::size_t obs_floats = std::size_t(4) * f.c.image * f.c.image;
  std::vector<float> obs(3 * obs_floats), v(std::size_t(3) * f.c.K), e(9);
  std::vector<NodePose> poses;
  for (int i = 0; i < 3; ++i) {
    data::unpack_observation(w, h, i, obs.data() + i * obs_floats);
    poses.push_back(NodePose{w.poses[3 * i], w.poses[3 * i + 1], w.poses[3 * i + 2]});
  }
  ErrorDetail d;
  ASSERT_EQ(link_map_from_observations(*f.model, 3, poses.data(), obs.data(), *f.arena, f.gemm, v.data(), e.data(), &d),
            TP_OK) << d.text;
  for (int i = 0; i < 3; ++i) EXPECT_EQ(e[std::size_t(4 * i)], 1.f);
  // node by node, as tp_map_insert_linked() builds a map
  TopoMap map(8, f.c.K);
  for (int i = 0; i < 3; ++i) {
    auto link = [&](const NodePose& pose, const float* feature, const TopoMap& m, int skip, float* to, float* from) {
      return link_rows(*f.model, pose, feature, m, skip, *f.arena, f.gemm, to, from, &d);
    };
    ASSERT_EQ(map.insert(poses[std::size_t(i)], v.data() + i * f.c.K, TopoMap::LinkFunction(link), nullptr, &d), TP_OK)
        << d.text;
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) EXPECT_EQ(map.probability(i, j), e[std::size_t(3 * i + j)]) << i << " " << j;
  EXPECT_EQ(link_map_from_observations(*f.model, 3, nullptr, obs.data(), *f.arena, f.gemm, v.data(), e.data(), &d),
            TP_ERR_NULL_ARGUMENT);
}

}  // namespace
}  // namespace tp::train
