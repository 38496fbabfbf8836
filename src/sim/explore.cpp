#include "sim/explore.h"

#include <cmath>

#include "sim/agents.h"
#include "sim/edge_noise.h"

namespace tp::sim {

namespace {
constexpr float kPi = 3.14159265358979f;
constexpr float kViewRad = 0.5f * kPi, kViewRange = 3.0f;  // what a cell needs to count as seen
}  // namespace

// ---- frontier explorer -------------------------------------------------------------------------

void FrontierExplorer::begin(const Pose2& start, Rng* rng) {
  rng_ = rng;
  coverage_.reset(world_->world.grid);
  have_goal_ = false;
  last_ = start;
  idle_ = -1;  // no move judged yet
}

Status FrontierExplorer::act(const Pose2& p, const float*, Action* action, ErrorDetail* detail) {
  if (rng_ == nullptr) return fail(detail, TP_ERR_INVALID_ARGUMENT, "frontier explorer: act() before begin()");
  const NavWorld& w = *world_;
  const Grid& g = w.world.grid;
  // steps without translation (turns, blocked moves) since the last goal
  if (idle_ >= 0) idle_ = (p.x != last_.x || p.y != last_.y) ? 0 : idle_ + 1;
  else idle_ = 0;
  last_ = p;
  coverage_.observe(g, p.x, p.y, p.yaw, kViewRad, kViewRange);
  // a new goal: at the start, on arrival, or when no heading makes progress toward it
  if (!have_goal_ || goal_field_.at(p.x, p.y) < 0.3f || idle_ >= 20) {
    idle_ = 0;
    std::vector<int> unseen;
    for (int k : w.region)
      if (!coverage_.seen()[std::size_t(k)]) unseen.push_back(k);
    const std::vector<int>& pool = unseen.size() * 20 >= w.region.size() ? unseen : w.region;
    const int k = pool[rng_->below(uint32_t(pool.size()))];
    world_->solver.solve(w.cell_x(k), w.cell_y(k), &goal_field_);
    have_goal_ = true;
  }
  // down the goal's geodesic field along headings whose step is drivable straight
  const float step = w.robot.forward_step;
  auto probe = [&](const Pose2& from, float yaw, float* x, float* y) {
    *x = from.x + step * std::cos(yaw);
    *y = from.y + step * std::sin(yaw);
    return straight_free(w, from.x, from.y, *x, *y);
  };
  *action = descend_field(goal_field_, p, probe);
  return TP_OK;
}

// ---- random explorer ---------------------------------------------------------------------------

void RandomExplorer::begin(const Pose2&, Rng* rng) { rng_ = rng; }

Status RandomExplorer::act(const Pose2&, const float*, Action* action, ErrorDetail* detail) {
  if (rng_ == nullptr) return fail(detail, TP_ERR_INVALID_ARGUMENT, "random explorer: act() before begin()");
  *action = random_action(*rng_);
  return TP_OK;
}

// ---- map building ------------------------------------------------------------------------------

Status validate(const MapBuildOptions& o, ErrorDetail* detail) {
  if (o.capacity < 2 || o.capacity > TopoMap::kMaxCapacity)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "map: capacity %d outside 2..%d", o.capacity, TopoMap::kMaxCapacity);
  if (o.steps < 1) return fail(detail, TP_ERR_INVALID_ARGUMENT, "map: %d exploration steps", o.steps);
  if (!(o.node_spacing > 0 && std::isfinite(o.node_spacing)))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "map: node spacing must be > 0");
  if (!(o.max_range > 0 && std::isfinite(o.max_range)))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "map: max range must be > 0");
  if (!(o.noise >= 0 && o.noise <= 1)) return fail(detail, TP_ERR_INVALID_ARGUMENT, "map: noise must be in [0, 1]");
  if (o.edges != MapEdges::Noise && o.edges != MapEdges::None)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "map: unknown edge model %d", int(o.edges));
  return TP_OK;
}

