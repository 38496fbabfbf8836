// How well an explorer covers worlds it never saw, and what maps its walks make: the
// measurement behind `topoplan train-explore`'s report (the learned policy against the frontier
// explorer and a random walk, on the same worlds and starts).
//
// World i (0 .. worlds-1) is make_nav_world(source, seed + i) and its walk build_map(..., seed +
// i): every explorer starts from the same pose in the same world, and the walk and nodes are
// those gen-data would make of (source, seed + i) with that explorer (sim/exploration_data.h).
// Per world: the fraction of the world's free region seen (build_map's coverage: free, within
// 3 m, in the 90 degree view, reached by a 2D ray), the map's nodes, its E* edges as gen-data
// draws them (line of sight within data.los_range, classify_pair) and whether E* connects every
// node. Threads split the worlds; the figures do not depend on their number.
#pragma once

#include <cstdint>
#include <vector>

#include "sim/exploration_data.h"
#include "sim/explore.h"
#include "sim/policy_explorer.h"
#include "sim/nav_world.h"
#include "topoplan/models/policy.h"

namespace tp::sim {


struct ExplorationEvalOptions {
  WorldSource source;          // generated apartments (default) or a floor plan
  // map.steps = the walk's length, map capacity and node spacing, los_range (E*), robot (the
  // camera a policy explorer sees through) and image (its view's side: the policy's input)
  ExplorationDataOptions data;
  int worlds = 50;
  uint64_t seed = 1;
  int threads = 2;
};

struct ExploredWorld {
  float coverage = 0;
  int nodes = 0, truth_edges = 0;  // undirected E* (line-of-sight) edges
  bool connected = false;
};

struct ExplorationEvaluation {
  std::vector<ExploredWorld> per_world;
  double coverage = 0, nodes = 0, truth_edges = 0, connected = 0;  // means over the worlds
};

// `policy` (borrowed) is required for the policy kinds, an exploration policy
// (check_exploration_policy) reading data.image square views. Errors: options, the worlds'
// loader, the explorer's. `out` is only written on success.
Status evaluate_explorer(ExplorerKind kind, const Policy* policy, const ExplorationEvalOptions& options,
                         ExplorationEvaluation* out, ErrorDetail* detail);

}  // namespace tp::sim
