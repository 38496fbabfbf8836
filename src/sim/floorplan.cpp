#include "sim/floorplan.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <sstream>

#include "sim/apartment.h"
#include "sim/ground_truth.h"
#include "sim/png_io.h"

namespace tp::sim {

namespace {

constexpr float kLowHeight = 0.6f, kTallHeight = 1.8f;

int priority(uint8_t kind) {
  switch (kind) {
    case kWall: return 3;
    case kTall: return 2;
    case kLow: return 1;
    default: return 0;
  }
}

bool ends_with(const std::string& s, const char* suffix) {
  const size_t n = std::char_traits<char>::length(suffix);
  if (s.size() < n) return false;
  for (size_t k = 0; k < n; ++k)
    if (std::tolower(static_cast<unsigned char>(s[s.size() - n + k])) != suffix[k]) return false;
  return true;
}

}  // namespace

Status world_from_cells(const std::vector<uint8_t>& kinds, int width, int height, float res, float ceiling,
                        uint64_t seed, World* out, ErrorDetail* detail) {
  if (!out) return fail(detail, TP_ERR_NULL_ARGUMENT, "floorplan: out is null");
  if (width < 1 || height < 1 || size_t(width) * size_t(height) != kinds.size())
    return fail(detail, TP_ERR_SIZE_MISMATCH, "floorplan: %dx%d cells but %zu kinds", width, height, kinds.size());
  if (width > 4000 || height > 4000)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "floorplan: %dx%d cells is larger than 4000x4000", width, height);
  if (!(ceiling >= 1.5f && ceiling <= 5.0f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "floorplan: ceiling %g outside [1.5, 5] m", double(ceiling));
  World w;
  w.seed = seed;
  w.ceiling = ceiling;
  Grid& g = w.grid;
  g.resize(width + 2, height + 2, res);  // one wall cell around
  std::fill(g.kind.begin(), g.kind.end(), uint8_t(kWall));
  std::fill(g.top.begin(), g.top.end(), ceiling);
  size_t nfree = 0;
  for (int j = 0; j < height; ++j)
    for (int i = 0; i < width; ++i) {
      const uint8_t kd = kinds[size_t(j) * size_t(width) + size_t(i)];
      if (kd > kTall) return fail(detail, TP_ERR_INVALID_ARGUMENT, "floorplan: cell kind %d at (%d, %d)", kd, i, j);
      const size_t k = size_t(g.index(i + 1, j + 1));
      g.kind[k] = kd;
      g.top[k] = kd == kWall ? ceiling : kd == kTall ? kTallHeight : kd == kLow ? kLowHeight : 0.0f;
      nfree += kd == kFree;
    }
  if (nfree == 0) return fail(detail, TP_ERR_INVALID_ARGUMENT, "floorplan: no free cell");

  // rooms: free space (furniture ignored) cut at doors by eroding 0.45 m, then every non-wall
  // cell joins the nearest room
  Grid walls_only = g;
  for (auto& kd : walls_only.kind) if (kd != kWall) kd = kFree;
  std::vector<uint8_t> eroded;
  inflate(walls_only, 0.45f, &eroded);
  std::vector<int> label(g.kind.size(), -1);
  std::vector<int> stack, queue;
  int nrooms = 0;
  const int min_cells = std::max(1, int(0.1f / (res * res)));  // 0.1 m^2 after erosion
  for (size_t k = 0; k < g.kind.size(); ++k) {
    if (eroded[k] || label[k] >= 0) continue;
    std::vector<int> comp{int(k)};
    label[k] = nrooms;
    for (size_t q = 0; q < comp.size(); ++q) {
      const int c = comp[q], i = c % g.width, j = c / g.width;
      const int nb[4][2] = {{i + 1, j}, {i - 1, j}, {i, j + 1}, {i, j - 1}};
      for (const auto& n : nb) {
        if (!g.in_bounds(n[0], n[1])) continue;
        const size_t m = size_t(g.index(n[0], n[1]));
        if (!eroded[m] && label[m] < 0) { label[m] = nrooms; comp.push_back(int(m)); }
      }
    }
    if (int(comp.size()) < min_cells) {
      for (int c : comp) label[size_t(c)] = -2;  // too small to be a room: joins a neighbour
      continue;
    }
    ++nrooms;
  }
  for (auto& l : label) if (l == -2) l = -1;
  if (nrooms == 0) {
    for (size_t k = 0; k < g.kind.size(); ++k) if (g.kind[k] != kWall) label[k] = 0;
    nrooms = 1;
  }
  for (size_t k = 0; k < g.kind.size(); ++k) if (label[k] >= 0) queue.push_back(int(k));
  for (size_t q = 0; q < queue.size(); ++q) {
    const int c = queue[q], i = c % g.width, j = c / g.width;
    const int nb[4][2] = {{i + 1, j}, {i - 1, j}, {i, j + 1}, {i, j - 1}};
    for (const auto& n : nb) {
      if (!g.in_bounds(n[0], n[1])) continue;
      const size_t m = size_t(g.index(n[0], n[1]));
      if (g.kind[m] != kWall && label[m] < 0) { label[m] = label[size_t(c)]; queue.push_back(int(m)); }
    }
  }
  w.rooms.assign(size_t(nrooms), Room{1e30f, 1e30f, -1e30f, -1e30f});
  for (size_t k = 0; k < g.kind.size(); ++k) {
    if (g.kind[k] == kWall || label[k] < 0) continue;
    g.room[k] = int16_t(label[k]);
    Room& r = w.rooms[size_t(label[k])];
    const int i = int(k) % g.width, j = int(k) / g.width;
    r.x0 = std::min(r.x0, g.origin_x + float(i) * res);
    r.x1 = std::max(r.x1, g.origin_x + float(i + 1) * res);
    r.y0 = std::min(r.y0, g.origin_y + float(j) * res);
    r.y1 = std::max(r.y1, g.origin_y + float(j + 1) * res);
  }
  for (auto& r : w.rooms) if (r.x0 > r.x1) r = Room{0, 0, 0, 0};
  dress_world(&w, seed, 2);
  *out = std::move(w);
  return TP_OK;
}

namespace {

// The pixel limits of a floor-plan PNG at `m_per_px`: no side beyond the 400 m the cell check of
// world_from_image allows (with a margin: that check decides), at most kPngMaxPixels. Checked
// from the PNG header before any pixel is decoded.
PngLimits floorplan_png_limits(float m_per_px) {
  PngLimits limits;
  const double max_side = std::floor(400.01 / double(m_per_px));
  limits.max_width = limits.max_height = uint32_t(std::min(max_side, double(kPngMaxSide)));
  return limits;
}

Status check_m_per_px(float m_per_px, ErrorDetail* detail) {
  if (!(m_per_px >= 0.005f && m_per_px <= 1.0f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "floorplan: %g metres per pixel outside [0.005, 1]", double(m_per_px));
  return TP_OK;
}

// A decoded occupancy image (the header's pixel meaning) as a world; `source` names it.
Status world_from_image(const Image8& img, const char* source, float m_per_px, uint64_t seed, World* out,
                        ErrorDetail* detail) {
  const float res = 0.1f;
  const float wm = float(img.width) * m_per_px, hm = float(img.height) * m_per_px;
  const int cw = std::max(1, int(std::ceil(wm / res - 1e-4f))), ch = std::max(1, int(std::ceil(hm / res - 1e-4f)));
  if (cw > 4000 || ch > 4000)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "floorplan: %s is %gx%g m, larger than 400 m", source, double(wm), double(hm));
  auto class_of = [&](int px, int py) -> uint8_t {
    const uint8_t* p = img.pixels.data() + (size_t(py) * size_t(img.width) + size_t(px)) * size_t(img.channels);
    int lum;
    bool transparent = false;
    switch (img.channels) {
      case 1: lum = p[0]; break;
      case 2: lum = p[0]; transparent = p[1] < 128; break;
      case 3: lum = (p[0] + p[1] + p[2]) / 3; break;
      default: lum = (p[0] + p[1] + p[2]) / 3; transparent = p[3] < 128; break;
    }
    if (transparent || lum < 64) return kWall;
    if (lum < 128) return kTall;
    if (lum < 192) return kLow;
    return kFree;
  };
  std::vector<uint8_t> kinds(size_t(cw) * size_t(ch), kWall);
  for (int j = 0; j < ch; ++j)
    for (int i = 0; i < cw; ++i) {
      // pixels overlapping the cell (image rows run from north to south)
      const float x0 = float(i) * res, x1 = float(i + 1) * res;
      const float yn0 = hm - float(j + 1) * res, yn1 = hm - float(j) * res;  // distance from the top edge
      const int px0 = std::max(0, int(std::floor(x0 / m_per_px + 1e-4f)));
      const int px1 = std::min(img.width - 1, int(std::ceil(x1 / m_per_px - 1e-4f)) - 1);
      const int py0 = std::max(0, int(std::floor(yn0 / m_per_px + 1e-4f)));
      const int py1 = std::min(img.height - 1, int(std::ceil(yn1 / m_per_px - 1e-4f)) - 1);
      uint8_t best = kFree;
      bool any = false;
      for (int py = py0; py <= py1; ++py)
        for (int px = px0; px <= px1; ++px) {
          const uint8_t c = class_of(px, py);
          if (!any || priority(c) > priority(best)) best = c;
          any = true;
        }
      kinds[size_t(j) * size_t(cw) + size_t(i)] = any ? best : uint8_t(kWall);
    }
  return world_from_cells(kinds, cw, ch, res, 2.5f, seed, out, detail);
}

}  // namespace

Status load_floorplan_png(const std::string& path, float m_per_px, uint64_t seed, World* out, ErrorDetail* detail) {
  TP_RETURN_IF_ERROR(check_m_per_px(m_per_px, detail));
  Image8 img;
  TP_RETURN_IF_ERROR(read_png(path, &img, detail, floorplan_png_limits(m_per_px)));
  return world_from_image(img, path.c_str(), m_per_px, seed, out, detail);
}

Status parse_floorplan_png(const uint8_t* data, std::size_t size, float m_per_px, uint64_t seed, World* out,
                           ErrorDetail* detail) {
  TP_RETURN_IF_ERROR(check_m_per_px(m_per_px, detail));
  Image8 img;
  TP_RETURN_IF_ERROR(decode_png(data, size, &img, detail, floorplan_png_limits(m_per_px)));
  return world_from_image(img, "<png>", m_per_px, seed, out, detail);
}

Status parse_floorplan_text(const std::string& text, uint64_t seed, World* out, ErrorDetail* detail) {
  std::istringstream in(text);
  std::string line;
  int lineno = 0;
  bool header = false, in_map = false;
  float res = 0.1f, ceiling = 2.5f;
  int map_line = 0;
  std::vector<std::string> rows;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (in_map) {
      if (line == "end") { in_map = false; break; }
      rows.push_back(line);
      continue;
    }
    const size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream ls(line.substr(first));
    std::string key;
    ls >> key;
    if (!header) {
      int version = 0;
      if (key != "topoplan-floorplan" || !(ls >> version))
        return fail(detail, TP_ERR_PARSE, "floorplan: line %d: expected 'topoplan-floorplan 1'", lineno);
      if (version != 1) return fail(detail, TP_ERR_BAD_VERSION, "floorplan: line %d: version %d (this reader knows 1)", lineno, version);
      header = true;
    } else if (key == "resolution" || key == "ceiling") {
      float v = 0;
      if (!(ls >> v) || !std::isfinite(v))
        return fail(detail, TP_ERR_PARSE, "floorplan: line %d: '%s' needs a number", lineno, key.c_str());
      (key == "resolution" ? res : ceiling) = v;
    } else if (key == "map") {
      in_map = true;
      map_line = lineno;
    } else {
      return fail(detail, TP_ERR_PARSE, "floorplan: line %d: unknown key '%s'", lineno, key.c_str());
    }
  }
  if (!header) return fail(detail, TP_ERR_PARSE, "floorplan: missing 'topoplan-floorplan 1' header");
  if (rows.empty()) return fail(detail, TP_ERR_PARSE, "floorplan: no 'map' section or an empty map");
  if (!(res >= 0.02f && res <= 0.5f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "floorplan: resolution %g outside [0.02, 0.5] m", double(res));
  size_t width = 0;
  for (const auto& r : rows) width = std::max(width, r.size());
  const int h = int(rows.size()), wdt = int(width);
  if (wdt == 0) return fail(detail, TP_ERR_PARSE, "floorplan: the map rows are empty");
  std::vector<uint8_t> kinds(size_t(wdt) * size_t(h), kWall);
  const int map_start = map_line + 1;
  for (int r = 0; r < h; ++r) {
    const int j = h - 1 - r;  // first row is north
    for (int i = 0; i < wdt; ++i) {
      const char c = size_t(i) < rows[size_t(r)].size() ? rows[size_t(r)][size_t(i)] : ' ';
      uint8_t kd;
      switch (c) {
        case '#': case ' ': kd = kWall; break;
        case '.': kd = kFree; break;
        case 'o': kd = kLow; break;
        case 'T': kd = kTall; break;
        default:
          return fail(detail, TP_ERR_PARSE, "floorplan: map line %d column %d: unknown cell '%c'", map_start + r, i + 1, c);
      }
      kinds[size_t(j) * size_t(wdt) + size_t(i)] = kd;
    }
  }
  return world_from_cells(kinds, wdt, h, res, ceiling, seed, out, detail);
}

Status load_floorplan(const std::string& path, float m_per_px, uint64_t seed, World* out, ErrorDetail* detail) {
  if (ends_with(path, ".png")) return load_floorplan_png(path, m_per_px, seed, out, detail);
  if (ends_with(path, ".txt")) {
    std::ifstream f(path, std::ios::binary);
    if (!f) return fail(detail, TP_ERR_IO, "floorplan: cannot open '%s'", path.c_str());
    std::stringstream ss;
    ss << f.rdbuf();
    return parse_floorplan_text(ss.str(), seed, out, detail);
  }
  return fail(detail, TP_ERR_UNSUPPORTED, "floorplan: '%s' is neither .png nor .txt", path.c_str());
}

}  // namespace tp::sim
