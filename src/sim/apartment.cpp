#include "sim/apartment.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "sim/ground_truth.h"
#include "topoplan/core/rng.h"

namespace tp::sim {

Status validate(const ApartmentParams& p, ErrorDetail* detail) {
  if (!(p.resolution >= 0.02f && p.resolution <= 0.5f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "apartment: resolution %g outside [0.02, 0.5] m", double(p.resolution));
  if (!(p.min_size >= 3.0f && p.max_size >= p.min_size && p.max_size <= 60.0f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "apartment: sizes need 3 <= min_size <= max_size <= 60 m (got %g, %g)",
                double(p.min_size), double(p.max_size));
  if (p.min_rooms < 1 || p.max_rooms < p.min_rooms || p.max_rooms > 64)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "apartment: rooms need 1 <= min_rooms <= max_rooms <= 64 (got %d, %d)",
                p.min_rooms, p.max_rooms);
  if (!(p.clutter >= 0.0f && p.clutter <= 1.0f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "apartment: clutter %g outside [0, 1]", double(p.clutter));
  if (!(p.door_width >= 0.5f && p.door_width <= 2.0f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "apartment: door_width %g outside [0.5, 2] m", double(p.door_width));
  if (!(p.ceiling >= 1.5f && p.ceiling <= 5.0f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "apartment: ceiling %g outside [1.5, 5] m", double(p.ceiling));
  if (!(p.corridor_prob >= 0.0f && p.corridor_prob <= 1.0f && p.loop_prob >= 0.0f && p.loop_prob <= 1.0f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "apartment: probabilities must lie in [0, 1]");
  if (!(p.clearance_radius >= 0.0f && p.clearance_radius < p.door_width * 0.5f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "apartment: clearance_radius %g must be below half the door width",
                double(p.clearance_radius));
  if (p.posters_per_room < 0 || p.posters_per_room > 16)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "apartment: posters_per_room %d outside [0, 16]", p.posters_per_room);
  return TP_OK;
}

namespace {

struct Rect {
  int i0, j0, i1, j1;  // interior cells [i0, i1) x [j0, j1)
  bool corridor = false;
  int w() const { return i1 - i0; }
  int h() const { return j1 - j0; }
  int area() const { return w() * h(); }
};

MaterialDesc material(Pattern p, const float a[3], const float b[3], uint64_t seed) {
  MaterialDesc m;
  m.pattern = p;
  for (int c = 0; c < 3; ++c) {
    m.a[c] = uint8_t(std::min(255.0f, std::max(0.0f, a[c])));
    m.b[c] = uint8_t(std::min(255.0f, std::max(0.0f, b[c])));
  }
  m.seed = seed;
  return m;
}

void random_color(Rng& rng, float lo, float hi, float out[3]) {
  for (int c = 0; c < 3; ++c) out[c] = rng.uniform(lo, hi);
}

void scaled(const float in[3], float s, float out[3]) {
  for (int c = 0; c < 3; ++c) out[c] = in[c] * s;
}

// Material pools: rooms draw from small pools, so the same wallpaper or floor recurs in
// several rooms (a place is recognised by the combination, not by one texture).
struct Pools {
  std::vector<uint16_t> wall, floor_soft, floor_hard, ceiling, furniture;
};

Pools make_pools(World* w, Rng& rng) {
  Pools p;
  float a[3], b[3];
  const Pattern wall_patterns[] = {Pattern::kPlain, Pattern::kPlain, Pattern::kStripesU, Pattern::kBricks,
                                   Pattern::kWave, Pattern::kDots, Pattern::kPlain};
  for (Pattern pat : wall_patterns) {
    random_color(rng, 120, 245, a);
    scaled(a, rng.uniform(0.55f, 0.85f), b);
    p.wall.push_back(w->add_material(material(pat, a, b, rng.next_u64())));
  }
  for (int k = 0; k < 3; ++k) {  // wood and carpet
    const float wood[3] = {rng.uniform(110, 190), rng.uniform(70, 120), rng.uniform(30, 70)};
    scaled(wood, 0.7f, b);
    p.floor_soft.push_back(w->add_material(material(k == 2 ? Pattern::kPlain : Pattern::kPlanks, wood, b, rng.next_u64())));
  }
  for (int k = 0; k < 3; ++k) {  // tiles
    random_color(rng, 150, 240, a);
    scaled(a, 0.6f, b);
    p.floor_hard.push_back(w->add_material(material(k == 1 ? Pattern::kChecker : Pattern::kTiles, a, b, rng.next_u64())));
  }
  for (int k = 0; k < 2; ++k) {
    const float c = rng.uniform(215, 245);
    const float wh[3] = {c, c, c - rng.uniform(0, 15)};
    scaled(wh, 0.9f, b);
    p.ceiling.push_back(w->add_material(material(Pattern::kPlain, wh, b, rng.next_u64())));
  }
  const Pattern furn_patterns[] = {Pattern::kPlanks, Pattern::kPlain, Pattern::kPlain, Pattern::kStripesV,
                                   Pattern::kDots, Pattern::kChecker, Pattern::kPlain, Pattern::kPlanks};
  for (Pattern pat : furn_patterns) {
    random_color(rng, 40, 220, a);
    scaled(a, 0.6f, b);
    p.furniture.push_back(w->add_material(material(pat, a, b, rng.next_u64())));
  }
  return p;
}

void assign_room_materials(World* w, const Pools& pools, Rng& rng) {
  for (Room& r : w->rooms) {
    r.wall_material = pools.wall[rng.below(uint32_t(pools.wall.size()))];
    const bool hard = r.type == kKitchen || r.type == kBathroom;
    const auto& fl = hard ? pools.floor_hard : pools.floor_soft;
    r.floor_material = fl[rng.below(uint32_t(fl.size()))];
    r.ceiling_material = pools.ceiling[rng.below(uint32_t(pools.ceiling.size()))];
  }
}

// Posters on floor-to-ceiling walls and rugs on floors: unique materials that make places
// recognisable from their observations.
void add_decor(World* w, Rng& rng, int posters_per_room) {
  const size_t nfaces = w->faces.size();
  for (size_t r = 0; r < w->rooms.size(); ++r) {
    std::vector<size_t> cand;
    for (size_t f = 0; f < nfaces; ++f) {
      const Face& fc = w->faces[f];
      if (!fc.occluder || fc.room != int16_t(r)) continue;
      const float ex = fc.v[1][0] - fc.v[0][0], ey = fc.v[1][1] - fc.v[0][1];
      if (ex * ex + ey * ey >= 1.0f) cand.push_back(f);
    }
    for (int n = 0; n < posters_per_room && !cand.empty(); ++n) {
      const size_t pick = rng.below(uint32_t(cand.size()));
      const Face fc = w->faces[cand[pick]];
      cand.erase(cand.begin() + long(pick));
      const float ex = fc.v[1][0] - fc.v[0][0], ey = fc.v[1][1] - fc.v[0][1];
      const float len = std::sqrt(ex * ex + ey * ey);
      const float e[3] = {ex / len, ey / len, 0.0f};
      const float pw = rng.uniform(0.4f, std::min(1.2f, len - 0.2f));
      const float ph = rng.uniform(0.35f, 0.9f);
      const float z0 = rng.uniform(0.9f, std::min(1.4f, w->ceiling - ph - 0.2f));
      const float s = rng.uniform(0.1f, len - pw - 0.1f);
      const float bx = fc.v[0][0] + e[0] * s + fc.normal[0] * 0.01f;
      const float by = fc.v[0][1] + e[1] * s + fc.normal[1] * 0.01f;
      const float v[4][3] = {{bx, by, z0}, {bx + e[0] * pw, by + e[1] * pw, z0},
                             {bx + e[0] * pw, by + e[1] * pw, z0 + ph}, {bx, by, z0 + ph}};
      float a[3], b[3];
      random_color(rng, 60, 250, a);
      random_color(rng, 10, 80, b);
      const uint16_t mat = w->add_material(material(Pattern::kPoster, a, b, rng.next_u64()));
      const float zax[3] = {0, 0, 1}, org[3] = {bx, by, z0};
      w->add_polygon(v, 4, World::texture_of(mat, 0), e, zax, org, float(kTexSize) / pw,
                     float(kTexSize) / ph, int16_t(r), false);
    }
    // a rug in living rooms, bedrooms and offices
    const Room& rm = w->rooms[r];
    if (rm.type == kLiving || rm.type == kBedroom || rm.type == kOffice) {
      const float rw = std::min(rng.uniform(1.2f, 2.4f), rm.x1 - rm.x0 - 1.0f);
      const float rh = std::min(rng.uniform(0.8f, 1.6f), rm.y1 - rm.y0 - 1.0f);
      if (rw > 0.4f && rh > 0.4f) {
        const float x0 = rng.uniform(rm.x0 + 0.5f, rm.x1 - 0.5f - rw);
        const float y0 = rng.uniform(rm.y0 + 0.5f, rm.y1 - 0.5f - rh);
        const float z = 0.004f;
        const float v[4][3] = {{x0, y0, z}, {x0 + rw, y0, z}, {x0 + rw, y0 + rh, z}, {x0, y0 + rh, z}};
        float a[3], b[3];
        random_color(rng, 60, 230, a);
        random_color(rng, 30, 200, b);
        const Pattern pats[] = {Pattern::kChecker, Pattern::kStripesU, Pattern::kDots, Pattern::kWave};
        // two draws, sequenced: as function arguments their order is the compiler's (GCC drew the
        // seed first, clang the pattern, and the worlds differed); this keeps GCC's order
        const uint64_t texture_seed = rng.next_u64();
        const Pattern pattern = pats[rng.below(4)];
        const uint16_t mat = w->add_material(material(pattern, a, b, texture_seed));
        const float ua[3] = {1, 0, 0}, va[3] = {0, 1, 0}, org[3] = {x0, y0, z};
        w->add_polygon(v, 4, World::texture_of(mat, 0), ua, va, org, 24.0f, 24.0f, int16_t(r), false);
      }
    }
  }
}

struct Item {
  float w, d, h;      // along the wall, depth, height (metres)
  bool wall;          // against a wall (else free standing)
};

const std::vector<Item>& furniture_of(int type) {
  static const std::vector<Item> kLists[kRoomTypeCount] = {
      /* corridor */ {{0.9f, 0.35f, 0.9f, true}, {0.4f, 0.4f, 1.6f, true}},
      /* living   */ {{2.0f, 0.9f, 0.85f, true}, {1.2f, 0.7f, 0.45f, false}, {1.6f, 0.45f, 1.9f, true},
                      {0.8f, 0.8f, 0.9f, false}, {0.4f, 0.4f, 1.6f, true}, {1.0f, 0.4f, 0.6f, true}},
      /* bedroom  */ {{1.6f, 2.0f, 0.55f, true}, {1.2f, 0.6f, 2.1f, true}, {0.5f, 0.45f, 0.6f, true},
                      {1.2f, 0.6f, 0.75f, true}},
      /* kitchen  */ {{2.4f, 0.6f, 0.9f, true}, {0.7f, 0.7f, 1.9f, true}, {1.0f, 0.9f, 0.75f, false},
                      {0.8f, 0.4f, 1.8f, true}},
      /* bathroom */ {{1.7f, 0.75f, 0.6f, true}, {0.6f, 0.5f, 0.85f, true}, {0.5f, 0.4f, 1.8f, true}},
      /* office   */ {{1.4f, 0.7f, 0.75f, true}, {1.0f, 0.4f, 2.0f, true}, {0.6f, 0.6f, 0.9f, false},
                      {0.9f, 0.5f, 1.1f, true}},
  };
  return kLists[type];
}

// Reachable cells per room for a robot of `radius`, flood-filled from `start`.
void reachable_per_room(const Grid& g, float radius, int start, size_t nrooms, std::vector<int>* counts,
                        std::vector<uint8_t>* blocked, std::vector<int>* stack) {
  inflate(g, radius, blocked);
  counts->assign(nrooms, 0);
  std::vector<uint8_t>& b = *blocked;
  if (start < 0 || b[size_t(start)]) return;
  stack->clear();
  stack->push_back(start);
  b[size_t(start)] = 2;
  while (!stack->empty()) {
    const int k = stack->back();
    stack->pop_back();
    const int r = g.room[size_t(k)];
    if (r >= 0) ++(*counts)[size_t(r)];
    const int i = k % g.width, j = k / g.width;
    const int nb[4][2] = {{i + 1, j}, {i - 1, j}, {i, j + 1}, {i, j - 1}};
    for (const auto& n : nb) {
      if (!g.in_bounds(n[0], n[1])) continue;
      const size_t nk = size_t(g.index(n[0], n[1]));
      if (b[nk] == 0) {
        b[nk] = 2;
        stack->push_back(int(nk));
      }
    }
  }
}

}  // namespace

Status generate_apartment(const ApartmentParams& p, uint64_t seed, World* out, ErrorDetail* detail) {
  TP_RETURN_IF_ERROR(validate(p, detail));
  if (!out) return fail(detail, TP_ERR_NULL_ARGUMENT, "generate_apartment: out is null");
  Rng rng(seed);
  World w;
  w.seed = seed;
  w.ceiling = p.ceiling;
  const float res = p.resolution;
  const int iw = std::max(8, int(std::lround(rng.uniform(p.min_size, p.max_size) / res)));
  const int ih = std::max(8, int(std::lround(rng.uniform(p.min_size, p.max_size) / res)));
  Grid& g = w.grid;
  g.resize(iw + 2, ih + 2, res);
  std::fill(g.kind.begin(), g.kind.end(), uint8_t(kWall));
  std::fill(g.top.begin(), g.top.end(), p.ceiling);
  for (int j = 1; j <= ih; ++j)
    for (int i = 1; i <= iw; ++i) {
      g.kind[size_t(g.index(i, j))] = kFree;
      g.top[size_t(g.index(i, j))] = 0.0f;
    }

  // 1. binary space partition into rooms and corridors
  std::vector<Rect> leaves{{1, 1, 1 + iw, 1 + ih}};
  const int target = p.min_rooms + int(rng.below(uint32_t(p.max_rooms - p.min_rooms + 1)));
  const int min_side = std::max(3, int(std::lround(2.2f / res)));
  const int door = std::max(2, int(std::lround(p.door_width / res)));
  while (int(leaves.size()) < target) {
    int best = -1;
    for (int k = 0; k < int(leaves.size()); ++k) {
      const Rect& r = leaves[size_t(k)];
      if (r.corridor || std::max(r.w(), r.h()) < 2 * min_side + 1) continue;
      if (best < 0 || r.area() > leaves[size_t(best)].area()) best = k;
    }
    if (best < 0) break;
    const Rect r = leaves[size_t(best)];
    leaves.erase(leaves.begin() + best);
    const bool vertical = r.w() > r.h() || (r.w() == r.h() && rng.bernoulli(0.5f));  // wall is a column
    const int len = vertical ? r.w() : r.h();
    const int base = vertical ? r.i0 : r.j0;
    auto wall_line = [&](int s) {
      if (vertical) {
        for (int j = r.j0; j < r.j1; ++j) g.kind[size_t(g.index(s, j))] = kWall, g.top[size_t(g.index(s, j))] = p.ceiling;
      } else {
        for (int i = r.i0; i < r.i1; ++i) g.kind[size_t(g.index(i, s))] = kWall, g.top[size_t(g.index(i, s))] = p.ceiling;
      }
    };
    auto sub = [&](int a, int b, bool corridor) {
      Rect c = r;
      if (vertical) { c.i0 = a; c.i1 = b; } else { c.j0 = a; c.j1 = b; }
      c.corridor = corridor;
      leaves.push_back(c);
    };
    const int cw = int(std::lround(rng.uniform(1.0f, 1.4f) / res));
    const float area_m2 = float(r.area()) * res * res;
    if (area_m2 > 30.0f && int(leaves.size()) + 3 <= target && len >= 2 * min_side + cw + 2 &&
        rng.bernoulli(p.corridor_prob)) {
      const int s = base + min_side + int(rng.below(uint32_t(len - 2 * min_side - cw - 2 + 1)));
      wall_line(s);
      wall_line(s + cw + 1);
      sub(base, s, false);
      sub(s + 1, s + 1 + cw, true);
      sub(s + cw + 2, base + len, false);
    } else {
      const int s = base + min_side + int(rng.below(uint32_t(len - 2 * min_side)));
      wall_line(s);
      sub(base, s, false);
      sub(s + 1, base + len, false);
    }
  }
  const size_t nrooms = leaves.size();
  for (size_t r = 0; r < nrooms; ++r) {
    const Rect& rc = leaves[r];
    for (int j = rc.j0; j < rc.j1; ++j)
      for (int i = rc.i0; i < rc.i1; ++i) g.room[size_t(g.index(i, j))] = int16_t(r);
  }

  // 2. doors: a random spanning tree of the room adjacency, plus loops
  struct Shared { int a, b; bool vertical; int line, lo, hi; };
  std::vector<Shared> shared;
  const int margin = 2;
  for (size_t a = 0; a < nrooms; ++a)
    for (size_t b = a + 1; b < nrooms; ++b) {
      const Rect &A = leaves[a], &B = leaves[b];
      auto consider = [&](bool vertical, int line, int lo, int hi) {
        if (hi - lo >= door + 2 * margin) shared.push_back({int(a), int(b), vertical, line, lo, hi});
      };
      if (A.i1 + 1 == B.i0) consider(true, A.i1, std::max(A.j0, B.j0), std::min(A.j1, B.j1));
      if (B.i1 + 1 == A.i0) consider(true, B.i1, std::max(A.j0, B.j0), std::min(A.j1, B.j1));
      if (A.j1 + 1 == B.j0) consider(false, A.j1, std::max(A.i0, B.i0), std::min(A.i1, B.i1));
      if (B.j1 + 1 == A.j0) consider(false, B.j1, std::max(A.i0, B.i0), std::min(A.i1, B.i1));
    }
  for (size_t k = shared.size(); k > 1; --k) std::swap(shared[k - 1], shared[rng.below(uint32_t(k))]);
  std::vector<int> parent(nrooms);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[size_t(x)] != x) x = parent[size_t(x)] = parent[size_t(parent[size_t(x)])];
    return x;
  };
  std::vector<int> door_cells;
  for (const Shared& s : shared) {
    const int ra = find(s.a), rb = find(s.b);
    const bool tree = ra != rb;
    if (!tree && !rng.bernoulli(p.loop_prob)) continue;
    if (tree) parent[size_t(ra)] = rb;
    const int t = s.lo + margin + int(rng.below(uint32_t(s.hi - s.lo - 2 * margin - door + 1)));
    for (int q = t; q < t + door; ++q) {
      const int i = s.vertical ? s.line : q, j = s.vertical ? q : s.line;
      const size_t k = size_t(g.index(i, j));
      g.kind[k] = kFree;
      g.top[k] = 0.0f;
      g.room[k] = int16_t(s.a);
      door_cells.push_back(int(k));
    }
  }

  // 3. room types: the largest room is the living room, the smallest a bathroom
  w.rooms.resize(nrooms);
  std::vector<int> order;
  for (size_t r = 0; r < nrooms; ++r) {
    const Rect& rc = leaves[r];
    Room& rm = w.rooms[r];
    rm.x0 = g.origin_x + float(rc.i0) * res;
    rm.x1 = g.origin_x + float(rc.i1) * res;
    rm.y0 = g.origin_y + float(rc.j0) * res;
    rm.y1 = g.origin_y + float(rc.j1) * res;
    rm.type = rc.corridor ? kCorridor : -1;
    if (!rc.corridor) order.push_back(int(r));
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return leaves[size_t(a)].area() > leaves[size_t(b)].area(); });
  const int cycle[] = {kBedroom, kKitchen, kOffice, kBedroom, kBathroom};
  for (size_t k = 0; k < order.size(); ++k) {
    int type = k == 0 ? kLiving : cycle[(k - 1) % 5];
    if (k > 0 && k + 1 == order.size() && float(leaves[size_t(order[k])].area()) * res * res < 9.0f) type = kBathroom;
    w.rooms[size_t(order[k])].type = type;
  }
  const Pools pools = make_pools(&w, rng);
  assign_room_materials(&w, pools, rng);

  // 4. furniture, keeping door approaches clear and every room reachable
  std::vector<uint8_t> keepout(g.kind.size(), 0);
  const int kr = int(std::lround(0.8f / res));
  for (int k : door_cells) {
    const int ci = k % g.width, cj = k / g.width;
    for (int j = std::max(0, cj - kr); j <= std::min(g.height - 1, cj + kr); ++j)
      for (int i = std::max(0, ci - kr); i <= std::min(g.width - 1, ci + kr); ++i) keepout[size_t(g.index(i, j))] = 1;
  }
  int start = -1;
  if (!order.empty()) {
    const Rect& lr = leaves[size_t(order[0])];
    start = g.index((lr.i0 + lr.i1) / 2, (lr.j0 + lr.j1) / 2);
  }
  std::vector<int> base_counts, counts, stack;
  std::vector<uint8_t> blocked;
  reachable_per_room(g, p.clearance_radius, start, nrooms, &base_counts, &blocked, &stack);
  std::vector<int> cur_counts = base_counts;
  for (size_t r = 0; r < nrooms; ++r) {
    const Rect& rc = leaves[r];
    std::vector<Item> items = furniture_of(w.rooms[r].type);
    for (size_t k = items.size(); k > 1; --k) std::swap(items[k - 1], items[rng.below(uint32_t(k))]);
    for (const Item& it : items) {
      if (!rng.bernoulli(p.clutter)) continue;
      const uint16_t mat = pools.furniture[rng.below(uint32_t(pools.furniture.size()))];
      const uint8_t kind = it.h >= 1.3f ? kTall : kLow;
      for (int attempt = 0; attempt < 10; ++attempt) {
        int iw0 = int(std::lround(it.w / res)), id0 = int(std::lround(it.d / res));
        int x0, y0, x1, y1;
        if (it.wall) {
          const int side = int(rng.below(4));  // 0 south, 1 north, 2 west, 3 east
          const bool along_x = side < 2;
          const int a = along_x ? iw0 : id0, b = along_x ? id0 : iw0;  // extent in i, j
          if (a > rc.w() || b > rc.h()) continue;
          x0 = side == 2 ? rc.i0 : side == 3 ? rc.i1 - a : rc.i0 + int(rng.below(uint32_t(rc.w() - a + 1)));
          y0 = side == 0 ? rc.j0 : side == 1 ? rc.j1 - b : rc.j0 + int(rng.below(uint32_t(rc.h() - b + 1)));
          x1 = x0 + a;
          y1 = y0 + b;
        } else {
          if (rng.bernoulli(0.5f)) std::swap(iw0, id0);
          const int m = int(std::lround(0.6f / res));
          if (iw0 + 2 * m > rc.w() || id0 + 2 * m > rc.h()) continue;
          x0 = rc.i0 + m + int(rng.below(uint32_t(rc.w() - 2 * m - iw0 + 1)));
          y0 = rc.j0 + m + int(rng.below(uint32_t(rc.h() - 2 * m - id0 + 1)));
          x1 = x0 + iw0;
          y1 = y0 + id0;
        }
        bool ok = true;
        for (int j = y0; j < y1 && ok; ++j)
          for (int i = x0; i < x1 && ok; ++i) {
            const size_t k = size_t(g.index(i, j));
            ok = g.kind[k] == kFree && !keepout[k];
          }
        if (!ok) continue;
        for (int j = y0; j < y1; ++j)
          for (int i = x0; i < x1; ++i) {
            const size_t k = size_t(g.index(i, j));
            g.kind[k] = kind;
            g.top[k] = it.h;
            g.material[k] = mat;
          }
        reachable_per_room(g, p.clearance_radius, start, nrooms, &counts, &blocked, &stack);
        bool connected = true;
        for (size_t q = 0; q < nrooms && connected; ++q)
          connected = base_counts[q] == 0 || counts[q] * 2 >= cur_counts[q];
        if (connected) {
          cur_counts = counts;
          break;
        }
        for (int j = y0; j < y1; ++j)
          for (int i = x0; i < x1; ++i) {
            const size_t k = size_t(g.index(i, j));
            g.kind[k] = kFree;
            g.top[k] = 0.0f;
            g.material[k] = 0;
          }
      }
    }
  }

  // 5. faces, decor, blocks
  w.build_faces_from_grid();
  add_decor(&w, rng, p.posters_per_room);
  w.finalize();
  *out = std::move(w);
  return TP_OK;
}

void dress_world(World* w, uint64_t seed, int posters_per_room) {
  Rng rng(seed ^ 0xA5A5A5A5DEADBEEFull);
  w->materials.clear();
  w->texels.clear();
  w->faces.clear();
  const Pools pools = make_pools(w, rng);
  assign_room_materials(w, pools, rng);
  // one furniture material per connected obstacle (4-neighbour, same kind), in scan order
  Grid& g = w->grid;
  std::vector<uint8_t> done(g.kind.size(), 0);
  std::vector<int> stack;
  for (size_t k = 0; k < g.kind.size(); ++k) {
    const uint8_t kd = g.kind[k];
    if (done[k] || (kd != kLow && kd != kTall)) continue;
    const uint16_t mat = pools.furniture[rng.below(uint32_t(pools.furniture.size()))];
    stack.assign(1, int(k));
    done[k] = 1;
    while (!stack.empty()) {
      const int c = stack.back();
      stack.pop_back();
      g.material[size_t(c)] = mat;
      const int i = c % g.width, j = c / g.width;
      const int nb[4][2] = {{i + 1, j}, {i - 1, j}, {i, j + 1}, {i, j - 1}};
      for (const auto& n : nb) {
        if (!g.in_bounds(n[0], n[1])) continue;
        const size_t q = size_t(g.index(n[0], n[1]));
        if (!done[q] && g.kind[q] == kd) { done[q] = 1; stack.push_back(int(q)); }
      }
    }
  }
  w->build_faces_from_grid();
  add_decor(w, rng, posters_per_room);
  w->finalize();
}

}  // namespace tp::sim
