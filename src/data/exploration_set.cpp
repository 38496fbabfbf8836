#include "data/exploration_set.h"

#include <cerrno>
#include <cmath>
#include <cstring>

#include "topoplan/core/crc32.h"
#include "topoplan/core/file_io.h"
#include "topoplan/models/observation.h"

namespace tp::data {
namespace {

static_assert(sizeof(float) == 4, "exploration files store IEEE-754 binary32");

constexpr uint32_t kRecordHeaderBytes = 56;
constexpr uint32_t kChannels = 4;
constexpr uint32_t kMaxSourceBytes = 4096;

bool little_endian() {
  const uint32_t one = 1;
  uint8_t first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

// ---- little-endian fields ----

void put_u16(std::vector<uint8_t>& b, uint16_t v) {
  b.push_back(uint8_t(v));
  b.push_back(uint8_t(v >> 8));
}
void put_u32(std::vector<uint8_t>& b, uint32_t v) {
  for (int k = 0; k < 4; ++k) b.push_back(uint8_t(v >> (8 * k)));
}
void put_u64(std::vector<uint8_t>& b, uint64_t v) {
  for (int k = 0; k < 8; ++k) b.push_back(uint8_t(v >> (8 * k)));
}
void put_f32(std::vector<uint8_t>& b, float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  put_u32(b, u);
}
void put_bytes(std::vector<uint8_t>& b, const void* p, std::size_t n) {
  const std::size_t at = b.size();
  b.resize(at + n);
  if (n) std::memcpy(b.data() + at, p, n);
}
void pad4(std::vector<uint8_t>& b) {
  while (b.size() % 4) b.push_back(0);
}
uint16_t get_u16(const uint8_t* p) { return uint16_t(p[0] | p[1] << 8); }
uint32_t get_u32(const uint8_t* p) {
  return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}
uint64_t get_u64(const uint8_t* p) { return uint64_t(get_u32(p)) | uint64_t(get_u32(p + 4)) << 32; }
float get_f32(const uint8_t* p) {
  const uint32_t u = get_u32(p);
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}
uint64_t round4(uint64_t x) { return (x + 3) & ~uint64_t(3); }

// ---- sizes ----

struct RecordCounts {
  uint64_t n = 0, targets = 0, pairs = 0, source = 0;
};

// Bytes of a record with these counts for images of `pixels` pixels.
uint64_t record_bytes(const RecordCounts& c, uint64_t pixels) {
  const uint64_t views = c.n + c.targets;
  return kRecordHeaderBytes + round4(c.source) + 12 * c.n + round4(c.n * c.n) + 12 * c.targets +
         round4(2 * c.targets) + 8 * c.pairs + round4(views * pixels * 3) + 4 * views * pixels;
}

uint64_t pixels_of(const ExplorationHeader& h) { return uint64_t(h.image_width) * uint64_t(h.image_height); }

// ---- the file header ----

void encode_header(const ExplorationHeader& h, uint32_t count, uint64_t file_bytes, uint32_t crc,
                   std::vector<uint8_t>* out) {
  std::vector<uint8_t>& b = *out;
  b.clear();
  put_bytes(b, kExplorationMagic, 4);
  put_u16(b, kExplorationVersionMajor);
  put_u16(b, kExplorationVersionMinor);
  put_u32(b, kExplorationHeaderBytes);
  put_u32(b, count);
  put_u64(b, file_bytes);
  put_u32(b, crc);
  put_u32(b, 0);  // flags
  put_u32(b, uint32_t(h.image_width));
  put_u32(b, uint32_t(h.image_height));
  put_u32(b, kChannels);
  put_u32(b, uint32_t(h.max_nodes));
  put_f32(b, h.los_range_m);
  put_f32(b, h.hfov_deg);
  put_f32(b, h.camera_height_m);
  put_u32(b, 0);  // reserved
}

Status check_header_values(const ExplorationHeader& h, ErrorDetail* detail) {
  if (h.image_width < 1 || h.image_width > kExplorationMaxImage || h.image_height < 1 ||
      h.image_height > kExplorationMaxImage)
    return fail(detail, TP_ERR_BAD_HEADER, "image %dx%d outside 1..%d", h.image_width, h.image_height,
                kExplorationMaxImage);
  if (h.max_nodes < 1 || h.max_nodes > kExplorationMaxNodes)
    return fail(detail, TP_ERR_BAD_HEADER, "max_nodes %d outside 1..%d", h.max_nodes, kExplorationMaxNodes);
  if (!(std::isfinite(h.los_range_m) && h.los_range_m > 0.f && h.los_range_m <= 1000.f))
    return fail(detail, TP_ERR_BAD_HEADER, "E* range %g m outside (0, 1000]", double(h.los_range_m));
  if (!(std::isfinite(h.hfov_deg) && h.hfov_deg > 0.f && h.hfov_deg < 180.f))
    return fail(detail, TP_ERR_BAD_HEADER, "horizontal field of view %g outside (0, 180) degrees",
                double(h.hfov_deg));
  if (!(std::isfinite(h.camera_height_m) && h.camera_height_m > 0.f && h.camera_height_m <= 100.f))
    return fail(detail, TP_ERR_BAD_HEADER, "camera height %g m outside (0, 100]", double(h.camera_height_m));
  return TP_OK;
}

struct ParsedHeader {
  ExplorationHeader settings;
  uint32_t count = 0, crc = 0;
  uint64_t file_bytes = 0;
};

Status parse_header(const uint8_t* p, std::size_t size, uint64_t actual_bytes, ParsedHeader* out,
                    ErrorDetail* detail) {
  if (size < 4 || std::memcmp(p, kExplorationMagic, 4) != 0)
    return fail(detail, TP_ERR_BAD_MAGIC, "not an exploration data set (magic TPXD expected)");
  if (size < kExplorationHeaderBytes)
    return fail(detail, TP_ERR_FILE_TRUNCATED, "%zu bytes, shorter than the %u-byte header", size,
                kExplorationHeaderBytes);
  const uint16_t major = get_u16(p + 4), minor = get_u16(p + 6);
  if (major != kExplorationVersionMajor)
    return fail(detail, TP_ERR_BAD_VERSION, "format version %u.%u (this reader knows %u.x)", major, minor,
                kExplorationVersionMajor);
  if (get_u32(p + 8) != kExplorationHeaderBytes)
    return fail(detail, TP_ERR_BAD_HEADER, "header_bytes %u, expected %u", get_u32(p + 8), kExplorationHeaderBytes);
  if (get_u32(p + 28) != 0) return fail(detail, TP_ERR_BAD_HEADER, "unknown flags 0x%x", get_u32(p + 28));
  if (get_u32(p + 40) != kChannels)
    return fail(detail, TP_ERR_BAD_HEADER, "%u channels, expected %u (RGB-D)", get_u32(p + 40), kChannels);
  if (get_u32(p + 60) != 0) return fail(detail, TP_ERR_BAD_HEADER, "reserved bytes are not zero");
  ParsedHeader h;
  h.count = get_u32(p + 12);
  h.file_bytes = get_u64(p + 16);
  h.crc = get_u32(p + 24);
  const uint32_t w = get_u32(p + 32), hh = get_u32(p + 36), nodes = get_u32(p + 44);
  h.settings.image_width = w > uint32_t(kExplorationMaxImage) ? -1 : int(w);
  h.settings.image_height = hh > uint32_t(kExplorationMaxImage) ? -1 : int(hh);
  h.settings.max_nodes = nodes > uint32_t(kExplorationMaxNodes) ? -1 : int(nodes);
  h.settings.los_range_m = get_f32(p + 48);
  h.settings.hfov_deg = get_f32(p + 52);
  h.settings.camera_height_m = get_f32(p + 56);
  TP_RETURN_IF_ERROR(check_header_values(h.settings, detail));
  if (h.file_bytes < kExplorationHeaderBytes)
    return fail(detail, TP_ERR_BAD_HEADER, "file_bytes %llu is below the header size",
                (unsigned long long)h.file_bytes);
  if (actual_bytes < h.file_bytes)
    return fail(detail, TP_ERR_FILE_TRUNCATED, "%llu bytes, the header says %llu",
                (unsigned long long)actual_bytes, (unsigned long long)h.file_bytes);
  if (actual_bytes > h.file_bytes)
    return fail(detail, TP_ERR_BAD_HEADER, "%llu bytes after the %llu the header gives",
                (unsigned long long)(actual_bytes - h.file_bytes), (unsigned long long)h.file_bytes);
  if (h.count == 0 && h.file_bytes != kExplorationHeaderBytes)
    return fail(detail, TP_ERR_BAD_HEADER, "no records but %llu bytes after the header",
                (unsigned long long)(h.file_bytes - kExplorationHeaderBytes));
  *out = h;
  return TP_OK;
}

// ---- records ----

// The record's counts from its first kRecordHeaderBytes, checked against the bytes left.
Status parse_record_header(const uint8_t* p, uint64_t left, const ExplorationHeader& h, uint32_t ordinal,
                           uint32_t* bytes, uint32_t* world_index, ErrorDetail* detail) {
  if (left < kRecordHeaderBytes)
    return fail(detail, TP_ERR_FILE_TRUNCATED, "world record %u: %llu bytes left, its header needs %u", ordinal,
                (unsigned long long)left, kRecordHeaderBytes);
  RecordCounts c;
  const uint32_t size = get_u32(p);
  c.n = get_u32(p + 24);
  c.targets = get_u32(p + 28);
  c.pairs = get_u32(p + 32);
  c.source = get_u32(p + 36);
  if (c.n < 1 || c.n > uint64_t(h.max_nodes))
    return fail(detail, TP_ERR_BAD_HEADER, "world record %u: %llu nodes (1..%d allowed)", ordinal,
                (unsigned long long)c.n, h.max_nodes);
  if (c.targets > 4 * c.n)
    return fail(detail, TP_ERR_BAD_HEADER, "world record %u: %llu target views for %llu nodes (at most 4 each)",
                ordinal, (unsigned long long)c.targets, (unsigned long long)c.n);
  if (c.pairs > c.n * (c.n - 1))
    return fail(detail, TP_ERR_BAD_HEADER, "world record %u: %llu pairs, more than %llu ordered node pairs", ordinal,
                (unsigned long long)c.pairs, (unsigned long long)(c.n * (c.n - 1)));
  if (c.source > kMaxSourceBytes)
    return fail(detail, TP_ERR_BAD_HEADER, "world record %u: a %llu-byte source name (max %u)", ordinal,
                (unsigned long long)c.source, kMaxSourceBytes);
  if (get_u32(p + 52) != 0) return fail(detail, TP_ERR_BAD_HEADER, "world record %u: unknown flags", ordinal);
  const uint64_t expect = record_bytes(c, pixels_of(h));
  if (expect > 0xFFFFFFFFull)
    return fail(detail, TP_ERR_SIZE_OVERFLOW, "world record %u is too large", ordinal);
  if (size != expect)
    return fail(detail, TP_ERR_BAD_HEADER, "world record %u: record_bytes %u, its counts give %llu", ordinal, size,
                (unsigned long long)expect);
  if (size > left)
    return fail(detail, TP_ERR_FILE_TRUNCATED, "world record %u: %u bytes, %llu left", ordinal, size,
                (unsigned long long)left);
  *bytes = size;
  *world_index = get_u32(p + 4);
  return TP_OK;
}

// Decodes a record whose header passed parse_record_header, then validates the values.
Status decode_record(const uint8_t* p, const ExplorationHeader& h, ExplorationWorld* out, ErrorDetail* detail) {
  ExplorationWorld w;
  w.index = get_u32(p + 4);
  w.seed = get_u64(p + 8);
  w.world_hash = get_u64(p + 16);
  w.n = int(get_u32(p + 24));
  const std::size_t t = get_u32(p + 28), pairs = get_u32(p + 32), source = get_u32(p + 36);
  w.coverage = get_f32(p + 40);
  w.candidates = get_u32(p + 44);
  w.steps = get_u32(p + 48);
  const std::size_t n = std::size_t(w.n), px = std::size_t(pixels_of(h)), views = n + t;
  const uint8_t* q = p + kRecordHeaderBytes;
  w.source.assign(reinterpret_cast<const char*>(q), source);
  q += round4(source);
  auto floats = [&](std::vector<float>& v, std::size_t count) {
    v.resize(count);
    if (count) std::memcpy(v.data(), q, 4 * count);
    q += 4 * count;
  };
  floats(w.poses, 3 * n);
  w.los.assign(q, q + n * n);
  q += round4(n * n);
  floats(w.target_poses, 3 * t);
  w.target_node.resize(t);
  for (std::size_t k = 0; k < t; ++k) w.target_node[k] = get_u16(q + 2 * k);
  q += round4(2 * t);
  w.pairs.resize(pairs);
  for (std::size_t k = 0; k < pairs; ++k, q += 8) {
    if (q[5] != 0 || q[6] != 0 || q[7] != 0)
      return fail(detail, TP_ERR_BAD_HEADER, "world %u: pair %zu has non-zero padding", w.index, k);
    if (q[4] >= kPairKindCount)
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %u: pair %zu has unknown kind %u", w.index, k, q[4]);
    w.pairs[k] = LinkPair{get_u16(q), get_u16(q + 2), PairKind(q[4])};
  }
  w.rgb.assign(q, q + views * px * 3);
  q += round4(views * px * 3);
  floats(w.depth, views * px);
  TP_RETURN_IF_ERROR(w.validate(h, detail));
  *out = std::move(w);
  return TP_OK;
}

}  // namespace

const char* pair_kind_name(PairKind kind) {
  switch (kind) {
    case PairKind::Clear: return "clear";
    case PairKind::OverLow: return "over_low";
    case PairKind::Wall: return "wall";
    case PairKind::NearMiss: return "near_miss";
    case PairKind::Far: return "far";
  }
  return "?";
}

bool ExplorationHeader::operator==(const ExplorationHeader& o) const {
  return image_width == o.image_width && image_height == o.image_height && max_nodes == o.max_nodes &&
         los_range_m == o.los_range_m && hfov_deg == o.hfov_deg && camera_height_m == o.camera_height_m;
}

bool ExplorationWorld::operator==(const ExplorationWorld& o) const {
  auto same_pairs = [&]() {
    if (pairs.size() != o.pairs.size()) return false;
    for (std::size_t k = 0; k < pairs.size(); ++k)
      if (pairs[k].i != o.pairs[k].i || pairs[k].j != o.pairs[k].j || pairs[k].kind != o.pairs[k].kind) return false;
    return true;
  };
  auto same_bits = [](const std::vector<float>& a, const std::vector<float>& b) {
    return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), 4 * a.size()) == 0);
  };
  return index == o.index && seed == o.seed && world_hash == o.world_hash && source == o.source &&
         std::memcmp(&coverage, &o.coverage, 4) == 0 && candidates == o.candidates && steps == o.steps && n == o.n &&
         same_bits(poses, o.poses) && los == o.los && same_bits(target_poses, o.target_poses) &&
         target_node == o.target_node && same_pairs() && rgb == o.rgb && same_bits(depth, o.depth);
}

