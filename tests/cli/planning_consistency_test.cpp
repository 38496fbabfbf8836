// Every caller of planning gives the same answer: on 200 random graphs (half of them with
// E_ii = 1, half with E_ii = 0), `topoplan plan --json`, plan_next_waypoint(), tp_planner_plan(),
// the Navigator and `eval-planner --plans-out` agree on every node's next hop and loop verdict,
// and the command line and the C API on the path and its cost, for the neural planner (random
// weights, which loop often) and the symbolic ones.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli_helpers.h"
#include "data/graph.h"
#include "topoplan.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/model_init.h"
#include "topoplan/nav/navigator.h"

namespace tp::testing {
namespace {

using nlohmann::json;

constexpr int kGraphs = 200, kTarget = 5, kSource = 0;

std::vector<data::Graph> random_graphs() {
  Rng rng(2027);
  std::vector<data::Graph> out;
  for (int k = 0; k < kGraphs; ++k) {
    const int n = 12 + int(rng.below(5));
    data::Graph g = data::Graph::zeros(n);
    g.name = "g" + std::to_string(k);
    for (int i = 0; i < n; ++i) {
      g.positions[2 * i] = rng.uniform(0.f, 10.f);
      g.positions[2 * i + 1] = rng.uniform(0.f, 10.f);
    }
    g.ground_truth_adjacency.assign(std::size_t(n) * n, 0.f);
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) {
        const bool edge = g.distance(i, j) < 4.f && rng.uniform() < 0.7f;
        const float p = edge ? rng.uniform(0.4f, 0.99f) : rng.uniform(0.01f, 0.6f);
        g.edge_probabilities[std::size_t(i) * n + j] = g.edge_probabilities[std::size_t(j) * n + i] = p;
        g.ground_truth_adjacency[std::size_t(i) * n + j] = g.ground_truth_adjacency[std::size_t(j) * n + i] = edge;
      }
    if (k % 2 == 1)
      for (int i = 0; i < n; ++i) g.edge_probabilities[std::size_t(i) * n + i] = 1.f;  // the map's convention
    out.push_back(g);
  }
  return out;
}

// What one caller said about one graph.
struct Answer {
  std::vector<int> next;
  std::vector<int> loop;
  std::vector<int> path;  // from kSource; empty when it loops or breaks
  float path_cost = kInfiniteCost;
};

struct Kind {
  const char* name;
  tp_planner_kind c;
  PlannerKind cpp;
  const char* flags;
};
const Kind kKinds[4] = {{"neural", TP_PLANNER_NEURAL, PlannerKind::Neural, ""},
                        {"threshold", TP_PLANNER_THRESHOLD, PlannerKind::Threshold, " --threshold 0.5"},
                        {"custom-cost", TP_PLANNER_CUSTOM_COST, PlannerKind::CustomCost, " --lambda 1"},
                        {"bellman-ford", TP_PLANNER_BELLMAN_FORD, PlannerKind::BellmanFord, " --lambda 1"}};

std::vector<Answer> command_line(const Kind& k, const std::string& set, const std::string& weights) {
  const auto r = run_topoplan("plan --graph " + set + " --target " + std::to_string(kTarget) + " --source " +
                              std::to_string(kSource) + " --planner " + k.name + k.flags +
                              (k.cpp == PlannerKind::Neural ? " --weights " + weights : std::string()) + " --json");
  EXPECT_EQ(r.exit_code, 0) << r.errors;
  std::vector<Answer> out;
  std::istringstream lines(r.output);
  for (std::string line; std::getline(lines, line);) {
    const json j = json::parse(line);
    Answer a;
    a.next = j["next_hop"].get<std::vector<int>>();
    for (const auto& v : j["loop"]) a.loop.push_back(v.get<bool>());
    if (j["path_end"] == "target") {
      a.path = j["path"].get<std::vector<int>>();
      a.path_cost = j["path_cost"].get<float>();
    }
    out.push_back(a);
  }
  return out;
}

tp_map* c_map(const data::Graph& g) {
  tp_map* m = nullptr;
  EXPECT_EQ(tp_map_create(32, 0, 1.0f, &m), TP_OK);
  std::vector<float> to(std::size_t(g.n)), from(std::size_t(g.n));
  for (int i = 0; i < g.n; ++i) {
    for (int j = 0; j < i; ++j) to[j] = g.probability(i, j), from[j] = g.probability(j, i);
    EXPECT_EQ(tp_map_insert(m, g.x(i), g.y(i), 0.f, nullptr, to.data(), from.data(), nullptr), TP_OK);
  }
  return m;
}

tp_plan_request c_request(const Kind& k, int current) {
  tp_plan_request r = tp_plan_request_default();
  r.planner = k.c;
  r.threshold = 0.5f;
  r.lambda = 1.f;
  r.current_node = current;
  r.target_node = kTarget;
  return r;
}

// plan_next_waypoint() from every node, tp_planner_plan() for the whole field and the path
void c_api(const Kind& k, const data::Graph& g, tp_state* state, Answer* waypoint, Answer* whole) {
  tp_map* m = c_map(g);
  tp_state* s = k.cpp == PlannerKind::Neural ? state : nullptr;
  for (int i = 0; i < g.n; ++i) {
    const tp_plan_request r = c_request(k, i);
    tp_waypoint w;
    const tp_status st = plan_next_waypoint(m, s, &r, &w);
    ASSERT_TRUE(st == TP_OK || st == TP_ERR_NO_PATH) << tp_map_errmsg(m);
    waypoint->next.push_back(st == TP_OK ? w.next_node : -1);
    waypoint->loop.push_back(st == TP_OK ? w.loop : 0);
  }
  const tp_plan_request r = c_request(k, kSource);
  whole->next.assign(std::size_t(g.n), -9);
  std::vector<float> cost(std::size_t(g.n));
  std::vector<int> path(std::size_t(g.n));
  int len = 0;
  const tp_status st = tp_planner_plan(m, s, &r, whole->next.data(), cost.data(), path.data(), g.n, &len);
  ASSERT_TRUE(st == TP_OK || st == TP_ERR_NO_PATH) << tp_map_errmsg(m);
  if (st == TP_OK) {
    whole->path.assign(path.begin(), path.begin() + len);
    // the symbolic cost to the target, or the neural path's sum of -log A (summed from the end)
    if (k.cpp == PlannerKind::Neural) {
      float c = 0.f;
      for (int h = len - 2; h >= 0; --h) c = cost[std::size_t(path[h])] + c;
      whole->path_cost = c;
    } else {
      whole->path_cost = cost[kSource];
    }
  }
  tp_map_free(m);
}

// Always forward: the navigator's first step plans from the node the robot stands on.
class Forward : public LocalController {
 public:
  void reset() override {}
  Status act(const NodePose&, float, float, const float*, Action* a, ErrorDetail*) override {
    *a = Action::Forward;
    return TP_OK;
  }
};

void navigator(const Kind& k, const data::Graph& g, const PlannerGnn* model, PlannerState* state, Answer* out) {
  TopoMap map(g.n, 0);
  std::vector<NodePose> poses(std::size_t(g.n));
  for (int i = 0; i < g.n; ++i) poses[std::size_t(i)] = NodePose{g.x(i), g.y(i), 0.f};
  ASSERT_EQ(map.assign(g.n, poses.data(), nullptr, g.edge_probabilities.data(), nullptr), TP_OK);
  NavigatorOptions o;
  o.plan.planner = k.cpp;
  o.plan.threshold = 0.5f;
  o.plan.lambda = 1.f;
  o.success_radius = 0.f;
  std::unique_ptr<Navigator> nav;
  ASSERT_EQ(Navigator::create(map, o, model, state, &nav, nullptr), TP_OK);
  Forward ctl;
  for (int i = 0; i < g.n; ++i) {
    if (i == kTarget) {  // a robot on the target node has arrived: nothing to plan
      out->next.push_back(kTarget);
      out->loop.push_back(0);
      continue;
    }
    ASSERT_EQ(nav->begin(kTarget, ctl, nullptr), TP_OK);
    NavStep s;
    ASSERT_EQ(nav->step(poses[std::size_t(i)], nullptr, &s, nullptr), TP_OK);
    ASSERT_EQ(s.current_node, i);
    out->next.push_back(i == kTarget ? kTarget : s.next_node);
    out->loop.push_back(s.loop);
  }
}

// eval-planner's decisions for target kTarget of every graph, by method name prefix
std::map<std::string, std::vector<Answer>> evaluator(const std::string& dir, const std::string& weights) {
  const std::string plans = temp_path("consistency_plans.jsonl");
  const auto r = run_topoplan("eval-planner --graphs " + dir + " --weights " + weights +
                              " --thresholds 0.5 --lambdas 1 --resamples 0 --threads 2 --plans-out " + plans);
  EXPECT_EQ(r.exit_code, 0) << r.errors;
  std::map<std::string, std::vector<Answer>> out;
  std::ifstream in(plans);
  for (std::string line; std::getline(in, line);) {
    const json j = json::parse(line);
    if (j["target"] != kTarget) continue;
    const std::string m = j["method"];
    const char* key = m.rfind("neural", 0) == 0 ? "neural" : m.rfind("threshold", 0) == 0 ? "threshold"
                      : m.rfind("custom", 0) == 0                                          ? "custom-cost"
                                                                                           : "oracle";
    Answer a;
    a.next = j["next_hop"].get<std::vector<int>>();
    a.loop = j["loop"].get<std::vector<int>>();
    auto& v = out[key];
    EXPECT_EQ(j["graph"].get<std::size_t>(), v.size());
    v.push_back(a);
  }
  std::remove(plans.c_str());
  return out;
}

TEST(PlanningConsistency, EveryCallerGivesTheSameNextHopsLoopsAndPaths) {
  // the graphs, as a set for the command line and a split for the evaluator
  const std::vector<data::Graph> graphs = random_graphs();
  const std::string dir = temp_path("consistency_graphs");
  std::filesystem::create_directories(dir);
  const std::string set = dir + "/test.tpg";
  ErrorDetail e;
  ASSERT_EQ(data::write_graphs_binary(set, graphs, &e), TP_OK) << e.text;
  // a small planner without visual features, at the authors' initialisation
  PlannerConfig c;
  c.N = 16;
  c.K = 0;
  c.use_visual = false;
  c.M = c.H = c.R = 16;
  c.steps = 3;
  const std::string weights = temp_path("consistency_planner.tpw");
  {
    WeightWriter w(ModelKind::Planner);
    ASSERT_EQ(init_weights(c.spec(), 5, &w, &e), TP_OK) << e.text;
    ASSERT_EQ(w.write(weights, &e), TP_OK) << e.text;
  }
  WeightFile file;
  ASSERT_EQ(WeightFile::open(weights.c_str(), &file, &e), TP_OK) << e.text;
  std::unique_ptr<PlannerGnn> model;
  ASSERT_EQ(PlannerGnn::load(file, &model, &e), TP_OK);
  std::unique_ptr<PlannerState> nav_state;
  ASSERT_EQ(PlannerState::create(*model, ExecOptions{}, &nav_state, &e), TP_OK);
  tp_model* c_model = nullptr;
  ASSERT_EQ(tp_model_load_file(weights.c_str(), &c_model, nullptr, 0), TP_OK);
  tp_state* c_state = nullptr;
  ASSERT_EQ(tp_state_create(c_model, TP_BACKEND_DEFAULT, 1, &c_state), TP_OK);

  const auto eval = evaluator(dir, weights);
  int loops = 0, nodes = 0, looping_paths = 0;
  for (const Kind& k : kKinds) {
    const std::vector<Answer> cli = command_line(k, set, weights);
    ASSERT_EQ(cli.size(), graphs.size()) << k.name;
    for (std::size_t gi = 0; gi < graphs.size(); ++gi) {
      const data::Graph& g = graphs[gi];
      Answer wp, whole, nav;
      c_api(k, g, c_state, &wp, &whole);
      navigator(k, g, model.get(), nav_state.get(), &nav);
      const std::string where = std::string(k.name) + " graph " + std::to_string(gi);
      EXPECT_EQ(cli[gi].next, wp.next) << where << ": plan_next_waypoint";
      EXPECT_EQ(cli[gi].next, whole.next) << where << ": tp_planner_plan";
      EXPECT_EQ(cli[gi].next, nav.next) << where << ": navigator";
      EXPECT_EQ(cli[gi].loop, wp.loop) << where << ": plan_next_waypoint loop";
      EXPECT_EQ(cli[gi].loop, nav.loop) << where << ": navigator loop";
      EXPECT_EQ(cli[gi].path, whole.path) << where << ": path";
      if (!cli[gi].path.empty()) {
        EXPECT_NEAR(cli[gi].path_cost, whole.path_cost, 1e-5f * std::max(1.f, std::abs(cli[gi].path_cost))) << where;
      } else {
        looping_paths += k.cpp == PlannerKind::Neural;
      }
      if (k.cpp != PlannerKind::BellmanFord) {  // eval-planner sweeps threshold and custom cost
        const auto it = eval.find(k.name);
        ASSERT_NE(it, eval.end()) << k.name;
        ASSERT_EQ(it->second.size(), graphs.size());
        EXPECT_EQ(cli[gi].next, it->second[gi].next) << where << ": eval-planner";
        EXPECT_EQ(cli[gi].loop, it->second[gi].loop) << where << ": eval-planner loop";
      }
      for (int l : cli[gi].loop) loops += l, ++nodes;
    }
  }
  // the random planner loops from some nodes and not from others, so both verdicts were compared
  EXPECT_GT(loops, 0);
  EXPECT_LT(loops, nodes);
  EXPECT_GT(looping_paths, 0);
  tp_state_free(c_state);
  tp_model_free(c_model);
  std::filesystem::remove_all(dir);
  std::remove(weights.c_str());
}

// The diagonal convention: a graph file with E_ii = 1 and the same file with E_ii = 0 plan the same.
TEST(PlanningConsistency, TheDiagonalOfEChangesNothing) {
  data::Graph g;
  ErrorDetail e;
  ASSERT_EQ(data::read_graph_json(source_path("examples/graphs/apartment.json"), &g, &e), TP_OK);
  data::Graph zero = g;
  for (int i = 0; i < g.n; ++i) zero.edge_probabilities[std::size_t(i) * g.n + i] = 0.f;
  const std::string a = temp_path("diag_one.json"), b = temp_path("diag_zero.json");
  ASSERT_EQ(data::write_graph_json(a, g, &e), TP_OK);
  ASSERT_EQ(data::write_graph_json(b, zero, &e), TP_OK);
  for (const char* planner : {"neural --weights " TOPOPLAN_SOURCE_DIR "/weights/planner_probs_embedded.tpw",
                              "threshold", "custom-cost --lambda 5", "bellman-ford --lambda 5"}) {
    const std::string args = " --target 9 --source 0 --json --planner " + std::string(planner);
    const auto ra = run_topoplan("plan --graph " + a + args), rb = run_topoplan("plan --graph " + b + args);
    ASSERT_EQ(ra.exit_code, 0) << ra.errors;
    ASSERT_EQ(rb.exit_code, 0) << rb.errors;
    json ja = json::parse(ra.output), jb = json::parse(rb.output);
    ja.erase("graph");
    jb.erase("graph");
    EXPECT_EQ(ja, jb) << planner;
  }
  std::remove(a.c_str());
  std::remove(b.c_str());
}

}  // namespace
}  // namespace tp::testing
