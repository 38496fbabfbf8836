#include "dist/ordered_sum.h"

#include <algorithm>
#include <cstring>

namespace tp::dist {

Status OrderedSum::run(Communicator& comm, const std::vector<float*>& local, std::size_t n, float* out,
                       ErrorDetail* detail) {
  if (local.empty()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "ordered sum of no buffers");
  const int P = comm.size(), T = int(local.size());
  owners_.resize(std::size_t(P) * std::size_t(T));
  for (std::size_t w = 0; w < owners_.size(); ++w) owners_[w] = int(w) / T;
  return run(comm, local, owners_, n, out, detail);
}

Status OrderedSum::run(Communicator& comm, const std::vector<float*>& local, const std::vector<int>& owners,
                       std::size_t n, float* out, ErrorDetail* detail) {
  const std::size_t P = std::size_t(comm.size()), me = std::size_t(comm.rank()), K = owners.size();
  // pieces per rank, and where each rank's pieces start among the received ones (rank order)
  std::vector<std::size_t> count(P, 0);
  for (const int o : owners) {
    if (o < 0 || std::size_t(o) >= P)
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "ordered sum: a buffer owned by rank %d of %zu", o, P);
    ++count[std::size_t(o)];
  }
  if (K == 0) return fail(detail, TP_ERR_INVALID_ARGUMENT, "ordered sum of no buffers");
  if (count[me] != local.size())
    return fail(detail, TP_ERR_SIZE_MISMATCH, "ordered sum: rank %zu holds %zu buffers, the order gives it %zu", me,
                local.size(), count[me]);
  if (P == 1) {
    // the fold itself, with no transport
    if (out != local[0]) std::memmove(out, local[0], n * sizeof(float));
    for (std::size_t k = 1; k < K; ++k) {
      const float* b = local[k];
      for (std::size_t i = 0; i < n; ++i) out[i] += b[i];
    }
    return TP_OK;
  }
  if (K * (n / P + 1) > std::size_t(INT32_MAX))
    return fail(detail, TP_ERR_SIZE_OVERFLOW, "ordered sum: %zu x %zu floats over %zu ranks passes MPI's int counts", K,
                n, P);
  auto begin = [&](std::size_t r) { return r * n / P; };
  const std::size_t mine = begin(me + 1) - begin(me), L = local.size();
  // 1-2: slice r of each local buffer, for rank r
  send_.resize(L * n);
  send_counts_.assign(P, 0);
  recv_counts_.assign(P, 0);
  slice_counts_.assign(P, 0);
  first_.assign(P, 0);
  float* at = send_.data();
  for (std::size_t r = 0; r < P; ++r) {
    const std::size_t b = begin(r), len = begin(r + 1) - b;
    for (std::size_t t = 0; t < L; ++t, at += len) std::memcpy(at, local[t] + b, len * sizeof(float));
    send_counts_[r] = int(L * len);
    slice_counts_[r] = int(len);
    recv_counts_[r] = int(count[r] * mine);
    if (r > 0) first_[r] = first_[r - 1] + count[r - 1];
  }
  recv_.resize(K * mine);
  TP_RETURN_IF_ERROR(comm.all_to_all(send_.data(), send_counts_, recv_.data(), recv_counts_, detail));
  // 3: recv_ holds rank 0's pieces (in its order), then rank 1's, ...: fold them in the global order
  std::vector<std::size_t> next = first_;
  for (std::size_t k = 0; k < K; ++k) {
    const float* piece = recv_.data() + next[std::size_t(owners[k])]++ * mine;
    if (k == 0) slice_.assign(piece, piece + mine);
    else
      for (std::size_t i = 0; i < mine; ++i) slice_[i] += piece[i];
  }
  // 4: every summed slice to every rank
  return comm.all_gather(slice_.data(), out, slice_counts_, detail);
}

Status ordered_sum(Communicator& comm, const std::vector<double>& local, double* out, ErrorDetail* detail) {
  std::vector<double> all(local.size() * std::size_t(comm.size()));
  TP_RETURN_IF_ERROR(comm.all_gather(local.data(), local.size(), all.data(), detail));
  double sum = 0.0;
  for (double v : all) sum += v;
  *out = sum;
  return TP_OK;
}

}  // namespace tp::dist
