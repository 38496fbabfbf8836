// One navigation world ready for episodes, as every command that navigates prepares it
// (`topoplan demo`, `topoplan eval-nav`): the world (a generated apartment or a floor plan), the
// map built from a frontier-exploration walk (sim/explore.h), its edges E from f_link on the
// nodes' rendered views when a link classifier is given (sim/learned_map.h) else from the
// noise model, and the episodes sampled on it (sim/nav_episode.h).
#pragma once

#include <cstdint>
#include <vector>

#include "sim/explore.h"
#include "sim/nav_episode.h"
#include "sim/nav_world.h"
#include "topoplan/core/error.h"
#include "topoplan/models/link_classifier.h"

namespace tp::sim {

struct NavWorldSetup {
  WorldSource source;      // source.floorplan: this world's plan (empty: a generated apartment)
  MapBuildOptions map;     // map.edges is ignored with a link classifier (E comes from f_link)
  EpisodeSampling episodes;
  const LinkClassifier* link = nullptr;  // borrowed, nullable
};

struct PreparedNavWorld {
  NavWorld world;
  BuiltMap map;
  std::vector<NavEpisode> episodes;  // fewer than asked when the map has too few distant pairs
};

// The world of `seed`, its map (walk and episodes seeded by `seed` too). Errors: the world's
// (a bad floor plan, no cell fits the robot), the map's, the link classifier's; prefixed by what
// failed. `out` is only complete on success.
Status prepare_nav_world(const NavWorldSetup& setup, uint64_t seed, PreparedNavWorld* out, ErrorDetail* detail);

}  // namespace tp::sim
