// The planner metrics, defined once (paper, section 5.1; docs/architecture.md "Where metrics are
// defined"); every tool reports these.
//
// Per graph, given the ground truth (Dijkstra on E*, D) and a predicted next hop pred[t*n + i]
// for every (node i, target t) pair (-1 = no prediction):
//   Acc     over pairs whose ground-truth path has >= 2 hops: fraction with pred == GT next hop.
//   PAcc_k  the same accuracy restricted to pairs whose GT path has exactly k hops, k = 2..5,
//           and >= 6 hops for k = 6 (so the buckets partition the pairs of Acc).
//   H-SPL   over the same pairs: follow pred from S until T or 2N hops (N = planner capacity);
//           success iff T is reached and every traversed edge is in E*; per pair
//           S * l / max(p, l), l = GT shortest path length (sum of D), p = length travelled.
//   Acc_near (a diagnostic, not the paper's) over the same pairs: fraction whose pred is an E*
//           neighbour v of S on a path within kNearShare of the shortest, D(S,v) + l(v) <=
//           (1 + kNearShare) l(S). `rivals`: the fraction of pairs where two or more neighbours
//           qualify, a property of the graphs alone: there Acc asks for one of several
//           near-equal next hops (dense line-of-sight graphs have many).
// A graph's value is the mean over its pairs; a set's value is the mean over graphs that have
// at least one such pair (graph level). Bootstrap confidence intervals resample graphs.
#pragma once

#include <cstdint>
#include <vector>

#include "train/bootstrap.h"
#include "train/synthetic_graphs.h"

namespace tp::train {

constexpr int kPaccMin = 2, kPaccMax = 6;
constexpr double kNearShare = 0.05;

struct GraphScores {
  bool has_pairs = false;
  double acc = 0.0;
  double hspl = 0.0;
  double success = 0.0;            // fraction of pairs whose rollout reached T on E*
  double acc_near = 0.0, rivals = 0.0;
  double pacc[kPaccMax + 1] = {};  // k = 2..6 used
  bool pacc_has[kPaccMax + 1] = {};
  int pairs = 0;
};

GraphScores score_graph(const GraphTruth& truth, const int* pred, int capacity);

struct SetScores {
  int graphs = 0;
  Interval acc, hspl, success, acc_near, rivals;
  Interval pacc[kPaccMax + 1];
};
// Mean over graphs and percentile bootstrap CIs (train/bootstrap.h; each metric its own seed).
SetScores aggregate_scores(const std::vector<GraphScores>& per_graph, int resamples = 1000, uint64_t seed = 1);

}  // namespace tp::train
