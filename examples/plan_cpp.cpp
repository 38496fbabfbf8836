// plan_cpp: the same as plan_c through the C++ runtime directly (TopoMap and the planning path
// tp::Planner of topoplan/nav/plan.h, which plan_next_waypoint() uses too), for applications that
// link the C++ library. Without weights it plans with the custom cost D - lambda log E; with
// weights the neural planner drives, and where its argmax chain loops the custom-cost planner
// chooses the next node. lambda from TOPOPLAN_LAMBDA (default 5).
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
#include "topoplan/map/topo_map.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/nav/plan.h"

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s GRAPH.json SOURCE TARGET [PLANNER.tpw]\n", argv[0]);
    return 2;
  }
  if (!tp_version_compatible()) {
    std::fprintf(stderr, "the topoplan library %s cannot serve a program built against the %s header\n",
                 tp_version_string(), TOPOPLAN_VERSION_STRING);
    return 1;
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
    example_graph_free(&g);
    return 2;
  }
  tp::ErrorDetail detail;
  tp::Status s = TP_OK;
  int rc = 1;
  // the map, with the file's features when a planner reads them
  tp::WeightFile file;
  std::unique_ptr<tp::PlannerGnn> model;
  std::unique_ptr<tp::PlannerState> state;
  if (argc > 4 && ((s = tp::WeightFile::open(argv[4], &file, &detail)) != TP_OK ||
                   (s = tp::PlannerGnn::load(file, &model, &detail)) != TP_OK ||
                   (s = tp::PlannerState::create(*model, tp::ExecOptions{}, &state, &detail)) != TP_OK)) {
    std::fprintf(stderr, "cannot load %s: %s: %s\n", argv[4], tp_status_string(s), detail.text);
    example_graph_free(&g);
    return 1;
  }
  const int features = model && model->config().use_visual ? g.feature_dim : 0;
  tp::TopoMap map(g.n, features);
  std::vector<tp::NodePose> poses(std::size_t(g.n));
  for (int i = 0; i < g.n; ++i) poses[std::size_t(i)] = tp::NodePose{g.positions[2 * i], g.positions[2 * i + 1], 0};
  std::unique_ptr<tp::Planner> planner;
  tp::PlanOptions options;
  options.planner = model ? tp::PlannerKind::Neural : tp::PlannerKind::CustomCost;
  options.fallback = model ? tp::LoopFallback::CustomCost : tp::LoopFallback::None;
  options.lambda = std::getenv("TOPOPLAN_LAMBDA") ? float(std::atof(std::getenv("TOPOPLAN_LAMBDA"))) : 5.0f;
  std::vector<int> path(std::size_t(g.n));
  int len = 0;
  tp::ChainEnd end = tp::ChainEnd::NoPath;
  float metres = 0;
  if ((s = map.assign(g.n, poses.data(), features ? g.features : nullptr, g.probabilities, &detail)) != TP_OK ||
      (s = tp::Planner::create(g.n, model.get(), state.get(), &planner, &detail)) != TP_OK ||
      (s = planner->plan(tp::map_view(map), tp::PlanKey{}, target, options, &detail)) != TP_OK ||
      (s = planner->path(source, path.data(), g.n, &len, &end, &metres, nullptr, &detail)) != TP_OK) {
    std::fprintf(stderr, "planning failed: %s: %s\n", tp_status_string(s), detail.text);
  } else {
    if (model)
      std::printf("planner: neural (%s; custom cost, lambda = %g, where its chain loops)\n", argv[4],
                  double(options.lambda));
    else
      std::printf("planner: custom cost D - lambda log E (lambda = %g)\n", double(options.lambda));
    int loops = 0;
    for (int i = 0; i < g.n; ++i) loops += planner->chain_end(i) == tp::ChainEnd::Loop;
    if (loops > 0) std::printf("the neural argmax chain loops from %d of %d nodes\n", loops, g.n);
    std::printf("path:");
    for (int k = 0; k < len; ++k) std::printf(" %s%d", k ? "-> " : "", path[std::size_t(k)]);
    std::printf("\n%s\n", end == tp::ChainEnd::Target ? "reached the target"
                          : end == tp::ChainEnd::Loop ? "the next hops loop before the target"
                                                      : "no path to the target");
    rc = end == tp::ChainEnd::Target ? 0 : 1;
  }
  example_graph_free(&g);
  return rc;
}
