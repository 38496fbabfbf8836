// End-to-end: topoplan plan on the bundled apartment graph (examples/graphs/apartment.json),
// checked against an independent Floyd-Warshall on the same file read with plain nlohmann, and
// the neural path against a direct forward pass of the same weights.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <vector>

#include "cli_helpers.h"
#include "data/graph.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/model_init.h"
#include "topoplan/models/planner_gnn.h"

namespace tp::testing {
namespace {

using nlohmann::json;

const std::string& apartment() {
  static const std::string path = source_path("examples/graphs/apartment.json");
  return path;
}

json read_json(const std::string& path) {
  std::ifstream in(path);
  return json::parse(in);
}

// The expected threshold plan, from the raw file: edges with E >= tau (or E* when `truth`),
// Euclidean cost, Floyd-Warshall in double; next hop = lowest-index neighbour on a best path.
struct Expected {
  std::vector<int> next;
  std::vector<double> cost;
};
Expected expected_threshold(const json& g, int target, double tau, bool truth) {
  const int n = int(g["positions"].size());
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> c(std::size_t(n) * n, inf), d(std::size_t(n) * n, inf);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double dx = g["positions"][i][0].get<double>() - g["positions"][j][0].get<double>();
      const double dy = g["positions"][i][1].get<double>() - g["positions"][j][1].get<double>();
      const double e = truth ? g["ground_truth_adjacency"][i][j].get<double>()
                             : double(float(g["edge_probabilities"][i][j].get<double>()));
      if (i != j && e >= tau) c[i * n + j] = std::sqrt(dx * dx + dy * dy);
      d[i * n + j] = i == j ? 0.0 : c[i * n + j];
    }
  for (int k = 0; k < n; ++k)
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) d[i * n + j] = std::min(d[i * n + j], d[i * n + k] + d[k * n + j]);
  Expected r{std::vector<int>(n, -1), std::vector<double>(n, inf)};
  for (int i = 0; i < n; ++i) {
    r.cost[i] = d[i * n + target];
    if (i == target) {
      r.next[i] = target;
      continue;
    }
    for (int j = 0; j < n && r.cost[i] < inf; ++j)
      if (j != i && std::fabs(c[i * n + j] + d[j * n + target] - r.cost[i]) < 1e-9) {
        r.next[i] = j;
        break;
      }
  }
  return r;
}

void expect_plan_matches(const json& out, const Expected& want) {
  ASSERT_EQ(out["next_hop"].size(), want.next.size());
  ASSERT_EQ(out["cost"].size(), want.cost.size());
  for (std::size_t i = 0; i < want.next.size(); ++i) {
    EXPECT_EQ(out["next_hop"][i].get<int>(), want.next[i]) << "node " << i;
    if (std::isinf(want.cost[i])) {
      EXPECT_TRUE(out["cost"][i].is_null()) << "node " << i;
    } else {
      EXPECT_NEAR(out["cost"][i].get<double>(), want.cost[i], 1e-4) << "node " << i;
    }
  }
}

TEST(PlanCli, ApartmentGraphIsValidAndHasFeaturesForTheEmbeddedPlanner) {
  data::Graph g;
  ErrorDetail e;
  ASSERT_EQ(data::read_graph_json(apartment(), &g, &e), TP_OK) << e.text;
  EXPECT_EQ(g.n, 12);
  EXPECT_EQ(g.feature_dim, PlannerConfig::embedded().K);
  EXPECT_TRUE(g.has_ground_truth());
}

TEST(PlanCli, ThresholdPlannerMatchesFloydWarshall) {
  const json g = read_json(apartment());
  for (double tau : {0.0, 0.3, 0.5, 0.8}) {
    for (int target : {0, 11}) {
      SCOPED_TRACE("tau " + std::to_string(tau) + " target " + std::to_string(target));
      const auto r = run_topoplan("plan --graph " + apartment() + " --target " + std::to_string(target) +
                                  " --planner threshold --threshold " + std::to_string(tau) + " --json");
      ASSERT_EQ(r.exit_code, 0) << r.errors;
      const json out = json::parse(r.output);
      EXPECT_EQ(out["planner"], "threshold");
      EXPECT_EQ(out["n"], 12);
      EXPECT_EQ(out["target"], target);
      expect_plan_matches(out, expected_threshold(g, target, tau, false));
    }
  }
}

