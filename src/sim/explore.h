// Maps from exploration: an explorer walks the robot through a NavWorld one action at a time,
// and the walk becomes an uncertain topological map (paper section 3, eq. 7) with its ground
// truth, which can be navigated on (sim/nav_episode.h) or written as a training graph.
//
//   walk       start at a random cell of the world's largest free region, random heading;
//              `steps` actions from the Explorer, exact motion (sim/robot.h)
//   nodes      a node is dropped after every `node_spacing` metres of travel into a TopoMap of
//              `capacity` nodes (σ = 1 m); when full, eq. 7's kernel replacement keeps the spread
//   E          the edge-noise model (sim/edge_noise.h) on E* with c = boundary_clearance(),
//              computed against every node at insertion; or none (MapEdges::None), for E
//              from f_link on the final nodes afterwards (sim/learned_map.h)
//   E*         edge_in_ground_truth() (sim/nav_world.h) on the final nodes
//
// One random stream per map (from the seed): the start, the edge noise and the explorer's own
// draws, in step order, so the same seed gives the same map bit for bit.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "data/graph.h"
#include "sim/nav_world.h"
#include "sim/renderer.h"
#include "topoplan/core/error.h"
#include "topoplan/core/rng.h"
#include "topoplan/map/topo_map.h"

namespace tp::sim {

// Chooses the walk's actions, one per call. The frontier explorer below is the geometric one; a
// learned explorative policy plugs in through the same interface (it reads the observation).
class Explorer {
 public:
  virtual ~Explorer() = default;
  // Start of a walk at `start`. `rng` is the map's random stream, borrowed until the next
  // begin(): an explorer that draws random numbers draws them from it.
  virtual void begin(const Pose2& start, Rng* rng) = 0;
  // True when act() reads the observation; the map builder renders one only then.
  virtual bool needs_observation() const { return false; }
  // One action from the current pose and its observation (4 x H x W, Renderer::
  // pack_observation(); null unless needs_observation()).
  virtual Status act(const Pose2& pose, const float* observation, Action* action, ErrorDetail* detail) = 0;
};

// Frontier exploration: head along the geodesic for a random not-yet-seen cell of the region
// (seen: Coverage within 3 m in a 90 degree view), pick a new one within 0.3 m of it or after 20
// steps without moving; once 95 % of the region is seen, any cell of the region.
class FrontierExplorer final : public Explorer {
 public:
  // `world` is borrowed (its geodesic solver is used) and must outlive the explorer.
  explicit FrontierExplorer(NavWorld& world) : world_(&world) {}
  void begin(const Pose2& start, Rng* rng) override;
  Status act(const Pose2& pose, const float* observation, Action* action, ErrorDetail* detail) override;

 private:
  NavWorld* world_;
  Rng* rng_ = nullptr;
  Coverage coverage_;
  DistanceField goal_field_;
  bool have_goal_ = false;
  Pose2 last_{};
  int idle_ = 0;
};

// The random walk of sim/agents.h (random_action(): 60 % forward, never STOP) on the map's
// random stream: the floor of an exploration's coverage.
class RandomExplorer final : public Explorer {
 public:
  void begin(const Pose2& start, Rng* rng) override;
  Status act(const Pose2& pose, const float* observation, Action* action, ErrorDetail* detail) override;

 private:
  Rng* rng_ = nullptr;
};

// What E the map builder computes: the edge-noise model, or none (E = 0 off the diagonal, for
// callers that fill E later, e.g. from f_link). Both draw the same random numbers, so the walk and
// the nodes of a seed are the same either way.
enum class MapEdges : int { Noise = 0, None = 1 };

struct MapBuildOptions {
  int capacity = 32;          // N, the planner's node count
  int steps = 1200;           // actions of the walk
  float node_spacing = 1.0f;  // m of travel between dropped nodes
  float max_range = 4.0f;     // m: longer edges are out of range (not in E*)
  float noise = 0.08f;        // sigma of the edge-noise model
  MapEdges edges = MapEdges::Noise;
};
Status validate(const MapBuildOptions& options, ErrorDetail* detail);

struct BuiltMap {
  std::unique_ptr<TopoMap> noisy;  // E from the noise model (0 off the diagonal with MapEdges::None)
  std::unique_ptr<TopoMap> truth;  // the same nodes with E = E* (0/1, E_ii = 1)
  std::vector<Pose2> walk;         // the start and the pose after every action
  int candidates = 0;              // nodes dropped along the walk (kept or replaced)
  float coverage = 0;              // fraction of the region seen from the walk
  uint64_t seed = 0;               // the world's seed
};

// Walks `explorer` through `world` and builds the map. `renderer` (borrowed, nullable) renders
// the explorer's observations: required when explorer.needs_observation(). Errors: options,
// an empty region, the explorer's own status, TP_ERR_NULL_ARGUMENT. `out` is only written on
// success.
Status build_map(NavWorld& world, Explorer& explorer, const MapBuildOptions& options, uint64_t seed,
                 Renderer* renderer, BuiltMap* out, ErrorDetail* detail);

// The built map as a graph file (data/graph.h): positions, headings, E and E* with E_ii = 0 (as
// the training graphs have them), V when the map's nodes carry features (a map with learned
// links, sim/learned_map.h), metadata {source: "exploration", seed, floorplan (when given),
// max_range, edges ("f_link" with features, else "noise" or "none"), noise (noise edges only),
// node_spacing, steps, coverage}. Valid for write_graph_json() and the trainer.
data::Graph map_to_graph(const BuiltMap& map, const MapBuildOptions& options, const WorldSource& source);

}  // namespace tp::sim
