#include "data/graph.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>

#include "topoplan/core/crc32.h"
#include "topoplan/core/file_io.h"

namespace tp::data {
namespace {

static_assert(sizeof(float) == 4, "graph files store IEEE-754 binary32");

bool host_is_little_endian() {
  const uint32_t one = 1;
  uint8_t first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

// ---- shared value checks ----

Status check_finite_vector(const std::vector<float>& v, int cols, const char* field,
                           ErrorDetail* detail) {
  for (std::size_t k = 0; k < v.size(); ++k)
    if (!std::isfinite(v[k]))
      return fail(detail, TP_ERR_NOT_FINITE, "%s[%zu][%zu] is not finite", field, k / cols,
                  k % cols);
  return TP_OK;
}

// ---- JSON number formatting: shortest text that reads back as the same float ----

std::string float_text(float f) {
  // "-0" would read back as the integer 0 and lose its sign
  if (f == 0.f && std::signbit(f)) return "-0.0";
  char buf[32];
  // shortest round-trip spelling (C++17 to_chars); the reader goes through double, so check
  // that path too and fall back to a precision search in the (theoretical) case it differs
  const auto res = std::to_chars(buf, buf + sizeof buf - 1, f);
  if (res.ec == std::errc()) {
    *res.ptr = '\0';
    if (float(std::strtod(buf, nullptr)) == f) return buf;
  }
  for (int precision = 1; precision <= 9; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, double(f));
    if (float(std::strtod(buf, nullptr)) == f) break;
  }
  return buf;
}

void append_float_row(std::string& s, const float* v, int count) {
  s += '[';
  for (int k = 0; k < count; ++k) {
    if (k) s += ", ";
    s += float_text(v[k]);
  }
  s += ']';
}

void append_matrix(std::string& s, const float* v, int rows, int cols, const std::string& pad) {
  s += "[\n";
  for (int r = 0; r < rows; ++r) {
    s += pad;
    s += pad;
    append_float_row(s, v + std::size_t(r) * cols, cols);
    s += (r + 1 < rows) ? ",\n" : "\n";
  }
  s += pad;
  s += ']';
}

// ---- JSON parsing helpers ----

void line_and_column(std::string_view text, std::size_t byte, std::size_t* line,
                     std::size_t* column) {
  *line = 1;
  *column = 1;
  const std::size_t end = std::min(byte, text.size());
  for (std::size_t k = 0; k < end; ++k) {
    if (text[k] == '\n') {
      ++*line;
      *column = 1;
    } else {
      ++*column;
    }
  }
}

// thrown by the parser callback of parse_graph_json to stop at an array past its limit
struct ArrayTooLong {
  std::string what;
};

struct Reader {
  const std::string& source;
  ErrorDetail* detail;

  Status number(const nlohmann::json& v, const std::string& where, double* out) const {
    if (!v.is_number())
      return fail(detail, TP_ERR_PARSE, "%s: %s must be a number, got %s", source.c_str(),
                  where.c_str(), v.type_name());
    *out = v.get<double>();
    if (!std::isfinite(*out))
      return fail(detail, TP_ERR_NOT_FINITE, "%s: %s is not finite", source.c_str(), where.c_str());
    return TP_OK;
  }

  // A float that must be finite as a float too (1e300 overflows binary32).
  Status finite_float(const nlohmann::json& v, const std::string& where, float* out) const {
    double d = 0;
    TP_RETURN_IF_ERROR(number(v, where, &d));
    const float f = float(d);
    if (!std::isfinite(f))
      return fail(detail, TP_ERR_NOT_FINITE, "%s: %s = %g overflows a 32-bit float",
                  source.c_str(), where.c_str(), d);
    *out = f;
    return TP_OK;
  }

  // An array of exactly `count` elements: "<field> must be an array of <what>" or "<field> has
  // <size> <unit>, expected <count>".
  Status array_of(const nlohmann::json& v, const char* field, const char* what, const char* unit,
                  int count) const {
    if (!v.is_array())
      return fail(detail, TP_ERR_PARSE, "%s: %s must be an array of %s, got %s", source.c_str(), field,
                  what, v.type_name());
    if (int64_t(v.size()) != count)
      return fail(detail, TP_ERR_SIZE_MISMATCH, "%s: %s has %zu %s, expected %d", source.c_str(), field,
                  v.size(), unit, count);
    return TP_OK;
  }

