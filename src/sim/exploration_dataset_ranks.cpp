#include "sim/exploration_dataset_ranks.h"

#include <chrono>
#include <filesystem>

namespace tp::sim {
namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// every rank learns whether every rank succeeded: the first failing rank, or -1
Status first_failed_rank(dist::Communicator& comm, bool ok, int* failed, ErrorDetail* detail) {
  const double mine = ok ? 0.0 : 1.0;
  std::vector<double> all(std::size_t(comm.size()));
  TP_RETURN_IF_ERROR(comm.all_gather(&mine, 1, all.data(), detail));
  *failed = -1;
  for (std::size_t r = 0; r < all.size() && *failed < 0; ++r)
    if (all[r] != 0.0) *failed = int(r);
  return TP_OK;
}

}  // namespace

std::string rank_shard_dir(const std::string& dir, int rank, int ranks) {
  return dir + "/shards/" + std::to_string(rank) + "-of-" + std::to_string(ranks);
}

Status generate_dataset_on_ranks(const DatasetSpec& spec, const std::string& dir, const GenerateOptions& options,
                                 dist::Communicator& comm, GenerateReport* report,
                                 std::vector<GenerateReport>* per_rank, ErrorDetail* detail) {
  const double t0 = now_s();
  const int P = comm.size(), me = comm.rank();
  // 1. this rank's shard
  GenerateReport mine;
  ErrorDetail own;
  const Status made = generate_dataset(spec, ShardSpec{me, P}, rank_shard_dir(dir, me, P), options, &mine, &own);
  int failed = -1;
  TP_RETURN_IF_ERROR(first_failed_rank(comm, made == TP_OK, &failed, detail));
  if (made != TP_OK) return fail(detail, made, "rank %d of %d: %s", me, P, own.text);
  if (failed >= 0) return fail(detail, TP_ERR_IO, "rank %d of %d failed making its shard (its message says why)", failed, P);
  // 2. every rank's numbers, to every rank
  const double numbers[5] = {double(mine.worlds), double(mine.reused), double(mine.generated),
                             mine.complete ? 1.0 : 0.0, mine.seconds};
  std::vector<double> all(5 * std::size_t(P));
  TP_RETURN_IF_ERROR(comm.all_gather(numbers, 5, all.data(), detail));
  GenerateReport whole;
  bool complete = true;
  if (per_rank) per_rank->clear();
  for (int r = 0; r < P; ++r) {
    const double* v = all.data() + 5 * r;
    GenerateReport g;
    g.worlds = int64_t(v[0]);
    g.reused = int64_t(v[1]);
    g.generated = int64_t(v[2]);
    g.complete = v[3] != 0.0;
    g.seconds = v[4];
    whole.worlds += g.worlds;
    whole.reused += g.reused;
    whole.generated += g.generated;
    complete &= g.complete;
    if (per_rank) per_rank->push_back(g);
  }
  // 3. rank 0 merges once every shard is complete (a run stopped early merges nothing)
  Status merged = TP_OK;
  ErrorDetail merge_error;
  if (complete && me == 0) {
    std::vector<std::string> shards;
    for (int r = 0; r < P; ++r) shards.push_back(rank_shard_dir(dir, r, P));
    merged = merge_datasets(shards, dir, &merge_error);
    if (merged == TP_OK)
      for (int s = 0; s < kSplitCount; ++s) {
        std::error_code ec;
        whole.bytes += uint64_t(std::filesystem::file_size(split_path(dir, s), ec));
      }
  }
  TP_RETURN_IF_ERROR(first_failed_rank(comm, merged == TP_OK, &failed, detail));
  if (merged != TP_OK) return fail(detail, merged, "rank 0 merging the shards: %s", merge_error.text);
  if (failed >= 0) return fail(detail, TP_ERR_IO, "rank 0 failed merging the shards of %s", dir.c_str());
  uint64_t bytes = whole.bytes;
  TP_RETURN_IF_ERROR(comm.broadcast(&bytes, sizeof(bytes), 0, detail));
  whole.bytes = bytes;
  whole.complete = complete;
  whole.seconds = now_s() - t0;
  *report = whole;
  return TP_OK;
}

}  // namespace tp::sim