Status ExplorationWorld::validate(const ExplorationHeader& h, ErrorDetail* detail) const {
  TP_RETURN_IF_ERROR(check_header_values(h, detail));
  const uint32_t w = index;
  if (n < 1 || n > h.max_nodes)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %u: %d nodes (1..%d allowed)", w, n, h.max_nodes);
  const std::size_t nn = std::size_t(n), t = target_node.size(), px = std::size_t(pixels_of(h));
  if (t > 4 * nn)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %u: %zu target views for %d nodes (at most 4 each)", w, t, n);
  if (pairs.size() > nn * (nn - 1))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %u: %zu pairs, more than the ordered node pairs", w,
                pairs.size());
  if (source.size() > kMaxSourceBytes)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %u: source name longer than %u bytes", w, kMaxSourceBytes);
  if (poses.size() != 3 * nn)
    return fail(detail, TP_ERR_SIZE_MISMATCH, "world %u: poses has %zu values, expected %zu", w, poses.size(), 3 * nn);
  if (los.size() != nn * nn)
    return fail(detail, TP_ERR_SIZE_MISMATCH, "world %u: E* has %zu entries, expected %zu", w, los.size(), nn * nn);
  if (target_poses.size() != 3 * t)
    return fail(detail, TP_ERR_SIZE_MISMATCH, "world %u: target_poses has %zu values, expected %zu", w,
                target_poses.size(), 3 * t);
  if (rgb.size() != (nn + t) * px * 3 || depth.size() != (nn + t) * px)
    return fail(detail, TP_ERR_SIZE_MISMATCH, "world %u: observation buffers do not hold %zu views of %dx%d", w,
                nn + t, h.image_width, h.image_height);
  if (!(coverage >= 0.f && coverage <= 1.f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %u: coverage %g outside [0, 1]", w, double(coverage));
  for (std::size_t k = 0; k < poses.size(); ++k)
    if (!std::isfinite(poses[k]))
      return fail(detail, TP_ERR_NOT_FINITE, "world %u: pose of node %zu is not finite", w, k / 3);
  for (std::size_t k = 0; k < target_poses.size(); ++k)
    if (!std::isfinite(target_poses[k]))
      return fail(detail, TP_ERR_NOT_FINITE, "world %u: pose of target view %zu is not finite", w, k / 3);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const uint8_t e = los[std::size_t(i) * nn + j];
      if (e > 1) return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %u: E*[%d][%d] = %u is not 0 or 1", w, i, j, e);
      if (i == j && e != 0) return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %u: E*[%d][%d] is set", w, i, i);
      if (e != los[std::size_t(j) * nn + i])
        return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %u: E* is not symmetric at (%d, %d)", w, i, j);
    }
  for (std::size_t k = 0; k < t; ++k)
    if (target_node[k] >= nn)
      return fail(detail, TP_ERR_OUT_OF_RANGE, "world %u: target view %zu shows node %u of %d", w, k, target_node[k], n);
  std::vector<uint8_t> seen(nn * nn, 0);
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const LinkPair& p = pairs[k];
    if (p.i >= nn || p.j >= nn)
      return fail(detail, TP_ERR_OUT_OF_RANGE, "world %u: pair %zu (%u, %u) names a node outside 0..%d", w, k, p.i,
                  p.j, n - 1);
    if (p.i == p.j) return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %u: pair %zu joins node %u to itself", w, k, p.i);
    if (uint8_t(p.kind) >= kPairKindCount)
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %u: pair %zu has unknown kind %u", w, k, unsigned(p.kind));
    if (p.positive() != edge(p.i, p.j))
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %u: pair %zu is %s but E*[%u][%u] = %u", w, k,
                  pair_kind_name(p.kind), p.i, p.j, los[std::size_t(p.i) * nn + p.j]);
    const std::size_t a = std::min(p.i, p.j), b = std::max(p.i, p.j);
    if (seen[a * nn + b]++)
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %u: nodes %zu and %zu are paired twice", w, a, b);
  }
  for (std::size_t k = 0; k < depth.size(); ++k)
    if (!(std::isfinite(depth[k]) && depth[k] >= 0.f))
      return fail(detail, TP_ERR_NOT_FINITE, "world %u: depth of view %zu is not a finite distance >= 0", w, k / px);
  return TP_OK;
}

