// The synthetic graph set on disk, as `topoplan gen-graphs` writes it (graphs:
// train/synthetic_graphs.h):
//   DIR/{train,val,test}.tpg   binary graph sets (data/graph.h), graph i of split s from seed
//                              synthetic_graph_seed(seed, s, i)
//   DIR/json/<split>_<i>.json  the first `json_examples` graphs of each split
//   DIR/manifest.json          the generator's parameters, the seed rule and each split's summary
// Over the ranks of an MPI job (dist/communicator.h): rank r of P makes the graphs i with
// i % P == r of every split into DIR/shards/<r>-of-<P>/<split>.tpg; once every rank is done,
// rank 0 interleaves the shards by index into DIR/<split>.tpg and writes the manifest: the
// bytes of the single-process run with the same options (every rank must see DIR).
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "dist/communicator.h"
#include "train/synthetic_graphs.h"

namespace tp::train {

constexpr int kSynthSplits = 3;
extern const char* const kSynthSplitNames[kSynthSplits];  // train, val, test

struct SynthSetSpec {
  SynthConfig config;
  uint64_t seed = 1;
  int counts[kSynthSplits] = {4000, 200, 500};
  int json_examples = 3;
};

// The seed of graph `index` of split `split` (0 train, 1 val, 2 test): disjoint streams.
uint64_t synthetic_graph_seed(uint64_t seed, int split, int index);

// Writes the set in `dir` (made if missing); every rank calls it. *manifest (every rank) receives
// what manifest.json holds. on_progress (rank 0 only, nullable): this rank's graphs done and its
// total. *per_rank (nullable; every rank gets the same) receives one object per rank: the graphs
// it made, its seconds making them, graphs/s, its wait for the other ranks after its share, and
// (rank 0) the seconds merging the shards. A rank that fails makes every rank return an error.
Status write_synthetic_set(const SynthSetSpec& spec, const std::string& dir, dist::Communicator& comm,
                           const std::function<void(int64_t done, int64_t total)>& on_progress,
                           nlohmann::json* manifest, ErrorDetail* detail, nlohmann::json* per_rank = nullptr);

}  // namespace tp::train
