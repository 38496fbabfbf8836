// Exploration data set files (TPXD): round trips, streaming, every truncation, and one
// handcrafted bad file per way a file can be wrong, each with its own status.
#include "data/exploration_set.h"

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>

#include <gtest/gtest.h>

#include "common/temp_files.h"
#include "topoplan/core/crc32.h"
#include "topoplan/models/observation.h"

namespace tp::data {
namespace {

ExplorationHeader small_header() {
  ExplorationHeader h;
  h.image_width = 8;
  h.image_height = 6;
  h.max_nodes = 4;
  h.los_range_m = 4.0f;
  return h;
}

// Three nodes: 0 and 1 see each other, 2 sees nobody; one target view per node.
ExplorationWorld small_world(uint32_t index, const ExplorationHeader& h) {
  ExplorationWorld w;
  w.index = index;
  w.seed = 1000 + index;
  w.world_hash = 0xabcdef00ULL + index;
  w.source = index % 2 ? "plans/flat.txt" : "";
  w.coverage = 0.75f;
  w.candidates = 9;
  w.steps = 300;
  w.n = 3;
  w.poses = {0.f, 0.f, 0.1f, 1.f, 0.5f, -1.f, 3.f, 2.f, 2.f};
  w.los = {0, 1, 0, 1, 0, 0, 0, 0, 0};
  w.target_poses = {0.1f, 0.f, 0.2f, 1.f, 0.6f, -0.9f, 3.1f, 2.f, 2.1f};
  w.target_node = {0, 1, 2};
  w.pairs = {{0, 1, PairKind::Clear}, {2, 0, PairKind::Wall}, {1, 2, PairKind::Far}};
  const std::size_t px = std::size_t(h.image_width) * h.image_height, views = 6;
  w.rgb.resize(views * px * 3);
  w.depth.resize(views * px);
  for (std::size_t k = 0; k < w.rgb.size(); ++k) w.rgb[k] = uint8_t(k * 7 + index);
  for (std::size_t k = 0; k < w.depth.size(); ++k) w.depth[k] = 0.01f * float(k % 300);
  return w;
}

std::vector<uint8_t> encode_file(const ExplorationHeader& h, const std::vector<ExplorationWorld>& worlds) {
  const std::string dir = test::fresh_dir("exploration_set", "encode");
  EXPECT_EQ(write_exploration_file(dir + "/f.tpx", h, worlds, nullptr), TP_OK);
  std::vector<uint8_t> bytes;
  EXPECT_EQ(read_file(dir + "/f.tpx", &bytes, nullptr), TP_OK);
  return bytes;
}

void put_u32(std::vector<uint8_t>& b, std::size_t at, uint32_t v) {
  for (int k = 0; k < 4; ++k) b[at + k] = uint8_t(v >> (8 * k));
}
void put_f32(std::vector<uint8_t>& b, std::size_t at, float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  put_u32(b, at, u);
}
// recomputes the header's CRC so that the checks after it are reached
void fix_crc(std::vector<uint8_t>& b) { put_u32(b, 24, crc32(b.data() + 64, b.size() - 64)); }

Status decode(const std::vector<uint8_t>& b, std::string* text = nullptr) {
  ErrorDetail d;
  std::vector<ExplorationWorld> worlds;
  ExplorationHeader h;
  const Status s = decode_exploration_file(b.data(), b.size(), &h, &worlds, &d);
  if (text) *text = d.text;
  return s;
}

TEST(ExplorationSet, RoundTripStreamingAndGraph) {
  const ExplorationHeader h = small_header();
  const std::vector<ExplorationWorld> worlds = {small_world(2, h), small_world(5, h)};
  const std::string dir = test::fresh_dir("exploration_set", "roundtrip");
  ErrorDetail d;
  ASSERT_EQ(write_exploration_file(dir + "/a.tpx", h, worlds, &d), TP_OK) << d.text;
  EXPECT_TRUE(test::temporaries(dir).empty());
  ExplorationHeader h2;
  std::vector<ExplorationWorld> back;
  ASSERT_EQ(read_exploration_file(dir + "/a.tpx", &h2, &back, &d), TP_OK) << d.text;
  EXPECT_EQ(h2, h);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_TRUE(back[0] == worlds[0]);
  EXPECT_TRUE(back[1] == worlds[1]);
  // a copy record by record gives the same bytes
  ExplorationFileReader reader;
  ASSERT_EQ(reader.open(dir + "/a.tpx", &d), TP_OK) << d.text;
  ExplorationFileWriter writer;
  ASSERT_EQ(writer.open(dir + "/b.tpx", reader.header(), &d), TP_OK);
  std::vector<uint8_t> record;
  uint32_t index = 0;
  while (!reader.done()) {
    ASSERT_EQ(reader.next_record(&record, &index, &d), TP_OK) << d.text;
    ASSERT_EQ(writer.append_record(record, &d), TP_OK) << d.text;
  }
  EXPECT_EQ(index, 5u);
  ASSERT_EQ(writer.close(&d), TP_OK);
  std::vector<uint8_t> a, b;
  ASSERT_EQ(read_file(dir + "/a.tpx", &a, nullptr), TP_OK);
  ASSERT_EQ(read_file(dir + "/b.tpx", &b, nullptr), TP_OK);
  EXPECT_EQ(a, b);
  // only the first world
  ASSERT_EQ(read_exploration_file(dir + "/a.tpx", nullptr, &back, &d, 1), TP_OK);
  EXPECT_EQ(back.size(), 1u);
  // the observation as the runtime reads it, and the graph
  std::vector<float> obs(4 * 48), expect(4 * 48);
  unpack_observation(worlds[0], h, 4, obs.data());
  pack_rgbd_observation(worlds[0].rgb.data() + 4 * 48 * 3, worlds[0].depth.data() + 4 * 48, 8, 6, expect.data());
  EXPECT_EQ(obs, expect);
  EXPECT_EQ(obs[0], float(worlds[0].rgb[4 * 48 * 3]) * (1.0f / 255.0f));
  const Graph g = exploration_graph(worlds[0]);
  ASSERT_EQ(g.validate(&d), TP_OK) << d.text;
  EXPECT_EQ(g.adjacency(0, 1), 1.f);
  EXPECT_EQ(g.adjacency(0, 2), 0.f);
  EXPECT_EQ(g.probability(1, 0), 1.f);
  EXPECT_EQ(g.headings[2], 2.f);
}

TEST(ExplorationSet, EmptyFileAndWriterRules) {
  const ExplorationHeader h = small_header();
  const std::vector<uint8_t> empty = encode_file(h, {});
  EXPECT_EQ(empty.size(), 64u);
  EXPECT_EQ(decode(empty), TP_OK);
  // worlds in increasing index only; an invalid world writes nothing
  const std::string dir = test::fresh_dir("exploration_set", "rules");
  ExplorationFileWriter w;
  ASSERT_EQ(w.open(dir + "/x.tpx", h, nullptr), TP_OK);
  ASSERT_EQ(w.append(small_world(3, h), nullptr), TP_OK);
  EXPECT_EQ(w.append(small_world(3, h), nullptr), TP_ERR_INVALID_ARGUMENT);
  ExplorationWorld bad = small_world(4, h);
  bad.los[1] = 0;  // not symmetric
  EXPECT_EQ(w.append(bad, nullptr), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(w.count(), 1u);
  ASSERT_EQ(w.append(small_world(4, h), nullptr), TP_OK);
  ASSERT_EQ(w.close(nullptr), TP_OK);
  std::vector<ExplorationWorld> back;
  ASSERT_EQ(read_exploration_file(dir + "/x.tpx", nullptr, &back, nullptr), TP_OK);
  EXPECT_EQ(back.size(), 2u);
}

TEST(ExplorationSet, EveryTruncationIsAnError) {
  const ExplorationHeader h = small_header();
  const std::vector<uint8_t> b = encode_file(h, {small_world(0, h), small_world(1, h)});
  for (std::size_t n = 0; n < b.size(); n += (n < 200 ? 1 : 97)) {
    std::vector<uint8_t> cut(b.begin(), b.begin() + std::ptrdiff_t(n));
    EXPECT_NE(decode(cut), TP_OK) << n;
  }
  // the header kept, the records cut: truncated
  std::vector<uint8_t> cut(b.begin(), b.end() - 10);
  EXPECT_EQ(decode(cut), TP_ERR_FILE_TRUNCATED);
}

struct BadCase {
  const char* name;
  Status status;
  std::function<void(std::vector<uint8_t>&)> edit;
};

TEST(ExplorationSet, HandcraftedBadFiles) {
  const ExplorationHeader h = small_header();
  const std::vector<uint8_t> good = encode_file(h, {small_world(0, h), small_world(1, h)});
  ASSERT_EQ(decode(good), TP_OK);
  // offsets in the first record (after the 64-byte header): record header 56 bytes, no source
  // name (world 0), poses 36, E* 9 + 3 padding, target poses 36, target nodes 6 + 2, pairs 3 x 8
  const std::size_t rec = 64, body = rec + 56, poses = body, los = poses + 36, tposes = los + 12,
                    tnodes = tposes + 36, pairs = tnodes + 8, rgb = pairs + 24;
  const std::size_t depth = rgb + 6 * 48 * 3;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<BadCase> cases = {
      {"magic", TP_ERR_BAD_MAGIC, [](auto& b) { b[0] = 'X'; }},
      {"version", TP_ERR_BAD_VERSION, [](auto& b) { b[4] = 2; }},
      {"header_bytes", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, 8, 60); }},
      {"flags", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, 28, 1); }},
      {"channels", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, 40, 3); }},
      {"reserved", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, 60, 7); }},
      {"image zero", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, 32, 0); }},
      {"image huge", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, 36, 100000); }},
      {"max_nodes zero", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, 44, 0); }},
      {"range NaN", TP_ERR_BAD_HEADER, [nan](auto& b) { put_f32(b, 48, nan); }},
      {"hfov 180", TP_ERR_BAD_HEADER, [](auto& b) { put_f32(b, 52, 180.f); }},
      {"camera height", TP_ERR_BAD_HEADER, [](auto& b) { put_f32(b, 56, -1.f); }},
      {"file_bytes short", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, 16, uint32_t(b.size() - 4)); }},
      {"file_bytes long", TP_ERR_FILE_TRUNCATED, [](auto& b) { put_u32(b, 16, uint32_t(b.size() + 4)); }},
      {"checksum", TP_ERR_BAD_CHECKSUM, [](auto& b) { b[b.size() - 1] ^= 1; }},
      {"count high", TP_ERR_FILE_TRUNCATED, [](auto& b) { put_u32(b, 12, 3); }},
      {"count low", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, 12, 1); }},
      {"record_bytes", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, rec, 100); }},
      {"no nodes", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, rec + 24, 0); }},
      {"too many nodes", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, rec + 24, 5); }},
      {"too many targets", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, rec + 28, 13); }},
      {"too many pairs", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, rec + 32, 7); }},
      {"record flags", TP_ERR_BAD_HEADER, [](auto& b) { put_u32(b, rec + 52, 1); }},
      {"coverage", TP_ERR_INVALID_ARGUMENT, [](auto& b) { put_f32(b, rec + 40, 1.5f); }},
      {"pose NaN", TP_ERR_NOT_FINITE, [=](auto& b) { put_f32(b, poses + 4, nan); }},
      {"E* value", TP_ERR_INVALID_ARGUMENT, [=](auto& b) { b[los + 1] = 2; }},
      {"E* diagonal", TP_ERR_INVALID_ARGUMENT, [=](auto& b) { b[los + 4] = 1; }},
      {"E* asymmetric", TP_ERR_INVALID_ARGUMENT, [=](auto& b) { b[los + 2] = 1; }},
      {"target pose", TP_ERR_NOT_FINITE, [=](auto& b) { put_f32(b, tposes, nan); }},
      {"target node", TP_ERR_OUT_OF_RANGE, [=](auto& b) { b[tnodes + 2] = 3; }},
      {"pair node", TP_ERR_OUT_OF_RANGE, [=](auto& b) { b[pairs] = 9; }},
      {"pair self", TP_ERR_INVALID_ARGUMENT, [=](auto& b) { b[pairs + 2] = 0; }},
      {"pair kind", TP_ERR_INVALID_ARGUMENT, [=](auto& b) { b[pairs + 4] = 5; }},
      {"pair label", TP_ERR_INVALID_ARGUMENT, [=](auto& b) { b[pairs + 4] = uint8_t(PairKind::Wall); }},
      {"pair padding", TP_ERR_BAD_HEADER, [=](auto& b) { b[pairs + 6] = 1; }},
      {"pair twice", TP_ERR_INVALID_ARGUMENT, [=](auto& b) { b[pairs + 8] = 1; b[pairs + 10] = 0;
                                                                b[pairs + 12] = uint8_t(PairKind::Clear); }},
      {"depth negative", TP_ERR_NOT_FINITE, [=](auto& b) { put_f32(b, depth + 8, -1.f); }},
      {"depth NaN", TP_ERR_NOT_FINITE, [=](auto& b) { put_f32(b, depth, nan); }},
      {"indices not increasing", TP_ERR_BAD_HEADER, [=](auto& b) { put_u32(b, rec + 4, 1); }},
  };
  for (const BadCase& c : cases) {
    std::vector<uint8_t> b = good;
    c.edit(b);
    if (c.status != TP_ERR_BAD_CHECKSUM && std::string(c.name).rfind("file_bytes", 0) != 0) fix_crc(b);
    std::string text;
    EXPECT_EQ(decode(b, &text), c.status) << c.name << ": " << text;
    EXPECT_FALSE(text.empty()) << c.name;
    // the streaming reader says the same
    const std::string dir = test::fresh_dir("exploration_set", "bad");
    ASSERT_EQ(write_file_atomically(dir + "/bad.tpx", b.data(), b.size(), nullptr), TP_OK);
    ExplorationHeader hh;
    std::vector<ExplorationWorld> worlds;
    EXPECT_EQ(read_exploration_file(dir + "/bad.tpx", &hh, &worlds, nullptr), c.status) << c.name;
  }
}

}  // namespace
}  // namespace tp::data