void unpack_observation(const ExplorationWorld& world, const ExplorationHeader& h, int view, float* out) {
  const std::size_t px = std::size_t(pixels_of(h));
  pack_rgbd_observation(world.rgb.data() + std::size_t(view) * px * 3, world.depth.data() + std::size_t(view) * px,
                        h.image_width, h.image_height, out);
}

Graph exploration_graph(const ExplorationWorld& w, const float* probabilities) {
  const std::size_t n = std::size_t(w.n);
  Graph g = Graph::zeros(w.n);
  g.headings.resize(n);
  g.ground_truth_adjacency.resize(n * n);
  for (std::size_t i = 0; i < n; ++i) {
    g.positions[2 * i] = w.poses[3 * i];
    g.positions[2 * i + 1] = w.poses[3 * i + 1];
    g.headings[i] = w.poses[3 * i + 2];
  }
  for (std::size_t k = 0; k < n * n; ++k) {
    g.ground_truth_adjacency[k] = w.los[k] ? 1.f : 0.f;
    g.edge_probabilities[k] = probabilities ? probabilities[k] : g.ground_truth_adjacency[k];
  }
  g.metadata = nlohmann::json::object();
  g.metadata["source"] = "exploration";
  g.metadata["world"] = w.index;
  g.metadata["seed"] = w.seed;
  if (!w.source.empty()) g.metadata["floorplan"] = w.source;
  return g;
}

