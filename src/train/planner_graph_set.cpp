#include "train/planner_graph_set.h"

#include <utility>

namespace tp::train {

Status check_planner_graph_set(const std::vector<data::Graph>& graphs, const PlannerGraphRequirements& needs,
                               const std::string& source, ErrorDetail* detail) {
  const int feature_dim = needs.feature_dim >= 0 ? needs.feature_dim : graphs.empty() ? 0 : graphs[0].feature_dim;
  for (std::size_t k = 0; k < graphs.size(); ++k) {
    const data::Graph& g = graphs[k];
    const std::string which = "graph " + std::to_string(k) + (g.name.empty() ? "" : " ('" + g.name + "')");
    if (needs.ground_truth && !g.has_ground_truth())
      return fail(detail, TP_ERR_INVALID_ARGUMENT,
                  "%s: %s has no ground_truth_adjacency (the planner's labels and metrics need E*)", source.c_str(),
                  which.c_str());
    if (needs.max_nodes > 0 && g.n > needs.max_nodes)
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "%s: %s has %d nodes, more than the planner's N = %d",
                  source.c_str(), which.c_str(), g.n, needs.max_nodes);
    if (g.feature_dim != feature_dim)
      return fail(detail, TP_ERR_SIZE_MISMATCH, "%s: %s has %d features per node, expected %d", source.c_str(),
                  which.c_str(), g.feature_dim, feature_dim);
  }
  return TP_OK;
}

Status load_planner_graph_set(const std::string& path, int limit, const PlannerGraphRequirements& needs,
                              std::vector<PlanGraph>* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "load_planner_graph_set: out is null");
  std::vector<data::Graph> graphs;
  TP_RETURN_IF_ERROR(data::read_graphs(path, &graphs, detail));
  if (limit >= 0 && graphs.size() > std::size_t(limit)) graphs.resize(std::size_t(limit));
  TP_RETURN_IF_ERROR(check_planner_graph_set(graphs, needs, path, detail));
  *out = prepare_graphs(std::move(graphs));
  return TP_OK;
}

}  // namespace tp::train
