#include "sim/exploration_data.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include "sim/detmath.h"
#include "sim/ground_truth.h"
#include "sim/learned_map.h"
#include "sim/policy_explorer.h"
#include "sim/renderer.h"

namespace tp::sim {
namespace {

using data::LinkPair;
using data::PairKind;

constexpr float kPi = 3.14159265358979f;
constexpr uint64_t kViewsAndPairsStream = 0x7a1d0000ULL;

// Line of sight through the middle of (a, b) pushed sideways by `shift` metres.
bool bent_sight(const Grid& g, const NodePose& a, const NodePose& b, float shift) {
  const float len = std::hypot(b.x - a.x, b.y - a.y);
  if (len <= 0) return line_of_sight(g, a.x, a.y, b.x, b.y);
  const float mx = 0.5f * (a.x + b.x) - shift * (b.y - a.y) / len, my = 0.5f * (a.y + b.y) + shift * (b.x - a.x) / len;
  return line_of_sight(g, a.x, a.y, mx, my) && line_of_sight(g, mx, my, b.x, b.y);
}

void shuffle(std::vector<LinkPair>& v, Rng& rng) {
  for (std::size_t k = v.size(); k > 1; --k) std::swap(v[k - 1], v[rng.below(uint32_t(k))]);
}

// The balanced pair sample of the header comment.
// `kinds`: n x n, the kind of every pair i < j.
std::vector<LinkPair> sample_pairs(const std::vector<PairKind>& kinds, int n, Rng& rng) {
  std::vector<LinkPair> pool[data::kPairKindCount];
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      const PairKind kind = kinds[std::size_t(i) * n + j];
      pool[int(kind)].push_back(LinkPair{uint16_t(i), uint16_t(j), kind});
    }
  for (auto& p : pool) shuffle(p, rng);
  std::vector<LinkPair>& clear = pool[int(PairKind::Clear)];
  std::vector<LinkPair>& low = pool[int(PairKind::OverLow)];
  std::vector<LinkPair>* negatives[3] = {&pool[int(PairKind::NearMiss)], &pool[int(PairKind::Wall)],
                                         &pool[int(PairKind::Far)]};
  std::size_t available = 0;
  for (auto* p : negatives) available += p->size();
  const std::size_t k = std::min(clear.size() + low.size(), available);
  std::vector<LinkPair> out;
  // positives: over low obstacles first when they must be cut
  for (std::size_t q = 0; q < low.size() && out.size() < k; ++q) out.push_back(low[q]);
  for (std::size_t q = 0; q < clear.size() && out.size() < k; ++q) out.push_back(clear[q]);
  // negatives by quota (near misses 40 %, walls 40 %, far 20 %), then topped up in that order
  const std::size_t quota[3] = {(k * 2 + 4) / 5, 0, k / 5};
  std::size_t taken[3] = {0, 0, 0};
  std::size_t wanted = k;
  for (int c : {0, 2}) {
    taken[c] = std::min(quota[c], negatives[c]->size());
    wanted -= taken[c];
  }
  taken[1] = std::min(wanted, negatives[1]->size());
  wanted -= taken[1];
  for (int c = 0; c < 3 && wanted > 0; ++c) {
    const std::size_t more = std::min(wanted, negatives[c]->size() - taken[c]);
    taken[c] += more;
    wanted -= more;
  }
  for (int c = 0; c < 3; ++c)
    for (std::size_t q = 0; q < taken[c]; ++q) out.push_back((*negatives[c])[q]);
  // a random direction per pair, then node order
  for (LinkPair& p : out)
    if (rng.below(2)) std::swap(p.i, p.j);
  std::sort(out.begin(), out.end(), [](const LinkPair& a, const LinkPair& b) {
    const int a0 = std::min(a.i, a.j), b0 = std::min(b.i, b.j);
    return a0 != b0 ? a0 < b0 : std::max(a.i, a.j) < std::max(b.i, b.j);
  });
  return out;
}

// A target view of `node`: a free pose near it that sees it, heading jittered.
void target_pose(const NavWorld& w, const ExplorationDataOptions& o, const NodePose& node, Rng& rng, float out[3]) {
  const float jitter = o.target_yaw_deg * kPi / 180.0f;
  float x = node.x, y = node.y;
  for (int attempt = 0; attempt < 16; ++attempt) {
    const float r = o.target_offset_m * std::sqrt(rng.uniform()), a = rng.uniform(-kPi, kPi);
    const float tx = node.x + r * det_cos(a), ty = node.y + r * det_sin(a);
    if (pose_free(w.world.grid, w.blocked, tx, ty) && line_of_sight(w.world.grid, node.x, node.y, tx, ty)) {
      x = tx;
      y = ty;
      break;
    }
  }
  out[0] = x;
  out[1] = y;
  out[2] = node.heading + rng.uniform(-jitter, jitter);
}

}  // namespace