// ---- writing ----

Status encode_exploration_world(const ExplorationHeader& h, const ExplorationWorld& w, std::vector<uint8_t>* out,
                                ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "encode_exploration_world: out is null");
  if (!little_endian()) return fail(detail, TP_ERR_UNSUPPORTED, "exploration files need a little-endian host");
  TP_RETURN_IF_ERROR(w.validate(h, detail));
  RecordCounts c{uint64_t(w.n), uint64_t(w.targets()), w.pairs.size(), w.source.size()};
  const uint64_t size = record_bytes(c, pixels_of(h));
  if (size > 0xFFFFFFFFull) return fail(detail, TP_ERR_SIZE_OVERFLOW, "world %u is too large for one record", w.index);
  std::vector<uint8_t>& b = *out;
  b.clear();
  b.reserve(size);
  put_u32(b, uint32_t(size));
  put_u32(b, w.index);
  put_u64(b, w.seed);
  put_u64(b, w.world_hash);
  put_u32(b, uint32_t(w.n));
  put_u32(b, uint32_t(w.targets()));
  put_u32(b, uint32_t(w.pairs.size()));
  put_u32(b, uint32_t(w.source.size()));
  put_f32(b, w.coverage);
  put_u32(b, w.candidates);
  put_u32(b, w.steps);
  put_u32(b, 0);  // flags
  put_bytes(b, w.source.data(), w.source.size());
  pad4(b);
  put_bytes(b, w.poses.data(), 4 * w.poses.size());
  put_bytes(b, w.los.data(), w.los.size());
  pad4(b);
  put_bytes(b, w.target_poses.data(), 4 * w.target_poses.size());
  for (uint16_t k : w.target_node) put_u16(b, k);
  pad4(b);
  for (const LinkPair& p : w.pairs) {
    put_u16(b, p.i);
    put_u16(b, p.j);
    b.push_back(uint8_t(p.kind));
    b.push_back(0);
    b.push_back(0);
    b.push_back(0);
  }
  put_bytes(b, w.rgb.data(), w.rgb.size());
  pad4(b);
  put_bytes(b, w.depth.data(), 4 * w.depth.size());
  return TP_OK;
}

