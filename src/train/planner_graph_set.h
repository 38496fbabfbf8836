// The graph sets the planner is trained and scored on: one check and one loader, so that
// `train-planner` and `eval-planner` accept and refuse the same sets with the same messages.
// The training labels (next hops) and every metric come from the ground truth E*
// (compute_truth), so a graph without ground_truth_adjacency has nothing to learn or score: it
// is refused, never read as an all-zero E*.
#pragma once

#include <string>
#include <vector>

#include "data/graph.h"
#include "topoplan/core/error.h"
#include "train/synthetic_graphs.h"

namespace tp::train {

struct PlannerGraphRequirements {
  bool ground_truth = true;  // every graph has ground_truth_adjacency (labels, metrics)
  int max_nodes = 0;         // > 0: at most this many nodes (the planner's N); 0: any size
  int feature_dim = -1;      // >= 0: every graph has exactly K = feature_dim; -1: the first graph's K
};

// TP_OK, or the first graph that fails: TP_ERR_INVALID_ARGUMENT (no ground truth, too many
// nodes) or TP_ERR_SIZE_MISMATCH (feature dimension), the detail naming `source` (a path), the
// graph's index and name, and what is required.
Status check_planner_graph_set(const std::vector<data::Graph>& graphs, const PlannerGraphRequirements& needs,
                               const std::string& source, ErrorDetail* detail);

// Reads `path` (data::read_graphs: a binary set, a JSON graph or a directory of them), keeps the
// first `limit` graphs (limit < 0: all), checks them (check_planner_graph_set) and computes
// their ground truth (prepare_graphs). `out` is only written on success.
Status load_planner_graph_set(const std::string& path, int limit, const PlannerGraphRequirements& needs,
                              std::vector<PlanGraph>* out, ErrorDetail* detail);

}  // namespace tp::train
