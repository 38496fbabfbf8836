// topoplan plan: every node's next hop and cost toward a target on a graph file, through the one
// planning path (topoplan/nav/plan.h) that plan_next_waypoint() and the navigator use: a symbolic
// planner (threshold, custom cost, Bellman-Ford) or the neural planner (a .tpw planner file),
// loops of the neural chain reported and, with --fallback, replaced.
// Graph format and output keys: docs/graph-format.md.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "data/graph.h"
#include "topoplan/cli.h"
#include "topoplan/core/tpw.h"
#include "topoplan/nav/plan.h"

namespace tp::cli {
namespace {

constexpr const char* kUsage =
    "usage: topoplan plan --graph G --target T [--source S] [--index K]\n"
    "                     [--planner neural|threshold|custom-cost|bellman-ford]\n"
    "                     [--threshold TAU] [--lambda LAMBDA] [--weights F.tpw] [--use-ground-truth]\n"
    "                     [--fallback none|sample|threshold|custom-cost|bellman-ford] [--sample --seed S]\n"
    "                     [--json]\n"
    "  Plans toward node T (0-based) on the graph G (JSON, or a TPGB set: --index K picks graph K;\n"
    "  with --json and no --index every graph of the set is planned, one JSON object a line;\n"
    "  docs/graph-format.md) and prints, for every node, its next hop and its cost to T, and the\n"
    "  path from S when given. Planners see no self-edges: E_ii is read as 0.\n"
    "  --planner            threshold (default): Dijkstra on the edges with E >= TAU, cost D\n"
    "                       custom-cost: Dijkstra on D - LAMBDA log E (eq. 8; E = 0 is no edge)\n"
    "                       bellman-ford: Bellman-Ford on the same cost\n"
    "                       neural: the planner GNN of --weights; next hop = argmax_j A[i][j],\n"
    "                       cost = -log A[i][next hop] (the confidence of one step, not additive)\n"
    "  --threshold TAU      in [0, 1], default 0.5 (threshold planner or fallback)\n"
    "  --lambda LAMBDA      >= 0, default 1 (custom-cost, bellman-ford, as planner or fallback)\n"
    "  --use-ground-truth   symbolic: plan on the ground-truth adjacency instead of E;\n"
    "                       neural: feed it as the adjacency input (models trained with it)\n"
    "  --fallback F         where the neural argmax chain from a node cycles without reaching T (a\n"
    "                       loop, always reported), take F's next hop instead (default none)\n"
    "  --sample --seed S    neural: next hops sampled from A (one draw per node, in node order)\n"
    "  --json               one JSON object: next_hop (-1 = no path), cost (null = unreachable),\n"
    "                       loop, fallback_used; path, path_end, path_cost, path_length_m with --source\n";

nlohmann::ordered_json number_or_null(float v) {
  return std::isfinite(v) ? nlohmann::ordered_json(double(v)) : nlohmann::ordered_json(nullptr);
}

// What one `plan` run asks for, parsed and checked.
struct Request {
  std::string path, weights;
  PlanOptions options;
  int64_t target = 0, source = -1, index = -1;
  uint64_t seed = 0;
  bool json = false;
  bool lines = false;  // several graphs: one JSON object a line
};

// The planner model (neural) and the planning path over it, for graphs of up to `capacity` nodes.
struct Planning {
  WeightFile file;
  std::unique_ptr<PlannerGnn> model;
  std::unique_ptr<PlannerState> state;
  std::unique_ptr<Planner> planner;
};

int make_planning(const Request& r, int capacity, Planning* p) {
  ErrorDetail e;
  if (r.options.planner == PlannerKind::Neural) {
    if (WeightFile::open(r.weights.c_str(), &p->file, &e) != TP_OK) return failure("plan", r.weights + ": " + e.text);
    if (p->file.kind() != ModelKind::Planner)
      return failure("plan", r.weights + " holds a " + model_kind_name(p->file.kind()) + " model, not a planner");
    if (PlannerGnn::load(p->file, &p->model, &e) != TP_OK) return failure("plan", r.weights + ": " + e.text);
    if (capacity > p->model->config().N)
      return failure("plan", "a graph has " + std::to_string(capacity) + " nodes, the planner takes at most " +
                                 std::to_string(p->model->config().N));
    if (PlannerState::create(*p->model, ExecOptions{}, &p->state, &e) != TP_OK) return failure("plan", e.text);
  }
  if (Planner::create(capacity, p->model.get(), p->state.get(), &p->planner, &e) != TP_OK)
    return failure("plan", e.text);
  return 0;
}

GraphView graph_view(const data::Graph& g, const std::vector<float>& distances) {
  GraphView v;
  v.n = v.stride = g.n;
  v.probabilities = g.edge_probabilities.data();
  v.distances = distances.data();
  v.ground_truth = g.has_ground_truth() ? g.ground_truth_adjacency.data() : nullptr;
  v.features = g.has_features() ? g.features.data() : nullptr;
  v.feature_dim = g.feature_dim;
  return v;
}

const char* chain_end_name(ChainEnd e) {
  return e == ChainEnd::Target ? "target" : e == ChainEnd::Loop ? "loop" : "no-path";
}

// Plans one graph and prints it (a JSON line, or the table).
int plan_graph(const Request& r, const data::Graph& g, Planner& planner) {
  if (r.target >= g.n)
    return usage_error("plan", "--target " + std::to_string(r.target) + " is not a node of " +
                                   (g.name.empty() ? r.path : g.name) + " (" + std::to_string(g.n) + " nodes, 0-based)");
  if (r.source >= g.n)
    return usage_error("plan", "--source " + std::to_string(r.source) + " is not a node (the graph has " +
                                   std::to_string(g.n) + ", 0-based)");
  const std::vector<float> d = g.distances();
  ErrorDetail e;
  if (planner.plan(graph_view(g, d), PlanKey{}, int(r.target), r.options, &e) != TP_OK) return failure("plan", e.text);
  // every node's decision, as plan_next_waypoint() makes it (one draw per node when sampling)
  Rng rng(r.seed);
  std::vector<PlanDecision> dec(std::size_t(g.n));
  for (int i = 0; i < g.n; ++i) dec[std::size_t(i)] = planner.decision(i, r.options.sample ? &rng : nullptr);
  std::vector<int> route(std::size_t(g.n));
  int len = 0;
  ChainEnd end = ChainEnd::NoPath;
  float metres = 0, route_cost = kInfiniteCost;
  if (r.source >= 0 &&
      planner.path(int(r.source), route.data(), g.n, &len, &end, &metres, &route_cost, &e) != TP_OK)
    return failure("plan", e.text);
  route.resize(std::size_t(len));
  const bool neural = r.options.planner == PlannerKind::Neural;

  if (r.json) {
    nlohmann::ordered_json j;  // keys in the documented order
    j["graph"] = r.path;
    if (!g.name.empty()) j["name"] = g.name;
    j["n"] = g.n;
    j["planner"] = planner_kind_name(r.options.planner);
    j["target"] = r.target;
    if (r.options.planner == PlannerKind::Threshold || r.options.fallback == LoopFallback::Threshold)
      j["threshold"] = r.options.threshold;
    if (r.options.planner == PlannerKind::CustomCost || r.options.planner == PlannerKind::BellmanFord ||
        r.options.fallback == LoopFallback::CustomCost || r.options.fallback == LoopFallback::BellmanFord)
      j["lambda"] = r.options.lambda;
    if (r.options.use_ground_truth) j["use_ground_truth"] = true;
    j["fallback"] = loop_fallback_name(r.options.fallback);
    nlohmann::ordered_json hops = nlohmann::ordered_json::array(), costs = hops, loops = hops, used = hops;
    for (const PlanDecision& x : dec) {
      hops.push_back(x.next);
      costs.push_back(number_or_null(x.next == kNoNode ? kInfiniteCost : x.cost));
      loops.push_back(x.loop);
      used.push_back(x.fallback_used == LoopFallback::None ? nlohmann::ordered_json(nullptr)
                                                           : nlohmann::ordered_json(loop_fallback_name(x.fallback_used)));
    }
    j["next_hop"] = hops;
    j["cost"] = costs;
    j["loop"] = loops;
    j["fallback_used"] = used;
    if (r.source >= 0) {
      j["source"] = r.source;
      j["path"] = end == ChainEnd::Target ? route : std::vector<int>();
      j["path_end"] = chain_end_name(end);
      j["path_cost"] = number_or_null(route_cost);
      j["path_length_m"] = end == ChainEnd::Target ? number_or_null(metres) : nlohmann::ordered_json(nullptr);
    }
    std::printf("%s\n", j.dump(r.lines ? -1 : 2).c_str());
    return 0;
  }

  std::printf("graph %s%s%s: %d nodes; planner %s", r.path.c_str(), g.name.empty() ? "" : " (",
              g.name.empty() ? "" : (g.name + ")").c_str(), g.n, planner_kind_name(r.options.planner));
  if (r.options.planner == PlannerKind::Threshold) std::printf(" (threshold %g)", double(r.options.threshold));
  if (is_symbolic(r.options.planner) && r.options.planner != PlannerKind::Threshold)
    std::printf(" (lambda %g)", double(r.options.lambda));
  if (r.options.use_ground_truth) std::printf(" on the ground-truth adjacency");
  if (r.options.fallback != LoopFallback::None) std::printf("; loop fallback %s", loop_fallback_name(r.options.fallback));
  std::printf("; target %lld\n", (long long)r.target);
  std::printf("%6s %6s %12s  %s\n", "node", "next", neural ? "-log A" : "cost", "");
  std::vector<int> looping;
  for (int i = 0; i < g.n; ++i) {
    const PlanDecision& x = dec[std::size_t(i)];
    char cost[32];
    if (x.next != kNoNode && std::isfinite(x.cost)) std::snprintf(cost, sizeof cost, "%.4f", double(x.cost));
    else std::snprintf(cost, sizeof cost, "inf");
    std::string note;
    if (x.loop) {
      looping.push_back(i);
      note = "loop";
      if (x.fallback_used != LoopFallback::None) note += std::string(" -> ") + loop_fallback_name(x.fallback_used);
    } else if (x.fallback_used != LoopFallback::None) {
      note = std::string("no path -> ") + loop_fallback_name(x.fallback_used);
    }
    if (x.next == kNoNode) std::printf("%6d %6s %12s  %s\n", i, "-", cost, note.c_str());
    else std::printf("%6d %6d %12s  %s\n", i, x.next, cost, note.c_str());
  }
  if (!looping.empty()) {
    std::printf("the argmax chain of %zu node(s) cycles without reaching %lld:", looping.size(), (long long)r.target);
    for (int i : looping) std::printf(" %d", i);
    std::printf(r.options.fallback == LoopFallback::None ? " (no fallback: --fallback custom-cost plans them)\n"
                                                         : " (their next hops come from the fallback)\n");
  }
  if (r.source >= 0) {
    if (end == ChainEnd::Target) {
      std::printf("path:");
      for (std::size_t k = 0; k < route.size(); ++k) std::printf("%s%d", k ? " -> " : " ", route[k]);
      std::printf(" (%.4f m", double(metres));
      if (!neural || r.options.fallback != LoopFallback::None) std::printf(", cost %.4f", double(route_cost));
      std::printf(")\n");
    } else if (end == ChainEnd::Loop) {
      std::printf("no path from %lld: the next hops loop:", (long long)r.source);
      for (std::size_t k = 0; k < route.size(); ++k) std::printf("%s%d", k ? " -> " : " ", route[k]);
      std::printf(" -> ...\n");
    } else {
      std::printf("no path from %lld to %lld\n", (long long)r.source, (long long)r.target);
    }
  }
  return 0;
}

int run_plan(const std::vector<std::string>& argv) {
  static const std::vector<std::string> kFlags = {"json", "help", "use-ground-truth", "sample"};
  Args args(argv, kFlags);
  if (args.has("help")) {
    std::printf("%s", kUsage);
    return 0;
  }
  for (const auto& u : args.unknown({"json", "help", "use-ground-truth", "sample", "graph", "target", "source",
                                     "planner", "threshold", "lambda", "weights", "fallback", "seed", "index"}))
    return usage_error("plan", "unknown option --" + u);
  if (!args.positionals().empty()) return usage_error("plan", "unexpected argument '" + args.positionals()[0] + "'");
  if (!args.has("graph")) return usage_error("plan", "--graph is required");
  if (!args.has("target")) return usage_error("plan", "--target is required");
  Request r;
  r.path = args.get("graph");
  r.weights = args.get("weights");
  r.json = args.has("json");
  const std::string planner = args.get("planner", "threshold"), fallback = args.get("fallback", "none");
  if (!parse_planner_kind(planner.c_str(), &r.options.planner))
    return usage_error("plan", "--planner must be neural, threshold, custom-cost or bellman-ford, not '" + planner + "'");
  if (!parse_loop_fallback(fallback.c_str(), &r.options.fallback))
    return usage_error("plan", "--fallback must be none, sample, threshold, custom-cost or bellman-ford, not '" +
                                   fallback + "'");
  r.target = args.get_int("target", 0);
  r.source = args.get_int("source", -1);
  r.index = args.get_int("index", -1);
  r.seed = uint64_t(args.get_int("seed", 0));
  const double threshold = args.get_double("threshold", 0.5), lambda = args.get_double("lambda", 1.0);
  if (!args.ok()) return usage_error("plan", args.error());
  const bool neural = r.options.planner == PlannerKind::Neural;
  const bool uses_threshold = r.options.planner == PlannerKind::Threshold || r.options.fallback == LoopFallback::Threshold;
  const bool uses_lambda = r.options.planner == PlannerKind::CustomCost || r.options.planner == PlannerKind::BellmanFord ||
                           r.options.fallback == LoopFallback::CustomCost || r.options.fallback == LoopFallback::BellmanFord;
  if (args.has("threshold") && !uses_threshold)
    return usage_error("plan", "--threshold applies to the threshold planner or fallback only");
  if (args.has("lambda") && !uses_lambda)
    return usage_error("plan", "--lambda applies to the custom-cost and bellman-ford planners or fallbacks only");
  if (r.target < 0) return usage_error("plan", "--target " + std::to_string(r.target) + " is not a node (0-based)");
  if (args.has("source") && r.source < 0)
    return usage_error("plan", "--source " + std::to_string(r.source) + " is not a node (0-based)");
  if (!(threshold >= 0.0 && threshold <= 1.0)) return usage_error("plan", "--threshold must be in [0, 1]");
  if (!(std::isfinite(lambda) && lambda >= 0.0)) return usage_error("plan", "--lambda must be finite and >= 0");
  if (neural && r.weights.empty()) return usage_error("plan", "--planner neural needs --weights F.tpw");
  if (!neural && !r.weights.empty()) return usage_error("plan", "--weights applies to --planner neural only");
  if (args.has("seed") && !args.has("sample") && r.options.fallback != LoopFallback::Sample)
    return usage_error("plan", "--seed applies to --sample and --fallback sample only");
  r.options.threshold = float(threshold);
  r.options.lambda = float(lambda);
  r.options.use_ground_truth = args.has("use-ground-truth");
  r.options.sample = args.has("sample");
  ErrorDetail e;
  if (r.options.validate(&e) != TP_OK) return usage_error("plan", e.text);

  // the graph(s)
  std::vector<data::Graph> graphs;
  if (data::read_graphs(r.path, &graphs, &e) != TP_OK) return failure("plan", e.text);
  if (r.index >= int64_t(graphs.size()) || (args.has("index") && r.index < 0))
    return usage_error("plan", "--index " + std::to_string(r.index) + ": " + r.path + " holds " +
                                   std::to_string(graphs.size()) + " graph(s)");
  if (r.index >= 0) graphs = {graphs[std::size_t(r.index)]};
  if (graphs.size() != 1 && !r.json)
    return usage_error("plan", r.path + " holds " + std::to_string(graphs.size()) +
                                   " graphs: pick one with --index K, or plan them all with --json");
  r.lines = graphs.size() > 1;
  int capacity = 1;
  for (const data::Graph& g : graphs) capacity = std::max(capacity, g.n);
  Planning p;
  if (const int rc = make_planning(r, capacity, &p)) return rc;
  for (const data::Graph& g : graphs)
    if (const int rc = plan_graph(r, g, *p.planner)) return rc;
  return 0;
}

Registration reg{"plan", "next hop and cost of every node toward a target on a graph file", run_plan};

}  // namespace
}  // namespace tp::cli