Status ExplorationFileWriter::open(const std::string& path, const ExplorationHeader& h, ErrorDetail* detail) {
  if (file_.is_open()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "writer already open");
  if (!little_endian()) return fail(detail, TP_ERR_UNSUPPORTED, "exploration files need a little-endian host");
  TP_RETURN_IF_ERROR(check_header_values(h, detail));
  std::vector<uint8_t> head;
  encode_header(h, 0, 0, 0, &head);  // rewritten by close()
  TP_RETURN_IF_ERROR(file_.open(path, detail));
  TP_RETURN_IF_ERROR(file_.write(head.data(), head.size(), detail));
  header_ = h;
  count_ = 0;
  crc_ = 0;
  last_index_ = -1;
  return TP_OK;
}

Status ExplorationFileWriter::append_checked(const uint8_t* record, std::size_t size, uint32_t index,
                                             ErrorDetail* detail) {
  if (int64_t(index) <= last_index_)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "world %u after world %lld: records go in increasing world index",
                index, (long long)last_index_);
  if (count_ == 0xFFFFFFFFu) return fail(detail, TP_ERR_CAPACITY, "too many worlds for one file");
  TP_RETURN_IF_ERROR(file_.write(record, size, detail));
  crc_ = crc32_update(crc_, record, size);
  ++count_;
  last_index_ = index;
  return TP_OK;
}

