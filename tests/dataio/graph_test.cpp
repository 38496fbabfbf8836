// Graph files (src/data/graph.cpp): JSON and binary round trips, and every malformed input.
#include "data/graph.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "common/alloc_counter.h"
#include "common/temp_files.h"
#include "topoplan/core/crc32.h"
#include "topoplan/core/rng.h"

namespace tp::data {
namespace {

Graph random_graph(uint64_t seed, int n, int k, bool headings, bool gt) {
  Rng rng(seed);
  Graph g = Graph::zeros(n);
  for (auto& p : g.positions) p = rng.uniform(-10.f, 10.f);
  for (auto& e : g.edge_probabilities) e = rng.uniform();
  g.edge_probabilities[0] = 1.f;  // the closed interval's ends
  if (n > 1) g.edge_probabilities[1] = 0.f;
  if (headings) {
    g.headings.resize(n);
    for (auto& h : g.headings) h = rng.uniform(-3.14159f, 3.14159f);
  }
  if (k > 0) {
    g.feature_dim = k;
    g.features.resize(std::size_t(n) * k);
    // awkward floats on purpose: denormals, huge, negative zero
    for (auto& f : g.features) f = rng.normal() * std::pow(10.f, float(int(rng.below(60)) - 30));
    g.features[0] = -0.f;
    g.features.back() = std::numeric_limits<float>::denorm_min();
  }
  if (gt) {
    g.ground_truth_adjacency.resize(std::size_t(n) * n);
    for (auto& a : g.ground_truth_adjacency) a = rng.bernoulli(0.3f) ? 1.f : 0.f;
  }
  return g;
}

std::string temp_path(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("topoplan_dataio_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

// ---- Graph ----

TEST(Graph, DistancesAreEuclidean) {
  Graph g = Graph::zeros(3);
  g.positions = {0, 0, 3, 4, -1, 0};
  EXPECT_FLOAT_EQ(g.distance(0, 1), 5.f);
  EXPECT_FLOAT_EQ(g.distance(1, 0), 5.f);
  EXPECT_FLOAT_EQ(g.distance(0, 2), 1.f);
  const auto d = g.distances();
  ASSERT_EQ(d.size(), 9u);
  EXPECT_FLOAT_EQ(d[1 * 3 + 2], std::sqrt(16.f + 16.f));
  EXPECT_EQ(d[4], 0.f);
}

TEST(Graph, ValidateCatchesEachProblem) {
  ErrorDetail e;
  EXPECT_EQ(random_graph(1, 5, 3, true, true).validate(&e), TP_OK) << e.text;
  {
    Graph g;
    EXPECT_EQ(g.validate(&e), TP_ERR_INVALID_ARGUMENT);
  }
  {
    Graph g = random_graph(1, 4, 0, false, false);
    g.positions.pop_back();
    EXPECT_EQ(g.validate(&e), TP_ERR_SIZE_MISMATCH);
    EXPECT_NE(std::strstr(e.text, "positions"), nullptr) << e.text;
  }
  {
    Graph g = random_graph(1, 4, 0, false, false);
    g.edge_probabilities[5] = 1.0001f;
    EXPECT_EQ(g.validate(&e), TP_ERR_PROBABILITY_RANGE);
    EXPECT_NE(std::strstr(e.text, "[1][1]"), nullptr) << e.text;
  }
  {
    Graph g = random_graph(1, 4, 0, false, false);
    g.edge_probabilities[3] = std::nanf("");
    EXPECT_EQ(g.validate(&e), TP_ERR_NOT_FINITE);
  }
  {
    Graph g = random_graph(1, 4, 2, false, false);
    g.features[7] = std::numeric_limits<float>::infinity();
    EXPECT_EQ(g.validate(&e), TP_ERR_NOT_FINITE);
    EXPECT_NE(std::strstr(e.text, "features[3][1]"), nullptr) << e.text;
  }
  {
    Graph g = random_graph(1, 4, 2, false, false);
    g.features.pop_back();
    EXPECT_EQ(g.validate(&e), TP_ERR_SIZE_MISMATCH);
  }
  {
    Graph g = random_graph(1, 4, 0, true, false);
    g.headings.push_back(0);
    EXPECT_EQ(g.validate(&e), TP_ERR_SIZE_MISMATCH);
  }
  {
    Graph g = random_graph(1, 4, 0, false, true);
    g.ground_truth_adjacency[2] = 0.5f;
    EXPECT_EQ(g.validate(&e), TP_ERR_INVALID_ARGUMENT);
  }
  {
    Graph g = random_graph(1, 4, 0, false, false);
    g.metadata = nlohmann::json::array({1, 2});
    EXPECT_EQ(g.validate(&e), TP_ERR_INVALID_ARGUMENT);
  }
}

// ---- JSON ----

TEST(GraphJson, RoundTripIsBitIdentical) {
  for (uint64_t seed = 0; seed < 20; ++seed) {
    Graph g = random_graph(seed, 1 + int(seed % 9), int(seed % 3) * 5, seed % 2 == 0, seed % 3 == 0);
    if (seed % 4 == 0) g.name = "g\"" + std::to_string(seed) + "\\\n";
    if (seed % 5 == 0) g.metadata = {{"seed", seed}, {"split", "train"}};
    for (int indent : {-1, 0, 2}) {
      Graph back;
      ErrorDetail e;
      ASSERT_EQ(parse_graph_json(graph_to_json_text(g, indent), &back, &e), TP_OK) << e.text;
      EXPECT_TRUE(back == g) << "seed " << seed << " indent " << indent;
    }
  }
}

TEST(GraphJson, FileRoundTripAndNumbersAreShort) {
  Graph g = Graph::zeros(2);
  g.positions = {0.1f, 2.5f, -3.f, 1e-3f};
  g.edge_probabilities = {1.f, 0.9f, 0.3f, 1.f};
  const std::string path = temp_path("short.json");
  ErrorDetail e;
  ASSERT_EQ(write_graph_json(path, g, &e), TP_OK) << e.text;
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("[0.1, 2.5]"), std::string::npos) << text;
  EXPECT_NE(text.find("[0.3, 1]"), std::string::npos) << text;
  Graph back;
  ASSERT_EQ(read_graph_json(path, &back, &e), TP_OK) << e.text;
  EXPECT_TRUE(back == g);
  // the nlohmann view agrees
  const nlohmann::json j = graph_to_json(g);
  EXPECT_EQ(j["positions"][1][0].get<double>(), -3.0);
  EXPECT_EQ(j["edge_probabilities"].size(), 2u);
}

TEST(GraphJson, MinimalHandWrittenGraph) {
  const char* text = R"({
    "positions": [[0, 0], [1, 0], [1, 1]],
    "edge_probabilities": [[1, 0.5, 0], [0.5, 1, 0.25], [0, 0.25, 1]],
    "ground_truth_adjacency": [[1, true, 0], [1, 1, 1], [false, 1, 1.0]]
  })";
  Graph g;
  ErrorDetail e;
  ASSERT_EQ(parse_graph_json(text, &g, &e), TP_OK) << e.text;
  EXPECT_EQ(g.n, 3);
  EXPECT_FALSE(g.has_features());
  EXPECT_FALSE(g.has_headings());
  EXPECT_EQ(g.probability(1, 2), 0.25f);
  EXPECT_EQ(g.adjacency(0, 1), 1.f);
  EXPECT_EQ(g.adjacency(2, 0), 0.f);
  EXPECT_FLOAT_EQ(g.distance(0, 2), std::sqrt(2.f));
}

// Found by fuzz_graph_json after 1.09 M inputs: an adjacency entry written -0.0 parsed as the
// float -0, which the binary format (0/1 bits) gives back as +0, so a graph read from JSON
// changed when written as a graph set. Every adjacency entry now parses to +0 or 1.
TEST(GraphJson, ANegativeZeroAdjacencyIsZeroAndSurvivesTheBinaryFormat) {
  const char* text = R"({
    "positions": [[0, 0], [1, 0]],
    "edge_probabilities": [[0, 0.5], [0.5, 0]],
    "ground_truth_adjacency": [[-0.00, 1], [1, -0]]
  })";
  Graph g;
  ErrorDetail e;
  ASSERT_EQ(parse_graph_json(text, &g, &e), TP_OK) << e.text;
  EXPECT_FALSE(std::signbit(g.adjacency(0, 0)));
  EXPECT_FALSE(std::signbit(g.adjacency(1, 1)));
  std::vector<uint8_t> bin;
  ASSERT_EQ(encode_graphs_binary({g}, &bin, &e), TP_OK) << e.text;
  std::vector<Graph> back;
  ASSERT_EQ(decode_graphs_binary(bin.data(), bin.size(), &back, &e), TP_OK) << e.text;
  ASSERT_EQ(back.size(), 1u);
  EXPECT_TRUE(back[0] == g);
}

