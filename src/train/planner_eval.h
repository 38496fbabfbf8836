// Evaluating planners on graph sets: every (node, target) pair of every graph planned through
// the one planning path (topoplan/nav/plan.h) that the C API and the navigator use, then scored
// with the metrics of planner_metrics.h. `eval-planner` is a thin command over this.
#pragma once

#include <string>
#include <vector>

#include "topoplan/nav/plan.h"
#include "train/planner_metrics.h"
#include "train/synthetic_graphs.h"

namespace tp::train {

// What a planner decided on one graph: pred[t * n + i] = node i's next hop toward target t
// (kNoNode = none), loop[t * n + i] = 1 when i's own chain toward t cycles.
struct GraphPlans {
  int n = 0;
  std::vector<int> pred;
  std::vector<unsigned char> loop;
};

// A graph of a set as the planners read it: E, D, and E* as the ground truth. With
// `certain_map`, E* also serves as E: the map of a robot that knows every edge for sure (0 or
// 1), which a model that reads E plans on as it plans on any E (eval-planner --certain-map, the
// trainer's certain-map share).
GraphView plan_graph_view(const PlanGraph& g, bool certain_map = false);
// Sets every graph's E to its E*: the certain map of plan_graph_view(g, true), for a command whose
// every consumer (planners, pictures, reports) should read that map from the graphs themselves.
void make_maps_certain(std::vector<PlanGraph>* graphs);
// Sets every graph's E to E' = calibrate_edges(E, D, weights) (topoplan/map/edge_calibration.h):
// the map an edge-calibration planner reads, for the symbolic planners to search
// (eval-planner --calibrated-baselines).
void calibrate_map_edges(std::vector<PlanGraph>* graphs, const float* weights);

// Plans every target of every graph with `options` (the decisions of Planner::decision without
// sampling: the fallback applied, if any) and scores them. `model` is needed for the neural
// planner (null otherwise); `threads` workers each own a planner state. plans (nullable) receives
// every graph's decisions. A neural model that reads ground-truth adjacency only is planned on
// the graphs' E* (options.use_ground_truth is set for it: the Table 2b sanity check).
// gru_precision: Bf16 runs a float model's GRU in bf16 (ExecOptions::gru_precision).
Status evaluate_planner_on(const PlannerGnn* model, const std::vector<PlanGraph>& graphs, PlanOptions options,
                           int threads, std::vector<GraphScores>* scores, std::vector<GraphPlans>* plans,
                           ErrorDetail* detail, GemmPrecision gru_precision = GemmPrecision::F32);

// The fraction of (node i, target t) pairs with i != t of every graph on which two runs of
// evaluate_planner_on over the same graphs chose the same next hop (e.g. an int8 planner against
// its float model); *pairs (nullable) receives the number of pairs compared. 1 for no pairs.
double next_hop_agreement(const std::vector<GraphPlans>& a, const std::vector<GraphPlans>& b, int64_t* pairs);

// True for a planner file that reads the ground-truth adjacency and no edge probabilities.
bool reads_ground_truth_only(const PlannerConfig& config);

}  // namespace tp::train
