#include "sim/world.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <tuple>

#include "sim/detmath.h"

#include "topoplan/core/rng.h"

namespace tp::sim {

void Grid::resize(int w, int h, float res) {
  width = w;
  height = h;
  resolution = res;
  const size_t n = size_t(w) * size_t(h);
  kind.assign(n, kFree);
  top.assign(n, 0.0f);
  room.assign(n, -1);
  material.assign(n, 0);
}

void Grid::cell_of(float x, float y, int* i, int* j) const {
  *i = int(std::floor((x - origin_x) / resolution));
  *j = int(std::floor((y - origin_y) / resolution));
}

uint8_t Grid::kind_at(float x, float y) const {
  int i, j;
  cell_of(x, y, &i, &j);
  return in_bounds(i, j) ? kind[size_t(index(i, j))] : uint8_t(kWall);
}

namespace {

uint32_t pack(float r, float g, float b) {
  auto c = [](float v) { return uint32_t(std::min(255.0f, std::max(0.0f, v + 0.5f))); };
  return c(r) | (c(g) << 8) | (c(b) << 16) | (0xFFu << 24);
}

}  // namespace

// Every pattern is a few integer tests per texel: textures are built once per world, and the
// renderer only looks them up.
void make_texture(const MaterialDesc& m, float brightness, uint32_t* out) {
  Rng rng(m.seed * 0x9E3779B97F4A7C15ull + 17);
  // poster layout: a few discs and bars in random colours over a gradient
  struct Blob { float x, y, r; float c[3]; };
  Blob blobs[5];
  for (auto& b : blobs) {
    b.x = rng.uniform(4.0f, 28.0f);
    b.y = rng.uniform(4.0f, 28.0f);
    b.r = rng.uniform(3.0f, 9.0f);
    for (float& c : b.c) c = rng.uniform(20.0f, 250.0f);
  }
  float plank_shade[8];
  for (float& s : plank_shade) s = rng.uniform(0.82f, 1.12f);
  for (int y = 0; y < kTexSize; ++y) {
    for (int x = 0; x < kTexSize; ++x) {
      float t = 0.0f;  // 0 = colour a, 1 = colour b
      float shade = 1.0f + (rng.uniform() - 0.5f) * 0.08f;  // fine grain so surfaces are not flat
      float col[3];
      switch (m.pattern) {
        case Pattern::kPlain: break;
        case Pattern::kStripesU: t = ((x >> 2) & 1) ? 1.0f : 0.0f; break;
        case Pattern::kStripesV: t = ((y >> 2) & 1) ? 1.0f : 0.0f; break;
        case Pattern::kChecker: t = (((x >> 3) ^ (y >> 3)) & 1) ? 1.0f : 0.0f; break;
        case Pattern::kBricks: {
          const int row = y >> 2;
          const int xo = (x + ((row & 1) ? 4 : 0)) & kTexMask;
          t = ((y & 3) == 0 || (xo & 7) == 0) ? 1.0f : 0.0f;
          break;
        }
        case Pattern::kPlanks: {
          shade *= plank_shade[y >> 2];
          t = ((y & 3) == 0) ? 1.0f : 0.0f;
          shade *= 1.0f + 0.06f * det_sin(float(x) * 0.7f + float(y >> 2) * 2.0f);
          break;
        }
        case Pattern::kTiles: t = ((x & 15) == 0 || (y & 15) == 0) ? 1.0f : 0.0f; break;
        case Pattern::kDots: {
          const int dx = (x & 7) - 4, dy = (y & 7) - 4;
          t = (dx * dx + dy * dy <= 4) ? 1.0f : 0.0f;
          break;
        }
        case Pattern::kWave: {
          const float w = det_sin(float(x) * 0.3927f) * 3.0f;
          t = (int(std::floor((float(y) + w) / 4.0f)) & 1) ? 1.0f : 0.0f;
          break;
        }
        case Pattern::kPoster: break;
      }
      for (int c = 0; c < 3; ++c) col[c] = float(m.a[c]) * (1.0f - t) + float(m.b[c]) * t;
      if (m.pattern == Pattern::kPoster) {
        // gradient background, frame of colour b, discs in random colours
        for (int c = 0; c < 3; ++c)
          col[c] = float(m.a[c]) * (0.6f + 0.4f * float(y) / float(kTexSize));
        for (const auto& b : blobs) {
          const float dx = float(x) - b.x, dy = float(y) - b.y;
          if (dx * dx + dy * dy < b.r * b.r)
            for (int c = 0; c < 3; ++c) col[c] = b.c[c];
        }
        if (x < 2 || y < 2 || x >= kTexSize - 2 || y >= kTexSize - 2)
          for (int c = 0; c < 3; ++c) col[c] = float(m.b[c]);
        shade = 1.0f;
      }
      const float s = shade * brightness;
      out[y * kTexSize + x] = pack(col[0] * s, col[1] * s, col[2] * s);
    }
  }
}

uint16_t World::add_material(const MaterialDesc& desc) {
  const auto id = uint16_t(materials.size());
  materials.push_back(desc);
  const size_t base = texels.size();
  texels.resize(base + 2 * kTexSize * kTexSize);
  make_texture(desc, 1.0f, texels.data() + base);
  make_texture(desc, 0.78f, texels.data() + base + kTexSize * kTexSize);
  return id;
}

bool World::add_polygon(const float (*verts)[3], int n, uint16_t texture, const float u_axis[3],
                        const float v_axis[3], const float origin[3], float texels_u,
                        float texels_v, int16_t room_id, bool is_occluder) {
  if (n < 3 || n > 4) return false;
  // Newell's normal: robust for any planar polygon
  double nx = 0, ny = 0, nz = 0;
  for (int k = 0; k < n; ++k) {
    const float* a = verts[k];
    const float* b = verts[(k + 1) % n];
    nx += double(a[1] - b[1]) * double(a[2] + b[2]);
    ny += double(a[2] - b[2]) * double(a[0] + b[0]);
    nz += double(a[0] - b[0]) * double(a[1] + b[1]);
  }
  const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
  if (!(len > 1e-12)) return false;
  Face f;
  f.nverts = uint8_t(n);
  for (int k = 0; k < n; ++k)
    for (int c = 0; c < 3; ++c) f.v[k][c] = verts[k][c];
  for (int k = n; k < 4; ++k)
    for (int c = 0; c < 3; ++c) f.v[k][c] = verts[n - 1][c];
  f.normal[0] = float(nx / len);
  f.normal[1] = float(ny / len);
  f.normal[2] = float(nz / len);
  f.d = f.normal[0] * verts[0][0] + f.normal[1] * verts[0][1] + f.normal[2] * verts[0][2];
  f.texture = texture;
  f.room = room_id;
  f.occluder = is_occluder ? 1 : 0;
  float uo = 0, vo = 0;
  for (int c = 0; c < 3; ++c) {
    f.u_coef[c] = u_axis[c] * texels_u;
    f.v_coef[c] = v_axis[c] * texels_v;
    uo += f.u_coef[c] * origin[c];
    vo += f.v_coef[c] * origin[c];
  }
  f.u_coef[3] = -uo;
  f.v_coef[3] = -vo;
  faces.push_back(f);
  return true;
}

namespace {

constexpr float kTexelsPerMetre = 16.0f;  // textures repeat every 2 m

}  // namespace

void World::build_faces_from_grid() {
  const Grid& g = grid;
  const float res = g.resolution;
  const int bs = std::max(1, int(std::lround(4.0f / res)));  // runs break at 4 m blocks
  auto height_of = [&](int i, int j) -> float {
    if (!g.in_bounds(i, j)) return ceiling;
    const size_t k = size_t(g.index(i, j));
    switch (g.kind[k]) {
      case kFree: return 0.0f;
      case kWall: return ceiling;
      default: return std::min(g.top[k], ceiling);
    }
  };
  auto room_mat = [&](int16_t r, int which) -> uint16_t {
    if (r < 0 || size_t(r) >= rooms.size()) return 0;
    const Room& rm = rooms[size_t(r)];
    return which == 0 ? rm.wall_material : which == 1 ? rm.floor_material : rm.ceiling_material;
  };
  // texture of the vertical face whose upper side is cell (ui, uj) and lower side (li, lj)
  auto vertical_texture = [&](int ui, int uj, int li, int lj, int shade) -> uint16_t {
    const bool upper_wall = !g.in_bounds(ui, uj) || g.kind[size_t(g.index(ui, uj))] == kWall;
    const int16_t lroom = g.in_bounds(li, lj) ? g.room[size_t(g.index(li, lj))] : int16_t(-1);
    const uint16_t mat = upper_wall ? room_mat(lroom, 0) : g.material[size_t(g.index(ui, uj))];
    return texture_of(mat, shade);
  };
  const float zaxis[3] = {0, 0, 1};

  // vertical faces on boundaries x = const (between columns i and i+1), merged along y
  for (int i = 0; i + 1 < g.width; ++i) {
    const float X = g.origin_x + float(i + 1) * res;
    for (int dir = 0; dir < 2; ++dir) {  // 0: face looks +x (left cell higher), 1: looks -x
      int j = 0;
      while (j < g.height) {
        const int hi_i = dir == 0 ? i : i + 1, lo_i = dir == 0 ? i + 1 : i;
        const float ht = height_of(hi_i, j), hb = height_of(lo_i, j);
        if (!(ht > hb)) { ++j; continue; }
        const uint16_t tex = vertical_texture(hi_i, j, lo_i, j, 1);
        const int16_t rm = g.room[size_t(g.index(lo_i, j))];
        int j1 = j + 1;
        while (j1 < g.height && (j1 % bs) != 0 && height_of(hi_i, j1) == ht &&
               height_of(lo_i, j1) == hb && vertical_texture(hi_i, j1, lo_i, j1, 1) == tex &&
               g.room[size_t(g.index(lo_i, j1))] == rm)
          ++j1;
        const float y0 = g.origin_y + float(j) * res, y1 = g.origin_y + float(j1) * res;
        float v[4][3];
        if (dir == 0) {
          const float q[4][3] = {{X, y0, hb}, {X, y1, hb}, {X, y1, ht}, {X, y0, ht}};
          std::memcpy(v, q, sizeof v);
        } else {
          const float q[4][3] = {{X, y1, hb}, {X, y0, hb}, {X, y0, ht}, {X, y1, ht}};
          std::memcpy(v, q, sizeof v);
        }
        const float uaxis[3] = {0, 1, 0}, org[3] = {0, 0, 0};
        const bool occ = hb == 0.0f && ht >= ceiling;
        add_polygon(v, 4, tex, uaxis, zaxis, org, kTexelsPerMetre, kTexelsPerMetre, rm, occ);
        j = j1;
      }
    }
  }
  // vertical faces on boundaries y = const (between rows j and j+1), merged along x
  for (int j = 0; j + 1 < g.height; ++j) {
    const float Y = g.origin_y + float(j + 1) * res;
    for (int dir = 0; dir < 2; ++dir) {  // 0: face looks +y (lower row higher), 1: looks -y
      int i = 0;
      while (i < g.width) {
        const int hi_j = dir == 0 ? j : j + 1, lo_j = dir == 0 ? j + 1 : j;
        const float ht = height_of(i, hi_j), hb = height_of(i, lo_j);
        if (!(ht > hb)) { ++i; continue; }
        const uint16_t tex = vertical_texture(i, hi_j, i, lo_j, 0);
        const int16_t rm = g.room[size_t(g.index(i, lo_j))];
        int i1 = i + 1;
        while (i1 < g.width && (i1 % bs) != 0 && height_of(i1, hi_j) == ht &&
               height_of(i1, lo_j) == hb && vertical_texture(i1, hi_j, i1, lo_j, 0) == tex &&
               g.room[size_t(g.index(i1, lo_j))] == rm)
          ++i1;
        const float x0 = g.origin_x + float(i) * res, x1 = g.origin_x + float(i1) * res;
        float v[4][3];
        if (dir == 0) {
          const float q[4][3] = {{x1, Y, hb}, {x0, Y, hb}, {x0, Y, ht}, {x1, Y, ht}};
          std::memcpy(v, q, sizeof v);
        } else {
          const float q[4][3] = {{x0, Y, hb}, {x1, Y, hb}, {x1, Y, ht}, {x0, Y, ht}};
          std::memcpy(v, q, sizeof v);
        }
        const float uaxis[3] = {1, 0, 0}, org[3] = {0, 0, 0};
        const bool occ = hb == 0.0f && ht >= ceiling;
        add_polygon(v, 4, tex, uaxis, zaxis, org, kTexelsPerMetre, kTexelsPerMetre, rm, occ);
        i = i1;
      }
    }
  }

  // horizontal faces: greedy rectangles inside each block, keyed by (kind of face, height,
  // texture); key 0 means "no face here"
  std::vector<uint64_t> key(size_t(g.width) * size_t(g.height));
  std::vector<uint8_t> used(key.size());
  auto emit_rects = [&](float z, bool up) {
    std::fill(used.begin(), used.end(), 0);
    for (int by = 0; by < g.height; by += bs) {
      for (int bx = 0; bx < g.width; bx += bs) {
        const int ex = std::min(g.width, bx + bs), ey = std::min(g.height, by + bs);
        for (int j = by; j < ey; ++j) {
          for (int i = bx; i < ex; ++i) {
            const size_t k = size_t(g.index(i, j));
            if (used[k] || key[k] == 0) continue;
            const uint64_t kk = key[k];
            int i1 = i + 1;
            while (i1 < ex && !used[size_t(g.index(i1, j))] && key[size_t(g.index(i1, j))] == kk) ++i1;
            int j1 = j + 1;
            for (; j1 < ey; ++j1) {
              bool ok = true;
              for (int t = i; t < i1 && ok; ++t)
                ok = !used[size_t(g.index(t, j1))] && key[size_t(g.index(t, j1))] == kk;
              if (!ok) break;
            }
            for (int jj = j; jj < j1; ++jj)
              for (int ii = i; ii < i1; ++ii) used[size_t(g.index(ii, jj))] = 1;
            const float x0 = g.origin_x + float(i) * res, x1 = g.origin_x + float(i1) * res;
            const float y0 = g.origin_y + float(j) * res, y1 = g.origin_y + float(j1) * res;
            const float zz = up ? float((kk >> 16) & 0xFFFFFF) * 0.001f : z;
            const auto tex = uint16_t(kk & 0xFFFF);
            float v[4][3];
            if (up) {
              const float q[4][3] = {{x0, y0, zz}, {x1, y0, zz}, {x1, y1, zz}, {x0, y1, zz}};
              std::memcpy(v, q, sizeof v);
            } else {
              const float q[4][3] = {{x0, y0, zz}, {x0, y1, zz}, {x1, y1, zz}, {x1, y0, zz}};
              std::memcpy(v, q, sizeof v);
            }
            const float ua[3] = {1, 0, 0}, va[3] = {0, 1, 0}, org[3] = {0, 0, 0};
            add_polygon(v, 4, tex, ua, va, org, kTexelsPerMetre, kTexelsPerMetre, g.room[k]);
          }
        }
      }
    }
  };
  // upward faces (floors at 0, obstacle tops): key = presence bit 62 | height in mm << 16 |
  // texture, so equal keys merge and 0 means "no face here"
  for (int j = 0; j < g.height; ++j)
    for (int i = 0; i < g.width; ++i) {
      const size_t k = size_t(g.index(i, j));
      const uint8_t kd = g.kind[k];
      if (kd == kFree) {
        key[k] = uint64_t(texture_of(room_mat(g.room[k], 1), 0)) | (1ull << 62);
      } else if (kd == kLow || kd == kTall) {
        const auto mm = uint64_t(std::lround(std::min(g.top[k], ceiling) * 1000.0f));
        key[k] = uint64_t(texture_of(g.material[k], 0)) | (mm << 16) | (1ull << 62);
      } else {
        key[k] = 0;
      }
    }
  emit_rects(0.0f, true);
  // ceilings over every cell that is not a wall
  for (int j = 0; j < g.height; ++j)
    for (int i = 0; i < g.width; ++i) {
      const size_t k = size_t(g.index(i, j));
      key[k] = g.kind[k] != kWall ? (uint64_t(texture_of(room_mat(g.room[k], 2), 0)) | (1ull << 62)) : 0;
    }
  emit_rects(ceiling, false);
}

void World::finalize(float block_size) {
  if (faces.empty()) {
    blocks.clear();
    return;
  }
  // block grid over the faces' footprint
  float x0 = 1e30f, y0 = 1e30f, x1 = -1e30f, y1 = -1e30f;
  for (const Face& f : faces)
    for (int k = 0; k < f.nverts; ++k) {
      x0 = std::min(x0, f.v[k][0]); x1 = std::max(x1, f.v[k][0]);
      y0 = std::min(y0, f.v[k][1]); y1 = std::max(y1, f.v[k][1]);
    }
  const int nbx = std::max(1, int(std::ceil((x1 - x0) / block_size)));
  const int nby = std::max(1, int(std::ceil((y1 - y0) / block_size)));
  std::vector<std::pair<int, uint32_t>> order(faces.size());
  for (size_t n = 0; n < faces.size(); ++n) {
    const Face& f = faces[n];
    float cx = 0, cy = 0;
    for (int k = 0; k < f.nverts; ++k) { cx += f.v[k][0]; cy += f.v[k][1]; }
    cx /= float(f.nverts);
    cy /= float(f.nverts);
    const int bx = std::min(nbx - 1, std::max(0, int((cx - x0) / block_size)));
    const int by = std::min(nby - 1, std::max(0, int((cy - y0) / block_size)));
    order[n] = {by * nbx + bx, uint32_t(n)};
  }
  std::stable_sort(order.begin(), order.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<Face> sorted(faces.size());
  for (size_t n = 0; n < order.size(); ++n) sorted[n] = faces[order[n].second];
  faces.swap(sorted);
  // shading groups: identical (texture, u mapping, v mapping)
  std::map<std::vector<uint32_t>, uint32_t> groups;
  for (Face& f : faces) {
    std::vector<uint32_t> key(9);
    key[0] = f.texture;
    std::memcpy(key.data() + 1, f.u_coef, 16);
    std::memcpy(key.data() + 5, f.v_coef, 16);
    const auto it = groups.emplace(key, uint32_t(groups.size())).first;
    f.shading_group = it->second;
  }
  num_shading_groups = uint32_t(groups.size());
  blocks.clear();
  for (size_t n = 0; n < order.size();) {
    size_t e = n;
    FaceBlock b{1e30f, 1e30f, -1e30f, -1e30f, uint32_t(n), 0};
    while (e < order.size() && order[e].first == order[n].first) {
      const Face& f = faces[e];
      for (int k = 0; k < f.nverts; ++k) {
        b.x0 = std::min(b.x0, f.v[k][0]); b.x1 = std::max(b.x1, f.v[k][0]);
        b.y0 = std::min(b.y0, f.v[k][1]); b.y1 = std::max(b.y1, f.v[k][1]);
      }
      ++e;
    }
    b.count = uint32_t(e - n);
    blocks.push_back(b);
    n = e;
  }
}

namespace {

void fnv(uint64_t* h, const void* data, size_t n) {
  const auto* p = static_cast<const uint8_t*>(data);
  for (size_t k = 0; k < n; ++k) {
    *h ^= p[k];
    *h *= 0x100000001B3ull;
  }
}

}  // namespace

uint64_t World::hash() const {
  uint64_t h = 0xCBF29CE484222325ull;
  fnv(&h, grid.kind.data(), grid.kind.size());
  fnv(&h, grid.top.data(), grid.top.size() * sizeof(float));
  fnv(&h, grid.room.data(), grid.room.size() * sizeof(int16_t));
  for (const Face& f : faces) {
    fnv(&h, f.v, sizeof f.v);
    fnv(&h, &f.texture, sizeof f.texture);
    fnv(&h, f.u_coef, sizeof f.u_coef);
    fnv(&h, f.v_coef, sizeof f.v_coef);
  }
  fnv(&h, texels.data(), texels.size() * sizeof(uint32_t));
  return h;
}

}  // namespace tp::sim
