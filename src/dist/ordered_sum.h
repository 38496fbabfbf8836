// The deterministic sum of gradient buffers over every worker of every rank: the one reduction
// of the data-parallel trainers.
//
// Workers are numbered globally, w = rank * T + t (T local workers per rank, the same on every
// rank), and the result is, element by element, the left fold in worker order
//     sum[i] = (...((b_0[i] + b_1[i]) + b_2[i]) + ...) + b_{W-1}[i],   W = P * T,
// the order one process with W threads sums in, so P ranks x T threads give the bits of 1 rank x
// P*T threads. (MPI_Allreduce fixes no summation order, hence no MPI_Allreduce.)
//
// Algorithm (a reduce-scatter and an all-gather, each by rank order; bandwidth independent of P):
//   1. the n elements are cut into P contiguous slices, slice r = [r*n/P, (r+1)*n/P);
//   2. all-to-all: every rank sends slice r of each of its T buffers to rank r;
//   3. rank r folds its slice over the P*T received pieces in global worker order;
//   4. all-gather: every rank receives every summed slice.
// Each rank sends and receives about (T + 1) * n floats per call, whatever P is.
#pragma once

#include <cstddef>
#include <vector>

#include "dist/communicator.h"

namespace tp::dist {

class OrderedSum {
 public:
  // Sums `local` (this rank's T buffers of n floats each, in local worker order) over every rank
  // into out[0..n) (may be local[0]); the same bits on every rank.
  Status run(Communicator& comm, const std::vector<float*>& local, std::size_t n, float* out, ErrorDetail* detail);
  // The same sum in an explicit global order whose buffers' owners interleave (PPO's chunks,
  // dealt by environment): buffer k of the order lives on rank owners[k] (the same vector on
  // every rank), `local` holds this rank's buffers in increasing k (possibly none); the result is
  // the left fold over k. run() above is this with owners[w] = w / T.
  Status run(Communicator& comm, const std::vector<float*>& local, const std::vector<int>& owners, std::size_t n,
             float* out, ErrorDetail* detail);

 private:
  std::vector<float> send_, recv_, slice_;  // reused from call to call
  std::vector<int> send_counts_, recv_counts_, slice_counts_, owners_;
  std::vector<std::size_t> first_;  // per rank: its first piece in the received pieces
};

// The sum in global worker order of one double per worker (the losses): every rank contributes
// its T values, every rank gets the same sum.
Status ordered_sum(Communicator& comm, const std::vector<double>& local, double* out, ErrorDetail* detail);

}  // namespace tp::dist