Status ExplorationFileWriter::append(const ExplorationWorld& w, ErrorDetail* detail) {
  if (!file_.is_open()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "writer not open");
  std::vector<uint8_t> record;
  TP_RETURN_IF_ERROR(encode_exploration_world(header_, w, &record, detail));
  return append_checked(record.data(), record.size(), w.index, detail);
}

Status ExplorationFileWriter::append_record(const std::vector<uint8_t>& record, ErrorDetail* detail) {
  if (!file_.is_open()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "writer not open");
  uint32_t bytes = 0, index = 0;
  TP_RETURN_IF_ERROR(parse_record_header(record.data(), record.size(), header_, count_, &bytes, &index, detail));
  if (bytes != record.size())
    return fail(detail, TP_ERR_BAD_HEADER, "a %zu-byte buffer holds a %u-byte record", record.size(), bytes);
  ExplorationWorld check;
  TP_RETURN_IF_ERROR(decode_record(record.data(), header_, &check, detail));
  return append_checked(record.data(), record.size(), index, detail);
}

Status ExplorationFileWriter::close(ErrorDetail* detail) {
  if (!file_.is_open()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "writer not open");
  std::vector<uint8_t> head;
  encode_header(header_, count_, file_.size(), crc_, &head);
  TP_RETURN_IF_ERROR(file_.write_at(0, head.data(), head.size(), detail));
  return file_.commit(detail);
}