  // A rows x cols matrix of numbers; rows fixed by the caller, cols fixed (>= 0) or -1 = take
  // the first row's length (which must be >= 1).
  Status matrix(const nlohmann::json& v, const char* field, int rows, int* cols,
                std::vector<float>* out) const {
    if (!v.is_array())
      return fail(detail, TP_ERR_PARSE, "%s: %s must be an array of rows, got %s",
                  source.c_str(), field, v.type_name());
    if (int64_t(v.size()) != rows)
      return fail(detail, TP_ERR_SIZE_MISMATCH, "%s: %s has %zu rows, expected %d (one per node)",
                  source.c_str(), field, v.size(), rows);
    out->clear();
    for (int r = 0; r < rows; ++r) {
      const nlohmann::json& row = v[std::size_t(r)];
      if (!row.is_array())
        return fail(detail, TP_ERR_PARSE, "%s: %s[%d] must be an array, got %s", source.c_str(),
                    field, r, row.type_name());
      if (*cols < 0) {
        if (row.empty())
          return fail(detail, TP_ERR_SIZE_MISMATCH, "%s: %s[0] is empty", source.c_str(), field);
        if (row.size() > std::size_t(kGraphMaxFeatureDim))
          return fail(detail, TP_ERR_SIZE_MISMATCH, "%s: %s rows have %zu entries (max %d)",
                      source.c_str(), field, row.size(), kGraphMaxFeatureDim);
        *cols = int(row.size());
        out->reserve(std::size_t(rows) * *cols);
      }
      if (int64_t(row.size()) != *cols)
        return fail(detail, TP_ERR_SIZE_MISMATCH, "%s: %s[%d] has %zu entries, expected %d",
                    source.c_str(), field, r, row.size(), *cols);
      for (int c = 0; c < *cols; ++c) {
        float f = 0;
        TP_RETURN_IF_ERROR(finite_float(row[std::size_t(c)],
                                        std::string(field) + "[" + std::to_string(r) + "][" +
                                            std::to_string(c) + "]",
                                        &f));
        out->push_back(f);
      }
    }
    return TP_OK;
  }
};

// ---- binary helpers ----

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
uint32_t get_u32(const uint8_t* p) {
  return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}
uint16_t get_u16(const uint8_t* p) { return uint16_t(p[0] | p[1] << 8); }
uint64_t get_u64(const uint8_t* p) { return uint64_t(get_u32(p)) | uint64_t(get_u32(p + 4)) << 32; }
void put_floats(std::vector<uint8_t>& b, const std::vector<float>& v) {
  const std::size_t at = b.size();
  b.resize(at + v.size() * 4);
  if (!v.empty()) std::memcpy(b.data() + at, v.data(), v.size() * 4);
}
void pad4(std::vector<uint8_t>& b) {
  while (b.size() % 4) b.push_back(0);
}
std::size_t round4(std::size_t x) { return (x + 3) & ~std::size_t(3); }

constexpr uint32_t kFlagHeadings = 1u;
constexpr uint32_t kFlagFeatures = 2u;
constexpr uint32_t kFlagGroundTruth = 4u;
constexpr uint32_t kRecordHeaderBytes = 24;

// Size of the record of a graph with these parts; 0 on overflow of the u32 record size.
uint64_t record_size(uint64_t n, uint64_t k, uint32_t flags, uint64_t name_bytes,
                     uint64_t meta_bytes) {
  uint64_t s = kRecordHeaderBytes + round4(name_bytes + meta_bytes);
  s += 4 * 2 * n;
  if (flags & kFlagHeadings) s += 4 * n;
  s += 4 * n * n;
  if (flags & kFlagFeatures) s += 4 * n * k;
  if (flags & kFlagGroundTruth) s += round4(n * n);
  return s;
}

Status encode_record(const Graph& g, std::vector<uint8_t>* out, ErrorDetail* detail) {
  TP_RETURN_IF_ERROR(g.validate(detail));
  const std::string meta = g.metadata.is_null() ? std::string() : g.metadata.dump();
  uint32_t flags = 0;
  if (g.has_headings()) flags |= kFlagHeadings;
  if (g.has_features()) flags |= kFlagFeatures;
  if (g.has_ground_truth()) flags |= kFlagGroundTruth;
  const uint64_t size = record_size(g.n, g.feature_dim, flags, g.name.size(), meta.size());
  if (size > 0xFFFFFFFFull)
    return fail(detail, TP_ERR_SIZE_OVERFLOW, "graph '%s' is too large for one record",
                g.name.c_str());
  std::vector<uint8_t>& b = *out;
  b.clear();
  b.reserve(size);
  put_u32(b, uint32_t(size));
  put_u32(b, uint32_t(g.n));
  put_u32(b, uint32_t(g.feature_dim));
  put_u32(b, flags);
  put_u32(b, uint32_t(g.name.size()));
  put_u32(b, uint32_t(meta.size()));
  b.insert(b.end(), g.name.begin(), g.name.end());
  b.insert(b.end(), meta.begin(), meta.end());
  pad4(b);
  put_floats(b, g.positions);
  if (flags & kFlagHeadings) put_floats(b, g.headings);
  put_floats(b, g.edge_probabilities);
  if (flags & kFlagFeatures) put_floats(b, g.features);
  if (flags & kFlagGroundTruth) {
    for (float a : g.ground_truth_adjacency) b.push_back(a != 0.f ? 1 : 0);
    pad4(b);
  }
  return TP_OK;
}

void file_header(uint32_t count, uint64_t file_bytes, uint32_t crc, std::vector<uint8_t>* out) {
  std::vector<uint8_t>& b = *out;
  b.clear();
  b.insert(b.end(), kGraphBinaryMagic, kGraphBinaryMagic + 4);
  put_u16(b, kGraphBinaryVersionMajor);
  put_u16(b, kGraphBinaryVersionMinor);
  put_u32(b, kGraphBinaryHeaderBytes);
  put_u32(b, count);
  put_u64(b, file_bytes);
  put_u32(b, crc);
  put_u32(b, 0);  // flags
}

// Distances (D) are computed in float from the positions: every pair must be a finite float
// apart. With the spread of x and y below sqrt(FLT_MAX / 4) each, every dx * dx + dy * dy stays
// finite; positions near 3e38 are refused here, naming them, not later as "D[0][1]".
Status check_position_spread(const Graph& g, ErrorDetail* detail) {
  const double kMaxSpread = std::sqrt(double(std::numeric_limits<float>::max()) / 4);
  for (int axis = 0; axis < 2; ++axis) {
    int lo = 0, hi = 0;
    for (int i = 1; i < g.n; ++i) {
      const float v = g.positions[std::size_t(2) * i + axis];
      if (v < g.positions[std::size_t(2) * lo + axis]) lo = i;
      if (v > g.positions[std::size_t(2) * hi + axis]) hi = i;
    }
    const double spread = double(g.positions[std::size_t(2) * hi + axis]) - double(g.positions[std::size_t(2) * lo + axis]);
    if (spread > kMaxSpread)
      return fail(detail, TP_ERR_NOT_FINITE,
                  "positions[%d] and positions[%d] are %g m apart in %c: their distance overflows a 32-bit float "
                  "(nodes may be at most %.3g m apart along an axis)",
                  lo, hi, spread, axis == 0 ? 'x' : 'y', kMaxSpread);
  }
  return TP_OK;
}

}  // namespace

// ---- Graph ----

Graph Graph::zeros(int n) {
  Graph g;
  g.n = n;
  g.positions.assign(std::size_t(2) * n, 0.f);
  g.edge_probabilities.assign(std::size_t(n) * n, 0.f);
  return g;
}

float Graph::distance(int i, int j) const {
  const float dx = x(i) - x(j), dy = y(i) - y(j);
  return std::sqrt(dx * dx + dy * dy);
}

std::vector<float> Graph::distances() const {
  std::vector<float> d(std::size_t(n) * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) d[std::size_t(i) * n + j] = distance(i, j);
  return d;
}

Status Graph::validate(ErrorDetail* detail) const {
  if (n < 1 || n > kGraphMaxNodes)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "graph has %d nodes (1..%d allowed)", n,
                kGraphMaxNodes);
  const std::size_t nn = std::size_t(n) * n;
  if (positions.size() != std::size_t(2) * n)
    return fail(detail, TP_ERR_SIZE_MISMATCH, "positions has %zu values, expected %d (n x 2)",
                positions.size(), 2 * n);
  if (!headings.empty() && headings.size() != std::size_t(n))
    return fail(detail, TP_ERR_SIZE_MISMATCH, "headings has %zu values, expected %d",
                headings.size(), n);
  if (edge_probabilities.size() != nn)
    return fail(detail, TP_ERR_SIZE_MISMATCH,
                "edge_probabilities has %zu values, expected %zu (n x n)",
                edge_probabilities.size(), nn);
  if (feature_dim < 0 || feature_dim > kGraphMaxFeatureDim)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "feature_dim %d outside 0..%d", feature_dim,
                kGraphMaxFeatureDim);
  if (features.size() != std::size_t(n) * feature_dim)
    return fail(detail, TP_ERR_SIZE_MISMATCH, "features has %zu values, expected %zu (n x %d)",
                features.size(), std::size_t(n) * feature_dim, feature_dim);
  if (!ground_truth_adjacency.empty() && ground_truth_adjacency.size() != nn)
    return fail(detail, TP_ERR_SIZE_MISMATCH,
                "ground_truth_adjacency has %zu values, expected %zu (n x n)",
                ground_truth_adjacency.size(), nn);
  TP_RETURN_IF_ERROR(check_finite_vector(positions, 2, "positions", detail));
  TP_RETURN_IF_ERROR(check_position_spread(*this, detail));
  TP_RETURN_IF_ERROR(check_finite_vector(headings, 1, "headings", detail));
  TP_RETURN_IF_ERROR(check_finite_vector(edge_probabilities, n, "edge_probabilities", detail));
  if (feature_dim > 0)
    TP_RETURN_IF_ERROR(check_finite_vector(features, feature_dim, "features", detail));
  for (std::size_t k = 0; k < nn; ++k) {
    const float p = edge_probabilities[k];
    if (!(p >= 0.f && p <= 1.f))
      return fail(detail, TP_ERR_PROBABILITY_RANGE, "edge_probabilities[%zu][%zu] = %g is outside [0, 1]",
                  k / n, k % n, double(p));
  }
  for (std::size_t k = 0; k < ground_truth_adjacency.size(); ++k) {
    const float a = ground_truth_adjacency[k];
    if (!(a == 0.f || a == 1.f))
      return fail(detail, TP_ERR_INVALID_ARGUMENT,
                  "ground_truth_adjacency[%zu][%zu] = %g is not 0 or 1", k / n, k % n, double(a));
  }
  if (!metadata.is_null() && !metadata.is_object())
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "metadata must be a JSON object, got %s",
                metadata.type_name());
  return TP_OK;
}

