// Internal: the host backend's own fp32 GEMM for AVX-512 CPUs (chosen at run time, like the
// fused GRU step). It exists so that a state's products need no library call at all: oneDNN's
// primitive execution allocates and frees its argument maps on every call, and a planner pass
// or a policy step on the host backend must not allocate. It serves C = beta C + A op(B) + bias
// with A not transposed, where op(B) is read as rows of a [k x n] matrix: B itself when
// trans_b is false (conv's im2col columns), or a packed transpose made once per constant weight
// (gemm_pack_transposed) when trans_b is true (PyTorch Linear weights).
#pragma once

#include <cstddef>

namespace tp::detail {

// True when this CPU runs the kernel (AVX-512 F).
bool gemm_avx512_supported();

// Packed layout of a constant B [n x k] (row stride ldb): its transpose, [k x n16] row-major with
// n16 = n rounded up to 16 and zero columns past n.
inline int gemm_packed_ld(int n) { return (n + 15) / 16 * 16; }
inline std::size_t gemm_packed_floats(int n, int k) { return std::size_t(gemm_packed_ld(n)) * std::size_t(k); }
void gemm_pack_transposed(const float* b, int n, int k, int ldb, float* packed);

// C[m x n] (row stride ldc) = (accumulate ? C : 0) + A[m x k] (lda) * Bk[k x n] (ldbk) + bias[n]
// (bias may be null). Bk rows are read 16 columns at a time with masks past n, so Bk needs no
// padding. Allocates nothing.
void gemm_rows_avx512(const float* a, int lda, const float* bk, int ldbk, float* c, int ldc, int m, int n, int k,
                      const float* bias, bool accumulate);

}  // namespace tp::detail
