// One world of an exploration data set (data/exploration_set.h, docs/exploration-data.md): what
// `topoplan gen-data` makes per world.
//
//   walk, nodes  build_map() (sim/explore.h) with the frontier explorer (or any Explorer), N = 32
//                nodes by eq. 7's kernel replacement through TopoMap; no E (MapEdges::None: E
//                comes later from f_link); the same walk and nodes as the demo's map of the seed
//   E*           2D line of sight on the occupancy grid (walls and tall obstacles block, low ones
//                do not: ground_truth.h sight_line) between nodes closer than `los_range`
//                (4 m: about the reach of a 64 x 64 view, and MapBuildOptions::max_range)
//   views        each node's RGB-D observation at its pose; a target view per node from a pose
//                within `target_offset_m` of it (free, in sight of it) and `target_yaw_deg` of its
//                heading, for retrieval (TopoMap::find_target)
//   pairs        f_link samples among the nodes, balanced: every positive (line of sight in range;
//                those over low obstacles kept first when positives must be cut), as many
//                negatives: 40 % near misses (blocked, but a sideways bend of the line's middle of
//                at most 0.5 m sees through: a door jamb, a wall end), 40 % through walls, 20 %
//                beyond the range, a short pool topped up from the others in that order; each
//                pair's direction (which node is i) drawn at random
//
// Random streams: build_map's (start, explorer), then one stream of the seed for the target views
// and the pairs: a world is a pure function of (source, seed, index, options).
#pragma once

#include <cstdint>

#include "data/exploration_set.h"
#include "sim/explore.h"
#include "sim/nav_world.h"
#include "topoplan/core/error.h"
#include "topoplan/models/policy.h"

namespace tp::sim {

struct ExplorationDataOptions {
  MapBuildOptions map;             // capacity (N), steps, node spacing; its edges are not used
  float los_range = 4.0f;          // m, E*
  int image = 64;                  // observation side: tp::LinkConfig::embedded().image
  float target_offset_m = 0.3f;    // target views: at most this far from their node
  float target_yaw_deg = 30.0f;    // and at most this many degrees off its heading
  float near_miss_bend_m = 0.5f;   // the largest sideways bend that makes a near miss
  RobotSpec robot;                 // radius, camera height, pitch, field of view, motion
};
Status validate(const ExplorationDataOptions& options, ErrorDetail* detail);
// The file header every world of these options shares.
data::ExplorationHeader exploration_header(const ExplorationDataOptions& options);

// Classifies the node pair (a, b) as the data set does (Far beyond the range).
data::PairKind classify_pair(const NavWorld& world, const ExplorationDataOptions& options, const NodePose& a,
                             const NodePose& b);

// Generates world `index` of a data set from `source` and `seed`: exploration by the frontier
// explorer, or by the learned explorative policy `explorer_policy` (borrowed, nullable; actions
// sampled from its softmax with the map's random stream, sim/policy_explorer.h, since its argmax
// walk loops: docs/ppo.md; its image must be options.image), E*, views, pairs. Errors: the
// options, the world's loader (a bad floor plan), the policy, the exploration. `out` is only
// written on success.
Status generate_exploration_world(const WorldSource& source, uint64_t seed, uint32_t index,
                                  const ExplorationDataOptions& options, data::ExplorationWorld* out,
                                  ErrorDetail* detail, const Policy* explorer_policy = nullptr);
// The same on a world at hand with a given explorer (tests, learned explorers).
Status generate_exploration_world(NavWorld& world, Explorer& explorer, uint64_t seed, uint32_t index,
                                  const ExplorationDataOptions& options, data::ExplorationWorld* out,
                                  ErrorDetail* detail);

}  // namespace tp::sim