struct BadJson {
  const char* what;
  const char* text;
  Status status;
  const char* mention;  // the message must name the field / place
};

const char* const kOkE = R"("edge_probabilities": [[1, 0.5], [0.5, 1]])";

TEST(GraphJson, MalformedInputsAreRejectedWithSpecificErrors) {
  const std::string e2 = kOkE;
  const std::string p2 = R"("positions": [[0, 0], [1, 0]])";
  const std::vector<std::pair<BadJson, std::string>> cases = {
      {{"syntax", nullptr, TP_ERR_PARSE, "t.json:3:"}, "{\n" + p2 + ",\n  \"edge_probabilities\": [[1, 0.5] [0.5, 1]]\n}"},
      {{"truncated", nullptr, TP_ERR_PARSE, "invalid JSON"}, "{" + p2 + ", " + e2.substr(0, 20)},
      {{"nan literal", nullptr, TP_ERR_PARSE, "invalid JSON"}, "{" + p2 + R"(, "edge_probabilities": [[1, NaN], [0.5, 1]]})"},
      {{"top array", nullptr, TP_ERR_PARSE, "top level"}, "[1, 2]"},
      {{"unknown key", nullptr, TP_ERR_PARSE, "\"distances\""}, "{" + p2 + ", " + e2 + R"(, "distances": [[0]]})"},
      {{"typo key", nullptr, TP_ERR_PARSE, "\"edge_probability\""}, "{" + p2 + R"(, "edge_probability": [[1]]})"},
      {{"missing positions", nullptr, TP_ERR_PARSE, "positions"}, "{" + e2 + "}"},
      {{"missing E", nullptr, TP_ERR_PARSE, "edge_probabilities"}, "{" + p2 + "}"},
      {{"positions not array", nullptr, TP_ERR_PARSE, "positions"}, R"({"positions": 3, )" + e2 + "}"},
      {{"positions empty", nullptr, TP_ERR_INVALID_ARGUMENT, "positions"}, R"({"positions": [], "edge_probabilities": []})"},
      {{"position of 3", nullptr, TP_ERR_SIZE_MISMATCH, "positions[1]"}, R"({"positions": [[0, 0], [1, 0, 0]], )" + e2 + "}"},
      {{"position string", nullptr, TP_ERR_PARSE, "positions[1][0]"}, R"({"positions": [[0, 0], ["1", 0]], )" + e2 + "}"},
      {{"position null (NaN)", nullptr, TP_ERR_PARSE, "positions[0][1]"}, R"({"positions": [[0, null], [1, 0]], )" + e2 + "}"},
      {{"position overflow", nullptr, TP_ERR_NOT_FINITE, "positions[0][0]"}, R"({"positions": [[1e300, 0], [1, 0]], )" + e2 + "}"},
      {{"E too few rows", nullptr, TP_ERR_SIZE_MISMATCH, "edge_probabilities has 1 rows"}, "{" + p2 + R"(, "edge_probabilities": [[1, 0.5]]})"},
      {{"E non-square", nullptr, TP_ERR_SIZE_MISMATCH, "edge_probabilities[1]"}, "{" + p2 + R"(, "edge_probabilities": [[1, 0.5], [0.5, 1, 0]]})"},
      {{"E row not array", nullptr, TP_ERR_PARSE, "edge_probabilities[0]"}, "{" + p2 + R"(, "edge_probabilities": [1, [0.5, 1]]})"},
      {{"E above 1", nullptr, TP_ERR_PROBABILITY_RANGE, "edge_probabilities[0][1]"}, "{" + p2 + R"(, "edge_probabilities": [[1, 1.5], [0.5, 1]]})"},
      {{"E negative", nullptr, TP_ERR_PROBABILITY_RANGE, "edge_probabilities[1][0]"}, "{" + p2 + R"(, "edge_probabilities": [[1, 0.5], [-0.01, 1]]})"},
      {{"E bool", nullptr, TP_ERR_PARSE, "edge_probabilities[1][1]"}, "{" + p2 + R"(, "edge_probabilities": [[1, 0.5], [0.5, true]]})"},
      {{"features ragged", nullptr, TP_ERR_SIZE_MISMATCH, "features[1]"}, "{" + p2 + ", " + e2 + R"(, "features": [[1, 2], [3]]})"},
      {{"features empty rows", nullptr, TP_ERR_SIZE_MISMATCH, "features[0] is empty"}, "{" + p2 + ", " + e2 + R"(, "features": [[], []]})"},
      {{"features one row", nullptr, TP_ERR_SIZE_MISMATCH, "features has 1 rows"}, "{" + p2 + ", " + e2 + R"(, "features": [[1, 2]]})"},
      {{"headings length", nullptr, TP_ERR_SIZE_MISMATCH, "headings"}, "{" + p2 + ", " + e2 + R"(, "headings": [0]})"},
      {{"headings object", nullptr, TP_ERR_PARSE, "headings"}, "{" + p2 + ", " + e2 + R"(, "headings": {}})"},
      {{"gt value 2", nullptr, TP_ERR_INVALID_ARGUMENT, "ground_truth_adjacency[1][0]"}, "{" + p2 + ", " + e2 + R"(, "ground_truth_adjacency": [[1, 0], [2, 1]]})"},
      {{"gt value 0.5", nullptr, TP_ERR_INVALID_ARGUMENT, "ground_truth_adjacency[0][1]"}, "{" + p2 + ", " + e2 + R"(, "ground_truth_adjacency": [[1, 0.5], [0, 1]]})"},
      {{"gt non-square", nullptr, TP_ERR_SIZE_MISMATCH, "ground_truth_adjacency[0]"}, "{" + p2 + ", " + e2 + R"(, "ground_truth_adjacency": [[1], [0, 1]]})"},
      {{"name number", nullptr, TP_ERR_PARSE, "name"}, "{" + p2 + ", " + e2 + R"(, "name": 5})"},
      {{"metadata array", nullptr, TP_ERR_PARSE, "metadata"}, "{" + p2 + ", " + e2 + R"(, "metadata": [1]})"},
      {{"format", nullptr, TP_ERR_PARSE, "format"}, "{" + p2 + ", " + e2 + R"(, "format": "other"})"},
      {{"version 2", nullptr, TP_ERR_PARSE, "version"}, "{" + p2 + ", " + e2 + R"(, "version": 2})"},
      {{"duplicate key", nullptr, TP_ERR_PARSE, "\"positions\" appears twice"}, "{" + p2 + ", " + e2 + ", " + p2 + "}"},
      {{"duplicate in metadata", nullptr, TP_ERR_PARSE, "\"a\" appears twice"}, "{" + p2 + ", " + e2 + R"(, "metadata": {"a": 1, "b": {"a": 2}, "a": 3}})"},
  };
  for (const auto& c : cases) {
    Graph g = random_graph(7, 3, 2, true, true);
    const Graph before = g;
    ErrorDetail e;
    EXPECT_EQ(parse_graph_json(c.second, &g, &e, "t.json"), c.first.status) << c.first.what << ": " << e.text;
    EXPECT_NE(std::strstr(e.text, c.first.mention), nullptr)
        << c.first.what << ": message '" << e.text << "' lacks '" << c.first.mention << "'";
    EXPECT_TRUE(g == before) << c.first.what << ": output changed on failure";
  }
}

