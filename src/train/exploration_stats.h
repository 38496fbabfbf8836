// The statistics of an exploration data set's split (data/exploration_set.h): graph sizes, E*
// edge counts, the hop-length histogram of the planner's labels (compute_truth: Dijkstra on E*
// with cost D, the labels train-planner learns), f_link pairs by kind, coverage and bytes. The
// report of `topoplan gen-data` and `topoplan data-stats`.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "data/exploration_set.h"

namespace tp::train {

struct ExplorationStats {
  int64_t worlds = 0;
  std::vector<int64_t> nodes_histogram;  // [n]: worlds with n nodes
  int64_t nodes = 0;                     // summed over worlds
  int64_t edges = 0;                     // undirected E* edges, summed
  int64_t connected = 0;                 // worlds whose E* is connected
  std::vector<int64_t> hops_histogram;   // [h]: ordered (source, target) pairs, source != target, h hops
  int64_t unreachable = 0;               // ordered pairs without an E* path
  int64_t pairs[data::kPairKindCount] = {0, 0, 0, 0, 0};
  double coverage = 0.0;                 // summed
  uint64_t bytes = 0;                    // of the file

  void add(const data::ExplorationWorld& world);
  nlohmann::json to_json() const;
};

// Streams the split file at `path`.
Status exploration_file_stats(const std::string& path, ExplorationStats* out, ErrorDetail* detail);

}  // namespace tp::train
