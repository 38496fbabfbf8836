// The report of a planner evaluation (eval-planner): each evaluated planner's scores as a
// Markdown table and JSON, and every decision as JSON lines, for people and for tests.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "topoplan/nav/plan.h"
#include "train/planner_eval.h"
#include "train/planner_metrics.h"

namespace tp::train {

// One row of the report: a planner with its setting, scores and (optionally) its decisions.
struct Method {
  std::string name, param;
  PlanOptions options;
  SetScores val, test;
  std::vector<GraphPlans> plans;  // the evaluation split's, when kept
};

nlohmann::json scores_json(const SetScores& s);
// The table of methods (test split), a note on the intervals and the sweeps table;
// `sweeps` holds {"threshold": [...], "custom_cost": [...]} rows of {value, val, test}.
std::string report_markdown(const std::vector<Method>& methods, const nlohmann::json& sweeps, std::size_t graphs,
                            const std::string& split, int resamples);
// One line per (method, graph, target): {method, setting, graph, target, next_hop, loop}.
Status write_plans_jsonl(const std::string& path, const std::vector<Method>& methods, ErrorDetail* detail);

}  // namespace tp::train