// Array lengths are checked while the JSON streams through the parser: a 50 MB, 5000-node file
// used to take 529 MB and 3 s before "5000 nodes (max 4096)" (the whole document was parsed
// first); now the 4097th entry of the first node-indexed array stops it.
TEST(GraphJson, OversizedArraysAreRefusedWhileParsing) {
  const int n = 5000;
  const auto zeros_row = [](int count) {
    std::string r = "[";
    for (int j = 0; j < count; ++j) r += j ? ",0" : "0";
    return r + "]";
  };
  const std::string row = zeros_row(n);
  std::string matrix = "[";
  for (int i = 0; i < n; ++i) matrix += (i ? "," : "") + row;
  matrix += "]";
  std::string positions = "[";
  for (int i = 0; i < n; ++i) positions += i ? ",[0,0]" : "[0,0]";
  positions += "]";
  struct Case {
    std::string text;
    const char* says;
  };
  const Case cases[] = {
      {"{\"edge_probabilities\": " + matrix + ", \"positions\": " + positions + "}", "edge_probabilities[0] has more than 4096"},
      {"{\"positions\": " + positions + ", \"edge_probabilities\": " + matrix + "}", "positions has more than 4096"},
      {"{\"positions\": [[0,0]], \"edge_probabilities\": [[0]], \"features\": [" + zeros_row(65537) + "]}",
       "features[0] has more than 65536"},
  };
  for (const Case& c : cases) {
    const long bytes_before = tp::test::allocated_bytes();
    Graph g;
    ErrorDetail e;
    EXPECT_EQ(parse_graph_json(c.text, &g, &e, "big.json"), TP_ERR_INVALID_ARGUMENT);
    EXPECT_NE(std::strstr(e.text, c.says), nullptr) << e.text;
    EXPECT_NE(std::strstr(e.text, "big.json"), nullptr) << e.text;
    EXPECT_EQ(g.n, 0);
    if (tp::test::allocation_counting_available()) {
      EXPECT_LT(tp::test::allocated_bytes() - bytes_before, 16L << 20);
    }
  }
  // at the limits it still parses: 4096 positions and 65536-feature rows are not refused here
  const std::string ok_features = "[" + zeros_row(65536) + "]";
  Graph g;
  ErrorDetail e;
  EXPECT_EQ(parse_graph_json("{\"positions\": [[0,0]], \"edge_probabilities\": [[0]], \"features\": " + ok_features + "}",
                             &g, &e),
            TP_OK)
      << e.text;
  EXPECT_EQ(g.feature_dim, 65536);
  // metadata is free-form
  std::string long_list = "[";
  for (int k = 0; k < 5000; ++k) long_list += k ? ",1" : "1";
  long_list += "]";
  EXPECT_EQ(parse_graph_json("{\"positions\": [[0,0]], \"edge_probabilities\": [[0]], \"metadata\": {\"l\": " + long_list + "}}",
                             &g, &e),
            TP_OK)
      << e.text;
}