// ---- reading ----

ExplorationFileReader::~ExplorationFileReader() {
  if (file_ != nullptr) std::fclose(file_);
}

Status ExplorationFileReader::open(const std::string& path, ErrorDetail* detail) {
  if (file_ != nullptr) return fail(detail, TP_ERR_INVALID_ARGUMENT, "reader already open");
  std::FILE* f = nullptr;
  uint64_t end = 0;
  TP_RETURN_IF_ERROR(open_for_streaming(path, &f, &end, detail));
  auto bail = [&](Status s, const char* text) {
    std::fclose(f);
    return fail(detail, s, "%s: %s", path.c_str(), text);
  };
  uint8_t head[kExplorationHeaderBytes];
  const std::size_t got = std::fread(head, 1, sizeof head, f);
  ParsedHeader h;
  ErrorDetail inner;
  if (const Status s = parse_header(head, got, end, &h, &inner); s != TP_OK) return bail(s, inner.text);
  // the CRC covers every record: checked in one pass now, so next() never returns corrupt data
  std::vector<uint8_t> chunk(1 << 20);
  uint32_t crc = 0;
  for (;;) {
    const std::size_t r = std::fread(chunk.data(), 1, chunk.size(), f);
    crc = crc32_update(crc, chunk.data(), r);
    if (r < chunk.size()) break;
  }
  if (std::ferror(f)) return bail(TP_ERR_IO, "read error");
  if (crc != h.crc) {
    char text[96];
    std::snprintf(text, sizeof text, "CRC-32 is 0x%08x, the header says 0x%08x", crc, h.crc);
    return bail(TP_ERR_BAD_CHECKSUM, text);
  }
  if (std::fseek(f, long(kExplorationHeaderBytes), SEEK_SET) != 0) return bail(TP_ERR_IO, "cannot seek");
  path_ = path;
  file_ = f;
  header_ = h.settings;
  count_ = h.count;
  index_ = 0;
  offset_ = kExplorationHeaderBytes;
  file_bytes_ = h.file_bytes;
  last_index_ = -1;
  return TP_OK;
}

Status ExplorationFileReader::next_record(std::vector<uint8_t>* record, uint32_t* world_index, ErrorDetail* detail) {
  if (record == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "next_record: out is null");
  if (file_ == nullptr) return fail(detail, TP_ERR_INVALID_ARGUMENT, "reader not open");
  if (index_ >= count_) return fail(detail, TP_ERR_OUT_OF_RANGE, "all %u worlds have been read", count_);
  const uint64_t left = file_bytes_ - offset_;
  uint8_t head[kRecordHeaderBytes];
  const std::size_t got = std::fread(head, 1, sizeof head, file_);
  uint32_t bytes = 0, index = 0;
  ErrorDetail inner;
  if (const Status s = parse_record_header(head, got < sizeof head ? got : left, header_, index_, &bytes, &index, &inner);
      s != TP_OK)
    return fail(detail, s, "%s: %s", path_.c_str(), inner.text);
  if (int64_t(index) <= last_index_)
    return fail(detail, TP_ERR_BAD_HEADER, "%s: world %u after world %lld (indices must increase)", path_.c_str(),
                index, (long long)last_index_);
  record->resize(bytes);
  std::memcpy(record->data(), head, sizeof head);
  if (std::fread(record->data() + sizeof head, 1, bytes - sizeof head, file_) != bytes - sizeof head)
    return fail(detail, TP_ERR_IO, "%s: world record %u: short read", path_.c_str(), index_);
  offset_ += bytes;
  ++index_;
  last_index_ = index;
  if (index_ == count_ && offset_ != file_bytes_)
    return fail(detail, TP_ERR_BAD_HEADER, "%s: %llu bytes after the last of %u worlds", path_.c_str(),
                (unsigned long long)(file_bytes_ - offset_), count_);
  if (world_index) *world_index = index;
  return TP_OK;
}