TEST(PlanCli, HandCheckedRoutesOnTheApartment) {
  // hall (0) to kitchen (8) at tau 0.5: through the corridor (2, 3) and the kitchen door (7);
  // the bedroom (10) falls into the false edge through the bathroom wall (10 -> 11)
  auto r = run_topoplan("plan --graph " + apartment() + " --target 8 --source 0 --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  json out = json::parse(r.output);
  EXPECT_EQ(out["path"], json({0, 2, 3, 7, 8}));
  EXPECT_EQ(out["next_hop"][10], 11);
  EXPECT_NEAR(out["path_cost"].get<double>(), out["cost"][0].get<double>(), 1e-9);
  // on the ground-truth adjacency the bedroom goes out through its door (9, 4)
  r = run_topoplan("plan --graph " + apartment() + " --target 8 --source 10 --use-ground-truth --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  out = json::parse(r.output);
  EXPECT_EQ(out["path"], json({10, 9, 4, 3, 7, 8}));
  expect_plan_matches(out, expected_threshold(read_json(apartment()), 8, 0.5, true));
  // above every uncertain probability only the target is reachable: next -1, cost null, no path
  r = run_topoplan("plan --graph " + apartment() + " --target 8 --source 0 --threshold 1 --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  out = json::parse(r.output);
  EXPECT_EQ(out["next_hop"][0], -1);
  EXPECT_TRUE(out["cost"][0].is_null());
  EXPECT_EQ(out["next_hop"][8], 8);
  EXPECT_EQ(out["path"], json::array());
  EXPECT_TRUE(out["path_cost"].is_null());
}

TEST(PlanCli, CustomCostAndBellmanFordAgree) {
  for (double lambda : {0.0, 1.0, 3.0}) {
    const std::string common = "plan --graph " + apartment() + " --target 6 --source 9 --lambda " +
                               std::to_string(lambda) + " --json --planner ";
    const auto a = run_topoplan(common + "custom-cost");
    const auto b = run_topoplan(common + "bellman-ford");
    ASSERT_EQ(a.exit_code, 0) << a.errors;
    ASSERT_EQ(b.exit_code, 0) << b.errors;
    const json ja = json::parse(a.output), jb = json::parse(b.output);
    EXPECT_EQ(ja["next_hop"], jb["next_hop"]);
    EXPECT_EQ(ja["cost"], jb["cost"]);
    EXPECT_EQ(ja["path"], jb["path"]);
    EXPECT_EQ(ja["lambda"], lambda);
    EXPECT_EQ(ja["path"][0], 9);
    EXPECT_EQ(ja["path"].back(), 6);
  }
  // lambda 0 on a graph where every E > 0: every node goes straight to the target
  const auto r = run_topoplan("plan --graph " + apartment() + " --target 6 --planner custom-cost --lambda 0 --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const json out = json::parse(r.output);
  for (int i = 0; i < 12; ++i) EXPECT_EQ(out["next_hop"][i], 6) << i;
}

TEST(PlanCli, HumanReadableOutput) {
  const auto r = run_topoplan("plan --graph " + apartment() + " --target 8 --source 0");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  EXPECT_NE(r.output.find("path: 0 -> 2 -> 3 -> 7 -> 8"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("12 nodes"), std::string::npos) << r.output;
}

TEST(PlanCli, NeuralPlannerIsTheArgmaxOfOneForwardPass) {
  // random embedded-config weights written here, so the test needs no other command
  const std::string tpw = temp_path("plan_cli_planner.tpw");
  {
    WeightWriter w(ModelKind::Planner);
    ErrorDetail e;
    ASSERT_EQ(init_weights(PlannerConfig::embedded().spec(), 11, &w, &e), TP_OK) << e.text;
    ASSERT_EQ(w.write(tpw, &e), TP_OK) << e.text;
  }
  const int target = 5;
  const auto r = run_topoplan("plan --graph " + apartment() + " --target 5 --source 9 --planner neural --weights " +
                              tpw + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const json out = json::parse(r.output);
  // the same pass done directly
  data::Graph g;
  ErrorDetail e;
  ASSERT_EQ(data::read_graph_json(apartment(), &g, &e), TP_OK);
  WeightFile file;
  ASSERT_EQ(WeightFile::open(tpw.c_str(), &file, &e), TP_OK) << e.text;
  std::unique_ptr<PlannerGnn> model;
  ASSERT_EQ(PlannerGnn::load(file, &model, &e), TP_OK) << e.text;
  std::unique_ptr<PlannerState> state;
  ASSERT_EQ(PlannerState::create(*model, ExecOptions{}, &state, &e), TP_OK) << e.text;
  const auto d = g.distances();
  // the planners' input rule: no self-edges (the file has E_ii = 1)
  std::vector<float> e0 = g.edge_probabilities;
  for (int i = 0; i < g.n; ++i) e0[std::size_t(i) * g.n + i] = 0.0f;
  PlannerInput in;
  in.num_nodes = g.n;
  in.features = g.features.data();
  in.probabilities = e0.data();
  in.distances = d.data();
  in.target = target;
  std::vector<float> a(std::size_t(g.n) * g.n);
  ASSERT_EQ(model->forward(in, *state, a.data(), nullptr, &e), TP_OK) << e.text;
  for (int i = 0; i < g.n; ++i) {
    int best = 0;
    for (int j = 1; j < g.n; ++j)
      if (a[i * g.n + j] > a[i * g.n + best]) best = j;
    if (i == target) best = target;
    EXPECT_EQ(out["next_hop"][i].get<int>(), best) << i;
    if (i != target) {
      EXPECT_NEAR(out["cost"][i].get<double>(), -std::log(a[i * g.n + best]), 1e-5) << i;
    }
  }
  EXPECT_EQ(out["planner"], "neural");
  EXPECT_TRUE(out.contains("path"));
}

TEST(PlanCli, BadUsageAndBadFiles) {
  struct Case {
    const char* args;
    int exit_code;
    const char* message;
  };
  const std::string bad_graph = temp_path("plan_cli_bad.json");
  std::ofstream(bad_graph) << R"({"positions": [[0, 0], [1, 0]], "edge_probabilities": [[1, 0.5], [1.5, 1]]})";
  const std::string g = " --graph " + apartment();
  const std::vector<std::pair<std::string, std::pair<int, std::string>>> cases = {
      {"plan --target 1", {2, "--graph"}},
      {"plan" + g, {2, "--target"}},
      {"plan" + g + " --target 12", {2, "not a node"}},
      {"plan" + g + " --target -1", {2, "not a node"}},
      {"plan" + g + " --target 1 --source 40", {2, "--source"}},
      {"plan" + g + " --target x", {2, "integer"}},
      {"plan" + g + " --target 1 --planner dijkstra", {2, "--planner"}},
      {"plan" + g + " --target 1 --threshold 1.5", {2, "[0, 1]"}},
      {"plan" + g + " --target 1 --planner custom-cost --lambda -1", {2, "--lambda"}},
      {"plan" + g + " --target 1 --planner custom-cost --threshold 0.3", {2, "--threshold"}},
      {"plan" + g + " --target 1 --lambda 2", {2, "--lambda"}},
      {"plan" + g + " --target 1 --planner neural", {2, "--weights"}},
      {"plan" + g + " --target 1 --bogus 3", {2, "--bogus"}},
      {"plan" + g + " --target 1 --planner neural --weights /nonexistent/w.tpw", {1, "w.tpw"}},
      {"plan --graph /nonexistent/g.json --target 0", {1, "g.json"}},
      {"plan --graph " + bad_graph + " --target 0", {1, "edge_probabilities[1][0]"}},
  };
  for (const auto& c : cases) {
    const auto r = run_topoplan(c.first);
    EXPECT_EQ(r.exit_code, c.second.first) << c.first << "\n" << r.errors;
    EXPECT_NE(r.errors.find(c.second.second), std::string::npos) << c.first << "\n" << r.errors;
  }
}

}  // namespace
}  // namespace tp::testing