// Positions whose distance overflows a float (near 3e38) used to pass the reader and fail later
// as "D[0][1] is not finite" with no file or field; the reader names both now.
TEST(GraphJson, PositionsWhoseDistanceOverflowsAreRefused) {
  Graph g;
  ErrorDetail e;
  const std::string e2 = ", \"edge_probabilities\": [[0, 1], [1, 0]]}";
  EXPECT_EQ(parse_graph_json("{\"positions\": [[3e38, 0], [-3e38, 0]]" + e2, &g, &e, "far.json"), TP_ERR_NOT_FINITE);
  EXPECT_NE(std::strstr(e.text, "far.json"), nullptr) << e.text;
  EXPECT_NE(std::strstr(e.text, "positions[1] and positions[0]"), nullptr) << e.text;
  EXPECT_EQ(parse_graph_json("{\"positions\": [[0, 0], [0, 1e19]]" + e2, &g, &e, "far.json"), TP_ERR_NOT_FINITE);
  EXPECT_NE(std::strstr(e.text, "in y"), nullptr) << e.text;
  EXPECT_EQ(g.n, 0);
  // far from the origin but close to each other, or 1e18 m apart: distances are finite
  ASSERT_EQ(parse_graph_json("{\"positions\": [[3e38, 0], [3e38, 1]]" + e2, &g, &e), TP_OK) << e.text;
  EXPECT_TRUE(std::isfinite(g.distance(0, 1)));
  ASSERT_EQ(parse_graph_json("{\"positions\": [[0, 0], [1e18, 1e18]]" + e2, &g, &e), TP_OK) << e.text;
  EXPECT_TRUE(std::isfinite(g.distance(0, 1)));
}

