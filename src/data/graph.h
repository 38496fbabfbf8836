// Graph files: the uncertain graphs that `topoplan plan`, the dataset generator, the trainer and
// the evaluator exchange. Two encodings of one in-memory type (format: docs/graph-format.md):
//   - JSON, one graph per file, for hand-made and inspected graphs;
//   - a compact binary form ("TPGB"), many graphs per file with a header and a CRC-32, for sets.
// Offline library (nlohmann_json); the runtime never includes this header.
// Every reader validates strictly and names the field (and line, for syntax errors) that is
// wrong; no exception escapes these functions.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "topoplan/core/error.h"
#include "topoplan/core/file_io.h"

namespace tp::data {

struct Graph {
  int n = 0;                               // number of nodes (>= 1 when valid)
  std::vector<float> positions;            // n x 2, metres: x0, y0, x1, y1, ...
  std::vector<float> headings;             // n radians, or empty
  std::vector<float> edge_probabilities;   // n x n row-major, E[i][j] = P(edge i -> j) in [0, 1]
  int feature_dim = 0;                     // K; 0 = no features
  std::vector<float> features;             // n x K row-major, or empty
  std::vector<float> ground_truth_adjacency;  // n x n of 0/1, or empty (E*)
  std::string name;                        // optional
  nlohmann::json metadata;                 // optional: null or a JSON object (seed, split, ...)

  // An empty graph of n nodes: positions 0, E = 0, no optional parts.
  static Graph zeros(int n);

  bool has_headings() const { return !headings.empty(); }
  bool has_features() const { return feature_dim > 0; }
  bool has_ground_truth() const { return !ground_truth_adjacency.empty(); }

  float x(int i) const { return positions[std::size_t(2) * i]; }
  float y(int i) const { return positions[std::size_t(2) * i + 1]; }
  float probability(int i, int j) const { return edge_probabilities[std::size_t(i) * n + j]; }
  float adjacency(int i, int j) const { return ground_truth_adjacency[std::size_t(i) * n + j]; }
  const float* feature(int i) const { return features.data() + std::size_t(i) * feature_dim; }
  // Euclidean distance between the positions of i and j (D of the paper).
  float distance(int i, int j) const;
  // The full n x n distance matrix D, row-major.
  std::vector<float> distances() const;

  // Checks sizes and values: n >= 1, every vector of its size, finite numbers, E in [0, 1],
  // adjacency exactly 0 or 1, metadata null or an object. TP_OK or the first problem found.
  Status validate(ErrorDetail* detail) const;

  bool operator==(const Graph& other) const;
  bool operator!=(const Graph& other) const { return !(*this == other); }
};

// ---- JSON ---------------------------------------------------------------------------------
// Parses one graph from JSON text. `source` names the input in error messages (a path).
// TP_ERR_PARSE (syntax, with line and column; wrong types; unknown keys), TP_ERR_SIZE_MISMATCH
// (row lengths, non-square), TP_ERR_NOT_FINITE, TP_ERR_PROBABILITY_RANGE, TP_ERR_INVALID_ARGUMENT.
// `out` is only written on success.
Status parse_graph_json(std::string_view text, Graph* out, ErrorDetail* detail, const std::string& source = "<json>");
Status read_graph_json(const std::string& path, Graph* out, ErrorDetail* detail);
// JSON text of a valid graph (indent < 0: one line). Floats are written so they read back
// bit-identical.
std::string graph_to_json_text(const Graph& graph, int indent = 1);
nlohmann::json graph_to_json(const Graph& graph);
// Validates, then writes atomically (write_file_atomically).
Status write_graph_json(const std::string& path, const Graph& graph, ErrorDetail* detail);

// ---- binary (many graphs per file) -----------------------------------------------------------
constexpr char kGraphBinaryMagic[4] = {'T', 'P', 'G', 'B'};
constexpr uint16_t kGraphBinaryVersionMajor = 1;
constexpr uint16_t kGraphBinaryVersionMinor = 0;
constexpr uint32_t kGraphBinaryHeaderBytes = 32;
constexpr int kGraphMaxNodes = 4096;      // n * n must stay small; far above any planner's N
constexpr int kGraphMaxFeatureDim = 65536;

// Serialises graphs (each validated) into one buffer.
Status encode_graphs_binary(const std::vector<Graph>& graphs, std::vector<uint8_t>* out,
                            ErrorDetail* detail);
// Parses a whole buffer: TP_ERR_BAD_MAGIC, TP_ERR_BAD_VERSION, TP_ERR_BAD_HEADER,
// TP_ERR_FILE_TRUNCATED, TP_ERR_BAD_CHECKSUM, TP_ERR_SIZE_OVERFLOW, then the value checks of
// Graph::validate. `out` is only written on success.
Status decode_graphs_binary(const uint8_t* data, std::size_t size, std::vector<Graph>* out,
                            ErrorDetail* detail);
Status write_graphs_binary(const std::string& path, const std::vector<Graph>& graphs,
                           ErrorDetail* detail);
Status read_graphs_binary(const std::string& path, std::vector<Graph>* out, ErrorDetail* detail);

// Streams graphs into a binary file without keeping them in memory: open, append..., close.
// The file appears only on a successful close() (tp::AtomicFile: temporary, fsync, rename);
// destroying an unclosed writer, or a failed write, removes the temporary. An append refused
// for an invalid graph writes nothing and leaves the writer usable.
class GraphFileWriter {
 public:
  Status open(const std::string& path, ErrorDetail* detail);
  Status append(const Graph& graph, ErrorDetail* detail);
  Status close(ErrorDetail* detail);
  uint32_t count() const { return count_; }

 private:
  AtomicFile file_;
  uint32_t count_ = 0;
  uint32_t crc_ = 0;
};

// Reads a binary file one graph at a time (data sets larger than memory): open() checks the
// header and the CRC of the whole file in one streaming pass; next() decodes the next record
// with the same checks as decode_graphs_binary. TP_ERR_OUT_OF_RANGE after the last graph.
class GraphFileReader {
 public:
  GraphFileReader() = default;
  ~GraphFileReader();
  GraphFileReader(const GraphFileReader&) = delete;
  GraphFileReader& operator=(const GraphFileReader&) = delete;

  Status open(const std::string& path, ErrorDetail* detail);
  Status next(Graph* out, ErrorDetail* detail);
  uint32_t count() const { return count_; }
  uint32_t index() const { return index_; }  // graphs read so far
  bool done() const { return index_ >= count_; }

 private:
  std::string path_;
  std::FILE* file_ = nullptr;
  uint32_t count_ = 0, index_ = 0;
  uint64_t offset_ = 0, file_bytes_ = 0;
  std::vector<uint8_t> buffer_;
};

// ---- either form -------------------------------------------------------------------------
// Reads graphs from a JSON file (one graph), a binary file (detected by its magic, any name),
// or a directory (every *.json and *.tpg inside, in name order).
Status read_graphs(const std::string& path, std::vector<Graph>* out, ErrorDetail* detail);

}  // namespace tp::data