bool Graph::operator==(const Graph& o) const {
  // bitwise on floats (memcmp) so that -0 vs 0 and NaN payloads count as different
  auto same = [](const std::vector<float>& a, const std::vector<float>& b) {
    return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * 4) == 0);
  };
  return n == o.n && feature_dim == o.feature_dim && same(positions, o.positions) &&
         same(headings, o.headings) && same(edge_probabilities, o.edge_probabilities) &&
         same(features, o.features) && same(ground_truth_adjacency, o.ground_truth_adjacency) &&
         name == o.name && metadata == o.metadata;
}

// ---- JSON ----

namespace {
// a file's bytes as the text they hold, without a copy (a graph file may be tens of MB)
std::string_view as_text(const std::vector<uint8_t>& bytes) {
  return {reinterpret_cast<const char*>(bytes.data()), bytes.size()};
}
}  // namespace

Status parse_graph_json(std::string_view text, Graph* out, ErrorDetail* detail, const std::string& source) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "parse_graph_json: out is null");
  nlohmann::json doc;
  // nlohmann keeps the last of duplicated keys silently; a graph file with two "positions" is
  // wrong, so the parser callback records the first duplicate
  std::vector<std::vector<std::string>> keys;
  std::string duplicate;
  // Array lengths are checked while the text streams through the parser, not after the whole
  // document is built: a 5000-node file is refused at its 4097th entry instead of after 529 MB.
  // The arrays of a top-level key and their rows hold at most kGraphMaxNodes entries (features'
  // rows kGraphMaxFeatureDim); "metadata" is free-form.
  struct OpenArray {
    int depth;
    std::size_t count, limit;
  };
  std::vector<OpenArray> arrays;
  std::string top_key;
  const auto limit_of = [&](std::size_t level) -> std::size_t {
    if (top_key == "metadata" || level > 1) return SIZE_MAX;
    if (top_key == "features" && level == 1) return std::size_t(kGraphMaxFeatureDim);
    return std::size_t(kGraphMaxNodes);
  };
  const auto track = [&](int depth, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
    using E = nlohmann::json::parse_event_t;
    if (event == E::value || event == E::array_start || event == E::object_start) {
      if (!arrays.empty() && arrays.back().depth + 1 == depth && ++arrays.back().count > arrays.back().limit) {
        char text[160];
        if (arrays.size() == 1)
          std::snprintf(text, sizeof text, "%s has more than %zu entries (a graph has at most %d nodes)", top_key.c_str(),
                        arrays.back().limit, kGraphMaxNodes);
        else
          std::snprintf(text, sizeof text, "%s[%zu] has more than %zu entries", top_key.c_str(), arrays[0].count - 1,
                        arrays.back().limit);
        throw ArrayTooLong{text};
      }
      if (event == E::array_start) arrays.push_back(OpenArray{depth, 0, limit_of(arrays.size())});
    } else if (event == E::array_end && !arrays.empty()) {
      arrays.pop_back();
    }
    if (event == E::key && depth == 1 && parsed.is_string()) top_key = parsed.get<std::string>();
    if (event == E::object_start) {
      keys.emplace_back();
    } else if (event == E::object_end) {
      if (!keys.empty()) keys.pop_back();
    } else if (event == E::key && !keys.empty() && parsed.is_string()) {
      const std::string& k = parsed.get_ref<const std::string&>();
      auto& seen = keys.back();
      if (duplicate.empty() && std::find(seen.begin(), seen.end(), k) != seen.end()) duplicate = k;
      seen.push_back(k);
    }
    return true;
  };
  try {
    doc = nlohmann::json::parse(text.begin(), text.end(), track);
  } catch (const ArrayTooLong& e) {
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "%s: %s", source.c_str(), e.what.c_str());
  } catch (const nlohmann::json::parse_error& e) {
    std::size_t line, column;
    line_and_column(text, e.byte == 0 ? 0 : e.byte - 1, &line, &column);
    return fail(detail, TP_ERR_PARSE, "%s:%zu:%zu: invalid JSON (%s)", source.c_str(), line,
                column, e.what());
  } catch (const std::exception& e) {
    return fail(detail, TP_ERR_PARSE, "%s: invalid JSON (%s)", source.c_str(), e.what());
  }

  if (!duplicate.empty())
    return fail(detail, TP_ERR_PARSE, "%s: key \"%s\" appears twice in one object", source.c_str(),
                duplicate.c_str());

  try {
    const Reader rd{source, detail};
    if (!doc.is_object())
      return fail(detail, TP_ERR_PARSE, "%s: the top level must be an object, got %s",
                  source.c_str(), doc.type_name());
    static const char* const kKeys[] = {"format",   "version",  "name",
                                        "positions", "headings", "edge_probabilities",
                                        "features", "ground_truth_adjacency", "metadata"};
    for (auto it = doc.begin(); it != doc.end(); ++it) {
      bool known = false;
      for (const char* k : kKeys) known |= (it.key() == k);
      if (!known)
        return fail(detail, TP_ERR_PARSE,
                    "%s: unknown key \"%s\" (allowed: positions, edge_probabilities, headings, "
                    "features, ground_truth_adjacency, name, metadata, format, version; distances "
                    "are computed from positions)",
                    source.c_str(), it.key().c_str());
    }
    if (doc.contains("format") &&
        (!doc["format"].is_string() || doc["format"].get<std::string>() != "topoplan-graph"))
      return fail(detail, TP_ERR_PARSE, "%s: \"format\" must be \"topoplan-graph\"",
                  source.c_str());
    if (doc.contains("version")) {
      const auto& v = doc["version"];
      if (!v.is_number_integer() || v.get<int64_t>() != 1)
        return fail(detail, TP_ERR_PARSE, "%s: \"version\" must be the integer 1 (got %s)",
                    source.c_str(), v.dump().c_str());
    }

    Graph g;
    // positions fix n
    if (!doc.contains("positions"))
      return fail(detail, TP_ERR_PARSE, "%s: missing required key \"positions\"", source.c_str());
    if (!doc.contains("edge_probabilities"))
      return fail(detail, TP_ERR_PARSE, "%s: missing required key \"edge_probabilities\"",
                  source.c_str());
    const auto& pos = doc["positions"];
    if (!pos.is_array())
      return fail(detail, TP_ERR_PARSE, "%s: positions must be an array of [x, y], got %s",
                  source.c_str(), pos.type_name());
    if (pos.empty())
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "%s: positions is empty (a graph needs >= 1 node)",
                  source.c_str());
    if (pos.size() > std::size_t(kGraphMaxNodes))
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "%s: %zu nodes (max %d)", source.c_str(),
                  pos.size(), kGraphMaxNodes);
    g.n = int(pos.size());
    int two = 2;
    TP_RETURN_IF_ERROR(rd.matrix(pos, "positions", g.n, &two, &g.positions));
    int cols = g.n;
    TP_RETURN_IF_ERROR(rd.matrix(doc["edge_probabilities"], "edge_probabilities", g.n, &cols,
                                 &g.edge_probabilities));
    for (std::size_t k = 0; k < g.edge_probabilities.size(); ++k) {
      const float p = g.edge_probabilities[k];
      if (!(p >= 0.f && p <= 1.f))
        return fail(detail, TP_ERR_PROBABILITY_RANGE,
                    "%s: edge_probabilities[%zu][%zu] = %g is outside [0, 1]", source.c_str(),
                    k / g.n, k % g.n, double(p));
    }
    if (doc.contains("headings")) {
      const auto& h = doc["headings"];
      TP_RETURN_IF_ERROR(rd.array_of(h, "headings", "numbers", "entries", g.n));
      g.headings.resize(g.n);
      for (int i = 0; i < g.n; ++i)
        TP_RETURN_IF_ERROR(rd.finite_float(h[std::size_t(i)],
                                           "headings[" + std::to_string(i) + "]", &g.headings[i]));
    }
    if (doc.contains("features")) {
      int k = -1;
      TP_RETURN_IF_ERROR(rd.matrix(doc["features"], "features", g.n, &k, &g.features));
      g.feature_dim = k;
    }
    if (doc.contains("ground_truth_adjacency")) {
      const auto& a = doc["ground_truth_adjacency"];
      TP_RETURN_IF_ERROR(rd.array_of(a, "ground_truth_adjacency", "rows", "rows", g.n));
      g.ground_truth_adjacency.reserve(std::size_t(g.n) * g.n);
      for (int r = 0; r < g.n; ++r) {
        const auto& row = a[std::size_t(r)];
        if (!row.is_array())
          return fail(detail, TP_ERR_PARSE, "%s: ground_truth_adjacency[%d] must be an array",
                      source.c_str(), r);
        if (int64_t(row.size()) != g.n)
          return fail(detail, TP_ERR_SIZE_MISMATCH,
                      "%s: ground_truth_adjacency[%d] has %zu entries, expected %d",
                      source.c_str(), r, row.size(), g.n);
        for (int c = 0; c < g.n; ++c) {
          const auto& v = row[std::size_t(c)];
          double x = -1;
          if (v.is_boolean()) x = v.get<bool>() ? 1 : 0;
          else if (v.is_number()) x = v.get<double>();
          if (!(x == 0 || x == 1))
            return fail(detail, TP_ERR_INVALID_ARGUMENT,
                        "%s: ground_truth_adjacency[%d][%d] = %s must be 0 or 1", source.c_str(),
                        r, c, v.dump().c_str());
          // one value per truth (-0 == 0: written as -0.0 it would not survive the binary
          // format's 0/1 bits)
          g.ground_truth_adjacency.push_back(x == 1 ? 1.f : 0.f);
        }
      }
    }
    if (doc.contains("name")) {
      if (!doc["name"].is_string())
        return fail(detail, TP_ERR_PARSE, "%s: name must be a string", source.c_str());
      g.name = doc["name"].get<std::string>();
    }
    if (doc.contains("metadata")) {
      const auto& m = doc["metadata"];
      if (!m.is_object() && !m.is_null())
        return fail(detail, TP_ERR_PARSE, "%s: metadata must be an object, got %s",
                    source.c_str(), m.type_name());
      g.metadata = m;
    }
    ErrorDetail inner;
    if (const Status s = g.validate(&inner); s != TP_OK)
      return fail(detail, s, "%s: %s", source.c_str(), inner.text);
    *out = std::move(g);
    return TP_OK;
  } catch (const std::exception& e) {
    return fail(detail, TP_ERR_PARSE, "%s: %s", source.c_str(), e.what());
  }
}

