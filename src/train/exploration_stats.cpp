#include "train/exploration_stats.h"

#include <filesystem>

#include "train/synthetic_graphs.h"

namespace tp::train {

void ExplorationStats::add(const data::ExplorationWorld& w) {
  ++worlds;
  if (nodes_histogram.size() <= std::size_t(w.n)) nodes_histogram.resize(std::size_t(w.n) + 1, 0);
  ++nodes_histogram[std::size_t(w.n)];
  nodes += w.n;
  for (int i = 0; i < w.n; ++i)
    for (int j = i + 1; j < w.n; ++j) edges += w.edge(i, j) ? 1 : 0;
  // the labels' hop counts, as the planner's trainer computes them
  const GraphTruth t = compute_truth(data::exploration_graph(w));
  bool all = true;
  for (int tg = 0; tg < w.n; ++tg)
    for (int i = 0; i < w.n; ++i) {
      if (i == tg) continue;
      const int h = t.hops[std::size_t(tg) * w.n + i];
      if (h < 1) {
        ++unreachable;
        all = false;
        continue;
      }
      if (hops_histogram.size() <= std::size_t(h)) hops_histogram.resize(std::size_t(h) + 1, 0);
      ++hops_histogram[std::size_t(h)];
    }
  connected += all ? 1 : 0;
  for (const data::LinkPair& p : w.pairs) ++pairs[int(p.kind)];
  coverage += w.coverage;
}

nlohmann::json ExplorationStats::to_json() const {
  const double n = double(std::max<int64_t>(worlds, 1));
  int64_t positives = 0, total_pairs = 0, reachable = 0;
  nlohmann::json kinds = nlohmann::json::object();
  for (int k = 0; k < data::kPairKindCount; ++k) {
    kinds[data::pair_kind_name(data::PairKind(k))] = pairs[k];
    total_pairs += pairs[k];
    if (data::pair_kind_positive(data::PairKind(k))) positives += pairs[k];
  }
  double hop_sum = 0;
  for (std::size_t h = 0; h < hops_histogram.size(); ++h) {
    reachable += hops_histogram[h];
    hop_sum += double(h) * double(hops_histogram[h]);
  }
  return {{"worlds", worlds},
          {"mean_nodes", double(nodes) / n},
          {"nodes_histogram", nodes_histogram},
          {"mean_edges", double(edges) / n},
          {"mean_degree", nodes > 0 ? 2.0 * double(edges) / double(nodes) : 0.0},
          {"connected_fraction", double(connected) / n},
          {"hops_histogram", hops_histogram},
          {"mean_hops", reachable > 0 ? hop_sum / double(reachable) : 0.0},
          {"unreachable_pairs", unreachable},
          {"pairs", total_pairs},
          {"pairs_by_kind", kinds},
          {"positive_fraction", total_pairs > 0 ? double(positives) / double(total_pairs) : 0.0},
          {"mean_coverage", coverage / n},
          {"bytes", bytes},
          {"bytes_per_world", worlds > 0 ? double(bytes) / double(worlds) : 0.0}};
}

Status exploration_file_stats(const std::string& path, ExplorationStats* out, ErrorDetail* detail) {
  data::ExplorationFileReader reader;
  TP_RETURN_IF_ERROR(reader.open(path, detail));
  ExplorationStats s;
  data::ExplorationWorld w;
  while (!reader.done()) {
    TP_RETURN_IF_ERROR(reader.next(&w, detail));
    s.add(w);
  }
  std::error_code ec;
  s.bytes = std::filesystem::file_size(path, ec);
  *out = std::move(s);
  return TP_OK;
}

}  // namespace tp::train