Status validate(const ExplorationDataOptions& o, ErrorDetail* detail) {
  TP_RETURN_IF_ERROR(validate(o.map, detail));
  if (o.map.capacity > data::kExplorationMaxNodes)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: capacity %d above %d", o.map.capacity,
                data::kExplorationMaxNodes);
  if (!(o.los_range > 0 && o.los_range <= 100))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: E* range %g m outside (0, 100]", double(o.los_range));
  if (o.image < 8 || o.image > data::kExplorationMaxImage)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: image side %d outside 8..%d", o.image,
                data::kExplorationMaxImage);
  if (!(o.target_offset_m >= 0 && o.target_offset_m <= 2) || !(o.target_yaw_deg >= 0 && o.target_yaw_deg <= 180))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: target views within [0, 2] m and [0, 180] degrees");
  if (!(o.near_miss_bend_m >= 0 && o.near_miss_bend_m <= 2))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: near-miss bend %g m outside [0, 2]",
                double(o.near_miss_bend_m));
  if (!(o.robot.hfov_deg > 0 && o.robot.hfov_deg < 180) || !(o.robot.camera_height > 0 && o.robot.camera_height <= 100))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "gen-data: camera field of view %g degrees, height %g m",
                double(o.robot.hfov_deg), double(o.robot.camera_height));
  return TP_OK;
}

data::ExplorationHeader exploration_header(const ExplorationDataOptions& o) {
  data::ExplorationHeader h;
  h.image_width = h.image_height = o.image;
  h.max_nodes = o.map.capacity;
  h.los_range_m = o.los_range;
  h.hfov_deg = o.robot.hfov_deg;
  h.camera_height_m = o.robot.camera_height;
  return h;
}

PairKind classify_pair(const NavWorld& w, const ExplorationDataOptions& o, const NodePose& a, const NodePose& b) {
  if (!(std::hypot(a.x - b.x, a.y - b.y) < o.los_range)) return PairKind::Far;
  const Grid& g = w.world.grid;
  switch (sight_line(g, a.x, a.y, b.x, b.y)) {
    case SightLine::Clear: return PairKind::Clear;
    case SightLine::OverLow: return PairKind::OverLow;
    case SightLine::Blocked: break;
  }
  for (int k = 1; 0.1f * float(k) <= o.near_miss_bend_m + 1e-6f; ++k) {
    const float s = 0.1f * float(k);
    if (bent_sight(g, a, b, s) || bent_sight(g, a, b, -s)) return PairKind::NearMiss;
  }
  return PairKind::Wall;
}