Status read_graph_json(const std::string& path, Graph* out, ErrorDetail* detail) {
  std::vector<uint8_t> bytes;
  TP_RETURN_IF_ERROR(read_file(path, &bytes, detail));
  return parse_graph_json(as_text(bytes), out, detail, path);
}

nlohmann::json graph_to_json(const Graph& g) {
  // through the text form so that numbers carry their shortest float spelling
  return nlohmann::json::parse(graph_to_json_text(g, -1));
}

std::string graph_to_json_text(const Graph& g, int indent) {
  const bool pretty = indent >= 0;
  const std::string pad = pretty ? std::string(std::size_t(indent), ' ') : std::string();
  const std::string nl = pretty ? "\n" : "";
  std::string s = "{" + nl;
  auto key = [&](const char* k) {
    s += pad;
    s += '"';
    s += k;
    s += "\": ";
  };
  auto matrix = [&](const float* v, int rows, int cols) {
    if (pretty) {
      append_matrix(s, v, rows, cols, pad);
    } else {
      s += '[';
      for (int r = 0; r < rows; ++r) {
        if (r) s += ", ";
        append_float_row(s, v + std::size_t(r) * cols, cols);
      }
      s += ']';
    }
  };
  key("format");
  s += "\"topoplan-graph\"," + nl;
  key("version");
  s += "1," + nl;
  if (!g.name.empty()) {
    key("name");
    s += nlohmann::json(g.name).dump() + "," + nl;
  }
  key("positions");
  matrix(g.positions.data(), g.n, 2);
  if (g.has_headings()) {
    s += "," + nl;
    key("headings");
    append_float_row(s, g.headings.data(), g.n);
  }
  s += "," + nl;
  key("edge_probabilities");
  matrix(g.edge_probabilities.data(), g.n, g.n);
  if (g.has_features()) {
    s += "," + nl;
    key("features");
    matrix(g.features.data(), g.n, g.feature_dim);
  }
  if (g.has_ground_truth()) {
    s += "," + nl;
    key("ground_truth_adjacency");
    s += '[' + nl;
    for (int r = 0; r < g.n; ++r) {
      s += pad + pad + '[';
      for (int c = 0; c < g.n; ++c) {
        if (c) s += ", ";
        s += g.adjacency(r, c) != 0.f ? '1' : '0';
      }
      s += ']';
      if (r + 1 < g.n) s += ',';
      s += pretty ? "\n" : " ";
    }
    s += pad + ']';
  }
  if (!g.metadata.is_null()) {
    s += "," + nl;
    key("metadata");
    s += g.metadata.dump();
  }
  s += nl + "}" + nl;
  return s;
}