TEST(GraphJson, MissingFileIsAnIoError) {
  Graph g;
  ErrorDetail e;
  EXPECT_EQ(read_graph_json(temp_path("does_not_exist.json"), &g, &e), TP_ERR_IO);
  EXPECT_NE(std::strstr(e.text, "does_not_exist"), nullptr);
}

TEST(GraphJson, WriterRefusesInvalidGraphs) {
  Graph g = random_graph(3, 3, 0, false, false);
  g.edge_probabilities[4] = 2.f;
  ErrorDetail e;
  const std::string path = temp_path("refused.json");
  std::filesystem::remove(path);
  EXPECT_EQ(write_graph_json(path, g, &e), TP_ERR_PROBABILITY_RANGE);
  EXPECT_FALSE(std::filesystem::exists(path));
}

// ---- binary ----

std::vector<Graph> some_graphs() {
  std::vector<Graph> gs;
  for (uint64_t s = 0; s < 12; ++s) {
    gs.push_back(random_graph(100 + s, 1 + int(s * 3 % 32), int(s % 4) * 3, s % 2 == 1, s % 3 != 0));
    if (s % 2) gs.back().name = "graph-" + std::to_string(s);
    if (s % 3 == 1) gs.back().metadata = {{"seed", s}, {"labels", {1, 2, 3}}};
  }
  return gs;
}

TEST(GraphBinary, RoundTripManyGraphs) {
  const auto gs = some_graphs();
  std::vector<uint8_t> bytes;
  ErrorDetail e;
  ASSERT_EQ(encode_graphs_binary(gs, &bytes, &e), TP_OK) << e.text;
  EXPECT_EQ(std::memcmp(bytes.data(), "TPGB", 4), 0);
  std::vector<Graph> back;
  ASSERT_EQ(decode_graphs_binary(bytes.data(), bytes.size(), &back, &e), TP_OK) << e.text;
  ASSERT_EQ(back.size(), gs.size());
  for (std::size_t k = 0; k < gs.size(); ++k) EXPECT_TRUE(back[k] == gs[k]) << k;
  // empty set is a valid file
  ASSERT_EQ(encode_graphs_binary({}, &bytes, &e), TP_OK);
  EXPECT_EQ(bytes.size(), kGraphBinaryHeaderBytes);
  ASSERT_EQ(decode_graphs_binary(bytes.data(), bytes.size(), &back, &e), TP_OK);
  EXPECT_TRUE(back.empty());
}