Status generate_exploration_world(NavWorld& w, Explorer& explorer, uint64_t seed, uint32_t index,
                                  const ExplorationDataOptions& o, data::ExplorationWorld* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "generate_exploration_world: out is null");
  TP_RETURN_IF_ERROR(validate(o, detail));
  Renderer renderer;
  TP_RETURN_IF_ERROR(renderer.configure(node_camera(o.robot, o.image), detail));
  // walk and nodes (eq. 7 through TopoMap), no E
  MapBuildOptions mo = o.map;
  mo.edges = MapEdges::None;
  BuiltMap map;
  TP_RETURN_IF_ERROR(build_map(w, explorer, mo, seed, explorer.needs_observation() ? &renderer : nullptr, &map, detail));
  data::ExplorationWorld r;
  r.index = index;
  r.seed = seed;
  r.world_hash = w.world.hash();
  r.coverage = map.coverage;
  r.candidates = uint32_t(map.candidates);
  r.steps = uint32_t(o.map.steps);
  r.n = map.noisy->size();
  const std::size_t n = std::size_t(r.n);
  std::vector<NodePose> nodes(n);
  r.poses.resize(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    nodes[i] = map.noisy->pose(int(i));
    r.poses[3 * i] = nodes[i].x;
    r.poses[3 * i + 1] = nodes[i].y;
    r.poses[3 * i + 2] = nodes[i].heading;
  }
  // every pair's kind; E*: line of sight within range
  std::vector<PairKind> kinds(n * n, PairKind::Far);
  r.los.assign(n * n, 0);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) {
      kinds[i * n + j] = classify_pair(w, o, nodes[i], nodes[j]);
      r.los[i * n + j] = r.los[j * n + i] = data::pair_kind_positive(kinds[i * n + j]) ? 1 : 0;
    }
  // target views, then pairs, from the world's second stream
  Rng rng = Rng(seed).split(kViewsAndPairsStream);
  r.target_poses.resize(3 * n);
  r.target_node.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    target_pose(w, o, nodes[i], rng, &r.target_poses[3 * i]);
    r.target_node[i] = uint16_t(i);
  }
  r.pairs = sample_pairs(kinds, r.n, rng);
  // observations: nodes, then target views, as rendered
  const std::size_t px = std::size_t(o.image) * o.image;
  r.rgb.resize(2 * n * px * 3);
  r.depth.resize(2 * n * px);
  for (std::size_t v = 0; v < 2 * n; ++v) {
    const float* pose = v < n ? &r.poses[3 * v] : &r.target_poses[3 * (v - n)];
    renderer.render(w.world, pose[0], pose[1], pose[2]);
    std::copy(renderer.rgb(), renderer.rgb() + px * 3, r.rgb.begin() + std::ptrdiff_t(v * px * 3));
    std::copy(renderer.depth(), renderer.depth() + px, r.depth.begin() + std::ptrdiff_t(v * px));
  }
  TP_RETURN_IF_ERROR(r.validate(exploration_header(o), detail));
  *out = std::move(r);
  return TP_OK;
}

Status generate_exploration_world(const WorldSource& source, uint64_t seed, uint32_t index,
                                  const ExplorationDataOptions& o, data::ExplorationWorld* out, ErrorDetail* detail,
                                  const Policy* explorer_policy) {
  TP_RETURN_IF_ERROR(validate(o, detail));
  if (explorer_policy != nullptr) TP_RETURN_IF_ERROR(check_exploration_policy(explorer_policy->config(), o.image, detail));
  NavWorld w;
  TP_RETURN_IF_ERROR(make_nav_world(source, seed, o.robot, &w, detail));
  std::unique_ptr<Explorer> explorer;  // a learned explorer samples: its argmax walk loops
  TP_RETURN_IF_ERROR(make_explorer(explorer_policy ? ExplorerKind::PolicySampled : ExplorerKind::Frontier, w,
                                   explorer_policy, &explorer, detail));
  data::ExplorationWorld r;
  TP_RETURN_IF_ERROR(generate_exploration_world(w, *explorer, seed, index, o, &r, detail));
  r.source = source.floorplan;
  *out = std::move(r);
  return TP_OK;
}

}  // namespace tp::sim
