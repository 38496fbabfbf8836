// The structured edge-noise model of the uncertain graphs: the probability E that a planner
// sees for one edge, given whether the edge is in the ground truth E*. One function for the
// synthetic training graphs (src/train/synthetic_graphs.h) and for the maps the simulator builds
// from an exploration walk (sim/explore.h), so a planner trained on the first sees the same
// statistics on the second.
//
//   d = edge length, r = max_range, c = the edge's clearance to what makes it ambiguous (the
//   callers define it: the nearest wall end for synthetic graphs, the smallest sideways bend
//   that flips "drivable" for explored maps), s = sigma:
//   in E*                  p = 0.92 - 0.30 d/r - 0.45 exp(-c/0.35) + N(0, s)
//   not in E*, d < r       p = 0.06 + 0.55 exp(-c/0.35)            + N(0, s)
//   not in E*, d >= r      p = 0.02 + |N(0, s/4)|
//   then clipped to [0.01, 0.99]. An edge through a wall close to a door edge looks open, a true
//   edge that grazes an obstacle looks doubtful.
//
// Every branch draws exactly one rng.normal(), so callers' random streams stay aligned whatever
// the branch. The two products that meet an addition are written as fused multiply-adds, so the
// bits are those of the FMA builds the shipped training sets came from, on every build (the
// simulator compiles without contraction; see docs/simulator.md).
#pragma once

#include "topoplan/core/rng.h"

namespace tp::sim {

float noisy_edge_probability(bool in_ground_truth, float distance, float clearance, float max_range, float sigma,
                             Rng& rng);

}  // namespace tp::sim
