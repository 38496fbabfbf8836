// The data parallelism every trainer shares, over threads and over the ranks of an MPI job
// (dist/communicator.h), with one rule for the bits:
//   - every rank runs `threads` workers, numbered globally w = rank * threads + t;
//   - the positions of a batch go to workers by q % (ranks * threads) (each worker runs
//     q = w, w + W, w + 2W, ... of the batch, W = ranks * threads);
//   - the workers' gradient buffers and losses are summed in global worker order
//     (dist/ordered_sum.h), the order one process with W threads sums in.
// So P ranks x T threads give the weights of 1 rank x P*T threads, bit for bit, and the worker
// count that a checkpoint records (train.threads) is W. Every rank holds the whole trainer state
// (weights, optimiser, validation); rank 0 alone writes files; a decision taken on a clock (a time
// limit) is rank 0's, broadcast. A failed collective ends the job (Communicator::abort_job): a
// rank that stopped calling would leave the others waiting.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "dist/communicator.h"
#include "dist/ordered_sum.h"

namespace tp::train {

// Where a rank's time went in this process's training steps.
struct RankTiming {
  int64_t steps = 0;
  int64_t items = 0;     // the batch positions this rank's workers ran
  double step_s = 0.0;   // in the steps, from the workers' start to the reduced gradient
  double wait_s = 0.0;   // of that, waiting for the slowest rank before the reduction
  double reduce_s = 0.0; // of that, in the ordered sum itself (the "allreduce")
};

class DataParallel {
 public:
  // comm: the job's ranks (not owned), null for the single process.
  DataParallel(dist::Communicator* comm, int threads);

  dist::Communicator& comm() const { return *comm_; }
  int rank() const { return comm_->rank(); }
  int ranks() const { return comm_->size(); }
  int threads() const { return threads_; }
  int global_workers() const { return ranks() * threads_; }
  int global_worker(int local) const { return rank() * threads_ + local; }
  bool writes() const { return rank() == 0; }

  // Marks the start of a step (before the workers run).
  void begin_step();
  // Sums the workers' gradient buffers (this rank's, in local worker order, n floats each) into
  // grads[0] and their losses, over every rank, in global worker order; `items` is the batch
  // size. The same bits on every rank. `what` names the trainer in the message of a failure.
  double end_step(const std::vector<float*>& grads, std::size_t n, const std::vector<double>& losses, int items,
                  int64_t step, const char* what);
  // should_stop() (nullable) as rank 0 answers it, on every rank.
  bool stop_requested(const std::function<bool()>& should_stop);

  // For a trainer whose buffers are not one per worker (PPO: one per trajectory chunk, dealt by
  // environment): the ordered sum in an explicit global order (OrderedSum::run with owners),
  // after a barrier, timed as the step's wait and reduction; a step may hold several. Then
  // finish_step counts the step and the items (frames) this rank ran in it.
  void sum_in_order(const std::vector<float*>& local, const std::vector<int>& owners, std::size_t n, float* out,
                    int64_t step, const char* what);
  void finish_step(int64_t items);

  // Ends the job with "topoplan: WHAT step STEP: DETAIL" (a failed collective; step < 0: none).
  [[noreturn]] void abort(const char* what, int64_t step, const ErrorDetail& d);

  const RankTiming& timing() const { return timing_; }

 private:
  std::unique_ptr<dist::Communicator> own_;  // the single process when none was given
  dist::Communicator* comm_;
  int threads_;
  dist::OrderedSum sum_;
  RankTiming timing_;
  double step_start_ = 0.0;
};

}  // namespace tp::train
