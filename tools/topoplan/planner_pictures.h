// eval-planner's map pictures: a few evaluation graphs drawn with their true edges, their edge
// probabilities and each kept planner's walk from a source to a target (viz/plan_draw.h).
#pragma once

#include <string>
#include <vector>

#include "topoplan/core/error.h"
#include "train/planner_report.h"
#include "train/synthetic_graphs.h"

namespace tp::cli {

// Draws the first `count` graphs of `graphs` (at most their number) into out_dir/map_<k>.png, on
// each the pair (source, target) whose true path has the most hops (the lowest target, then
// source, on ties), with the true path (Dijkstra on E*) and the walk of every method that kept its
// plans (Method::plans for these graphs), and appends a Markdown section that shows them to
// *markdown. Writes nothing for count <= 0.
Status write_plan_pictures(const std::string& out_dir, const std::vector<train::PlanGraph>& graphs,
                           const std::vector<train::Method>& methods, int count, std::string* markdown,
                           ErrorDetail* detail);

}  // namespace tp::cli
