// libFuzzer target: a binary graph set (TPGB, tp::data::decode_graphs_binary), as train-planner
// and eval-planner read DIR/*.tpg. The header's file_bytes and CRC are fixed up first so that
// mutations reach the record parser (the CRC's refusals: tests/dataio/graph_test.cpp). What
// decodes must re-encode to the same bytes. Seeds: sets written by gen-graphs (tools/fuzz.sh).
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "data/graph.h"
#include "topoplan/core/crc32.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::vector<uint8_t> buf(data, data + size);
  if (size >= 32) {
    const uint64_t n = size;
    for (int b = 0; b < 8; ++b) buf[16 + b] = uint8_t(n >> (8 * b));
    const uint32_t crc = tp::crc32(buf.data() + 32, size - 32);
    for (int b = 0; b < 4; ++b) buf[24 + b] = uint8_t(crc >> (8 * b));
  }
  std::vector<tp::data::Graph> graphs;
  tp::ErrorDetail e;
  if (tp::data::decode_graphs_binary(buf.data(), buf.size(), &graphs, &e) != TP_OK) return 0;
  for (const auto& g : graphs)
    if (g.validate(&e) != TP_OK) std::abort();
  std::vector<uint8_t> again;
  if (tp::data::encode_graphs_binary(graphs, &again, &e) != TP_OK) std::abort();
  std::vector<tp::data::Graph> back;
  if (tp::data::decode_graphs_binary(again.data(), again.size(), &back, &e) != TP_OK || back != graphs) std::abort();
  return 0;
}
