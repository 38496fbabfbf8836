#include "sim/nav_world.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "sim/floorplan.h"

namespace tp::sim {

Status make_nav_world(const WorldSource& source, uint64_t seed, const RobotSpec& robot, NavWorld* out,
                      ErrorDetail* detail) {
  World world;
  if (source.floorplan.empty())
    TP_RETURN_IF_ERROR(generate_apartment(source.apartment, seed, &world, detail));
  else
    TP_RETURN_IF_ERROR(load_floorplan(source.floorplan, source.m_per_px, seed, &world, detail));
  return make_nav_world(std::move(world), seed, robot, out, detail);
}

Status make_nav_world(World world, uint64_t seed, const RobotSpec& robot, NavWorld* out, ErrorDetail* detail) {
  NavWorld w;
  w.world = std::move(world);
  w.robot = robot;
  const Grid& g = w.world.grid;
  inflate(g, robot.radius, &w.blocked);
  inflate(g, robot.radius + kEdgeMargin, &w.margin);
  w.solver.init(g, w.blocked);
  std::vector<int> free_cells;
  for (std::size_t k = 0; k < w.blocked.size(); ++k)
    if (!w.blocked[k]) free_cells.push_back(int(k));
  if (free_cells.empty())
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %llu: no cell fits a robot of radius %g m",
                (unsigned long long)seed, double(robot.radius));
  // the largest region reachable from a few random cells (one that holds half the free cells
  // is the largest)
  Rng rng(seed ^ 0x5eedULL);
  DistanceField f;
  for (int attempt = 0; attempt < 8 && w.region.size() * 2 < free_cells.size(); ++attempt) {
    const int k = free_cells[rng.below(uint32_t(free_cells.size()))];
    w.solver.solve(w.cell_x(k), w.cell_y(k), &f);
    std::vector<int> reach;
    for (int c : free_cells)
      if (std::isfinite(f.dist[std::size_t(c)])) reach.push_back(c);
    if (reach.size() > w.region.size()) w.region = std::move(reach);
  }
  *out = std::move(w);
  return TP_OK;
}

bool straight_free(const NavWorld& w, float x0, float y0, float x1, float y1) {
  const float len = std::hypot(x1 - x0, y1 - y0);
  const int n = std::max(1, int(std::ceil(len / 0.025f)));
  for (int k = 0; k <= n; ++k) {
    const float t = float(k) / float(n);
    if (!pose_free(w.world.grid, w.blocked, x0 + t * (x1 - x0), y0 + t * (y1 - y0))) return false;
  }
  return true;
}

namespace {

// straight_free() through a midpoint pushed sideways by `shift` metres (end points fixed)
bool bent_free(const NavWorld& w, float x0, float y0, float x1, float y1, float shift) {
  const float len = std::hypot(x1 - x0, y1 - y0);
  if (len <= 0) return straight_free(w, x0, y0, x1, y1);
  const float mx = 0.5f * (x0 + x1) - shift * (y1 - y0) / len, my = 0.5f * (y0 + y1) + shift * (x1 - x0) / len;
  return straight_free(w, x0, y0, mx, my) && straight_free(w, mx, my, x1, y1);
}

}  // namespace

float boundary_clearance(const NavWorld& w, float x0, float y0, float x1, float y1, bool drivable) {
  for (int k = 1; k <= 20; ++k) {
    const float s = 0.05f * float(k);
    if (bent_free(w, x0, y0, x1, y1, s) != drivable || bent_free(w, x0, y0, x1, y1, -s) != drivable) return s;
  }
  return 1.05f;
}

bool edge_in_ground_truth(const NavWorld& w, float max_range, const NodePose& a, const NodePose& b) {
  const float d = std::hypot(a.x - b.x, a.y - b.y);
  if (!(d < max_range) || !straight_free(w, a.x, a.y, b.x, b.y)) return false;
  const int n = int(std::ceil(d / 0.025f));
  for (int k = 0; k <= n; ++k) {
    const float t = float(k) / float(std::max(n, 1));
    if (t * d < 0.2f || (1.0f - t) * d < 0.2f) continue;
    if (!pose_free(w.world.grid, w.margin, a.x + t * (b.x - a.x), a.y + t * (b.y - a.y))) return false;
  }
  return true;
}

}  // namespace tp::sim
