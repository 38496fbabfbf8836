#include "sim/ground_truth.h"

#include <algorithm>
#include <cmath>

#include "sim/detmath.h"

namespace tp::sim {

void inflate(const Grid& g, float radius, std::vector<uint8_t>* blocked) {
  const float res = g.resolution;
  // offsets whose square-to-square distance is below the radius
  std::vector<std::pair<int, int>> offs;
  const int r = int(std::ceil(radius / res)) + 1;
  for (int dj = -r; dj <= r; ++dj)
    for (int di = -r; di <= r; ++di) {
      const float ex = float(std::max(std::abs(di) - 1, 0)) * res;
      const float ey = float(std::max(std::abs(dj) - 1, 0)) * res;
      if (ex * ex + ey * ey < radius * radius) offs.emplace_back(di, dj);
    }
  blocked->assign(size_t(g.width) * size_t(g.height), 0);
  int reach = 0;
  for (const auto& o : offs) reach = std::max(reach, std::max(std::abs(o.first), std::abs(o.second)));
  for (int j = 0; j < g.height; ++j)
    for (int i = 0; i < g.width; ++i) {
      const size_t k = size_t(g.index(i, j));
      if (blocks_motion(g.kind[k])) {
        for (const auto& o : offs) {
          const int ii = i + o.first, jj = j + o.second;
          if (g.in_bounds(ii, jj)) (*blocked)[size_t(g.index(ii, jj))] = 1;
        }
      }
      // outside the grid counts as wall
      if (i < reach || j < reach || i >= g.width - reach || j >= g.height - reach) {
        for (const auto& o : offs)
          if (!g.in_bounds(i + o.first, j + o.second)) { (*blocked)[k] = 1; break; }
      }
    }
}

float DistanceField::at(float x, float y) const {
  const int ci = int(std::floor((x - origin_x) / resolution));
  const int cj = int(std::floor((y - origin_y) / resolution));
  float best = kInf;
  for (int dj = -1; dj <= 1; ++dj)
    for (int di = -1; di <= 1; ++di) {
      const float d = cell(ci + di, cj + dj);
      if (!(d < kInf)) continue;
      const float cx = origin_x + (float(ci + di) + 0.5f) * resolution - x;
      const float cy = origin_y + (float(cj + dj) + 0.5f) * resolution - y;
      best = std::min(best, d + std::sqrt(cx * cx + cy * cy));
    }
  return best;
}

void GeodesicSolver::init(const Grid& g, const std::vector<uint8_t>& blocked) {
  width_ = g.width;
  height_ = g.height;
  res_ = g.resolution;
  ox_ = g.origin_x;
  oy_ = g.origin_y;
  // 16 moves: axis, diagonal, knight; a and b are the cells the move's segment crosses
  struct Move { int di, dj, ai, aj, bi, bj; };
  Move mv[16];
  int n = 0;
  for (int dj = -2; dj <= 2; ++dj)
    for (int di = -2; di <= 2; ++di) {
      const int ai = std::abs(di), aj = std::abs(dj);
      const int sgi = (di > 0) - (di < 0), sgj = (dj > 0) - (dj < 0);
      if ((ai == 0 && aj == 0) || (ai == 2 && aj != 1) || (aj == 2 && ai != 1)) continue;
      Move m{di, dj, di, dj, di, dj};
      if (ai == 1 && aj == 1) m = {di, dj, di, 0, 0, dj};
      else if (ai == 1 && aj == 2) m = {di, dj, 0, sgj, di, sgj};
      else if (ai == 2 && aj == 1) m = {di, dj, sgi, 0, sgi, dj};
      delta_[n] = dj * g.width + di;
      cost_[n] = g.resolution * std::sqrt(float(di * di + dj * dj));
      mv[n++] = m;
    }
  auto free_at = [&](int i, int j) { return g.in_bounds(i, j) && !blocked[size_t(g.index(i, j))]; };
  moves_.assign(size_t(g.width) * size_t(g.height), 0);
  for (int j = 0; j < g.height; ++j)
    for (int i = 0; i < g.width; ++i) {
      uint16_t bits = 0;
      for (int m = 0; m < 16; ++m)
        if (free_at(i + mv[m].di, j + mv[m].dj) && free_at(i + mv[m].ai, j + mv[m].aj) && free_at(i + mv[m].bi, j + mv[m].bj))
          bits = uint16_t(bits | (1u << m));
      moves_[size_t(g.index(i, j))] = bits;
    }
  heap_.reserve(moves_.size());
}

void GeodesicSolver::solve(float sx, float sy, DistanceField* out) {
  out->width = width_;
  out->height = height_;
  out->resolution = res_;
  out->origin_x = ox_;
  out->origin_y = oy_;
  out->dist.assign(size_t(width_) * size_t(height_), DistanceField::kInf);
  const int si = int(std::floor((sx - ox_) / res_)), sj = int(std::floor((sy - oy_) / res_));
  if (si < 0 || sj < 0 || si >= width_ || sj >= height_) return;
  float* dist = out->dist.data();
  auto greater = [](const std::pair<float, int>& a, const std::pair<float, int>& b) { return a.first > b.first; };
  heap_.clear();
  const int s = sj * width_ + si;
  dist[s] = 0.0f;
  heap_.push_back({0.0f, s});
  while (!heap_.empty()) {
    std::pop_heap(heap_.begin(), heap_.end(), greater);
    const auto [d, k] = heap_.back();
    heap_.pop_back();
    if (d > dist[k]) continue;
    for (unsigned bits = moves_[size_t(k)]; bits; bits &= bits - 1) {
      const int m = __builtin_ctz(bits);
      const int nk = k + delta_[m];
      const float nd = d + cost_[m];
      if (nd < dist[nk]) {
        dist[nk] = nd;
        heap_.push_back({nd, nk});
        std::push_heap(heap_.begin(), heap_.end(), greater);
      }
    }
  }
}

void geodesic_field(const Grid& g, const std::vector<uint8_t>& blocked, float sx, float sy, DistanceField* out) {
  GeodesicSolver solver;
  solver.init(g, blocked);
  solver.solve(sx, sy, out);
}

namespace {

// Visits the cells the segment crosses in order (Amanatides & Woo); at exact corner crossings
// both side cells are visited. `visit(i, j)` returns false to stop; returns false if stopped.
template <typename Fn>
bool trace_cells(const Grid& g, float x0, float y0, float x1, float y1, Fn&& visit) {
  const float res = g.resolution;
  const float fx = (x0 - g.origin_x) / res, fy = (y0 - g.origin_y) / res;
  const float tx = (x1 - g.origin_x) / res, ty = (y1 - g.origin_y) / res;
  int i = int(std::floor(fx)), j = int(std::floor(fy));
  const int ei = int(std::floor(tx)), ej = int(std::floor(ty));
  const float dx = tx - fx, dy = ty - fy;
  const int si = dx > 0 ? 1 : -1, sj = dy > 0 ? 1 : -1;
  const float inf = std::numeric_limits<float>::infinity();
  const float tdx = dx != 0 ? std::abs(1.0f / dx) : inf, tdy = dy != 0 ? std::abs(1.0f / dy) : inf;
  float tmx = dx != 0 ? (dx > 0 ? (float(i + 1) - fx) : (fx - float(i))) * tdx : inf;
  float tmy = dy != 0 ? (dy > 0 ? (float(j + 1) - fy) : (fy - float(j))) * tdy : inf;
  if (!visit(i, j)) return false;
  const int max_steps = std::abs(ei - i) + std::abs(ej - j) + 2;
  for (int n = 0; n < max_steps && (i != ei || j != ej); ++n) {
    if (tmx < tmy) {
      i += si; tmx += tdx;
    } else if (tmy < tmx) {
      j += sj; tmy += tdy;
    } else {
      // through a corner: both neighbours count
      if (!visit(i + si, j) || !visit(i, j + sj)) return false;
      i += si; j += sj; tmx += tdx; tmy += tdy;
    }
    if (!visit(i, j)) return false;
  }
  return true;
}

}  // namespace

bool line_of_sight(const Grid& g, float x0, float y0, float x1, float y1) {
  return sight_line(g, x0, y0, x1, y1) != SightLine::Blocked;
}

SightLine sight_line(const Grid& g, float x0, float y0, float x1, float y1) {
  // one canonical direction so that the answer for (a, b) is the one for (b, a), bit for bit
  if (x1 < x0 || (x1 == x0 && y1 < y0)) {
    std::swap(x0, x1);
    std::swap(y0, y1);
  }
  bool low = false;
  const bool clear = trace_cells(g, x0, y0, x1, y1, [&](int i, int j) {
    if (!g.in_bounds(i, j)) return false;
    const uint8_t kind = g.kind[size_t(g.index(i, j))];
    low |= kind == kLow;
    return !blocks_sight(kind);
  });
  return !clear ? SightLine::Blocked : low ? SightLine::OverLow : SightLine::Clear;
}

void Coverage::reset(const Grid& g) {
  seen_.assign(size_t(g.width) * size_t(g.height), 0);
  count_ = 0;
}

int Coverage::observe(const Grid& g, float x, float y, float yaw, float hfov, float range) {
  if (seen_.size() != size_t(g.width) * size_t(g.height)) reset(g);
  // enough rays that neighbouring rays are at most half a cell apart at full range
  const int rays = std::max(8, int(std::ceil(hfov * range / (0.5f * g.resolution))));
  int added = 0;
  const float r2 = range * range;
  for (int n = 0; n < rays; ++n) {
    const float a = yaw + hfov * (0.5f - (float(n) + 0.5f) / float(rays));
    const float ex = x + range * det_cos(a), ey = y + range * det_sin(a);
    trace_cells(g, x, y, ex, ey, [&](int i, int j) {
      if (!g.in_bounds(i, j)) return false;
      const size_t k = size_t(g.index(i, j));
      const uint8_t kd = g.kind[k];
      if (blocks_sight(kd)) return false;
      const float cx = g.center_x(i) - x, cy = g.center_y(j) - y;
      if (kd == kFree && !seen_[k] && cx * cx + cy * cy <= r2) {
        seen_[k] = 1;
        ++added;
      }
      return true;
    });
  }
  count_ += added;
  return added;
}

}  // namespace tp::sim
