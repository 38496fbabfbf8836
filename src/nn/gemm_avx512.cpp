// The host backend's own fp32 GEMM for AVX-512 hosts (see gemm_avx512.h). Compiled for the
// build's baseline; only the functions marked TP_AVX512 use AVX-512, and they run only after the
// CPU check.
#include "nn/gemm_avx512.h"

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define TP_HAVE_GEMM_AVX512 1
#define TP_AVX512 __attribute__((target("avx512f,fma")))
#endif

namespace tp::detail {

void gemm_pack_transposed(const float* b, int n, int k, int ldb, float* packed) {
  const int ld = gemm_packed_ld(n);
  for (int kk = 0; kk < k; ++kk) {
    float* row = packed + std::size_t(kk) * std::size_t(ld);
    for (int j = 0; j < n; ++j) row[j] = b[std::size_t(j) * std::size_t(ldb) + std::size_t(kk)];
    for (int j = n; j < ld; ++j) row[j] = 0.0f;
  }
}

#if defined(TP_HAVE_GEMM_AVX512)

bool gemm_avx512_supported() { return __builtin_cpu_supports("avx512f"); }

namespace {

constexpr int kMaxRows = 8;   // 8 rows x 3 vectors = 24 accumulators, 3 B vectors, a broadcast
constexpr int kDepth = 128;   // k per pass: a 48-column slice of Bk (24 KB) stays in L1

// ROWS rows x NV vectors of 16 columns over k in [k0, k1). first: this pass starts C (beta and
// bias apply); later passes add to it. tail: valid columns of the last vector (the others are
// full).
template <int ROWS, int NV>
TP_AVX512 void block(const float* a, int lda, const float* bk, int ldbk, float* c, int ldc, int k0, int k1,
                     __mmask16 tail, const float* bias, bool accumulate, bool first) {
  __m512 acc[ROWS][3];
#pragma GCC unroll 8
  for (int r = 0; r < ROWS; ++r) {
    acc[r][0] = _mm512_setzero_ps();
    acc[r][1] = _mm512_setzero_ps();
    acc[r][2] = _mm512_setzero_ps();
  }
  const __mmask16 m0 = NV == 1 ? tail : __mmask16(0xffff), m1 = NV == 2 ? tail : __mmask16(0xffff);
  const float* w = bk + std::size_t(k0) * std::size_t(ldbk);
  for (int kk = k0; kk < k1; ++kk, w += ldbk) {
    const __m512 b0 = _mm512_maskz_loadu_ps(m0, w);
    const __m512 b1 = NV > 1 ? _mm512_maskz_loadu_ps(m1, w + 16) : _mm512_setzero_ps();
    const __m512 b2 = NV > 2 ? _mm512_maskz_loadu_ps(tail, w + 32) : _mm512_setzero_ps();
#pragma GCC unroll 8
    for (int r = 0; r < ROWS; ++r) {
      const __m512 x = _mm512_set1_ps(a[std::size_t(r) * std::size_t(lda) + std::size_t(kk)]);
      acc[r][0] = _mm512_fmadd_ps(x, b0, acc[r][0]);
      if (NV > 1) acc[r][1] = _mm512_fmadd_ps(x, b1, acc[r][1]);
      if (NV > 2) acc[r][2] = _mm512_fmadd_ps(x, b2, acc[r][2]);
    }
  }
  // the epilogue reads acc through a plain array so the loop above keeps it in registers
  alignas(64) float out[ROWS][48];
#pragma GCC unroll 8
  for (int r = 0; r < ROWS; ++r) {
    _mm512_store_ps(out[r], acc[r][0]);
    if (NV > 1) _mm512_store_ps(out[r] + 16, acc[r][1]);
    if (NV > 2) _mm512_store_ps(out[r] + 32, acc[r][2]);
  }
  const bool add_c = !first || accumulate, add_bias = first && bias != nullptr;
  for (int r = 0; r < ROWS; ++r) {
    float* row = c + std::size_t(r) * std::size_t(ldc);
    for (int v = 0; v < NV; ++v) {
      const __mmask16 m = v + 1 < NV ? __mmask16(0xffff) : tail;
      __m512 o = _mm512_load_ps(out[r] + 16 * v);
      if (add_c) o = _mm512_add_ps(o, _mm512_maskz_loadu_ps(m, row + 16 * v));
      if (add_bias) o = _mm512_add_ps(o, _mm512_maskz_loadu_ps(m, bias + 16 * v));
      _mm512_mask_storeu_ps(row + 16 * v, m, o);
    }
  }
}

using BlockFn = void (*)(const float*, int, const float*, int, float*, int, int, int, __mmask16, const float*, bool,
                         bool);

template <int NV>
constexpr BlockFn kBlocks[kMaxRows + 1] = {nullptr,         block<1, NV>, block<2, NV>, block<3, NV>, block<4, NV>,
                                          block<5, NV>, block<6, NV>, block<7, NV>, block<8, NV>};

}  // namespace

TP_AVX512 void gemm_rows_avx512(const float* a, int lda, const float* bk, int ldbk, float* c, int ldc, int m, int n,
                                int k, const float* bias, bool accumulate) {
  if (m <= 0 || n <= 0) return;
  const int blocks = (m + kMaxRows - 1) / kMaxRows;
  const int base = m / blocks, extra = m % blocks;
  for (int c0 = 0; c0 < n; c0 += 48) {
    const int cols = n - c0 < 48 ? n - c0 : 48;
    const int nv = (cols + 15) / 16;
    const int left = cols - 16 * (nv - 1);  // 1 .. 16 columns in the last vector
    const __mmask16 tail = left >= 16 ? __mmask16(0xffff) : __mmask16((1u << left) - 1u);
    const BlockFn* fns = nv == 3 ? kBlocks<3> : nv == 2 ? kBlocks<2> : kBlocks<1>;
    const float* bias_c = bias != nullptr ? bias + c0 : nullptr;
    // k = 0: the passes below never run; C still gets beta and bias
    const int depth = k > 0 ? k : 1;
    for (int k0 = 0; k0 < depth; k0 += kDepth) {
      const int k1 = k0 + kDepth < k ? k0 + kDepth : k;
      int row = 0;
      for (int b = 0; b < blocks; ++b) {
        const int rows = base + (b < extra ? 1 : 0);
        fns[rows](a + std::size_t(row) * std::size_t(lda), lda, bk + c0, ldbk, c + std::size_t(row) * std::size_t(ldc) + c0,
                  ldc, k0, k1 > k0 ? k1 : k0, tail, bias_c, accumulate, k0 == 0);
        row += rows;
      }
    }
  }
}

#else

bool gemm_avx512_supported() { return false; }
void gemm_rows_avx512(const float*, int, const float*, int, float*, int, int, int, int, const float*, bool) {}

#endif

}  // namespace tp::detail
