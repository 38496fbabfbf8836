// topoplan demo: the hierarchical navigation of the paper (section 3, Table 3) end to end in the
// simulator: generate an apartment, build an uncertain topological map from an exploration walk,
// navigate to image-goal style targets (places stored as map nodes) with the Navigator and the
// pursuit controller, and report success and SPL per episode and on average; pictures and a GIF
// of the first episode. docs/navigation.md describes the map building and its noise model.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "topoplan/cli.h"

#include <sys/stat.h>

#include <opencv2/imgproc.hpp>

#include "sim/apartment.h"
#include "sim/ground_truth.h"
#include "sim/renderer.h"
#include "sim/robot.h"
#include "sim/world.h"
#include "topoplan/core/tpw.h"
#include "topoplan/map/symbolic_planners.h"
#include "topoplan/map/topo_map.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/policy.h"
#include "topoplan/nav/navigator.h"
#include "viz/draw.h"

namespace tp::cli {
namespace {

constexpr float kPi = 3.14159265358979f;
// A ground-truth edge keeps this much clearance beyond the robot radius (away from its end
// points), so a controller that stops near a node (0.15 m) can still drive the edge straight.
constexpr float kEdgeMargin = 0.15f;
constexpr const char* kDefaultWeights = "weights/planner_probs_embedded.tpw";

constexpr const char* kUsage =
    "usage: topoplan demo [--seed S] [--worlds W] [--episodes E] [--planner P] [--weights F.tpw]\n"
    "                     [--sample] [--lambda L] [--threshold T] [--nodes N] [--explore-steps K]\n"
    "                     [--noise SIGMA] [--replan-steps M] [--max-steps S] [--controller pursuit|policy]\n"
    "                     [--policy F.tpw] [--paper-replan] [--nearest-any] [--out DIR] [--no-gif] [--json]\n"
    "  Generates W apartments (seeds S, S+1, ...), explores each with a frontier walk that drops a\n"
    "  node every metre into a TopoMap of N nodes (eq. 7 replacement), scores the edges with the\n"
    "  structured noise model of docs/navigation.md, and runs E navigation episodes per apartment:\n"
    "  the target is a map node (the place an image goal shows), >= 2 hops from the start on the\n"
    "  ground-truth graph; the Navigator re-plans every M steps (default 10) and the pursuit\n"
    "  controller (the stand-in for the learned local policy) drives; success = STOP within\n"
    "  0.2 m (geodesic) of the target place within S (500) steps; SPL on geodesic distance.\n"
    "  --planner  neural | threshold | custom-cost | bellman-ford | oracle (Dijkstra on the\n"
    "             ground-truth graph: the paper's graph oracle) | all (every one, same episodes;\n"
    "             neural deterministic and sampling when weights exist). Default: neural when\n"
    "             weights exist (--weights or " "weights/planner_probs_embedded.tpw), else custom-cost.\n"
    "  --sample   neural: sample the next node from A (seeded) instead of its argmax\n"
    "  --controller policy --policy F.tpw: the learned local point-goal policy on rendered RGB-D\n"
    "             instead of the pursuit controller\n"
    "  --paper-replan  re-plan from the nearest node's next hop always (no keep_waypoint)\n"
    "  --nearest-any   the current node is the nearest node, even behind a wall\n"
    "  --out DIR  pictures (default build/demo): episode0_<planner>.png, episode0.gif\n"
    "  --json     one JSON object with every episode and the averages\n";

struct DemoConfig {
  uint64_t seed = 1;
  int worlds = 1;
  int episodes = 10;
  int nodes = 32;
  int explore_steps = 1200;
  float node_spacing = 1.0f;  // drop a node after this much travel
  float max_range = 4.0f;     // edges longer than this are out of range
  float noise = 0.08f;
  // chosen on validation worlds (seeds 101-104, 25 episodes each; docs/navigation.md)
  float lambda = 16.0f, threshold = 0.6f;
  int replan_steps = 10, max_steps = 500;
  float success_radius = 0.2f;  // evaluation, geodesic
  float min_geodesic = 2.0f;    // episodes shorter than this are resampled
  bool json = false, gif = true;
  bool policy = false;         // --controller policy: the learned local policy (--policy F.tpw)
  bool filter = true;          // localize to the nearest drivable node (--nearest-any: any node)
  bool keep_waypoint = true;   // NavigatorOptions::keep_waypoint (--paper-replan: off)
  std::string out = "build/demo";
};

// One apartment with its configuration space and the connected free region the robot lives in.
struct WorldCtx {
  sim::World world;
  std::vector<uint8_t> blocked;
  std::vector<uint8_t> margin;  // inflated by radius + kEdgeMargin: edges keep clear of obstacles
  sim::GeodesicSolver solver;
  std::vector<int> region;  // cells of the largest connected free region
  sim::RobotSpec robot;
};

float cell_x(const sim::Grid& g, int k) { return g.center_x(k % g.width); }
float cell_y(const sim::Grid& g, int k) { return g.center_y(k / g.width); }

Status make_world(uint64_t seed, WorldCtx* ctx, ErrorDetail* e) {
  sim::ApartmentParams params;
  TP_RETURN_IF_ERROR(sim::generate_apartment(params, seed, &ctx->world, e));
  const sim::Grid& g = ctx->world.grid;
  sim::inflate(g, ctx->robot.radius, &ctx->blocked);
  sim::inflate(g, ctx->robot.radius + kEdgeMargin, &ctx->margin);
  ctx->solver.init(g, ctx->blocked);
  std::vector<int> free_cells;
  for (std::size_t k = 0; k < ctx->blocked.size(); ++k)
    if (!ctx->blocked[k]) free_cells.push_back(int(k));
  if (free_cells.empty()) return fail(e, TP_ERR_INVALID_ARGUMENT, "apartment %llu has no free cell", (unsigned long long)seed);
  // the largest region reachable from a few random cells
  Rng rng(seed ^ 0x5eedULL);
  sim::DistanceField f;
  for (int attempt = 0; attempt < 8 && ctx->region.size() * 2 < free_cells.size(); ++attempt) {
    const int k = free_cells[rng.below(uint32_t(free_cells.size()))];
    ctx->solver.solve(cell_x(g, k), cell_y(g, k), &f);
    std::vector<int> reach;
    for (int c : free_cells)
      if (std::isfinite(f.dist[std::size_t(c)])) reach.push_back(c);
    if (reach.size() > ctx->region.size()) ctx->region = std::move(reach);
  }
  return TP_OK;
}

// True when the robot can drive the straight segment (its centre stays in free configuration
// space), sampled every 2.5 cm.
bool straight_free(const WorldCtx& c, float x0, float y0, float x1, float y1) {
  const float len = std::hypot(x1 - x0, y1 - y0);
  const int n = std::max(1, int(std::ceil(len / 0.025f)));
  for (int k = 0; k <= n; ++k) {
    const float t = float(k) / float(n);
    if (!sim::pose_free(c.world.grid, c.blocked, x0 + t * (x1 - x0), y0 + t * (y1 - y0))) return false;
  }
  return true;
}

// The same through a midpoint pushed sideways by `shift` metres (endpoints fixed).
bool bent_free(const WorldCtx& c, float x0, float y0, float x1, float y1, float shift) {
  const float len = std::hypot(x1 - x0, y1 - y0);
  if (len <= 0) return straight_free(c, x0, y0, x1, y1);
  const float mx = 0.5f * (x0 + x1) - shift * (y1 - y0) / len, my = 0.5f * (y0 + y1) + shift * (x1 - x0) / len;
  return straight_free(c, x0, y0, mx, my) && straight_free(c, mx, my, x1, y1);
}

// Distance of an edge to the decision boundary of its ground truth: the smallest sideways bend
// of its midpoint (either side, 5 cm steps up to 1 m) that flips "drivable straight". A true edge
// that grazes an obstacle and a blocked one that almost clears a door jamb both get a small c.
float boundary_clearance(const WorldCtx& c, float x0, float y0, float x1, float y1, bool truth) {
  for (int k = 1; k <= 20; ++k) {
    const float s = 0.05f * float(k);
    if (bent_free(c, x0, y0, x1, y1, s) != truth || bent_free(c, x0, y0, x1, y1, -s) != truth) return s;
  }
  return 1.05f;
}

// The structured noise model of the synthetic training graphs (src/train/synthetic_graphs.h),
// with c from boundary_clearance().
float edge_probability(bool truth, float d, float c, const DemoConfig& cfg, Rng& rng) {
  float p;
  if (d >= cfg.max_range)
    p = 0.02f + std::abs(rng.normal() * cfg.noise * 0.25f);
  else if (truth)
    p = 0.92f - 0.30f * d / cfg.max_range - 0.45f * std::exp(-c / 0.35f) + rng.normal() * cfg.noise;
  else
    p = 0.06f + 0.55f * std::exp(-c / 0.35f) + rng.normal() * cfg.noise;
  return std::min(0.99f, std::max(0.01f, p));
}

// E*: in range and drivable straight, with kEdgeMargin of extra clearance except within 0.2 m
// of the end points (nodes may sit close to a wall or in a door).
bool edge_truth(const WorldCtx& c, const DemoConfig& cfg, const NodePose& a, const NodePose& b) {
  const float d = std::hypot(a.x - b.x, a.y - b.y);
  if (!(d < cfg.max_range) || !straight_free(c, a.x, a.y, b.x, b.y)) return false;
  const int n = int(std::ceil(d / 0.025f));
  for (int k = 0; k <= n; ++k) {
    const float t = float(k) / float(std::max(n, 1));
    if (t * d < 0.2f || (1.0f - t) * d < 0.2f) continue;
    if (!sim::pose_free(c.world.grid, c.margin, a.x + t * (b.x - a.x), a.y + t * (b.y - a.y))) return false;
  }
  return true;
}

// Frontier exploration: head for a random not-yet-seen free cell along the geodesic, look around
// (coverage within 3 m in the 90 degree view), drop a node after every node_spacing metres.
struct BuiltMap {
  std::unique_ptr<TopoMap> noisy, truth;
  std::vector<sim::Pose2> walk;
  int candidates = 0;
  float coverage = 0;
};

Action toward(const WorldCtx& c, const sim::DistanceField& f, const sim::Pose2& p) {
  const float step = c.robot.forward_step;
  const float here = f.at(p.x, p.y);
  float best = here, best_yaw = p.yaw;
  for (int k = 0; k < 36; ++k) {
    const float yaw = p.yaw + float(k) * 10.0f * kPi / 180.0f;
    const float x = p.x + step * std::cos(yaw), y = p.y + step * std::sin(yaw);
    if (!straight_free(c, p.x, p.y, x, y)) continue;
    const float d = f.at(x, y);
    if (d < best - 1e-4f) {
      best = d;
      best_yaw = yaw;
    }
  }
  const float diff = std::remainder(best_yaw - p.yaw, 2.0f * kPi);
  if (std::abs(diff) < 5.5f * kPi / 180.0f) return Action::Forward;
  return diff > 0 ? Action::TurnLeft : Action::TurnRight;
}

Status build_map(WorldCtx& c, const DemoConfig& cfg, uint64_t seed, BuiltMap* out, ErrorDetail* e) {
  const sim::Grid& g = c.world.grid;
  Rng rng(seed * 7919ULL + 17ULL);
  out->noisy = std::make_unique<TopoMap>(cfg.nodes, 0, 1.0f);
  out->truth = std::make_unique<TopoMap>(cfg.nodes, 0, 1.0f);
  TopoMap& map = *out->noisy;
  auto link = [&](const NodePose& pose, const float*, const TopoMap& m, int skip, float* to, float* from) -> Status {
    for (int j = 0; j < m.size(); ++j) {
      if (j == skip) continue;
      const NodePose& q = m.pose(j);
      const float d = std::hypot(pose.x - q.x, pose.y - q.y);
      const bool t = edge_truth(c, cfg, pose, q);
      const float cl = d < cfg.max_range ? boundary_clearance(c, pose.x, pose.y, q.x, q.y, t) : 1.05f;
      to[j] = from[j] = edge_probability(t, d, cl, cfg, rng);
    }
    return TP_OK;
  };
  const int start = c.region[rng.below(uint32_t(c.region.size()))];
  sim::Pose2 p{cell_x(g, start), cell_y(g, start), rng.uniform(-kPi, kPi)};
  sim::Coverage cov;
  cov.reset(g);
  sim::DistanceField f;
  bool have_goal = false;
  float last_x = 1e9f, last_y = 1e9f;
  int region_seen = 0, idle = 0;
  out->walk.push_back(p);
  for (int step = 0; step < cfg.explore_steps; ++step) {
    cov.observe(g, p.x, p.y, p.yaw, 0.5f * kPi, 3.0f);
    if (std::hypot(p.x - last_x, p.y - last_y) >= cfg.node_spacing) {
      int slot = -1;
      TP_RETURN_IF_ERROR(map.insert(NodePose{p.x, p.y, p.yaw}, nullptr, TopoMap::LinkFunction(link), &slot, e));
      last_x = p.x;
      last_y = p.y;
      out->candidates++;
    }
    if (!have_goal || f.at(p.x, p.y) < 0.3f || idle >= 20) {
      idle = 0;
      // a random unseen cell of the region (any cell once nearly all are seen)
      std::vector<int> unseen;
      for (int k : c.region)
        if (!cov.seen()[std::size_t(k)]) unseen.push_back(k);
      const std::vector<int>& pool = unseen.size() * 20 >= c.region.size() ? unseen : c.region;
      const int k = pool[rng.below(uint32_t(pool.size()))];
      c.solver.solve(cell_x(g, k), cell_y(g, k), &f);
      have_goal = true;
    }
    const sim::MoveResult mv = sim::apply_action(g, c.blocked, c.robot, sim::ActuationNoise(), nullptr, toward(c, f, p), &p);
    // a goal that cannot be approached (no heading lowers its distance) is dropped
    idle = mv.distance > 0 ? 0 : idle + 1;
    out->walk.push_back(p);
  }
  for (int k : c.region) region_seen += cov.seen()[std::size_t(k)] ? 1 : 0;
  out->coverage = float(region_seen) / float(c.region.size());
  // ground truth on the final nodes
  const int n = map.size();
  std::vector<NodePose> poses(static_cast<std::size_t>(n));
  std::vector<float> gt(std::size_t(n) * n, 0.0f);
  for (int i = 0; i < n; ++i) poses[std::size_t(i)] = map.pose(i);
  for (int i = 0; i < n; ++i) {
    gt[std::size_t(i) * n + i] = 1.0f;
    for (int j = i + 1; j < n; ++j)
      if (edge_truth(c, cfg, poses[std::size_t(i)], poses[std::size_t(j)])) gt[std::size_t(i) * n + j] = gt[std::size_t(j) * n + i] = 1.0f;
  }
  return out->truth->assign(n, poses.data(), nullptr, gt.data(), e);
}

// Hop count from source to target on the ground-truth graph (-1: unreachable).
int truth_hops(const TopoMap& truth, int source, int target) {
  const int n = truth.size();
  PlanScratch scratch(truth.capacity());
  std::vector<int> next(static_cast<std::size_t>(n));
  std::vector<float> cost(static_cast<std::size_t>(n));
  GraphView gv{n, truth.capacity(), truth.probabilities(), truth.distances()};
  PlanParams pp;
  pp.planner = SymbolicPlanner::Threshold;
  if (plan_symbolic(gv, target, pp, scratch, next.data(), cost.data(), nullptr) != TP_OK) return -1;
  std::vector<int> path(std::size_t(n) + 1);
  int len = 0;
  if (extract_path(next.data(), n, source, target, path.data(), n + 1, &len, nullptr) != TP_OK) return -1;
  return len - 1;
}

struct Episode {
  sim::Pose2 start;
  int target = 0;
  float geodesic = 0;  // start to the target place
  int hops = 0;        // on the ground-truth graph from the start's nearest node
};

// Episodes of a world: start at a source node (a place of the map, random heading), target a
// node >= 2 ground-truth hops away and at least min_geodesic metres of driving away.
std::vector<Episode> sample_episodes(WorldCtx& c, const BuiltMap& m, const DemoConfig& cfg, uint64_t seed) {
  Rng rng(seed * 104729ULL + 3ULL);
  std::vector<Episode> eps;
  sim::DistanceField f;
  for (int tries = 0; tries < 400 * cfg.episodes && int(eps.size()) < cfg.episodes; ++tries) {
    Episode ep;
    const int source = int(rng.below(uint32_t(m.noisy->size())));
    const NodePose& sp = m.noisy->pose(source);
    ep.start = sim::Pose2{sp.x, sp.y, rng.uniform(-kPi, kPi)};
    ep.target = int(rng.below(uint32_t(m.noisy->size())));
    ep.hops = truth_hops(*m.truth, source, ep.target);
    if (ep.hops < 2) continue;
    const NodePose& t = m.noisy->pose(ep.target);
    c.solver.solve(t.x, t.y, &f);
    ep.geodesic = f.at(ep.start.x, ep.start.y);
    if (!std::isfinite(ep.geodesic) || ep.geodesic < cfg.min_geodesic) continue;
    eps.push_back(ep);
  }
  return eps;
}

// A planner to evaluate: which map it plans on and how.
struct PlannerRun {
  std::string name;
  NavPlanner planner = NavPlanner::CustomCost;
  bool oracle = false;  // plans on the ground-truth map
  bool sample = false;
};

// The learned local policy and what it reads: RGB-D rendered at the robot's pose, CHW floats
// (RGB in [0, 1], depth in metres), the C API's observation layout.
struct PolicyCtx {
  const Policy* policy = nullptr;
  PolicyController* controller = nullptr;
  sim::Renderer* renderer = nullptr;
  std::vector<float> obs;
  const float* observe(const sim::World& w, const sim::Pose2& p) {
    renderer->render(w, p.x, p.y, p.yaw);
    const int hw = renderer->width() * renderer->height();
    const uint8_t* rgb = renderer->rgb();
    const float* depth = renderer->depth();
    for (int k = 0; k < hw; ++k) {
      for (int ch = 0; ch < 3; ++ch) obs[std::size_t(ch) * hw + k] = float(rgb[3 * k + ch]) * (1.0f / 255.0f);
      obs[std::size_t(3) * hw + k] = depth[k];
    }
    return obs.data();
  }
};

struct EpisodeResult {
  int world = 0, episode = 0, target = 0, hops = 0, steps = 0, replans = 0;
  float geodesic = 0, path_length = 0, final_geodesic = 0, spl = 0;
  bool success = false;
  NavOutcome outcome = NavOutcome::Running;
  int64_t plans = 0;
};

struct Recording {
  std::vector<sim::Pose2> trajectory;
  std::vector<int> planned;  // the first plan's path
  std::vector<int> waypoints;  // per step
};

Status run_episode(WorldCtx& c, const BuiltMap& m, const Episode& ep, const PlannerRun& run, const DemoConfig& cfg,
                   const PlannerGnn* model, PlannerState* state, PolicyCtx* pol, uint64_t seed, EpisodeResult* r,
                   Recording* rec, ErrorDetail* e) {
  const TopoMap& map = run.oracle ? *m.truth : *m.noisy;
  NavigatorOptions o;
  o.planner = run.planner;
  o.lambda = cfg.lambda;
  o.threshold = cfg.threshold;
  o.replan_steps = cfg.replan_steps;
  o.max_steps = cfg.max_steps;
  o.success_radius = 0.15f;  // on the pose: inside the evaluation's 0.2 m
  o.sample = run.sample;
  o.seed = seed;
  o.keep_waypoint = cfg.keep_waypoint;
  std::unique_ptr<Navigator> nav;
  TP_RETURN_IF_ERROR(Navigator::create(map, o, model, state, &nav, e));
  PursuitOptions po;
  po.stop_radius = 0.15f;
  po.turn_deg = c.robot.turn_deg;
  PursuitController pursuit(po);
  // the current node is the nearest one the robot could drive to straight (not one behind a wall)
  auto drivable = [&](const NodePose& pose, const NodePose& node) {
    return straight_free(c, pose.x, pose.y, node.x, node.y);
  };
  if (cfg.filter) nav->set_node_filter(drivable);
  LocalController& local = pol ? static_cast<LocalController&>(*pol->controller) : pursuit;
  TP_RETURN_IF_ERROR(nav->begin(ep.target, local, e));
  const int64_t plans0 = nav->plans_computed();
  sim::Pose2 p = ep.start;
  if (rec) {
    int near = 0;
    TP_RETURN_IF_ERROR(nav->localize(NodePose{p.x, p.y, p.yaw}, &near, e));
    std::vector<int> path(std::size_t(map.size()) * 2 + 2);
    int len = 0;
    if (nav->planned_path(near, path.data(), int(path.size()), &len, nullptr) == TP_OK) {
      path.resize(std::size_t(len));
      rec->planned = path;
    }
    rec->trajectory.push_back(p);
  }
  float travelled = 0;
  NavStep s;
  while (true) {
    const float* obs = pol ? pol->observe(c.world, p) : nullptr;
    TP_RETURN_IF_ERROR(nav->step(NodePose{p.x, p.y, p.yaw}, obs, &s, e));
    if (s.done) break;
    if (std::getenv("TOPOPLAN_DEMO_TRACE"))
      std::fprintf(stderr, "step %d pose %.2f %.2f %.0f cur %d next %d goal %.2f %.2f act %d%s\n", nav->steps(), p.x, p.y,
                   p.yaw * 180 / kPi, s.current_node, s.next_node, s.goal_x, s.goal_y, int(s.action),
                   s.replanned ? " replanned" : "");
    travelled += sim::apply_action(c.world.grid, c.blocked, c.robot, sim::ActuationNoise(), nullptr, s.action, &p).distance;
    if (rec) {
      rec->trajectory.push_back(p);
      rec->waypoints.push_back(s.next_node);
    }
  }
  const NodePose& t = m.noisy->pose(ep.target);
  sim::DistanceField f;
  c.solver.solve(t.x, t.y, &f);
  r->target = ep.target;
  r->hops = ep.hops;
  r->geodesic = ep.geodesic;
  r->steps = nav->steps();
  r->replans = nav->replans();
  r->path_length = travelled;
  r->final_geodesic = f.at(p.x, p.y);
  r->outcome = s.outcome;
  r->success = s.outcome == NavOutcome::Arrived && r->final_geodesic <= cfg.success_radius;
  r->spl = r->success ? ep.geodesic / std::max(travelled, ep.geodesic) : 0.0f;
  r->plans = nav->plans_computed() - plans0;
  return TP_OK;
}

// ---- pictures ----------------------------------------------------------------------------------

std::vector<float> node_xy(const TopoMap& m) {
  std::vector<float> xy;
  for (int i = 0; i < m.size(); ++i) {
    xy.push_back(m.pose(i).x);
    xy.push_back(m.pose(i).y);
  }
  return xy;
}

std::vector<float> packed_probs(const TopoMap& m) {
  const int n = m.size();
  std::vector<float> p(std::size_t(n) * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) p[std::size_t(i) * n + j] = i == j ? 0.0f : m.probability(i, j);
  return p;
}

void draw_path(cv::Mat& img, const viz::MapView& v, const TopoMap& m, const std::vector<int>& path,
               const cv::Scalar& colour) {
  for (std::size_t k = 1; k < path.size(); ++k) {
    const NodePose &a = m.pose(path[k - 1]), &b = m.pose(path[k]);
    cv::line(img, v.to_pixel(a.x, a.y), v.to_pixel(b.x, b.y), colour, 3, cv::LINE_AA);
  }
}

cv::Mat base_picture(const WorldCtx& c, const BuiltMap& m, int target, const viz::MapView& v) {
  cv::Mat img = viz::draw_topdown(v);
  viz::draw_graph(img, v, node_xy(*m.noisy), packed_probs(*m.noisy), 0.05f, {target});
  (void)c;
  return img;
}

// Two lines of text in a white band above the map (the map keeps its size and scale).
cv::Mat caption(const cv::Mat& img, const std::string& line1, const std::string& line2) {
  cv::Mat out;
  cv::copyMakeBorder(img, out, 40, 0, 0, 0, cv::BORDER_CONSTANT, cv::Scalar(255, 255, 255));
  cv::putText(out, line1, {4, 15}, cv::FONT_HERSHEY_SIMPLEX, 0.36, {0, 0, 0}, 1, cv::LINE_AA);
  cv::putText(out, line2, {4, 33}, cv::FONT_HERSHEY_SIMPLEX, 0.34, {60, 60, 60}, 1, cv::LINE_AA);
  return out;
}

constexpr const char* kLegend = "green start, red target, magenta plan, blue trajectory, orange point-goal";

Status write_pictures(const WorldCtx& c, const BuiltMap& m, const Episode& ep, const EpisodeResult& r,
                      const Recording& rec, const std::string& planner, const DemoConfig& cfg, bool gif,
                      std::vector<std::string>* written, ErrorDetail* e) {
  viz::MapView v;
  v.world = &c.world;
  // at least 520 pixels wide, so the caption fits over narrow apartments
  const float width_m = float(c.world.grid.width) * c.world.grid.resolution;
  v.px_per_m = std::max(40, int(std::ceil(520.0f / std::max(width_m, 1.0f))));
  const cv::Mat base = base_picture(c, m, ep.target, v);
  const NodePose& t = m.noisy->pose(ep.target);
  char text[160];
  std::snprintf(text, sizeof text, "%s: %s  SPL %.2f  %d steps  %.1f m (shortest %.1f m)", planner.c_str(),
                r.success ? "success" : nav_outcome_name(r.outcome), double(r.spl), r.steps, double(r.path_length),
                double(r.geodesic));
  const std::string line1 = text;
  cv::Mat img = base.clone();
  draw_path(img, v, *m.noisy, rec.planned, {200, 0, 200});
  viz::draw_trajectory(img, v, rec.trajectory);
  viz::draw_robot(img, v, ep.start, c.robot.radius, {0, 160, 0});
  viz::draw_goal(img, v, t.x, t.y);
  viz::draw_robot(img, v, rec.trajectory.back(), c.robot.radius, {0, 0, 0});
  img = caption(img, line1, kLegend);
  const std::string png = cfg.out + "/episode0_" + planner + ".png";
  TP_RETURN_IF_ERROR(viz::write_image(png, img, e));
  written->push_back(png);
  if (!gif) return TP_OK;
  // GIF: every other step, the trajectory so far, the point-goal and the robot
  std::vector<cv::Mat> frames;
  const std::size_t steps = rec.trajectory.size();
  const std::size_t every = std::max<std::size_t>(3, steps / 100 + 1);
  for (std::size_t k = 0; k < steps; k += every) {
    cv::Mat f = base.clone();
    draw_path(f, v, *m.noisy, rec.planned, {200, 0, 200});
    std::vector<sim::Pose2> sofar(rec.trajectory.begin(), rec.trajectory.begin() + std::ptrdiff_t(k + 1));
    viz::draw_trajectory(f, v, sofar);
    const sim::Pose2& p = rec.trajectory[k];
    if (k < rec.waypoints.size() && rec.waypoints[k] >= 0) {
      const NodePose& w = m.noisy->pose(rec.waypoints[k]);
      cv::line(f, v.to_pixel(p.x, p.y), v.to_pixel(w.x, w.y), {0, 160, 255}, 2, cv::LINE_AA);
      cv::circle(f, v.to_pixel(w.x, w.y), 8, {0, 160, 255}, 2, cv::LINE_AA);
    }
    viz::draw_goal(f, v, t.x, t.y);
    viz::draw_robot(f, v, p, c.robot.radius, {0, 0, 0});
    char step_text[200];
    std::snprintf(step_text, sizeof step_text, "%s: step %zu", planner.c_str(), k);
    frames.push_back(caption(f, step_text, kLegend));
  }
  frames.push_back(img);
  const std::string path = cfg.out + "/episode0.gif";
  TP_RETURN_IF_ERROR(viz::write_video(path, frames, 12.0, e));
  written->push_back(path);
  return TP_OK;
}

bool make_dirs(const std::string& dir) {
  std::string cur;
  for (std::size_t i = 0; i <= dir.size(); ++i) {
    if (i == dir.size() || dir[i] == '/') {
      if (!cur.empty()) {
        struct stat st;
        if (stat(cur.c_str(), &st) != 0 && mkdir(cur.c_str(), 0755) != 0) return false;
      }
    }
    if (i < dir.size()) cur += dir[i];
  }
  return true;
}

bool file_exists(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0;
}

int run_demo(const std::vector<std::string>& args) {
  Args a(args, {"json", "help", "sample", "no-gif", "nearest-any", "paper-replan"});
  if (a.has("help")) {
    std::printf("%s", kUsage);
    return 0;
  }
  const auto unknown = a.unknown({"json", "help", "sample", "no-gif", "nearest-any", "paper-replan", "seed", "worlds", "episodes", "planner", "weights",
                                  "lambda", "threshold", "nodes", "explore-steps", "noise", "replan-steps", "controller", "policy",
                                  "max-steps", "out"});
  if (!unknown.empty()) return usage_error("demo", "unknown option --" + unknown[0] + "\n" + kUsage);
  DemoConfig cfg;
  cfg.seed = uint64_t(a.get_int("seed", 1));
  cfg.worlds = int(a.get_int("worlds", 1));
  cfg.episodes = int(a.get_int("episodes", 10));
  cfg.nodes = int(a.get_int("nodes", 32));
  cfg.explore_steps = int(a.get_int("explore-steps", cfg.explore_steps));
  cfg.noise = float(a.get_double("noise", cfg.noise));
  cfg.lambda = float(a.get_double("lambda", cfg.lambda));
  cfg.threshold = float(a.get_double("threshold", cfg.threshold));
  cfg.replan_steps = int(a.get_int("replan-steps", cfg.replan_steps));
  cfg.max_steps = int(a.get_int("max-steps", cfg.max_steps));
  cfg.out = a.get("out", cfg.out);
  cfg.json = a.has("json");
  cfg.gif = !a.has("no-gif");
  cfg.filter = !a.has("nearest-any");
  cfg.keep_waypoint = !a.has("paper-replan");
  if (!a.ok()) return usage_error("demo", a.error());
  if (cfg.worlds < 1 || cfg.worlds > 1000) return usage_error("demo", "--worlds must be in 1..1000");
  if (cfg.episodes < 1 || cfg.episodes > 10000) return usage_error("demo", "--episodes must be in 1..10000");
  if (cfg.nodes < 2 || cfg.nodes > 256) return usage_error("demo", "--nodes must be in 2..256");
  if (cfg.explore_steps < 10) return usage_error("demo", "--explore-steps must be >= 10");
  if (!(cfg.noise >= 0 && cfg.noise <= 1)) return usage_error("demo", "--noise must be in [0, 1]");
  if (!(cfg.lambda >= 0 && std::isfinite(cfg.lambda))) return usage_error("demo", "--lambda must be >= 0");
  if (!(cfg.threshold >= 0 && cfg.threshold <= 1)) return usage_error("demo", "--threshold must be in [0, 1]");
  if (cfg.replan_steps < 1 || cfg.max_steps < 1) return usage_error("demo", "--replan-steps and --max-steps must be >= 1");

  // the local controller
  const std::string controller = a.get("controller", "pursuit");
  if (controller != "pursuit" && controller != "policy")
    return usage_error("demo", "--controller must be pursuit or policy");
  cfg.policy = controller == "policy";
  if (cfg.policy && !a.has("policy")) return usage_error("demo", "--controller policy needs --policy F.tpw");
  ErrorDetail pe;
  WeightFile policy_file;
  std::unique_ptr<Policy> policy;
  std::unique_ptr<PolicyController> policy_controller;
  sim::Renderer renderer;
  PolicyCtx pol;
  if (cfg.policy) {
    const std::string path = a.get("policy");
    if (WeightFile::open(path.c_str(), &policy_file, &pe) != TP_OK) return failure("demo", path + ": " + pe.text);
    if (policy_file.kind() != ModelKind::Policy)
      return failure("demo", path + " holds a " + model_kind_name(policy_file.kind()) + " model, not a policy");
    if (Policy::load(policy_file, &policy, &pe) != TP_OK) return failure("demo", path + ": " + pe.text);
    if (policy->config().channels != 4)
      return failure("demo", path + ": the demo renders RGB-D (4 channels), this policy reads " +
                                 std::to_string(policy->config().channels));
    if (PolicyController::create(*policy, default_gemm_backend(), &policy_controller, &pe) != TP_OK)
      return failure("demo", path + ": " + pe.text);
    sim::CameraSpec cam;
    cam.width = cam.height = policy->config().image;
    if (renderer.configure(cam, &pe) != TP_OK) return failure("demo", pe.text);
    pol.policy = policy.get();
    pol.controller = policy_controller.get();
    pol.renderer = &renderer;
    pol.obs.assign(std::size_t(4) * cam.width * cam.height, 0.0f);
  }

  // the neural planner, when weights exist
  std::string weights = a.get("weights");
  const bool weights_given = !weights.empty();
  if (!weights_given && file_exists(kDefaultWeights)) weights = kDefaultWeights;
  const std::string planner_arg = a.get("planner", weights.empty() ? "custom-cost" : "neural");
  ErrorDetail e;
  WeightFile file;
  std::unique_ptr<PlannerGnn> model;
  std::unique_ptr<PlannerState> state;
  const bool want_neural = planner_arg == "neural" || planner_arg == "all";
  if (want_neural && !weights.empty()) {
    if (WeightFile::open(weights.c_str(), &file, &e) != TP_OK) return failure("demo", weights + ": " + e.text);
    if (file.kind() != ModelKind::Planner)
      return failure("demo", weights + " holds a " + model_kind_name(file.kind()) + " model, not a planner");
    if (PlannerGnn::load(file, &model, &e) != TP_OK) return failure("demo", weights + ": " + e.text);
    if (model->config().use_visual)
      return failure("demo", weights + ": this planner needs visual features; the demo's maps have none (use a "
                                       "planner trained without visual features)");
    if (cfg.nodes > model->config().N) {
      if (a.has("nodes"))
        return usage_error("demo", "--nodes " + std::to_string(cfg.nodes) + " exceeds the planner's N = " +
                                       std::to_string(model->config().N));
      cfg.nodes = model->config().N;
    }
    if (PlannerState::create(*model, ExecOptions{}, &state, &e) != TP_OK) return failure("demo", e.text);
  } else if (planner_arg == "neural") {
    return failure("demo", "--planner neural needs --weights F.tpw (no " + std::string(kDefaultWeights) +
                               " found); try --planner custom-cost");
  }

  // a planner trained on ground-truth adjacency only plans on the ground-truth map
  const bool gt_model = model && model->config().input_adjacency && !model->config().input_probabilities;
  std::vector<PlannerRun> runs;
  if (planner_arg == "all") {
    runs.push_back({"oracle", NavPlanner::Threshold, true, false});
    runs.push_back({"threshold", NavPlanner::Threshold, false, false});
    runs.push_back({"custom-cost", NavPlanner::CustomCost, false, false});
    if (model) {
      runs.push_back({gt_model ? "neural-gt-sampling" : "neural-sampling", NavPlanner::Neural, gt_model, true});
      runs.push_back({gt_model ? "neural-gt" : "neural", NavPlanner::Neural, gt_model, false});
    }
  } else if (planner_arg == "oracle") {
    runs.push_back({"oracle", NavPlanner::Threshold, true, false});
  } else {
    PlannerRun r;
    if (!parse_nav_planner(planner_arg.c_str(), &r.planner))
      return usage_error("demo", "--planner must be neural, threshold, custom-cost, bellman-ford, oracle or all");
    r.name = planner_arg;
    r.sample = a.has("sample");
    if (r.sample && r.planner != NavPlanner::Neural) return usage_error("demo", "--sample needs --planner neural");
    r.oracle = r.planner == NavPlanner::Neural && gt_model;
    if (r.oracle) r.name = "neural-gt";
    if (r.sample) r.name += "-sampling";
    runs.push_back(r);
  }
  if (!cfg.json) {
    if (model)
      std::printf("neural planner: %s (N = %d, input %s)\n", weights.c_str(), model->config().N,
                  gt_model ? "ground-truth adjacency: plans on the ground-truth map" : "edge probabilities");
    else if (!a.has("planner"))
      std::printf("no planner weights (%s not found): using the custom-cost planner (eq. 8, lambda %g)\n",
                  kDefaultWeights, double(cfg.lambda));
    if (cfg.policy)
      std::printf("local controller: learned policy %s (argmax of the actor)\n", a.get("policy").c_str());
    else
      std::printf("local controller: pursuit (geometric stand-in for the learned local policy)\n");
  }
  if (!make_dirs(cfg.out)) return failure("demo", "cannot create " + cfg.out);

  nlohmann::json jworlds = nlohmann::json::array();
  std::vector<std::vector<EpisodeResult>> results(runs.size());
  std::vector<std::string> written;
  Progress progress("demo", int64_t(cfg.worlds) * cfg.episodes * int64_t(runs.size()), "episode");
  int64_t done = 0;
  for (int w = 0; w < cfg.worlds; ++w) {
    const uint64_t wseed = cfg.seed + uint64_t(w);
    WorldCtx ctx;
    if (make_world(wseed, &ctx, &e) != TP_OK) return failure("demo", e.text);
    BuiltMap m;
    if (build_map(ctx, cfg, wseed, &m, &e) != TP_OK) return failure("demo", std::string("map: ") + e.text);
    const std::vector<Episode> eps = sample_episodes(ctx, m, cfg, wseed);
    int true_edges = 0, noisy_edges = 0;
    for (int i = 0; i < m.noisy->size(); ++i)
      for (int j = i + 1; j < m.noisy->size(); ++j) {
        true_edges += m.truth->probability(i, j) > 0.5f;
        noisy_edges += m.noisy->probability(i, j) > 0.5f;
      }
    jworlds.push_back({{"seed", wseed},
                       {"nodes", m.noisy->size()},
                       {"node_candidates", m.candidates},
                       {"coverage", m.coverage},
                       {"true_edges", true_edges},
                       {"edges_above_half", noisy_edges},
                       {"episodes", eps.size()}});
    if (!cfg.json)
      std::printf("world %d (seed %llu): %d nodes kept of %d dropped, %d true edges, %d with E > 0.5, coverage %.0f%%, "
                  "%zu episodes\n",
                  w, (unsigned long long)wseed, m.noisy->size(), m.candidates, true_edges, noisy_edges,
                  100.0 * double(m.coverage), eps.size());
    for (std::size_t r = 0; r < runs.size(); ++r) {
      for (std::size_t k = 0; k < eps.size(); ++k) {
        EpisodeResult res;
        res.world = w;
        res.episode = int(k);
        Recording rec;
        const bool picture = w == 0 && k == 0;
        if (run_episode(ctx, m, eps[k], runs[r], cfg, model.get(), state.get(), cfg.policy ? &pol : nullptr,
                        wseed * 1000003ULL + k, &res,
                        picture ? &rec : nullptr, &e) != TP_OK)
          return failure("demo", runs[r].name + ": " + e.text);
        if (picture &&
            write_pictures(ctx, m, eps[k], res, rec, runs[r].name, cfg, cfg.gif && r + 1 == runs.size(), &written, &e) !=
                TP_OK)
          return failure("demo", e.text);
        results[r].push_back(res);
        progress.update(++done, runs[r].name);
      }
    }
  }
  progress.finish();

  // report
  nlohmann::json jruns = nlohmann::json::array();
  if (!cfg.json) std::printf("\n%-16s %9s %8s %8s %9s %9s\n", "planner", "episodes", "success", "SPL", "steps", "passes");
  for (std::size_t r = 0; r < runs.size(); ++r) {
    double succ = 0, spl = 0, steps = 0, passes = 0;
    nlohmann::json jeps = nlohmann::json::array();
    for (const EpisodeResult& x : results[r]) {
      succ += x.success;
      spl += x.spl;
      steps += x.steps;
      passes += double(x.plans);
      jeps.push_back({{"world", x.world},
                      {"episode", x.episode},
                      {"target", x.target},
                      {"hops", x.hops},
                      {"geodesic", x.geodesic},
                      {"success", x.success},
                      {"spl", x.spl},
                      {"steps", x.steps},
                      {"path_length", x.path_length},
                      {"final_geodesic", x.final_geodesic},
                      {"outcome", nav_outcome_name(x.outcome)},
                      {"replans", x.replans},
                      {"plans_computed", x.plans}});
    }
    const double n = std::max<double>(1, double(results[r].size()));
    jruns.push_back({{"planner", runs[r].name},
                     {"episodes", results[r].size()},
                     {"success_rate", succ / n},
                     {"spl", spl / n},
                     {"mean_steps", steps / n},
                     {"mean_plans_computed", passes / n},
                     {"per_episode", jeps}});
    if (!cfg.json) {
      if (runs.size() == 1 || cfg.episodes <= 10) {
        for (const EpisodeResult& x : results[r])
          std::printf("  %-14s w%d e%-3d target %2d hops %d geodesic %5.2f m: %-8s SPL %.3f steps %3d path %5.2f m\n",
                      runs[r].name.c_str(), x.world, x.episode, x.target, x.hops, double(x.geodesic),
                      x.success ? "success" : nav_outcome_name(x.outcome), double(x.spl), x.steps,
                      double(x.path_length));
      }
      std::printf("%-16s %9zu %8.3f %8.3f %9.1f %9.2f\n", runs[r].name.c_str(), results[r].size(), succ / n, spl / n,
                  steps / n, passes / n);
    }
  }
  if (cfg.json) {
    nlohmann::json j = {{"seed", cfg.seed},
                        {"controller", cfg.policy ? "policy" : "pursuit"},
                        {"weights", model ? weights : std::string()},
                        {"lambda", cfg.lambda},
                        {"threshold", cfg.threshold},
                        {"replan_steps", cfg.replan_steps},
                        {"max_steps", cfg.max_steps},
                        {"noise", cfg.noise},
                        {"worlds", jworlds},
                        {"planners", jruns},
                        {"files", written}};
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    for (const std::string& f : written) std::printf("wrote %s\n", f.c_str());
  }
  return 0;
}

}  // namespace

static Registration reg{"demo", "navigation demo: apartment, map from exploration, planner + local controller, success/SPL",
                        run_demo};

}  // namespace tp::cli