Status write_graph_json(const std::string& path, const Graph& graph, ErrorDetail* detail) {
  TP_RETURN_IF_ERROR(graph.validate(detail));
  const std::string text = graph_to_json_text(graph);
  return write_file_atomically(path, text.data(), text.size(), detail);
}

// ---- binary ----

Status encode_graphs_binary(const std::vector<Graph>& graphs, std::vector<uint8_t>* out,
                            ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "encode_graphs_binary: out is null");
  if (!host_is_little_endian())
    return fail(detail, TP_ERR_UNSUPPORTED, "graph binary files need a little-endian host");
  if (graphs.size() > 0xFFFFFFFFull)
    return fail(detail, TP_ERR_SIZE_OVERFLOW, "too many graphs for one file");
  std::vector<uint8_t> body, record;
  for (std::size_t k = 0; k < graphs.size(); ++k) {
    ErrorDetail inner;
    if (const Status s = encode_record(graphs[k], &record, &inner); s != TP_OK)
      return fail(detail, s, "graph %zu: %s", k, inner.text);
    body.insert(body.end(), record.begin(), record.end());
  }
  std::vector<uint8_t> header;
  file_header(uint32_t(graphs.size()), kGraphBinaryHeaderBytes + body.size(),
              crc32(body.data(), body.size()), &header);
  header.insert(header.end(), body.begin(), body.end());
  *out = std::move(header);
  return TP_OK;
}

