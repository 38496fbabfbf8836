// The one check of the planner's graph sets (src/train/planner_graph_set.cpp), shared by
// train-planner and eval-planner.
#include "train/planner_graph_set.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>

namespace tp::train {
namespace {

std::vector<data::Graph> graphs(int count, int n_min = 4, int n_max = 8) {
  SynthConfig sc;
  sc.n_min = n_min;
  sc.n_max = n_max;
  std::vector<data::Graph> g;
  for (int k = 0; k < count; ++k) {
    g.push_back(generate_graph(sc, 77 + k));
    g.back().name = "g" + std::to_string(k);
  }
  return g;
}

TEST(PlannerGraphSet, AcceptsGraphsWithGroundTruthWithinN) {
  PlannerGraphRequirements needs;
  needs.max_nodes = 8;
  ErrorDetail d;
  EXPECT_EQ(check_planner_graph_set(graphs(5), needs, "set", &d), TP_OK) << d.text;
  EXPECT_EQ(check_planner_graph_set({}, needs, "set", &d), TP_OK);
}

TEST(PlannerGraphSet, RefusesEachWayASetCanBeWrongNamingTheGraph) {
  ErrorDetail d;
  PlannerGraphRequirements needs;
  auto g = graphs(4);
  g[2].ground_truth_adjacency.clear();
  EXPECT_EQ(check_planner_graph_set(g, needs, "dir/train.tpg", &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(d.text, "dir/train.tpg: graph 2 ('g2') has no ground_truth_adjacency"), nullptr) << d.text;
  needs.ground_truth = false;  // a caller that needs no labels
  EXPECT_EQ(check_planner_graph_set(g, needs, "s", &d), TP_OK);

  needs = PlannerGraphRequirements{};
  needs.max_nodes = 5;
  g = graphs(2, 6, 12);
  EXPECT_EQ(check_planner_graph_set(g, needs, "s", &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(d.text, "more than the planner's N = 5"), nullptr) << d.text;

  needs = PlannerGraphRequirements{};
  g = graphs(3);
  g[1].feature_dim = 2;
  g[1].features.assign(std::size_t(g[1].n) * 2, 0.5f);
  EXPECT_EQ(check_planner_graph_set(g, needs, "s", &d), TP_ERR_SIZE_MISMATCH);
  EXPECT_NE(std::strstr(d.text, "graph 1 ('g1') has 2 features per node, expected 0"), nullptr) << d.text;
  needs.feature_dim = 2;  // the training set's K, required of the validation set
  EXPECT_EQ(check_planner_graph_set(g, needs, "s", &d), TP_ERR_SIZE_MISMATCH);
  EXPECT_NE(std::strstr(d.text, "graph 0 ('g0') has 0 features per node, expected 2"), nullptr) << d.text;
}

TEST(PlannerGraphSet, LoaderChecksTheGraphsItKeepsAndWritesOutputOnlyOnSuccess) {
  const auto dir = std::filesystem::path(::testing::TempDir()) / ("topoplan_graph_set_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "set.tpg").string();
  auto g = graphs(5);
  g[4].ground_truth_adjacency.clear();
  ErrorDetail d;
  ASSERT_EQ(data::write_graphs_binary(path, g, &d), TP_OK) << d.text;
  std::vector<PlanGraph> out(1);
  const PlannerGraphRequirements needs;
  EXPECT_EQ(load_planner_graph_set(path, -1, needs, &out, &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(out.size(), 1u);
  ASSERT_EQ(load_planner_graph_set(path, 4, needs, &out, &d), TP_OK) << d.text;
  ASSERT_EQ(out.size(), 4u);
  EXPECT_EQ(out[3].graph.name, "g3");
  EXPECT_EQ(out[3].truth.n, out[3].graph.n);
  EXPECT_EQ(load_planner_graph_set((dir / "absent.tpg").string(), -1, needs, &out, &d), TP_ERR_IO);
  EXPECT_EQ(out.size(), 4u);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace tp::train
