#include "dist/ordered_sum.h"

#include <algorithm>
#include <cstring>

namespace tp::dist {

Status OrderedSum::run(Communicator& comm, const std::vector<float*>& local, std::size_t n, float* out,
                       ErrorDetail* detail) {
  if (local.empty()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "ordered sum of no buffers");
  const std::size_t P = std::size_t(comm.size()), T = local.size(), me = std::size_t(comm.rank());
  if (P == 1) {
    // the fold itself, with no transport
    if (out != local[0]) std::memcpy(out, local[0], n * sizeof(float));
    for (std::size_t t = 1; t < T; ++t) {
      const float* b = local[t];
      for (std::size_t i = 0; i < n; ++i) out[i] += b[i];
    }
    return TP_OK;
  }
  if (T * n / P + T > std::size_t(INT32_MAX))
    return fail(detail, TP_ERR_SIZE_OVERFLOW, "ordered sum: %zu x %zu floats over %zu ranks passes MPI's int counts", T,
                n, P);
  auto begin = [&](std::size_t r) { return r * n / P; };
  const std::size_t mine = begin(me + 1) - begin(me);
  // 1-2: slice r of each local buffer, for rank r
  send_.resize(T * n);
  send_counts_.assign(P, 0);
  recv_counts_.assign(P, int(T * mine));
  slice_counts_.assign(P, 0);
  float* at = send_.data();
  for (std::size_t r = 0; r < P; ++r) {
    const std::size_t b = begin(r), len = begin(r + 1) - b;
    for (std::size_t t = 0; t < T; ++t, at += len) std::memcpy(at, local[t] + b, len * sizeof(float));
    send_counts_[r] = int(T * len);
    slice_counts_[r] = int(len);
  }
  recv_.resize(P * T * mine);
  TP_RETURN_IF_ERROR(comm.all_to_all(send_.data(), send_counts_, recv_.data(), recv_counts_, detail));
  // 3: recv_ holds the pieces of rank 0's workers, then rank 1's, ...: global worker order
  slice_.assign(recv_.begin(), recv_.begin() + std::ptrdiff_t(mine));
  for (std::size_t w = 1; w < P * T; ++w) {
    const float* piece = recv_.data() + w * mine;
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