Status build_map(NavWorld& w, Explorer& explorer, const MapBuildOptions& o, uint64_t seed, Renderer* renderer,
                 BuiltMap* out, ErrorDetail* detail) {
  TP_RETURN_IF_ERROR(validate(o, detail));
  if (w.region.empty()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "map: the world has no free region");
  const bool observe = explorer.needs_observation();
  if (observe && renderer == nullptr)
    return fail(detail, TP_ERR_NULL_ARGUMENT, "map: the explorer reads observations and no renderer was given");
  const Grid& g = w.world.grid;
  BuiltMap m;
  m.seed = seed;
  m.noisy = std::make_unique<TopoMap>(o.capacity, 0, 1.0f);
  m.truth = std::make_unique<TopoMap>(o.capacity, 0, 1.0f);
  Rng rng(seed * 7919ULL + 17ULL);
  // E of a new node against every node of the map
  auto link = [&](const NodePose& pose, const float*, const TopoMap& map, int skip, float* to, float* from) -> Status {
    for (int j = 0; j < map.size(); ++j) {
      if (j == skip) continue;
      if (o.edges == MapEdges::None) {
        rng.normal();  // the draw the noise model makes, so the walk stays that of MapEdges::Noise
        to[j] = from[j] = 0.0f;
        continue;
      }
      const NodePose& q = map.pose(j);
      const float d = std::hypot(pose.x - q.x, pose.y - q.y);
      const bool t = edge_in_ground_truth(w, o.max_range, pose, q);
      const float c = d < o.max_range ? boundary_clearance(w, pose.x, pose.y, q.x, q.y, t) : 1.05f;
      to[j] = from[j] = noisy_edge_probability(t, d, c, o.max_range, o.noise, rng);
    }
    return TP_OK;
  };
  const int start = w.region[rng.below(uint32_t(w.region.size()))];
  Pose2 p{w.cell_x(start), w.cell_y(start), rng.uniform(-kPi, kPi)};
  explorer.begin(p, &rng);
  Coverage seen;
  seen.reset(g);
  std::vector<float> obs(observe ? std::size_t(4) * renderer->width() * renderer->height() : 0);
  float last_x = 1e9f, last_y = 1e9f;
  m.walk.push_back(p);
  for (int step = 0; step < o.steps; ++step) {
    seen.observe(g, p.x, p.y, p.yaw, kViewRad, kViewRange);
    // a node after every node_spacing metres
    if (std::hypot(p.x - last_x, p.y - last_y) >= o.node_spacing) {
      TP_RETURN_IF_ERROR(m.noisy->insert(NodePose{p.x, p.y, p.yaw}, nullptr, TopoMap::LinkFunction(link), nullptr, detail));
      last_x = p.x;
      last_y = p.y;
      m.candidates++;
    }
    if (observe) {
      renderer->render(w.world, p.x, p.y, p.yaw);
      renderer->pack_observation(obs.data());
    }
    Action a;
    TP_RETURN_IF_ERROR(explorer.act(p, observe ? obs.data() : nullptr, &a, detail));
    apply_action(g, w.blocked, w.robot, ActuationNoise(), nullptr, a, &p);
    m.walk.push_back(p);
  }
  int region_seen = 0;
  for (int k : w.region) region_seen += seen.seen()[std::size_t(k)] ? 1 : 0;
  m.coverage = float(region_seen) / float(w.region.size());
  // E* on the final nodes
  const int n = m.noisy->size();
  std::vector<NodePose> poses(static_cast<std::size_t>(n));
  std::vector<float> gt(std::size_t(n) * n, 0.0f);
  for (int i = 0; i < n; ++i) poses[std::size_t(i)] = m.noisy->pose(i);
  for (int i = 0; i < n; ++i) {
    gt[std::size_t(i) * n + i] = 1.0f;
    for (int j = i + 1; j < n; ++j)
      if (edge_in_ground_truth(w, o.max_range, poses[std::size_t(i)], poses[std::size_t(j)]))
        gt[std::size_t(i) * n + j] = gt[std::size_t(j) * n + i] = 1.0f;
  }
  TP_RETURN_IF_ERROR(m.truth->assign(n, poses.data(), nullptr, gt.data(), detail));
  *out = std::move(m);
  return TP_OK;
}

data::Graph map_to_graph(const BuiltMap& m, const MapBuildOptions& o, const WorldSource& source) {
  const TopoMap& map = *m.noisy;
  const int n = map.size();
  data::Graph g = data::Graph::zeros(n);
  g.headings.assign(std::size_t(n), 0.0f);
  g.ground_truth_adjacency.assign(std::size_t(n) * n, 0.0f);
  if (map.feature_dim() > 0) {
    g.feature_dim = map.feature_dim();
    g.features.assign(map.features(), map.features() + std::size_t(n) * map.feature_dim());
  }
  for (int i = 0; i < n; ++i) {
    g.positions[std::size_t(2) * i] = map.pose(i).x;
    g.positions[std::size_t(2) * i + 1] = map.pose(i).y;
    g.headings[std::size_t(i)] = map.pose(i).heading;
    for (int j = 0; j < n; ++j) {
      if (i == j) continue;  // E_ii = 0, as in the training graphs
      g.edge_probabilities[std::size_t(i) * n + j] = map.probability(i, j);
      g.ground_truth_adjacency[std::size_t(i) * n + j] = m.truth->probability(i, j);
    }
  }
  g.metadata = nlohmann::json::object();
  g.metadata["source"] = "exploration";
  g.metadata["seed"] = m.seed;
  if (!source.floorplan.empty()) g.metadata["floorplan"] = source.floorplan;
  g.metadata["max_range"] = o.max_range;
  // a map whose nodes carry features got its E from f_link (sim/learned_map.h)
  g.metadata["edges"] = map.feature_dim() > 0 ? "f_link" : o.edges == MapEdges::Noise ? "noise" : "none";
  if (o.edges == MapEdges::Noise && map.feature_dim() == 0) g.metadata["noise"] = o.noise;
  g.metadata["node_spacing"] = o.node_spacing;
  g.metadata["steps"] = o.steps;
  g.metadata["coverage"] = m.coverage;
  return g;
}

}  // namespace tp::sim
