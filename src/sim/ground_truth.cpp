#include "sim/ground_truth.h"

#include <algorithm>
#include <cmath>
#include <queue>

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

void geodesic_field(const Grid& g, const std::vector<uint8_t>& blocked, float sx, float sy,
                    DistanceField* out) {
  out->width = g.width;
  out->height = g.height;
  out->resolution = g.resolution;
  out->origin_x = g.origin_x;
  out->origin_y = g.origin_y;
  out->dist.assign(size_t(g.width) * size_t(g.height), DistanceField::kInf);
  int si, sj;
  g.cell_of(sx, sy, &si, &sj);
  if (!g.in_bounds(si, sj)) return;
  const float res = g.resolution;
  struct Move { int di, dj; float cost; int ai, aj, bi, bj; };  // a, b: cells that must be free
  std::vector<Move> moves;
  for (int dj = -2; dj <= 2; ++dj)
    for (int di = -2; di <= 2; ++di) {
      const int ai = std::abs(di), aj = std::abs(dj);
      const int sgi = (di > 0) - (di < 0), sgj = (dj > 0) - (dj < 0);
      if ((ai == 0 && aj == 0) || (ai == 2 && aj != 1) || (aj == 2 && ai != 1)) continue;
      Move m{di, dj, res * std::sqrt(float(di * di + dj * dj)), 0, 0, 0, 0};
      if (ai == 1 && aj == 1) { m.ai = di; m.aj = 0; m.bi = 0; m.bj = dj; }
      else if (ai == 1 && aj == 2) { m.ai = 0; m.aj = sgj; m.bi = di; m.bj = sgj; }
      else if (ai == 2 && aj == 1) { m.ai = sgi; m.aj = 0; m.bi = sgi; m.bj = dj; }
      else { m.ai = di; m.aj = dj; m.bi = di; m.bj = dj; }
      moves.push_back(m);
    }
  using Item = std::pair<float, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap;
  out->dist[size_t(g.index(si, sj))] = 0.0f;
  heap.push({0.0f, g.index(si, sj)});
  auto free_at = [&](int i, int j) { return g.in_bounds(i, j) && !blocked[size_t(g.index(i, j))]; };
  while (!heap.empty()) {
    const auto [d, k] = heap.top();
    heap.pop();
    if (d > out->dist[size_t(k)]) continue;
    const int i = k % g.width, j = k / g.width;
    for (const Move& m : moves) {
      const int ni = i + m.di, nj = j + m.dj;
      if (!free_at(ni, nj) || !free_at(i + m.ai, j + m.aj) || !free_at(i + m.bi, j + m.bj)) continue;
      const float nd = d + m.cost;
      const size_t nk = size_t(g.index(ni, nj));
      if (nd < out->dist[nk]) {
        out->dist[nk] = nd;
        heap.push({nd, int(nk)});
      }
    }
  }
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
  // one canonical direction so that LOS(a, b) == LOS(b, a) bit for bit
  if (x1 < x0 || (x1 == x0 && y1 < y0)) {
    std::swap(x0, x1);
    std::swap(y0, y1);
  }
  return trace_cells(g, x0, y0, x1, y1, [&](int i, int j) {
    return g.in_bounds(i, j) && !blocks_sight(g.kind[size_t(g.index(i, j))]);
  });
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
    const float ex = x + range * std::cos(a), ey = y + range * std::sin(a);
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