namespace {

struct FileHeader {
  uint32_t count = 0;
  uint64_t file_bytes = 0;
  uint32_t crc = 0;
};

// Checks the 32-byte header (`size` = bytes available, at least the real file size's lower
// bound for the magic test) against the real file size.
Status parse_file_header(const uint8_t* data, std::size_t available, uint64_t file_size,
                         FileHeader* h, ErrorDetail* detail) {
  if (!host_is_little_endian())
    return fail(detail, TP_ERR_UNSUPPORTED, "graph binary files need a little-endian host");
  if (available < 4 || std::memcmp(data, kGraphBinaryMagic, 4) != 0)
    return fail(detail, TP_ERR_BAD_MAGIC, "not a topoplan graph file (magic is not \"TPGB\")");
  if (available < kGraphBinaryHeaderBytes)
    return fail(detail, TP_ERR_FILE_TRUNCATED, "file of %llu bytes is shorter than its %u-byte header",
                (unsigned long long)file_size, kGraphBinaryHeaderBytes);
  const uint16_t major = get_u16(data + 4), minor = get_u16(data + 6);
  if (major != kGraphBinaryVersionMajor)
    return fail(detail, TP_ERR_BAD_VERSION, "graph file version %u.%u (this reader knows %u.x)",
                major, minor, kGraphBinaryVersionMajor);
  if (get_u32(data + 8) != kGraphBinaryHeaderBytes)
    return fail(detail, TP_ERR_BAD_HEADER, "header_bytes is %u, expected %u", get_u32(data + 8),
                kGraphBinaryHeaderBytes);
  h->count = get_u32(data + 12);
  h->file_bytes = get_u64(data + 16);
  h->crc = get_u32(data + 24);
  if (get_u32(data + 28) != 0)
    return fail(detail, TP_ERR_BAD_HEADER, "header flags are 0x%x, expected 0", get_u32(data + 28));
  if (h->file_bytes > file_size)
    return fail(detail, TP_ERR_FILE_TRUNCATED, "file is %llu bytes, header says %llu",
                (unsigned long long)file_size, (unsigned long long)h->file_bytes);
  if (h->file_bytes < file_size)
    return fail(detail, TP_ERR_BAD_HEADER, "file is %llu bytes, header says %llu (trailing bytes)",
                (unsigned long long)file_size, (unsigned long long)h->file_bytes);
  // each record holds at least its header, so count is bounded by the size before reserving
  if (uint64_t(h->count) * kRecordHeaderBytes > file_size - kGraphBinaryHeaderBytes)
    return fail(detail, TP_ERR_FILE_TRUNCATED, "%u graphs cannot fit in %llu bytes", h->count,
                (unsigned long long)file_size);
  return TP_OK;
}

// Checks a record header (24 bytes at r, `left` bytes remain in the file) and returns the
// record's total size.
Status parse_record_header(const uint8_t* r, uint64_t left, uint32_t k, uint32_t* record_bytes,
                           ErrorDetail* detail) {
  if (left < kRecordHeaderBytes)
    return fail(detail, TP_ERR_FILE_TRUNCATED, "graph %u: record header past the end", k);
  const uint32_t rec_bytes = get_u32(r), n = get_u32(r + 4), dim = get_u32(r + 8),
                 flags = get_u32(r + 12), name_bytes = get_u32(r + 16), meta_bytes = get_u32(r + 20);
  if (flags & ~(kFlagHeadings | kFlagFeatures | kFlagGroundTruth))
    return fail(detail, TP_ERR_BAD_HEADER, "graph %u: unknown flags 0x%x", k, flags);
  if (n < 1 || n > uint32_t(kGraphMaxNodes))
    return fail(detail, TP_ERR_BAD_HEADER, "graph %u: %u nodes (1..%d allowed)", k, n, kGraphMaxNodes);
  if (dim > uint32_t(kGraphMaxFeatureDim) || ((flags & kFlagFeatures) != 0) != (dim > 0))
    return fail(detail, TP_ERR_BAD_HEADER, "graph %u: feature_dim %u inconsistent with flags", k, dim);
  const uint64_t expect = record_size(n, dim, flags, name_bytes, meta_bytes);
  if (expect > 0xFFFFFFFFull)
    return fail(detail, TP_ERR_SIZE_OVERFLOW, "graph %u: record size overflows", k);
  if (rec_bytes != expect)
    return fail(detail, TP_ERR_BAD_HEADER, "graph %u: record_bytes %u, its contents need %llu", k,
                rec_bytes, (unsigned long long)expect);
  if (rec_bytes > left)
    return fail(detail, TP_ERR_FILE_TRUNCATED, "graph %u: record of %u bytes past the end", k, rec_bytes);
  *record_bytes = rec_bytes;
  return TP_OK;
}

// Decodes one whole record whose header parse_record_header accepted.
Status decode_record(const uint8_t* r, uint32_t k, Graph* out, ErrorDetail* detail) {
  const uint32_t n = get_u32(r + 4), dim = get_u32(r + 8), flags = get_u32(r + 12),
                 name_bytes = get_u32(r + 16), meta_bytes = get_u32(r + 20);
  Graph g;
  g.n = int(n);
  g.feature_dim = int(dim);
  const uint8_t* p = r + kRecordHeaderBytes;
  g.name.assign(reinterpret_cast<const char*>(p), name_bytes);
  if (meta_bytes > 0) {
    const std::string meta(reinterpret_cast<const char*>(p + name_bytes), meta_bytes);
    g.metadata = nlohmann::json::parse(meta, nullptr, /*allow_exceptions=*/false);
    if (g.metadata.is_discarded() || !g.metadata.is_object())
      return fail(detail, TP_ERR_PARSE, "graph %u: metadata is not a JSON object", k);
  }
  p += round4(uint64_t(name_bytes) + meta_bytes);
  auto take = [&p](std::vector<float>& v, std::size_t count_floats) {
    v.resize(count_floats);
    if (count_floats) std::memcpy(v.data(), p, count_floats * 4);
    p += count_floats * 4;
  };
  take(g.positions, std::size_t(2) * n);
  if (flags & kFlagHeadings) take(g.headings, n);
  take(g.edge_probabilities, std::size_t(n) * n);
  if (flags & kFlagFeatures) take(g.features, std::size_t(n) * dim);
  if (flags & kFlagGroundTruth) {
    g.ground_truth_adjacency.resize(std::size_t(n) * n);
    for (std::size_t q = 0; q < std::size_t(n) * n; ++q) {
      if (p[q] > 1)
        return fail(detail, TP_ERR_INVALID_ARGUMENT,
                    "graph %u: ground_truth_adjacency[%zu][%zu] = %u is not 0 or 1", k, q / n, q % n,
                    unsigned(p[q]));
      g.ground_truth_adjacency[q] = float(p[q]);
    }
  }
  ErrorDetail inner;
  if (const Status s = g.validate(&inner); s != TP_OK) return fail(detail, s, "graph %u: %s", k, inner.text);
  *out = std::move(g);
  return TP_OK;
}

}  // namespace