Status ExplorationFileReader::next(ExplorationWorld* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "ExplorationFileReader::next: out is null");
  TP_RETURN_IF_ERROR(next_record(&buffer_, nullptr, detail));
  ErrorDetail inner;
  if (const Status s = decode_record(buffer_.data(), header_, out, &inner); s != TP_OK)
    return fail(detail, s, "%s: %s", path_.c_str(), inner.text);
  return TP_OK;
}

Status decode_exploration_file(const uint8_t* data, std::size_t size, ExplorationHeader* header,
                               std::vector<ExplorationWorld>* worlds, ErrorDetail* detail) {
  if (data == nullptr && size > 0) return fail(detail, TP_ERR_NULL_ARGUMENT, "decode_exploration_file: no data");
  ParsedHeader h;
  TP_RETURN_IF_ERROR(parse_header(data, size, size, &h, detail));
  const uint32_t crc = crc32(data + kExplorationHeaderBytes, std::size_t(h.file_bytes - kExplorationHeaderBytes));
  if (crc != h.crc)
    return fail(detail, TP_ERR_BAD_CHECKSUM, "CRC-32 is 0x%08x, the header says 0x%08x", crc, h.crc);
  std::vector<ExplorationWorld> all;
  uint64_t offset = kExplorationHeaderBytes;
  int64_t last = -1;
  for (uint32_t r = 0; r < h.count; ++r) {
    uint32_t bytes = 0, index = 0;
    TP_RETURN_IF_ERROR(parse_record_header(data + offset, size - offset, h.settings, r, &bytes, &index, detail));
    if (int64_t(index) <= last)
      return fail(detail, TP_ERR_BAD_HEADER, "world %u after world %lld (indices must increase)", index, (long long)last);
    ExplorationWorld w;
    TP_RETURN_IF_ERROR(decode_record(data + offset, h.settings, &w, detail));
    all.push_back(std::move(w));
    offset += bytes;
    last = index;
  }
  if (offset != size)
    return fail(detail, TP_ERR_BAD_HEADER, "%llu bytes after the last of %u worlds",
                (unsigned long long)(size - offset), h.count);
  if (header) *header = h.settings;
  if (worlds) *worlds = std::move(all);
  return TP_OK;
}

Status write_exploration_file(const std::string& path, const ExplorationHeader& header,
                              const std::vector<ExplorationWorld>& worlds, ErrorDetail* detail) {
  ExplorationFileWriter writer;
  TP_RETURN_IF_ERROR(writer.open(path, header, detail));
  for (const ExplorationWorld& w : worlds) TP_RETURN_IF_ERROR(writer.append(w, detail));
  return writer.close(detail);
}

Status read_exploration_file(const std::string& path, ExplorationHeader* header,
                             std::vector<ExplorationWorld>* worlds, ErrorDetail* detail, int max_worlds) {
  ExplorationFileReader reader;
  TP_RETURN_IF_ERROR(reader.open(path, detail));
  std::vector<ExplorationWorld> all;
  while (!reader.done() && (max_worlds < 0 || int(all.size()) < max_worlds)) {
    ExplorationWorld w;
    TP_RETURN_IF_ERROR(reader.next(&w, detail));
    all.push_back(std::move(w));
  }
  if (header) *header = reader.header();
  if (worlds) *worlds = std::move(all);
  return TP_OK;
}

}  // namespace tp::data
