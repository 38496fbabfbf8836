// plan_cpp: the same as plan_c through the C++ runtime directly (TopoMap, the symbolic planners
// and PlannerGnn), for applications that link the C++ library. Without weights it plans with
// the custom cost D - lambda log E, lambda from TOPOPLAN_LAMBDA (default 5).
//
//   plan_cpp GRAPH.json SOURCE TARGET [PLANNER.tpw]
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

extern "C" {
#include "graph_json_c.h"
}
#include "topoplan/core/tpw.h"
#include "topoplan/map/symbolic_planners.h"
#include "topoplan/map/topo_map.h"
#include "topoplan/models/planner_gnn.h"

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s GRAPH.json SOURCE TARGET [PLANNER.tpw]\n", argv[0]);
    return 2;
  }
  example_graph g;
  char error[256];
  if (example_graph_load(argv[1], &g, error, sizeof error) != 0) {
    std::fprintf(stderr, "%s\n", error);
    return 1;
  }
  const int source = std::atoi(argv[2]), target = std::atoi(argv[3]);
  if (source < 0 || source >= g.n || target < 0 || target >= g.n) {
    std::fprintf(stderr, "SOURCE and TARGET must be nodes 0..%d\n", g.n - 1);
    return 2;
  }
  tp::ErrorDetail detail;
  std::vector<int> next(std::size_t(g.n));
  std::vector<float> cost(std::size_t(g.n));
  tp::Status s;
  if (argc > 4) {
    // neural: one forward pass gives every node's next hop toward the target
    tp::WeightFile file;
    std::unique_ptr<tp::PlannerGnn> planner;
    if ((s = tp::WeightFile::open(argv[4], &file, &detail)) != TP_OK ||
        (s = tp::PlannerGnn::load(file, &planner, &detail)) != TP_OK) {
      std::fprintf(stderr, "cannot load %s: %s: %s\n", argv[4], tp_status_string(s), detail.text);
      return 1;
    }
    const tp::PlannerConfig& c = planner->config();
    if (g.n > c.N || (c.use_visual && g.feature_dim != c.K)) {
      std::fprintf(stderr, "the graph (%d nodes, %d features) does not fit this planner (N=%d, K=%d)\n", g.n,
                   g.feature_dim, c.N, c.use_visual ? c.K : 0);
      return 1;
    }
    std::vector<float> dist(std::size_t(g.n) * g.n), probs(std::size_t(g.n) * g.n);
    tp::TopoMap map(g.n, 0);
    std::vector<tp::NodePose> poses(std::size_t(g.n));
    for (int i = 0; i < g.n; ++i) poses[std::size_t(i)] = tp::NodePose{g.positions[2 * i], g.positions[2 * i + 1], 0};
    if ((s = map.assign(g.n, poses.data(), nullptr, g.probabilities, &detail)) != TP_OK) {
      std::fprintf(stderr, "bad graph: %s\n", detail.text);
      return 1;
    }
    for (int i = 0; i < g.n; ++i)
      for (int j = 0; j < g.n; ++j) dist[std::size_t(i) * g.n + j] = map.distance(i, j);
    std::unique_ptr<tp::PlannerState> state;
    if ((s = tp::PlannerState::create(*planner, tp::ExecOptions{}, &state, &detail)) != TP_OK) {
      std::fprintf(stderr, "%s\n", detail.text);
      return 1;
    }
    tp::PlannerInput in;
    in.num_nodes = g.n;
    in.features = c.use_visual ? g.features : nullptr;
    in.probabilities = g.probabilities;
    in.distances = dist.data();
    in.target = target;
    std::vector<float> A(std::size_t(g.n) * g.n);
    if ((s = planner->forward(in, *state, A.data(), nullptr, &detail)) != TP_OK) {
      std::fprintf(stderr, "forward failed: %s\n", detail.text);
      return 1;
    }
    for (int i = 0; i < g.n; ++i) {
      int best = 0;
      for (int j = 1; j < g.n; ++j)
        if (A[std::size_t(i) * g.n + j] > A[std::size_t(i) * g.n + best]) best = j;
      next[std::size_t(i)] = i == target ? target : best;
    }
    std::printf("planner: neural (%s)\n", argv[4]);
  } else {
    tp::TopoMap map(g.n, 0);
    std::vector<tp::NodePose> poses(std::size_t(g.n));
    for (int i = 0; i < g.n; ++i) poses[std::size_t(i)] = tp::NodePose{g.positions[2 * i], g.positions[2 * i + 1], 0};
    if ((s = map.assign(g.n, poses.data(), nullptr, g.probabilities, &detail)) != TP_OK) {
      std::fprintf(stderr, "bad graph: %s\n", detail.text);
      return 1;
    }
    tp::GraphView view{g.n, map.capacity(), map.probabilities(), map.distances()};
    tp::PlanParams params;
    params.planner = tp::SymbolicPlanner::CustomCost;
    params.lambda = std::getenv("TOPOPLAN_LAMBDA") ? float(std::atof(std::getenv("TOPOPLAN_LAMBDA"))) : 5.0f;
    tp::PlanScratch scratch(g.n);
    if ((s = tp::plan_symbolic(view, target, params, scratch, next.data(), cost.data(), &detail)) != TP_OK) {
      std::fprintf(stderr, "planning failed: %s\n", detail.text);
      return 1;
    }
    std::printf("planner: custom cost D - lambda log E (lambda = %g)\n", double(params.lambda));
  }
  std::vector<int> path(std::size_t(2 * g.n));
  int len = 0;
  s = tp::extract_path(next.data(), g.n, source, target, path.data(), int(path.size()), &len, &detail);
  std::printf("path:");
  for (int k = 0; k < len; ++k) std::printf(" %s%d", k ? "-> " : "", path[std::size_t(k)]);
  std::printf("\n%s\n", s == TP_OK ? "reached the target" : detail.text);
  example_graph_free(&g);
  return s == TP_OK ? 0 : 1;
}
