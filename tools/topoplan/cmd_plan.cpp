// topoplan plan: every node's next hop and cost toward a target on a graph file, by a symbolic
// planner (threshold, custom cost, Bellman-Ford) or the neural planner (a .tpw planner file).
// Graph format and output keys: docs/graph-format.md.
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "topoplan/cli.h"
#include "topoplan/core/tpw.h"
#include "topoplan/map/symbolic_planners.h"
#include "topoplan/models/planner_gnn.h"

#include "data/graph.h"

namespace tp::cli {
namespace {

constexpr const char* kUsage =
    "usage: topoplan plan --graph G.json --target T [--source S]\n"
    "                     [--planner neural|threshold|custom-cost|bellman-ford]\n"
    "                     [--threshold TAU] [--lambda LAMBDA] [--weights F.tpw]\n"
    "                     [--use-ground-truth] [--json]\n"
    "  Plans toward node T (0-based) on the graph G (JSON or TPGB binary holding one graph;\n"
    "  docs/graph-format.md) and prints, for every node, its next hop and its cost to T, and the\n"
    "  path from S when given.\n"
    "  --planner            threshold (default): Dijkstra on the edges with E >= TAU, cost D\n"
    "                       custom-cost: Dijkstra on D - LAMBDA log E (eq. 8; E = 0 is no edge)\n"
    "                       bellman-ford: Bellman-Ford on the same cost\n"
    "                       neural: the planner GNN of --weights; next hop = argmax_j A[i][j],\n"
    "                       cost = -log A[i][next hop] (the confidence of one step, not additive)\n"
    "  --threshold TAU      in [0, 1], default 0.5 (threshold planner)\n"
    "  --lambda LAMBDA      >= 0, default 1 (custom-cost, bellman-ford)\n"
    "  --use-ground-truth   symbolic: plan on the ground-truth adjacency instead of E;\n"
    "                       neural: feed it as the adjacency input (models trained with it)\n"
    "  --json               one JSON object: next_hop (-1 = no path), cost (null = unreachable),\n"
    "                       path and path_cost with --source\n";

struct PlanResult {
  std::vector<int> next_hop;
  std::vector<float> cost;
};

int plan_neural(const data::Graph& g, int target, const std::string& weights, bool ground_truth,
                PlanResult* out) {
  ErrorDetail e;
  WeightFile file;
  if (WeightFile::open(weights.c_str(), &file, &e) != TP_OK) return failure("plan", weights + ": " + e.text);
  if (file.kind() != ModelKind::Planner)
    return failure("plan", weights + " holds a " + model_kind_name(file.kind()) + " model, not a planner");
  std::unique_ptr<PlannerGnn> model;
  if (PlannerGnn::load(file, &model, &e) != TP_OK) return failure("plan", weights + ": " + e.text);
  const PlannerConfig& c = model->config();
  if (g.n > c.N)
    return failure("plan", "the graph has " + std::to_string(g.n) + " nodes, the planner takes at most " +
                               std::to_string(c.N));
  if (c.use_visual && (!g.has_features() || g.feature_dim != c.K))
    return failure("plan", "the planner needs " + std::to_string(c.K) + "-float node features, the graph has " +
                               (g.has_features() ? std::to_string(g.feature_dim) + "-float ones" : "none"));
  if (ground_truth && !c.input_adjacency)
    return failure("plan", "--use-ground-truth: this planner takes no adjacency input");
  if (ground_truth && !g.has_ground_truth())
    return failure("plan", "--use-ground-truth: the graph has no ground_truth_adjacency");
  std::unique_ptr<PlannerState> state;
  if (PlannerState::create(*model, ExecOptions{}, &state, &e) != TP_OK) return failure("plan", e.text);

  const std::vector<float> d = g.distances();
  PlannerInput in;
  in.num_nodes = g.n;
  in.features = c.use_visual ? g.features.data() : nullptr;
  in.probabilities = g.edge_probabilities.data();
  in.adjacency = ground_truth ? g.ground_truth_adjacency.data() : nullptr;
  in.distances = d.data();
  in.target = target;
  std::vector<float> a(std::size_t(g.n) * g.n);
  if (model->forward(in, *state, a.data(), nullptr, &e) != TP_OK) return failure("plan", e.text);

  // one pass answers every node: next hop = argmax of its row (lowest index on ties)
  out->next_hop.assign(g.n, kNoNode);
  out->cost.assign(g.n, kInfiniteCost);
  for (int i = 0; i < g.n; ++i) {
    const float* row = a.data() + std::size_t(i) * g.n;
    int best = 0;
    for (int j = 1; j < g.n; ++j)
      if (row[j] > row[best]) best = j;
    if (i == target) {
      out->next_hop[i] = target;
      out->cost[i] = 0.f;
    } else {
      out->next_hop[i] = best;
      out->cost[i] = row[best] > 0.f ? -std::log(row[best]) : kInfiniteCost;
    }
  }
  return 0;
}

int plan_symbolic_graph(const data::Graph& g, int target, const PlanParams& params, bool ground_truth,
                        PlanResult* out) {
  if (ground_truth && !g.has_ground_truth())
    return failure("plan", "--use-ground-truth: the graph has no ground_truth_adjacency");
  const std::vector<float> d = g.distances();
  const std::vector<float>& e = ground_truth ? g.ground_truth_adjacency : g.edge_probabilities;
  PlanScratch scratch(g.n);
  out->next_hop.assign(g.n, kNoNode);
  out->cost.assign(g.n, kInfiniteCost);
  ErrorDetail detail;
  if (plan_symbolic(GraphView{g.n, g.n, e.data(), d.data()}, target, params, scratch, out->next_hop.data(),
                    out->cost.data(), &detail) != TP_OK)
    return failure("plan", detail.text);
  return 0;
}

nlohmann::ordered_json number_or_null(float v) {
  return std::isfinite(v) ? nlohmann::ordered_json(double(v)) : nlohmann::ordered_json(nullptr);
}

int run_plan(const std::vector<std::string>& argv) {
  static const std::vector<std::string> kFlags = {"json", "help", "use-ground-truth"};
  Args args(argv, kFlags);
  if (args.has("help")) {
    std::printf("%s", kUsage);
    return 0;
  }
  for (const auto& u : args.unknown({"json", "help", "use-ground-truth", "graph", "target", "source", "planner",
                                     "threshold", "lambda", "weights"}))
    return usage_error("plan", "unknown option --" + u);
  if (!args.positionals().empty()) return usage_error("plan", "unexpected argument '" + args.positionals()[0] + "'");
  if (!args.has("graph")) return usage_error("plan", "--graph is required");
  if (!args.has("target")) return usage_error("plan", "--target is required");
  const std::string planner = args.get("planner", "threshold");
  const bool neural = planner == "neural";
  SymbolicPlanner symbolic = SymbolicPlanner::Threshold;
  if (!neural && !parse_symbolic_planner(planner.c_str(), &symbolic))
    return usage_error("plan", "--planner must be neural, threshold, custom-cost or bellman-ford, not '" + planner + "'");
  const int64_t target = args.get_int("target", 0);
  const int64_t source = args.get_int("source", -1);
  const double threshold = args.get_double("threshold", 0.5);
  const double lambda = args.get_double("lambda", 1.0);
  if (!args.ok()) return usage_error("plan", args.error());
  if (args.has("threshold") && (neural || symbolic != SymbolicPlanner::Threshold))
    return usage_error("plan", "--threshold applies to --planner threshold only");
  if (args.has("lambda") && (neural || symbolic == SymbolicPlanner::Threshold))
    return usage_error("plan", "--lambda applies to --planner custom-cost and bellman-ford only");
  if (!(threshold >= 0.0 && threshold <= 1.0)) return usage_error("plan", "--threshold must be in [0, 1]");
  if (!(std::isfinite(lambda) && lambda >= 0.0)) return usage_error("plan", "--lambda must be finite and >= 0");
  if (neural && !args.has("weights")) return usage_error("plan", "--planner neural needs --weights F.tpw");
  if (!neural && args.has("weights")) return usage_error("plan", "--weights applies to --planner neural only");
  const bool ground_truth = args.has("use-ground-truth");

  // the graph
  const std::string path = args.get("graph");
  std::vector<data::Graph> graphs;
  ErrorDetail e;
  if (data::read_graphs(path, &graphs, &e) != TP_OK) return failure("plan", e.text);
  if (graphs.size() != 1)
    return failure("plan", path + " holds " + std::to_string(graphs.size()) + " graphs; plan takes one");
  const data::Graph& g = graphs[0];
  if (target < 0 || target >= g.n)
    return usage_error("plan", "--target " + std::to_string(target) + " is not a node (the graph has " +
                                   std::to_string(g.n) + ", 0-based)");
  if (args.has("source") && (source < 0 || source >= g.n))
    return usage_error("plan", "--source " + std::to_string(source) + " is not a node (the graph has " +
                                   std::to_string(g.n) + ", 0-based)");

  PlanResult r;
  PlanParams params;
  params.planner = symbolic;
  params.threshold = float(threshold);
  params.lambda = float(lambda);
  const int rc = neural ? plan_neural(g, int(target), args.get("weights"), ground_truth, &r)
                        : plan_symbolic_graph(g, int(target), params, ground_truth, &r);
  if (rc != 0) return rc;

  // the path from the source, if any (a neural chain that loops has none)
  std::vector<int> route;
  float route_cost = kInfiniteCost;
  if (args.has("source")) {
    std::vector<int> buf(std::size_t(g.n));
    int len = 0;
    if (extract_path(r.next_hop.data(), g.n, int(source), int(target), buf.data(), g.n, &len, nullptr) == TP_OK) {
      route.assign(buf.begin(), buf.begin() + len);
      if (neural) {
        // the path's length in metres: the symbolic costs are sums already
        route_cost = 0.f;
        for (std::size_t k = 1; k < route.size(); ++k) route_cost += g.distance(route[k - 1], route[k]);
      } else {
        route_cost = r.cost[std::size_t(source)];
      }
    }
  }

  if (args.has("json")) {
    nlohmann::ordered_json j;  // keys in the documented order
    j["graph"] = path;
    if (!g.name.empty()) j["name"] = g.name;
    j["n"] = g.n;
    j["planner"] = planner;
    j["target"] = target;
    if (!neural && symbolic == SymbolicPlanner::Threshold) j["threshold"] = threshold;
    if (!neural && symbolic != SymbolicPlanner::Threshold) j["lambda"] = lambda;
    if (ground_truth) j["use_ground_truth"] = true;
    j["next_hop"] = r.next_hop;
    nlohmann::ordered_json costs = nlohmann::ordered_json::array();
    for (float c : r.cost) costs.push_back(number_or_null(c));
    j["cost"] = costs;
    if (args.has("source")) {
      j["source"] = source;
      j["path"] = route;
      j["path_cost"] = route.empty() ? nlohmann::ordered_json(nullptr) : number_or_null(route_cost);
      if (neural) j["path_length_m"] = j["path_cost"];
    }
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }

  std::printf("graph %s%s%s: %d nodes; planner %s", path.c_str(), g.name.empty() ? "" : " (",
              g.name.empty() ? "" : (g.name + ")").c_str(), g.n, planner.c_str());
  if (!neural && symbolic == SymbolicPlanner::Threshold) std::printf(" (threshold %g)", threshold);
  if (!neural && symbolic != SymbolicPlanner::Threshold) std::printf(" (lambda %g)", lambda);
  if (ground_truth) std::printf(" on the ground-truth adjacency");
  std::printf("; target %lld\n", (long long)target);
  std::printf("%6s %6s %12s\n", "node", "next", neural ? "-log A" : "cost");
  for (int i = 0; i < g.n; ++i) {
    char cost[32];
    if (std::isfinite(r.cost[i])) std::snprintf(cost, sizeof cost, "%.4f", double(r.cost[i]));
    else std::snprintf(cost, sizeof cost, "inf");
    if (r.next_hop[i] == kNoNode) std::printf("%6d %6s %12s\n", i, "-", cost);
    else std::printf("%6d %6d %12s\n", i, r.next_hop[i], cost);
  }
  if (args.has("source")) {
    if (route.empty()) {
      std::printf("no path from %lld to %lld\n", (long long)source, (long long)target);
    } else {
      std::printf("path:");
      for (std::size_t k = 0; k < route.size(); ++k) std::printf("%s%d", k ? " -> " : " ", route[k]);
      std::printf(neural ? " (%.4f m)\n" : " (cost %.4f)\n", double(route_cost));
    }
  }
  return 0;
}


Registration reg{"plan", "next hop and cost of every node toward a target on a graph file", run_plan};

}  // namespace
}  // namespace tp::cli