TEST(GraphBinary, StreamingWriterMatchesBufferEncoding) {
  const auto gs = some_graphs();
  const std::string path = temp_path("stream.tpg");
  ErrorDetail e;
  {
    GraphFileWriter w;
    ASSERT_EQ(w.open(path, &e), TP_OK) << e.text;
    for (const auto& g : gs) ASSERT_EQ(w.append(g, &e), TP_OK) << e.text;
    Graph bad = gs[0];
    bad.positions[0] = std::nanf("");
    EXPECT_EQ(w.append(bad, &e), TP_ERR_NOT_FINITE);  // refused, file stays consistent
    EXPECT_EQ(w.count(), gs.size());
    ASSERT_EQ(w.close(&e), TP_OK) << e.text;
  }
  std::vector<uint8_t> expect;
  ASSERT_EQ(encode_graphs_binary(gs, &expect, &e), TP_OK);
  std::ifstream in(path, std::ios::binary);
  const std::vector<uint8_t> got((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(got, expect);
  std::vector<Graph> back;
  ASSERT_EQ(read_graphs_binary(path, &back, &e), TP_OK) << e.text;
  EXPECT_EQ(back.size(), gs.size());
  // an abandoned writer leaves no file
  const std::string abandoned = temp_path("abandoned.tpg");
  std::filesystem::remove(abandoned);
  {
    GraphFileWriter w;
    ASSERT_EQ(w.open(abandoned, &e), TP_OK);
    ASSERT_EQ(w.append(gs[0], &e), TP_OK);
  }
  EXPECT_FALSE(std::filesystem::exists(abandoned));
}

// Every graph writer goes through the one atomic-write path: a write that fails leaves the old
// file and no temporary.
TEST(GraphFiles, FailedWritesKeepTheOldFileAndLeaveNoTemporary) {
  const auto dir = std::filesystem::path(temp_path("failing_writes"));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir / "target_is_dir.json" / "inside");
  std::filesystem::create_directories(dir / "target_is_dir.tpg" / "inside");
  const auto gs = some_graphs();
  ErrorDetail e;
  // the target is a directory
  EXPECT_EQ(write_graph_json((dir / "target_is_dir.json").string(), gs[0], &e), TP_ERR_IO);
  EXPECT_EQ(write_graphs_binary((dir / "target_is_dir.tpg").string(), gs, &e), TP_ERR_IO);
  GraphFileWriter w;
  EXPECT_EQ(w.open((dir / "target_is_dir.tpg").string(), &e), TP_ERR_IO);
  EXPECT_TRUE(std::filesystem::is_directory(dir / "target_is_dir.tpg" / "inside"));
  // the directory does not exist
  EXPECT_EQ(write_graph_json((dir / "missing" / "g.json").string(), gs[0], &e), TP_ERR_IO);
  EXPECT_EQ(w.open((dir / "missing" / "g.tpg").string(), &e), TP_ERR_IO);
  // the streaming writer fails half way (a file-size limit stands in for a full disk)
  const std::string path = (dir / "set.tpg").string();
  ASSERT_EQ(write_graphs_binary(path, {gs[0]}, &e), TP_OK);
  std::vector<Graph> before;
  ASSERT_EQ(read_graphs_binary(path, &before, &e), TP_OK);
  Status appended = TP_OK, closed = TP_OK;
  {
    test::FileSizeLimit limit(2048);
    ASSERT_TRUE(limit.ok());
    ASSERT_EQ(w.open(path, &e), TP_OK) << e.text;
    for (int k = 0; k < 200 && appended == TP_OK; ++k) appended = w.append(gs[k % gs.size()], &e);
    closed = w.close(&e);
  }
  EXPECT_EQ(appended, TP_ERR_IO);
  EXPECT_NE(closed, TP_OK);
  std::vector<Graph> after;
  ASSERT_EQ(read_graphs_binary(path, &after, &e), TP_OK) << e.text;
  ASSERT_EQ(after.size(), 1u);
  EXPECT_TRUE(after[0] == before[0]);
  EXPECT_TRUE(test::temporaries(dir.string()).empty());
}

// Rewrites the header CRC after a deliberate edit, so the value checks behind it are reached.
void fix_crc(std::vector<uint8_t>& b) {
  const uint32_t c = crc32(b.data() + kGraphBinaryHeaderBytes, b.size() - kGraphBinaryHeaderBytes);
  std::memcpy(b.data() + 24, &c, 4);
}

void set_u32(std::vector<uint8_t>& b, std::size_t at, uint32_t v) { std::memcpy(b.data() + at, &v, 4); }

TEST(GraphBinary, EveryTruncationIsRejected) {
  std::vector<uint8_t> bytes;
  ErrorDetail e;
  ASSERT_EQ(encode_graphs_binary({random_graph(1, 4, 2, true, true), random_graph(2, 3, 0, false, false)}, &bytes, &e), TP_OK);
  for (std::size_t len = 0; len < bytes.size(); ++len) {
    std::vector<Graph> out;
    const Status s = decode_graphs_binary(bytes.data(), len, &out, &e);
    EXPECT_NE(s, TP_OK) << len;
    if (len >= 4) {
      EXPECT_EQ(s, TP_ERR_FILE_TRUNCATED) << len << ": " << e.text;
    }
    EXPECT_TRUE(out.empty());
  }
}

TEST(GraphBinary, EveryFlippedBitInTheBodyFailsTheChecksum) {
  std::vector<uint8_t> bytes;
  ErrorDetail e;
  ASSERT_EQ(encode_graphs_binary({random_graph(1, 3, 1, false, true)}, &bytes, &e), TP_OK);
  for (std::size_t at = kGraphBinaryHeaderBytes; at < bytes.size(); ++at) {
    auto b = bytes;
    b[at] ^= uint8_t(1u << (at % 8));
    std::vector<Graph> out;
    EXPECT_EQ(decode_graphs_binary(b.data(), b.size(), &out, &e), TP_ERR_BAD_CHECKSUM) << at;
  }
}

TEST(GraphBinary, HandcraftedBadFiles) {
  std::vector<uint8_t> good;
  ErrorDetail e;
  const Graph g = random_graph(5, 3, 2, true, true);
  ASSERT_EQ(encode_graphs_binary({g}, &good, &e), TP_OK);
  // record layout of g: header 24, no name/metadata, positions 24, headings 12, E 36,
  // features 24, adjacency 9 (+3 pad)
  const std::size_t rec = kGraphBinaryHeaderBytes;
  const std::size_t pos_at = rec + 24, e_at = pos_at + 24 + 12, gt_at = e_at + 36 + 24;
  struct Case {
    const char* what;
    Status status;
    void (*edit)(std::vector<uint8_t>&, std::size_t, std::size_t, std::size_t, std::size_t);
  };
  const Case cases[] = {
      {"magic", TP_ERR_BAD_MAGIC, [](auto& b, auto, auto, auto, auto) { b[0] = 'X'; }},
      {"major version", TP_ERR_BAD_VERSION, [](auto& b, auto, auto, auto, auto) { b[4] = 2; }},
      {"header bytes", TP_ERR_BAD_HEADER, [](auto& b, auto, auto, auto, auto) { set_u32(b, 8, 64); }},
      {"header flags", TP_ERR_BAD_HEADER, [](auto& b, auto, auto, auto, auto) { set_u32(b, 28, 1); }},
      {"file bytes too large", TP_ERR_FILE_TRUNCATED, [](auto& b, auto, auto, auto, auto) { set_u32(b, 16, uint32_t(b.size() + 4)); }},
      {"trailing bytes", TP_ERR_BAD_HEADER, [](auto& b, auto, auto, auto, auto) { b.push_back(0); fix_crc(b); }},
      {"count too large", TP_ERR_FILE_TRUNCATED, [](auto& b, auto, auto, auto, auto) { set_u32(b, 12, 2); }},
      {"count huge", TP_ERR_FILE_TRUNCATED, [](auto& b, auto, auto, auto, auto) { set_u32(b, 12, 0xFFFFFFFFu); }},
      {"count too small", TP_ERR_BAD_HEADER, [](auto& b, auto, auto, auto, auto) { set_u32(b, 12, 0); }},
      {"record bytes", TP_ERR_BAD_HEADER, [](auto& b, auto r, auto, auto, auto) { set_u32(b, r, 8); fix_crc(b); }},
      {"zero nodes", TP_ERR_BAD_HEADER, [](auto& b, auto r, auto, auto, auto) { set_u32(b, r + 4, 0); fix_crc(b); }},
      {"huge n", TP_ERR_BAD_HEADER, [](auto& b, auto r, auto, auto, auto) { set_u32(b, r + 4, 0x7FFFFFFFu); fix_crc(b); }},
      {"n disagrees with size", TP_ERR_BAD_HEADER, [](auto& b, auto r, auto, auto, auto) { set_u32(b, r + 4, 2); fix_crc(b); }},
      {"features flag without dim", TP_ERR_BAD_HEADER, [](auto& b, auto r, auto, auto, auto) { set_u32(b, r + 8, 0); fix_crc(b); }},
      {"unknown record flag", TP_ERR_BAD_HEADER, [](auto& b, auto r, auto, auto, auto) { set_u32(b, r + 12, 0x17); fix_crc(b); }},
      {"name overflows", TP_ERR_SIZE_OVERFLOW, [](auto& b, auto r, auto, auto, auto) { set_u32(b, r + 16, 0xFFFFFFF0u); fix_crc(b); }},
      {"name length wrong", TP_ERR_BAD_HEADER, [](auto& b, auto r, auto, auto, auto) { set_u32(b, r + 16, 4); fix_crc(b); }},
      {"metadata not an object", TP_ERR_PARSE, [](auto& b, auto r, auto, auto, auto) {
         // grow the record by a 4-byte metadata text "[1] " in place of nothing
         std::vector<uint8_t> m = {'[', '1', ']', ' '};
         b.insert(b.begin() + r + 24, m.begin(), m.end());
         set_u32(b, r + 20, 4); set_u32(b, r, uint32_t(b.size() - r)); set_u32(b, 16, uint32_t(b.size()));
         fix_crc(b); }},
      {"NaN position", TP_ERR_NOT_FINITE, [](auto& b, auto, auto p, auto, auto) { set_u32(b, p + 4, 0x7FC00000u); fix_crc(b); }},
      {"probability 1.5", TP_ERR_PROBABILITY_RANGE, [](auto& b, auto, auto, auto ea, auto) { const float x = 1.5f; std::memcpy(b.data() + ea + 8, &x, 4); fix_crc(b); }},
      {"adjacency 2", TP_ERR_INVALID_ARGUMENT, [](auto& b, auto, auto, auto, auto ga) { b[ga + 4] = 2; fix_crc(b); }},
  };
  for (const auto& c : cases) {
    auto b = good;
    c.edit(b, rec, pos_at, e_at, gt_at);
    std::vector<Graph> out;
    e.clear();
    EXPECT_EQ(decode_graphs_binary(b.data(), b.size(), &out, &e), c.status) << c.what << ": " << e.text;
    EXPECT_TRUE(out.empty()) << c.what;
    EXPECT_NE(e.text[0], '\0') << c.what;
  }
  // the offsets above are right: the untouched file decodes
  std::vector<Graph> out;
  ASSERT_EQ(decode_graphs_binary(good.data(), good.size(), &out, &e), TP_OK);
  float p01;
  std::memcpy(&p01, good.data() + e_at + 4, 4);
  EXPECT_EQ(p01, g.probability(0, 1));
  EXPECT_EQ(good[gt_at + 4], g.adjacency(1, 1) != 0 ? 1 : 0);
}

TEST(GraphBinary, RandomCorruptionIsRejectedOrDecodesToValidGraphs) {
  // random byte edits with the CRC fixed afterwards reach the structural and value checks; every
  // outcome must be a clean status, and anything that still decodes must validate
  std::vector<uint8_t> good;
  ErrorDetail e;
  ASSERT_EQ(encode_graphs_binary(some_graphs(), &good, &e), TP_OK);
  Rng rng(99);
  int rejected = 0;
  for (int trial = 0; trial < 1500; ++trial) {
    auto b = good;
    const int edits = 1 + int(rng.below(4));
    for (int k = 0; k < edits; ++k) {
      const std::size_t at = kGraphBinaryHeaderBytes + rng.below(uint32_t(b.size() - kGraphBinaryHeaderBytes));
      b[at] = uint8_t(rng.below(256));
    }
    if (trial % 3 == 0) b.resize(kGraphBinaryHeaderBytes + rng.below(uint32_t(b.size() - kGraphBinaryHeaderBytes)));
    set_u32(b, 16, uint32_t(b.size()));
    fix_crc(b);
    std::vector<Graph> out;
    const Status s = decode_graphs_binary(b.data(), b.size(), &out, &e);
    if (s != TP_OK) {
      ++rejected;
      EXPECT_TRUE(out.empty());
      continue;
    }
    for (const auto& g : out) EXPECT_EQ(g.validate(&e), TP_OK) << e.text;
  }
  EXPECT_GT(rejected, 500);
}

TEST(GraphBinary, StreamingReaderMatchesWholeFileDecoding) {
  const auto gs = some_graphs();
  const std::string path = temp_path("read_stream.tpg");
  ErrorDetail e;
  ASSERT_EQ(write_graphs_binary(path, gs, &e), TP_OK) << e.text;
  GraphFileReader r;
  ASSERT_EQ(r.open(path, &e), TP_OK) << e.text;
  EXPECT_EQ(r.count(), gs.size());
  for (std::size_t k = 0; k < gs.size(); ++k) {
    ASSERT_FALSE(r.done());
    Graph g;
    ASSERT_EQ(r.next(&g, &e), TP_OK) << e.text;
    EXPECT_TRUE(g == gs[k]) << k;
  }
  EXPECT_TRUE(r.done());
  Graph g;
  EXPECT_EQ(r.next(&g, &e), TP_ERR_OUT_OF_RANGE);

  // a corrupt byte anywhere is caught by open(), before any graph is returned
  std::vector<uint8_t> bytes;
  ASSERT_EQ(encode_graphs_binary(gs, &bytes, &e), TP_OK);
  auto write_bytes = [&](const std::vector<uint8_t>& b) {
    std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
  };
  auto flipped = bytes;
  flipped[bytes.size() - 3] ^= 0x10;
  write_bytes(flipped);
  GraphFileReader bad;
  EXPECT_EQ(bad.open(path, &e), TP_ERR_BAD_CHECKSUM);
  EXPECT_NE(std::strstr(e.text, "read_stream.tpg"), nullptr) << e.text;
  write_bytes(std::vector<uint8_t>(bytes.begin(), bytes.end() - 10));
  GraphFileReader truncated;
  EXPECT_EQ(truncated.open(path, &e), TP_ERR_FILE_TRUNCATED);
  write_bytes(std::vector<uint8_t>(bytes.begin(), bytes.begin() + 10));
  GraphFileReader tiny;
  EXPECT_EQ(tiny.open(path, &e), TP_ERR_FILE_TRUNCATED);
  write_text(path, "{\"positions\": []}");
  GraphFileReader json_file;
  EXPECT_EQ(json_file.open(path, &e), TP_ERR_BAD_MAGIC);
  GraphFileReader missing;
  EXPECT_EQ(missing.open(temp_path("missing.tpg"), &e), TP_ERR_IO);
  // a record whose contents are wrong behind a valid CRC fails in next(), naming the graph
  auto wrong = bytes;
  const std::size_t second = kGraphBinaryHeaderBytes + [&] { uint32_t v; std::memcpy(&v, bytes.data() + kGraphBinaryHeaderBytes, 4); return v; }();
  set_u32(wrong, second + 4, 0);  // n = 0 in the second record
  fix_crc(wrong);
  write_bytes(wrong);
  GraphFileReader rec;
  ASSERT_EQ(rec.open(path, &e), TP_OK) << e.text;
  ASSERT_EQ(rec.next(&g, &e), TP_OK) << e.text;
  EXPECT_EQ(rec.next(&g, &e), TP_ERR_BAD_HEADER);
  EXPECT_NE(std::strstr(e.text, "graph 1"), nullptr) << e.text;
}

TEST(GraphBinary, EncoderRefusesInvalidGraphs) {
  auto gs = some_graphs();
  gs[3].edge_probabilities[0] = -1.f;
  std::vector<uint8_t> bytes;
  ErrorDetail e;
  EXPECT_EQ(encode_graphs_binary(gs, &bytes, &e), TP_ERR_PROBABILITY_RANGE);
  EXPECT_NE(std::strstr(e.text, "graph 3"), nullptr) << e.text;
}

// ---- either form ----

TEST(ReadGraphs, JsonBinaryAndDirectory) {
  const auto dir = std::filesystem::path(temp_path("set"));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const auto gs = some_graphs();
  ErrorDetail e;
  ASSERT_EQ(write_graph_json((dir / "a.json").string(), gs[0], &e), TP_OK);
  ASSERT_EQ(write_graphs_binary((dir / "b.tpg").string(), {gs[1], gs[2]}, &e), TP_OK);
  write_text((dir / "notes.txt").string(), "ignored");
  std::vector<Graph> out;
  ASSERT_EQ(read_graphs((dir / "a.json").string(), &out, &e), TP_OK) << e.text;
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0] == gs[0]);
  // binary detected by magic, whatever the extension
  std::filesystem::copy_file(dir / "b.tpg", dir / "b.bin");
  ASSERT_EQ(read_graphs((dir / "b.bin").string(), &out, &e), TP_OK) << e.text;
  ASSERT_EQ(out.size(), 2u);
  EXPECT_TRUE(out[1] == gs[2]);
  std::filesystem::remove(dir / "b.bin");
  ASSERT_EQ(read_graphs(dir.string(), &out, &e), TP_OK) << e.text;
  ASSERT_EQ(out.size(), 3u);
  EXPECT_TRUE(out[0] == gs[0] && out[1] == gs[1] && out[2] == gs[2]);
  // one bad file in the directory fails the whole read and is named
  write_text((dir / "c.json").string(), "{\"positions\": [[0, 0]]}");
  EXPECT_EQ(read_graphs(dir.string(), &out, &e), TP_ERR_PARSE);
  EXPECT_NE(std::strstr(e.text, "c.json"), nullptr) << e.text;
}

}  // namespace
}  // namespace tp::data
