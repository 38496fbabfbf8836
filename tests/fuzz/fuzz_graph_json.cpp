// libFuzzer target: one graph from JSON text (tp::data::parse_graph_json), as `topoplan plan
// --graph` reads it. What parses must be a valid graph that survives the binary encoding and the
// JSON writer bit for bit. Seeds: examples/graphs/*.json and the JSON examples gen-graphs writes.
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "data/graph.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  tp::data::Graph g;
  tp::ErrorDetail e;
  if (tp::data::parse_graph_json(text, &g, &e, "fuzz.json") != TP_OK) return 0;
  if (g.validate(&e) != TP_OK) std::abort();
  // round trips: binary, then JSON
  std::vector<uint8_t> bin;
  std::vector<tp::data::Graph> back;
  if (tp::data::encode_graphs_binary({g}, &bin, &e) != TP_OK) std::abort();
  if (tp::data::decode_graphs_binary(bin.data(), bin.size(), &back, &e) != TP_OK || back.size() != 1 || back[0] != g)
    std::abort();
  tp::data::Graph again;
  if (tp::data::parse_graph_json(tp::data::graph_to_json_text(g), &again, &e) != TP_OK || again != g) std::abort();
  return 0;
}