Status decode_graphs_binary(const uint8_t* data, std::size_t size, std::vector<Graph>* out,
                            ErrorDetail* detail) {
  if (out == nullptr || (data == nullptr && size > 0))
    return fail(detail, TP_ERR_NULL_ARGUMENT, "decode_graphs_binary: null argument");
  FileHeader h;
  TP_RETURN_IF_ERROR(parse_file_header(data, size, size, &h, detail));
  const uint32_t actual_crc = crc32(data + kGraphBinaryHeaderBytes, size - kGraphBinaryHeaderBytes);
  if (actual_crc != h.crc)
    return fail(detail, TP_ERR_BAD_CHECKSUM, "CRC-32 is 0x%08x, header says 0x%08x", actual_crc, h.crc);
  std::vector<Graph> graphs;
  graphs.reserve(h.count);
  std::size_t at = kGraphBinaryHeaderBytes;
  for (uint32_t k = 0; k < h.count; ++k) {
    uint32_t rec_bytes = 0;
    TP_RETURN_IF_ERROR(parse_record_header(data + at, size - at, k, &rec_bytes, detail));
    Graph g;
    TP_RETURN_IF_ERROR(decode_record(data + at, k, &g, detail));
    graphs.push_back(std::move(g));
    at += rec_bytes;
  }
  if (at != size)
    return fail(detail, TP_ERR_BAD_HEADER, "%zu bytes after the last of %u graphs", size - at, h.count);
  *out = std::move(graphs);
  return TP_OK;
}

// ---- streaming reader ----

GraphFileReader::~GraphFileReader() {
  if (file_ != nullptr) std::fclose(file_);
}

Status GraphFileReader::open(const std::string& path, ErrorDetail* detail) {
  if (file_ != nullptr) return fail(detail, TP_ERR_INVALID_ARGUMENT, "reader already open");
  std::FILE* f = nullptr;
  uint64_t end = 0;
  TP_RETURN_IF_ERROR(open_for_streaming(path, &f, &end, detail));
  auto bail = [&](Status s, const char* text) {
    std::fclose(f);
    return fail(detail, s, "%s: %s", path.c_str(), text);
  };
  uint8_t head[kGraphBinaryHeaderBytes];
  const std::size_t got = std::fread(head, 1, sizeof head, f);
  FileHeader h;
  ErrorDetail inner;
  if (const Status s = parse_file_header(head, got, end, &h, &inner); s != TP_OK)
    return bail(s, inner.text);
  // the CRC covers every record: one streaming pass now, so that next() never returns data
  // from a corrupt file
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
    std::snprintf(text, sizeof text, "CRC-32 is 0x%08x, header says 0x%08x", crc, h.crc);
    return bail(TP_ERR_BAD_CHECKSUM, text);
  }
  if (std::fseek(f, long(kGraphBinaryHeaderBytes), SEEK_SET) != 0) return bail(TP_ERR_IO, "cannot seek");
  file_ = f;
  path_ = path;
  count_ = h.count;
  index_ = 0;
  offset_ = kGraphBinaryHeaderBytes;
  file_bytes_ = h.file_bytes;
  return TP_OK;
}

