// Exploration data sets: what `topoplan gen-data` writes and `topoplan train-link` reads (format:
// docs/exploration-data.md). One record per world: the nodes an exploration kept (N <= 32, eq. 7),
// each with its pose and its RGB-D observation, a target view near each node (for retrieval),
// E* (2D line of sight within a range), and the sampled f_link pairs. D is not stored: it is the
// Euclidean distance between node positions, as in graph files (docs/graph-format.md).
//
// Binary form "TPXD": a header with the settings every record shares (image size, E* range,
// camera), then the records, a CRC-32 over them. Observations are stored as the renderer makes
// them (8-bit RGB, float depth), so that unpack_observation() gives exactly the floats the
// runtime reads (Renderer::pack_observation, the C API's observation layout).
// Every reader validates strictly, with one status per defect; no exception escapes.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "data/graph.h"
#include "topoplan/core/error.h"
#include "topoplan/core/file_io.h"

namespace tp::data {

constexpr char kExplorationMagic[4] = {'T', 'P', 'X', 'D'};
constexpr uint16_t kExplorationVersionMajor = 1;
constexpr uint16_t kExplorationVersionMinor = 0;
constexpr uint32_t kExplorationHeaderBytes = 64;
constexpr int kExplorationMaxNodes = 256;
constexpr int kExplorationMaxImage = 512;

// Why a pair was sampled (and what its label is): positives see each other within range,
// negatives do not. Stored as a byte; the label is 1 exactly for the first two kinds.
enum class PairKind : uint8_t {
  Clear = 0,     // positive: line of sight over free cells only
  OverLow = 1,   // positive: the sight line passes over a low obstacle (bed, table, sofa)
  Wall = 2,      // negative within range: a wall or a tall obstacle blocks the line
  NearMiss = 3,  // hard negative within range: blocked, but a sideways bend of the line's middle
                 // of at most 0.5 m would see through (the line grazes a door jamb or a wall end)
  Far = 4,       // negative: beyond the range of E*
};
constexpr int kPairKindCount = 5;
const char* pair_kind_name(PairKind kind);
inline bool pair_kind_positive(PairKind kind) { return kind == PairKind::Clear || kind == PairKind::OverLow; }

struct LinkPair {
  uint16_t i = 0, j = 0;  // node indices; f_link reads (o_i, o_j, pose of j seen from i)
  PairKind kind = PairKind::Clear;
  bool positive() const { return pair_kind_positive(kind); }
};

// Settings every record of a file shares (the file header).
struct ExplorationHeader {
  int image_width = 64, image_height = 64;  // observation size
  int max_nodes = 32;                        // N of the exploration (capacity of the map)
  float los_range_m = 4.0f;                  // E*: line of sight and closer than this
  float hfov_deg = 90.0f;                    // camera
  float camera_height_m = 1.25f;
  bool operator==(const ExplorationHeader& o) const;
  bool operator!=(const ExplorationHeader& o) const { return !(*this == o); }
};

struct ExplorationWorld {
  uint32_t index = 0;       // the world's index in its data set (over all splits)
  uint64_t seed = 0;        // the world's seed (generated apartment; floor plans: textures, start)
  uint64_t world_hash = 0;  // sim::World::hash(): equal worlds hash equal
  std::string source;       // the floor plan file as given; empty for a generated apartment
  float coverage = 0.f;     // fraction of the free region the exploration saw
  uint32_t candidates = 0;  // nodes dropped along the walk (kept or replaced)
  uint32_t steps = 0;       // actions of the walk
  int n = 0;                // nodes
  std::vector<float> poses;          // n x 3: x, y (metres), heading (radians)
  std::vector<uint8_t> los;          // n x n E*, 0/1, symmetric, diagonal 0
  std::vector<float> target_poses;   // t x 3: the target views' camera poses
  std::vector<uint16_t> target_node; // t: the node each target view shows
  std::vector<LinkPair> pairs;
  // (n + t) observations, nodes first then target views, as rendered: H x W x 3 bytes (RGB) and
  // H x W floats (depth in metres, 0 where nothing was hit)
  std::vector<uint8_t> rgb;
  std::vector<float> depth;

