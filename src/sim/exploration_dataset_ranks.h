// An exploration data set made by the ranks of an MPI job (dist/communicator.h), on top of the
// shards and the merge of sim/exploration_dataset.h:
//   - rank r of P makes shard r/P (the worlds w with w % P == r: a pure function of the world
//     index, the rank and P) in DIR/shards/<r>-of-<P>, resumable as any shard;
//   - once every rank has finished, rank 0 merges the shards into DIR: manifest.json and the
//     split files, the bytes of the single-process run with the same options. The shard
//     directories stay (a rerun of the same command finds them complete and merges again);
//     every rank must see DIR (a shared file system).
#pragma once

#include <string>
#include <vector>

#include "dist/communicator.h"
#include "sim/exploration_dataset.h"

namespace tp::sim {

// The shard directory of rank `rank` of `ranks` in `dir`.
std::string rank_shard_dir(const std::string& dir, int rank, int ranks);

// Every rank calls it. *report (every rank): the whole data set (worlds, generated and reused
// summed over the ranks; seconds: this call's wall time on this rank; complete and bytes: of the
// merged files); *per_rank (every rank, nullable): each rank's own report, in rank order. A rank
// that fails makes every rank return an error (the failing rank's message on that rank; the
// others name it), no rank waits forever.
Status generate_dataset_on_ranks(const DatasetSpec& spec, const std::string& dir, const GenerateOptions& options,
                                 dist::Communicator& comm, GenerateReport* report,
                                 std::vector<GenerateReport>* per_rank, ErrorDetail* detail);

}  // namespace tp::sim