Status GraphFileReader::next(Graph* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "GraphFileReader::next: out is null");
  if (file_ == nullptr) return fail(detail, TP_ERR_INVALID_ARGUMENT, "reader not open");
  if (index_ >= count_) return fail(detail, TP_ERR_OUT_OF_RANGE, "all %u graphs have been read", count_);
  uint8_t head[kRecordHeaderBytes];
  const uint64_t left = file_bytes_ - offset_;
  ErrorDetail inner;
  const std::size_t got = std::fread(head, 1, sizeof head, file_);
  uint32_t rec_bytes = 0;
  if (const Status s = parse_record_header(head, got < sizeof head ? got : left, index_, &rec_bytes, &inner);
      s != TP_OK)
    return fail(detail, s, "%s: %s", path_.c_str(), inner.text);
  buffer_.resize(rec_bytes);
  std::memcpy(buffer_.data(), head, sizeof head);
  if (std::fread(buffer_.data() + sizeof head, 1, rec_bytes - sizeof head, file_) != rec_bytes - sizeof head)
    return fail(detail, TP_ERR_IO, "%s: graph %u: short read", path_.c_str(), index_);
  if (const Status s = decode_record(buffer_.data(), index_, out, &inner); s != TP_OK)
    return fail(detail, s, "%s: %s", path_.c_str(), inner.text);
  offset_ += rec_bytes;
  ++index_;
  if (index_ == count_ && offset_ != file_bytes_)
    return fail(detail, TP_ERR_BAD_HEADER, "%s: %llu bytes after the last of %u graphs", path_.c_str(),
                (unsigned long long)(file_bytes_ - offset_), count_);
  return TP_OK;
}

Status write_graphs_binary(const std::string& path, const std::vector<Graph>& graphs,
                           ErrorDetail* detail) {
  std::vector<uint8_t> bytes;
  TP_RETURN_IF_ERROR(encode_graphs_binary(graphs, &bytes, detail));
  return write_file_atomically(path, bytes.data(), bytes.size(), detail);
}

Status read_graphs_binary(const std::string& path, std::vector<Graph>* out, ErrorDetail* detail) {
  std::vector<uint8_t> bytes;
  TP_RETURN_IF_ERROR(read_file(path, &bytes, detail));
  ErrorDetail inner;
  if (const Status s = decode_graphs_binary(bytes.data(), bytes.size(), out, &inner); s != TP_OK)
    return fail(detail, s, "%s: %s", path.c_str(), inner.text);
  return TP_OK;
}

// ---- streaming writer ----

Status GraphFileWriter::open(const std::string& path, ErrorDetail* detail) {
  if (file_.is_open()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "writer already open");
  if (!host_is_little_endian())
    return fail(detail, TP_ERR_UNSUPPORTED, "graph binary files need a little-endian host");
  std::vector<uint8_t> header;
  file_header(0, 0, 0, &header);  // rewritten by close()
  TP_RETURN_IF_ERROR(file_.open(path, detail));
  TP_RETURN_IF_ERROR(file_.write(header.data(), header.size(), detail));
  count_ = 0;
  crc_ = 0;
  return TP_OK;
}

Status GraphFileWriter::append(const Graph& graph, ErrorDetail* detail) {
  if (!file_.is_open()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "writer not open");
  if (count_ == 0xFFFFFFFFu) return fail(detail, TP_ERR_CAPACITY, "too many graphs for one file");
  std::vector<uint8_t> record;
  ErrorDetail inner;
  if (const Status s = encode_record(graph, &record, &inner); s != TP_OK)
    return fail(detail, s, "graph %u: %s", count_, inner.text);
  TP_RETURN_IF_ERROR(file_.write(record.data(), record.size(), detail));
  crc_ = crc32_update(crc_, record.data(), record.size());
  ++count_;
  return TP_OK;
}

Status GraphFileWriter::close(ErrorDetail* detail) {
  if (!file_.is_open()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "writer not open");
  std::vector<uint8_t> header;
  file_header(count_, file_.size(), crc_, &header);
  TP_RETURN_IF_ERROR(file_.write_at(0, header.data(), header.size(), detail));
  return file_.commit(detail);
}

// ---- either form ----

Status read_graphs(const std::string& path, std::vector<Graph>* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "read_graphs: out is null");
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    std::vector<std::string> files;
    for (const auto& entry : std::filesystem::directory_iterator(path, ec)) {
      const std::string ext = entry.path().extension().string();
      if (entry.is_regular_file() && (ext == ".json" || ext == ".tpg"))
        files.push_back(entry.path().string());
    }
    if (ec) return fail(detail, TP_ERR_IO, "cannot list %s: %s", path.c_str(), ec.message().c_str());
    std::sort(files.begin(), files.end());
    std::vector<Graph> all;
    for (const auto& f : files) {
      std::vector<Graph> part;
      TP_RETURN_IF_ERROR(read_graphs(f, &part, detail));
      for (auto& g : part) all.push_back(std::move(g));
    }
    *out = std::move(all);
    return TP_OK;
  }
  std::vector<uint8_t> bytes;
  TP_RETURN_IF_ERROR(read_file(path, &bytes, detail));
  if (bytes.size() >= 4 && std::memcmp(bytes.data(), kGraphBinaryMagic, 4) == 0) {
    ErrorDetail inner;
    if (const Status s = decode_graphs_binary(bytes.data(), bytes.size(), out, &inner); s != TP_OK)
      return fail(detail, s, "%s: %s", path.c_str(), inner.text);
    return TP_OK;
  }
  Graph g;
  TP_RETURN_IF_ERROR(parse_graph_json(as_text(bytes), &g, detail, path));
  out->clear();
  out->push_back(std::move(g));
  return TP_OK;
}

}  // namespace tp::data
