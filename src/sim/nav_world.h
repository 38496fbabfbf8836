// A world prepared for mapping and navigation: the robot's configuration space, a geodesic
// solver, and the largest connected free region (where explorations start and maps live), plus
// the ground truth of a map's edges (E*) on it. Used by the exploration that builds maps
// (sim/explore.h) and by navigation episodes (sim/nav_episode.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "sim/apartment.h"
#include "sim/ground_truth.h"
#include "sim/robot.h"
#include "sim/world.h"
#include "topoplan/core/error.h"
#include "topoplan/map/topo_map.h"

namespace tp::sim {

// Clearance an edge of E* keeps beyond the robot radius (away from its end points), so a
// controller that stops near a node (0.15 m) can still drive the edge straight.
constexpr float kEdgeMargin = 0.15f;

// Where a world comes from: a generated apartment (the seed picks it) or a floor plan file
// (sim/floorplan.h; the seed picks its textures).
struct WorldSource {
  std::string floorplan;  // .png or .txt; empty: generated apartments
  float m_per_px = 0.05f;  // PNG floor plans
  ApartmentParams apartment;
};

struct NavWorld {
  World world;
  RobotSpec robot;
  std::vector<uint8_t> blocked;  // inflated by the robot radius
  std::vector<uint8_t> margin;   // inflated by radius + kEdgeMargin: edges keep clear of obstacles
  GeodesicSolver solver;         // on `blocked`
  std::vector<int> region;       // cells of the largest connected free region (grid indices)

  float cell_x(int k) const { return world.grid.center_x(k % world.grid.width); }
  float cell_y(int k) const { return world.grid.center_y(k / world.grid.width); }
};

// Loads or generates the world of `seed` and prepares it for `robot`. TP_ERR_INVALID_ARGUMENT
// when no cell fits the robot; the loaders' errors for a bad floor plan. `out` is only written
// on success.
Status make_nav_world(const WorldSource& source, uint64_t seed, const RobotSpec& robot, NavWorld* out,
                      ErrorDetail* detail);
// The same for a world at hand (the seed picks the region's search).
Status make_nav_world(World world, uint64_t seed, const RobotSpec& robot, NavWorld* out, ErrorDetail* detail);

// True when the robot can drive the straight segment: its centre stays in free configuration
// space, sampled every 2.5 cm.
bool straight_free(const NavWorld& w, float x0, float y0, float x1, float y1);

// E*: shorter than max_range and drivable straight, with kEdgeMargin of extra clearance except
// within 0.2 m of the end points (nodes may sit close to a wall or in a door). Stricter than
// line of sight: low furniture blocks it.
bool edge_in_ground_truth(const NavWorld& w, float max_range, const NodePose& a, const NodePose& b);

// Distance of an edge to the decision boundary of its ground truth: the smallest sideways bend
// of its midpoint (either side, 5 cm steps up to 1 m) that flips "drivable straight"; 1.05 m
// when none does. A true edge that grazes an obstacle and a blocked one that almost clears a
// door jamb both get a small value: the c of the edge-noise model (sim/edge_noise.h).
float boundary_clearance(const NavWorld& w, float x0, float y0, float x1, float y1, bool drivable);

}  // namespace tp::sim