  int targets() const { return int(target_node.size()); }
  int views() const { return n + targets(); }
  bool edge(int i, int j) const { return los[std::size_t(i) * n + j] != 0; }
  // Checks sizes and values against `header`: TP_ERR_SIZE_MISMATCH, TP_ERR_INVALID_ARGUMENT
  // (counts, E* not 0/1, not symmetric, diagonal set, a pair's label disagreeing with E*),
  // TP_ERR_OUT_OF_RANGE (a node index), TP_ERR_NOT_FINITE.
  Status validate(const ExplorationHeader& header, ErrorDetail* detail) const;
  bool operator==(const ExplorationWorld& o) const;
};

// Observation `view` (node k, or target view n + k) in the runtime's layout: 4 x H x W floats,
// CHW, RGB in [0, 1], depth in metres (tp::pack_rgbd_observation). `out` holds 4 * H * W floats.
void unpack_observation(const ExplorationWorld& world, const ExplorationHeader& header, int view, float* out);
// The world's graph for planners and graph files: positions, headings, E* and D; E given by the
// caller (n x n, nullptr: E = E*).
Graph exploration_graph(const ExplorationWorld& world, const float* probabilities = nullptr);

// ---- binary files ----------------------------------------------------------------------------

// One record, validated first. TP_ERR_SIZE_OVERFLOW when it would not fit a record.
Status encode_exploration_world(const ExplorationHeader& header, const ExplorationWorld& world,
                                std::vector<uint8_t>* out, ErrorDetail* detail);

// Streams records into a file that appears only on a successful close() (tp::AtomicFile).
// Records must come in increasing world index. A refused append writes nothing.
class ExplorationFileWriter {
 public:
  Status open(const std::string& path, const ExplorationHeader& header, ErrorDetail* detail);
  Status append(const ExplorationWorld& world, ErrorDetail* detail);
  // An encoded record (from ExplorationFileReader::next_record), copied as is after its checks.
  Status append_record(const std::vector<uint8_t>& record, ErrorDetail* detail);
  Status close(ErrorDetail* detail);
  uint32_t count() const { return count_; }

 private:
  Status append_checked(const uint8_t* record, std::size_t size, uint32_t index, ErrorDetail* detail);
  AtomicFile file_;
  ExplorationHeader header_;
  uint32_t count_ = 0, crc_ = 0;
  int64_t last_index_ = -1;
};

// Reads a file one record at a time. open() checks the header and the CRC of the whole file in
// one streaming pass; next() decodes and validates the next record. Statuses: TP_ERR_IO,
// TP_ERR_BAD_MAGIC, TP_ERR_BAD_VERSION, TP_ERR_BAD_HEADER (header size, flags, reserved bytes,
// settings out of range, record sizes, bytes after the last record, world indices not
// increasing), TP_ERR_FILE_TRUNCATED, TP_ERR_BAD_CHECKSUM, then the value errors of
// ExplorationWorld::validate; TP_ERR_OUT_OF_RANGE after the last record.
class ExplorationFileReader {
 public:
  ExplorationFileReader() = default;
  ~ExplorationFileReader();
  ExplorationFileReader(const ExplorationFileReader&) = delete;
  ExplorationFileReader& operator=(const ExplorationFileReader&) = delete;

  Status open(const std::string& path, ErrorDetail* detail);
  Status next(ExplorationWorld* out, ErrorDetail* detail);
  // The next record's bytes, validated as next() does (for merging files without re-encoding).
  Status next_record(std::vector<uint8_t>* record, uint32_t* world_index, ErrorDetail* detail);
  const ExplorationHeader& header() const { return header_; }
  uint32_t count() const { return count_; }
  bool done() const { return index_ >= count_; }

 private:
  std::string path_;
  std::FILE* file_ = nullptr;
  ExplorationHeader header_;
  uint32_t count_ = 0, index_ = 0;
  uint64_t offset_ = 0, file_bytes_ = 0;
  int64_t last_index_ = -1;
  std::vector<uint8_t> buffer_;
};

// Decodes a whole buffer (tests, fuzzing): the reader's checks, in memory.
Status decode_exploration_file(const uint8_t* data, std::size_t size, ExplorationHeader* header,
                               std::vector<ExplorationWorld>* worlds, ErrorDetail* detail);
// Writes / reads a whole file.
Status write_exploration_file(const std::string& path, const ExplorationHeader& header,
                              const std::vector<ExplorationWorld>& worlds, ErrorDetail* detail);
// Reads every record (max_worlds >= 0: the first max_worlds only). `out` only written on success.
Status read_exploration_file(const std::string& path, ExplorationHeader* header,
                             std::vector<ExplorationWorld>* worlds, ErrorDetail* detail, int max_worlds = -1);

}  // namespace tp::data
