#include "train/synthetic_graph_set.h"

#include <chrono>
#include <memory>
#include <vector>

#include "data/directories.h"
#include "data/graph.h"
#include "topoplan/core/file_io.h"
#include "topoplan/core/rng.h"

namespace tp::train {

const char* const kSynthSplitNames[kSynthSplits] = {"train", "val", "test"};

namespace {

// the sums behind a split's summary (integers: summed over ranks exactly, in any order)
enum { kNodes, kEdges, kHops, kPairs, kConnected, kSums };

std::string shard_dir(const std::string& dir, int rank, int ranks) {
  return dir + "/shards/" + std::to_string(rank) + "-of-" + std::to_string(ranks);
}

// this rank's graphs of split s (i % P == rank) into `path`, their sums added to `sums`
Status write_split_share(const SynthSetSpec& spec, int s, int rank, int ranks, const std::string& dir,
                         const std::string& path, double* sums, const std::function<void()>& on_graph,
                         ErrorDetail* detail) {
  data::GraphFileWriter writer;
  TP_RETURN_IF_ERROR(writer.open(path, detail));
  const char* name = kSynthSplitNames[s];
  for (int i = rank; i < spec.counts[s]; i += ranks) {
    data::Graph g = generate_graph(spec.config, synthetic_graph_seed(spec.seed, s, i));
    g.name = std::string(name) + "_" + std::to_string(i);
    g.metadata["split"] = name;
    g.metadata["index"] = i;
    const GraphTruth t = compute_truth(g);
    bool conn = true;
    for (int v = 0; v < g.n; ++v) conn &= t.hops[std::size_t(v)] >= 0;
    sums[kConnected] += conn;
    sums[kNodes] += g.n;
    for (float a : g.ground_truth_adjacency) sums[kEdges] += a;
    for (int h : t.hops)
      if (h >= 1) {
        sums[kHops] += h;
        sums[kPairs] += 1;
      }
    TP_RETURN_IF_ERROR(writer.append(g, detail));
    if (i < spec.json_examples)
      TP_RETURN_IF_ERROR(data::write_graph_json(dir + "/json/" + g.name + ".json", g, detail));
    if (on_graph) on_graph();
  }
  return writer.close(detail);
}

// rank 0: graph i of the split from shard i % P, in index order
Status interleave_shards(const std::vector<std::string>& shards, int count, const std::string& path,
                         ErrorDetail* detail) {
  std::vector<std::unique_ptr<data::GraphFileReader>> readers;
  for (const std::string& p : shards) {
    readers.emplace_back(new data::GraphFileReader());
    TP_RETURN_IF_ERROR(readers.back()->open(p, detail));
  }
  data::GraphFileWriter writer;
  TP_RETURN_IF_ERROR(writer.open(path, detail));
  data::Graph g;
  for (int i = 0; i < count; ++i) {
    data::GraphFileReader& r = *readers[std::size_t(i) % readers.size()];
    if (r.done()) return fail(detail, TP_ERR_FILE_TRUNCATED, "%s ends before graph %d", shards[std::size_t(i) % shards.size()].c_str(), i);
    TP_RETURN_IF_ERROR(r.next(&g, detail));
    TP_RETURN_IF_ERROR(writer.append(g, detail));
  }
  return writer.close(detail);
}

// every rank learns whether every rank succeeded
Status all_succeeded(dist::Communicator& comm, Status mine, const ErrorDetail& own, const char* what,
                     ErrorDetail* detail) {
  const double failed = mine == TP_OK ? 0.0 : 1.0;
  std::vector<double> all(std::size_t(comm.size()));
  TP_RETURN_IF_ERROR(comm.all_gather(&failed, 1, all.data(), detail));
  if (mine != TP_OK)
    return comm.size() > 1 ? fail(detail, mine, "rank %d of %d: %s", comm.rank(), comm.size(), own.text)
                           : fail(detail, mine, "%s", own.text);
  for (std::size_t r = 0; r < all.size(); ++r)
    if (all[r] != 0.0) return fail(detail, TP_ERR_IO, "rank %zu of %d failed %s (its message says why)", r, comm.size(), what);
  return TP_OK;
}

}  // namespace

uint64_t synthetic_graph_seed(uint64_t seed, int split, int index) {
  return Rng(seed).split((uint64_t(split + 1) << 32) | uint32_t(index)).next_u64();
}

Status write_synthetic_set(const SynthSetSpec& spec, const std::string& dir, dist::Communicator& comm,
                           const std::function<void(int64_t, int64_t)>& on_progress, nlohmann::json* manifest,
                           ErrorDetail* detail, nlohmann::json* per_rank) {
  const auto now_s = []() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  };
  const double t0 = now_s();
  const int P = comm.size(), me = comm.rank();
  // 1. this rank's share of every split (the whole split on one rank: straight into DIR)
  const std::string own_dir = P > 1 ? shard_dir(dir, me, P) : dir;
  double sums[kSynthSplits][kSums] = {};
  int64_t mine = 0, done = 0;
  for (int s = 0; s < kSynthSplits; ++s) mine += spec.counts[s] > me ? (spec.counts[s] - me + P - 1) / P : 0;
  ErrorDetail own;
  Status made = data::make_directories(dir + "/json", &own);
  if (made == TP_OK && P > 1) made = data::make_directories(own_dir, &own);
  for (int s = 0; s < kSynthSplits && made == TP_OK; ++s) {
    const auto tick = [&]() {
      if (on_progress && me == 0) on_progress(++done, mine);
    };
    made = write_split_share(spec, s, me, P, dir, own_dir + "/" + kSynthSplitNames[s] + ".tpg", sums[s], tick, &own);
  }
  const double t_made = now_s();
  TP_RETURN_IF_ERROR(all_succeeded(comm, made, own, "making its share of the graphs", detail));
  const double t_waited = now_s();
  // 2. every rank's sums, added in rank order
  std::vector<double> all(std::size_t(P) * kSynthSplits * kSums);
  TP_RETURN_IF_ERROR(comm.all_gather(&sums[0][0], kSynthSplits * kSums, all.data(), detail));
  double total[kSynthSplits][kSums] = {};
  for (int r = 0; r < P; ++r)
    for (int s = 0; s < kSynthSplits; ++s)
      for (int k = 0; k < kSums; ++k) total[s][k] += all[(std::size_t(r) * kSynthSplits + s) * kSums + k];
  // 3. the summary and the manifest (the same on every rank)
  nlohmann::json summary = nlohmann::json::object();
  for (int s = 0; s < kSynthSplits; ++s) {
    const double c = std::max(1, spec.counts[s]);
    const double* t = total[s];
    summary[kSynthSplitNames[s]] = {{"graphs", spec.counts[s]},
                                    {"path", dir + "/" + kSynthSplitNames[s] + ".tpg"},
                                    {"mean_nodes", t[kNodes] / c},
                                    {"mean_directed_edges", t[kEdges] / c},
                                    {"mean_hops", t[kPairs] > 0 ? t[kHops] / t[kPairs] : 0.0},
                                    {"connected_fraction", t[kConnected] / c}};
  }
  const SynthConfig& sc = spec.config;
  *manifest = {
      {"generator", "topoplan gen-graphs (src/train/synthetic_graphs.h)"},
      {"seed", spec.seed},
      {"graph_seed", "Rng(seed).split(((split + 1) << 32) | index).next_u64(), split 0 train 1 val 2 test"},
      {"config",
       {{"n_min", sc.n_min},
        {"n_max", sc.n_max},
        {"side_m", sc.side},
        {"max_range_m", sc.max_range},
        {"long_walls", sc.long_walls},
        {"stubs", sc.stubs},
        {"noise", sc.noise}}},
      {"splits", summary}};
  // 4. rank 0: the shards interleaved into the splits, then the manifest
  Status wrote = TP_OK;
  own.clear();
  const double t_merge = now_s();
  if (me == 0) {
    for (int s = 0; s < kSynthSplits && wrote == TP_OK && P > 1; ++s) {
      std::vector<std::string> shards;
      for (int r = 0; r < P; ++r) shards.push_back(shard_dir(dir, r, P) + "/" + kSynthSplitNames[s] + ".tpg");
      wrote = interleave_shards(shards, spec.counts[s], dir + "/" + kSynthSplitNames[s] + ".tpg", &own);
    }
    if (wrote == TP_OK) {
      const std::string text = manifest->dump(1) + "\n";
      wrote = write_file_atomically(dir + "/manifest.json", text.data(), text.size(), &own);
    }
  }
  const double merge_s = now_s() - t_merge;
  TP_RETURN_IF_ERROR(all_succeeded(comm, wrote, own, "writing the merged splits", detail));
  if (per_rank) {
    // what each rank did: its graphs, making them, waiting for the others, merging (rank 0)
    constexpr int kFields = 4;
    const double fields[kFields] = {double(mine), t_made - t0, t_waited - t_made, merge_s};
    std::vector<double> every(std::size_t(P) * kFields);
    TP_RETURN_IF_ERROR(comm.all_gather(fields, kFields, every.data(), detail));
    *per_rank = nlohmann::json::array();
    for (int r = 0; r < P; ++r) {
      const double* v = every.data() + std::size_t(r) * kFields;
      per_rank->push_back({{"rank", r},
                           {"graphs", int64_t(v[0])},
                           {"seconds", v[1]},
                           {"graphs_per_s", v[1] > 0 ? v[0] / v[1] : 0.0},
                           {"wait_s", v[2]},
                           {"merge_s", v[3]}});
    }
  }
  return TP_OK;
}

}  // namespace tp::train
