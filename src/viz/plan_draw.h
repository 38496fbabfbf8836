// Pictures of planning on one graph (eval-planner's report): the nodes where they stand, the true
// edges E*, the edge probabilities E as opacity, and the paths of several planners from one source
// to one target. BGR cv::Mat, north (+y) up, with a scale bar and a legend.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace tp::viz {

// A planner's walk from the source: the nodes visited in order, and how it ended.
struct PlanPath {
  std::string label;          // e.g. "neural", "threshold tau=0.7"
  std::vector<int> nodes;     // source first
  std::string outcome;        // e.g. "reached in 5 hops", "loops after 3 hops"
  cv::Scalar colour;
};

struct PlanPicture {
  int n = 0;
  const float* positions = nullptr;   // n x 2, metres
  const float* probabilities = nullptr;  // E, n x n
  const float* ground_truth = nullptr;   // E*, n x n (0 / 1)
  int source = 0, target = 0;
  std::string title;
  std::vector<PlanPath> paths;  // drawn in order, each offset a little so that shared hops stay visible
};

// The walk of next hops `next[i]` (negative: none) from `source` until `target`, a dead end or a
// node met twice (the loop closed: the repeated node is the last entry); at most n hops.
std::vector<int> follow_next_hops(const int* next, int n, int source, int target);
// Whether a -> b is an edge of E* (n x n, 0 / 1) in either direction, and how many hops of a walk
// are not (hops a robot cannot drive).
bool is_true_hop(const float* ground_truth, int n, int a, int b);
int untrue_hops(const std::vector<int>& walk, const float* ground_truth, int n);
// "reached in H hops", "dead end after H hops" or "loops after H hops" for such a walk.
std::string walk_outcome(const std::vector<int>& walk, int target);

// The map part, `width` pixels wide (at least 480; height from the graph's extent): the title, E,
// E*, the paths and the nodes. Hops of a path that are not edges of E* are marked with a red cross
// at their middle. *px_per_m (nullable) receives the scale.
cv::Mat draw_plan_map(const PlanPicture& picture, int width, float* px_per_m = nullptr);
// The map over its key (legend_band: scale bar, edge and node symbols, each path's label and
// outcome).
cv::Mat draw_plan_picture(const PlanPicture& picture, int width = 640);

}  // namespace tp::viz
