// Host paths of the integer linear layer (NEON on AArch64: further down). AVX-512BW: the input row minus its zero point is
// widened to int16 once, each weight row is widened 32 at a time and multiplied pairwise into
// int32 (vpmaddwd: exact, no saturation), four output rows share each input load. The
// accumulators are the reference's exactly (integer sums in any order are equal) and the
// epilogue is the reference's requantize(), so the bits are the reference's. AVX-512 VNNI: the
// same kernels with each vpmaddwd + vpaddd fused into one vpdpwssd (dot_acc). The planner's
// int16-input layers run on weights packed as int16 pairs at load (linear_pairs16_avx512: 4 x 6
// tiles, one pass for narrow int16 weights), and sigmoid / tanh read their tables by permutes
// (interpolate_x32), not gathers. AVX2: the int8-weight products here (linear_rows_avx2), the
// planner's int16 layers, gates and messages in qkernels_avx2.cpp. AArch64: the int8-weight
// products here on NEON (vmlal) and, where the CPU has the dot-product instructions, sdot for
// int8 inputs; the planner's int16 layers, gates and messages in qkernels_neon.cpp.
#include "topoplan/nn/qkernels.h"

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <type_traits>

#include "nn/fixed_point_tables.h"
#include "nn/qkernels_avx2.h"
#include "nn/qkernels_neon.h"
#include "nn/requant_lanes.h"

#if defined(__GNUC__) && !defined(__clang__)
// GCC 12's _mm512_reduce_add_epi32, _mm512_extracti64x4_epi64 and _mm512_cvtepi32_epi64 read a
// deliberately undefined vector (its own header)
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define TP_HAVE_QKERNELS_AVX512 1
#define TP_AVX512BW __attribute__((target("avx512f,avx512bw,avx512vl")))
#define TP_AVX2 __attribute__((target("avx2")))
#elif defined(__aarch64__)
#include <arm_neon.h>
#define TP_HAVE_QKERNELS_NEON 1
// the dot-product instructions (sdot, Armv8.2-A's optional FEAT_DotProd), detected at run time
#define TP_NEON_DOT __attribute__((target("arch=armv8.2-a+dotprod")))
#if defined(__linux__)
#include <asm/hwcap.h>
#include <sys/auxv.h>
#endif
#endif

namespace tp::fixed {
namespace {

constexpr int kBlock = 2048;  // input columns widened at a time (16 KB of stack for four rows)

template <typename In, typename Out, typename Store>
void linear_rows_portable(const QuantLinear& layer, const In* x, int rows, int ldx, int32_t x_zero,
                          Out* y, int ldy, Store store) {
  for (int r = 0; r < rows; ++r)
    for (int o = 0; o < layer.out; ++o)
      y[int64_t(r) * ldy + o] = store(linear_accumulator(layer, x + int64_t(r) * ldx, x_zero, o), o);
}

#if TP_HAVE_QKERNELS_AVX512

TP_AVX512BW inline __m512i widen32(const int8_t* p, __mmask32 mask) {
  return _mm512_cvtepi8_epi16(_mm256_maskz_loadu_epi8(mask, p));
}

// acc + the pairwise products of x and w (16 int32 lanes, two int16 products each): vpmaddwd then
// vpaddd on AVX-512BW; one vpdpwssd with VNNI (Vnni: called only where the CPU has it). Both wrap
// modulo 2^32 alike, so both give the reference's exact sums. The VNNI instruction is written as
// inline assembly so that this file keeps one target (AVX-512BW) and the compiler never emits VNNI
// code on its own in the other instantiation.
template <bool Vnni>
TP_AVX512BW inline __m512i dot_acc(__m512i acc, __m512i x, __m512i w) {
  if constexpr (Vnni) {
    asm("vpdpwssd %2, %1, %0" : "+v"(acc) : "v"(x), "v"(w));
    return acc;
  } else {
    return _mm512_add_epi32(acc, _mm512_madd_epi16(x, w));
  }
}

// acc[0..3] += dot(x16[0..n), w_q[0..n)) for four weight rows
template <bool Vnni>
TP_AVX512BW void dot4(const int16_t* x16, int n, const int8_t* w0, const int8_t* w1, const int8_t* w2,
                      const int8_t* w3, int32_t* acc) {
  __m512i a0 = _mm512_setzero_si512(), a1 = a0, a2 = a0, a3 = a0;
  for (int k = 0; k < n; k += 32) {
    const int left = n - k;
    const __mmask32 mask = left >= 32 ? __mmask32(0xFFFFFFFFu) : __mmask32((1u << left) - 1u);
    const __m512i xv = _mm512_maskz_loadu_epi16(mask, x16 + k);
    a0 = dot_acc<Vnni>(a0, xv, widen32(w0 + k, mask));
    a1 = dot_acc<Vnni>(a1, xv, widen32(w1 + k, mask));
    a2 = dot_acc<Vnni>(a2, xv, widen32(w2 + k, mask));
    a3 = dot_acc<Vnni>(a3, xv, widen32(w3 + k, mask));
  }
  acc[0] += _mm512_reduce_add_epi32(a0);
  acc[1] += _mm512_reduce_add_epi32(a1);
  acc[2] += _mm512_reduce_add_epi32(a2);
  acc[3] += _mm512_reduce_add_epi32(a3);
}

TP_AVX512BW void widen_row(const int8_t* x, int n, int32_t x_zero, int16_t* x16) {
  const __m512i zero = _mm512_set1_epi16(int16_t(x_zero));
  for (int k = 0; k < n; k += 32) {
    const int left = n - k;
    const __mmask32 mask = left >= 32 ? __mmask32(0xFFFFFFFFu) : __mmask32((1u << left) - 1u);
    _mm512_mask_storeu_epi16(x16 + k, mask, _mm512_sub_epi16(widen32(x + k, mask), zero));
  }
}

// an int16 row (zero point 0: the callers' int16 inputs are symmetric) needs no widening
TP_AVX512BW void widen_row(const int16_t* x, int n, int32_t, int16_t* x16) {
  for (int k = 0; k < n; k += 32) {
    const int left = n - k;
    const __mmask32 mask = left >= 32 ? __mmask32(0xFFFFFFFFu) : __mmask32((1u << left) - 1u);
    _mm512_mask_storeu_epi16(x16 + k, mask, _mm512_maskz_loadu_epi16(mask, x + k));
  }
}

// acc[r][i] += dot(x16[r], w_i) for four input rows (x16 rows kBlock apart) and four weight rows:
// each weight chunk is widened once for the four rows
template <bool Vnni>
TP_AVX512BW void dot4x4(const int16_t* x16, int n, const int8_t* const w[4], int32_t acc[4][4]) {
  __m512i a[4][4];
  for (int r = 0; r < 4; ++r)
    for (int i = 0; i < 4; ++i) a[r][i] = _mm512_setzero_si512();
  for (int k = 0; k < n; k += 32) {
    const int left = n - k;
    const __mmask32 mask = left >= 32 ? __mmask32(0xFFFFFFFFu) : __mmask32((1u << left) - 1u);
    const __m512i w0 = widen32(w[0] + k, mask), w1 = widen32(w[1] + k, mask);
    const __m512i w2 = widen32(w[2] + k, mask), w3 = widen32(w[3] + k, mask);
    for (int r = 0; r < 4; ++r) {
      const __m512i xv = _mm512_maskz_loadu_epi16(mask, x16 + r * kBlock + k);
      a[r][0] = dot_acc<Vnni>(a[r][0], xv, w0);
      a[r][1] = dot_acc<Vnni>(a[r][1], xv, w1);
      a[r][2] = dot_acc<Vnni>(a[r][2], xv, w2);
      a[r][3] = dot_acc<Vnni>(a[r][3], xv, w3);
    }
  }
  for (int r = 0; r < 4; ++r)
    for (int i = 0; i < 4; ++i) acc[r][i] += _mm512_reduce_add_epi32(a[r][i]);
}

// The packed product's inner loop for NR rows (a compile-time count, so the accumulators stay in
// registers and the loop has no row test) and W weight sets sharing each broadcast input pair
// (the split layer's two halves): acc[h][r] += sum_p pair_p(x_r) * w_h[p], 16 int32 outputs per
// vector (vpmaddwd: exact). `full` pairs are read whole; with `odd`, the last input of each row
// is read alone (its partner 0: the packed weights' pad is 0 too), never past the row.
TP_AVX512BW inline __m512i load_pair_block(const int8_t* w) {
  return _mm512_cvtepi8_epi16(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(w)));
}

// one input pair p of dot_pairs: acc[h][r] += pair_p(x_r) * w_h[p]
template <int NR, int W, bool Vnni>
TP_AVX512BW inline void dot_pair(const int16_t* const* xr, int p, const int8_t* const* w, __m512i (&acc)[W][NR]) {
  __m512i wv[W];
  for (int h = 0; h < W; ++h) wv[h] = load_pair_block(w[h] + int64_t(p) * 32);
  for (int r = 0; r < NR; ++r) {
    int32_t pair;
    std::memcpy(&pair, xr[r] + 2 * p, sizeof pair);
    const __m512i xv = _mm512_set1_epi32(pair);
    for (int h = 0; h < W; ++h) acc[h][r] = dot_acc<Vnni>(acc[h][r], xv, wv[h]);
  }
}

// vpdpwssd's sum is on the loop-carried path (vpmaddwd + vpaddd leave only the add there), so
// with fewer than 8 accumulators the VNNI loop keeps U independent copies, pairs p, p + 1, ...
// going round them, added up at the end (int32 sums wrap alike in any order: the same bits)
template <int NR, int W, bool Vnni>
TP_AVX512BW inline void dot_pairs(const int16_t* const* xr, int full, bool odd, const int8_t* const* w,
                                  __m512i (&acc)[W][NR]) {
  constexpr int U = !Vnni || NR * W >= 8 ? 1 : NR * W >= 4 ? 2 : 4;
  int p = 0;
  if constexpr (U > 1) {
    __m512i part[U - 1][W][NR];
    for (int u = 0; u < U - 1; ++u)
      for (int h = 0; h < W; ++h)
        for (int r = 0; r < NR; ++r) part[u][h][r] = _mm512_setzero_si512();
    for (; p + U <= full; p += U) {
      dot_pair<NR, W, Vnni>(xr, p, w, acc);
      for (int u = 0; u < U - 1; ++u) dot_pair<NR, W, Vnni>(xr, p + 1 + u, w, part[u]);
    }
    for (int u = 0; u < U - 1; ++u)
      for (int h = 0; h < W; ++h)
        for (int r = 0; r < NR; ++r) acc[h][r] = _mm512_add_epi32(acc[h][r], part[u][h][r]);
  }
  for (; p < full; ++p) dot_pair<NR, W, Vnni>(xr, p, w, acc);
  if (odd) {
    __m512i wv[W];
    for (int h = 0; h < W; ++h) wv[h] = load_pair_block(w[h] + int64_t(full) * 32);
    for (int r = 0; r < NR; ++r) {
      const __m512i xv = _mm512_set1_epi32(int32_t(uint16_t(xr[r][2 * full])));
      for (int h = 0; h < W; ++h) acc[h][r] = dot_acc<Vnni>(acc[h][r], xv, wv[h]);
    }
  }
}

// dot_pairs on the first NR < 4 rows of four accumulators (a tail of rows)
template <int NR, int W, bool Vnni>
TP_AVX512BW inline void dot_pairs_first(const int16_t* const* xr, int full, bool odd, const int8_t* const* w,
                                        __m512i (&acc)[W][4]) {
  __m512i a[W][NR];
  for (int h = 0; h < W; ++h)
    for (int r = 0; r < NR; ++r) a[h][r] = acc[h][r];
  dot_pairs<NR, W, Vnni>(xr, full, odd, w, a);
  for (int h = 0; h < W; ++h)
    for (int r = 0; r < NR; ++r) acc[h][r] = a[h][r];
}

// NR = 1..4 rows of dot_pairs, chosen at run time
template <int W, bool Vnni>
TP_AVX512BW inline void dot_pairs_rows(int nr, const int16_t* const* xr, int full, bool odd, const int8_t* const* w,
                                       __m512i (&acc)[W][4]) {
  switch (nr) {
    case 4: dot_pairs<4, W, Vnni>(xr, full, odd, w, acc); break;
    case 3: dot_pairs_first<3, W, Vnni>(xr, full, odd, w, acc); break;
    case 2: dot_pairs_first<2, W, Vnni>(xr, full, odd, w, acc); break;
    default: dot_pairs_first<1, W, Vnni>(xr, full, odd, w, acc); break;
  }
}

// With packed weights (pack_weight_pairs) and in < kBlock: four rows at a time, each vector of
// 16 outputs times a broadcast pair of inputs (vpmaddwd), so no horizontal sum is needed; the
// int32 accumulators are the same exact sums. `epilogue(acc, o0, live, row)` writes the `live`
// outputs o0 .. o0 + live - 1 of row `row` from the 16 accumulators.
template <bool Vnni, typename In, typename Epilogue>
TP_AVX512BW void linear_rows_packed_avx512(const QuantLinear& layer, const In* x, int rows, int ldx, int32_t x_zero,
                                           Epilogue epilogue) {
  alignas(64) int16_t x16[4 * kBlock];
  const int pairs = (layer.in + 1) / 2, blocks = (layer.out + 15) / 16;
  const int16_t* const xr[4] = {x16, x16 + kBlock, x16 + 2 * kBlock, x16 + 3 * kBlock};
  for (int r0 = 0; r0 < rows; r0 += 4) {
    const int nr = rows - r0 < 4 ? rows - r0 : 4;
    for (int rr = 0; rr < nr; ++rr) {
      int16_t* row = x16 + rr * kBlock;
      widen_row(x + int64_t(r0 + rr) * ldx, layer.in, x_zero, row);
      row[layer.in] = 0;  // the pad of an odd row
    }
    for (int b = 0; b < blocks; ++b) {
      const int o0 = b * 16, live = layer.out - o0 < 16 ? layer.out - o0 : 16;
      const __mmask16 mask = __mmask16((1u << live) - 1u);
      const __m512i bias = layer.bias != nullptr ? _mm512_maskz_loadu_epi32(mask, layer.bias + o0) : _mm512_setzero_si512();
      __m512i acc[1][4] = {{bias, bias, bias, bias}};
      const int8_t* const w[1] = {layer.packed + int64_t(b) * pairs * 32};
      dot_pairs_rows<1, Vnni>(nr, xr, pairs, false, w, acc);  // (the widened rows carry their pad)
      for (int rr = 0; rr < nr; ++rr) epilogue(acc[0][rr], o0, live, r0 + rr);
    }
  }
}

// the scalar epilogue: each accumulator through the caller's store (a functor, not a lambda: GCC
// gives lambdas no target attribute, and the intrinsics need one)
template <typename Out, typename Store>
struct StoreEach {
  Out* y;
  int ldy;
  Store& store;
  TP_AVX512BW void operator()(__m512i acc, int o0, int live, int row) const {
    alignas(64) int32_t sums[16];
    _mm512_store_si512(sums, acc);
    Out* yr = y + int64_t(row) * ldy + o0;
    for (int i = 0; i < live; ++i) yr[i] = store(sums[i], o0 + i);
  }
};

template <bool Vnni, typename In, typename Out, typename Store>
TP_AVX512BW void linear_rows_packed_avx512(const QuantLinear& layer, const In* x, int rows, int ldx, int32_t x_zero,
                                           Out* y, int ldy, Store store) {
  linear_rows_packed_avx512<Vnni>(layer, x, rows, ldx, x_zero, StoreEach<Out, Store>{y, ldy, store});
}

// requantize on eight accumulators: the one rounding half up of the exact 64-bit product a * m,
// saturated to int32
TP_AVX512BW __m256i requantize_x8(__m256i a32, __m256i m32, __m256i r32) {
  const __m512i one = _mm512_set1_epi64(1);
  const __m512i a = _mm512_cvtepi32_epi64(a32), m = _mm512_cvtepi32_epi64(m32), r = _mm512_cvtepi32_epi64(r32);
  const __m512i rounded = _mm512_add_epi64(_mm512_mul_epi32(a, m), _mm512_sllv_epi64(one, _mm512_sub_epi64(r, one)));
  return _mm512_cvtsepi64_epi32(_mm512_srav_epi64(rounded, r));
}

// output_q12 on 16 accumulators at once (right = 31 - shift per lane), saturated to int16
TP_AVX512BW __m256i requantize_q12_x16(__m512i acc, __m512i mult, __m512i right) {
  const __m256i lo = requantize_x8(_mm512_castsi512_si256(acc), _mm512_castsi512_si256(mult), _mm512_castsi512_si256(right));
  const __m256i hi = requantize_x8(_mm512_extracti64x4_epi64(acc, 1), _mm512_extracti64x4_epi64(mult, 1),
                                   _mm512_extracti64x4_epi64(right, 1));
  return _mm512_cvtsepi32_epi16(_mm512_inserti64x4(_mm512_castsi256_si512(lo), hi, 1));
}

// the Q3.12 epilogue in vectors: the reference's bits (the same integer rule); the multipliers
// and shifts of every output laid out once per call (`m`, `right`: out rounded up to 16 lanes)
struct StoreQ12 {
  const int32_t* m;
  const int32_t* right;
  int16_t* y;
  int ldy;
  TP_AVX512BW void operator()(__m512i acc, int o0, int live, int row) const {
    const __m256i v = requantize_q12_x16(acc, _mm512_load_si512(m + o0), _mm512_load_si512(right + o0));
    _mm256_mask_storeu_epi16(y + int64_t(row) * ldy + o0, __mmask16((1u << live) - 1u), v);
  }
};

// the int8 epilogue in vectors (output_s8's rule: requantize, + zero point, clamp; the clamp is
// taken before the zero point is added, clamp(v + z, lo, hi) = clamp(v, lo - z, hi - z) + z, so
// no lane overflows), output o of row `row` stored at y[row * row_stride + o * col_stride]
// (col_stride 1: a row-major layer; 1 and `pixels`: a convolution's channel planes)
struct StoreS8 {
  const int32_t* m;
  const int32_t* right;
  int32_t zero, lo, hi;  // lo, hi: the clamp minus the zero point
  int8_t* y;
  int64_t row_stride, col_stride;
  TP_AVX512BW void operator()(__m512i acc, int o0, int live, int row) const {
    const __m512i mult = _mm512_load_si512(m + o0), r = _mm512_load_si512(right + o0);
    const __m256i v0 = requantize_x8(_mm512_castsi512_si256(acc), _mm512_castsi512_si256(mult), _mm512_castsi512_si256(r));
    const __m256i v1 = requantize_x8(_mm512_extracti64x4_epi64(acc, 1), _mm512_extracti64x4_epi64(mult, 1),
                                     _mm512_extracti64x4_epi64(r, 1));
    __m512i v = _mm512_inserti64x4(_mm512_castsi256_si512(v0), v1, 1);
    v = _mm512_add_epi32(_mm512_min_epi32(_mm512_max_epi32(v, _mm512_set1_epi32(lo)), _mm512_set1_epi32(hi)),
                         _mm512_set1_epi32(zero));
    const __m128i bytes = _mm512_cvtepi32_epi8(v);
    int8_t* dst = y + int64_t(row) * row_stride + int64_t(o0) * col_stride;
    if (col_stride == 1) {
      _mm_mask_storeu_epi8(dst, __mmask16((1u << live) - 1u), bytes);
      return;
    }
    alignas(16) int8_t b[16];
    _mm_store_si128(reinterpret_cast<__m128i*>(b), bytes);
    for (int i = 0; i < live; ++i) dst[int64_t(i) * col_stride] = b[i];
  }
};

// An int8 output layer with packed weights (out <= kMaxLaneOutputs, in < kBlock): the packed
// products, StoreS8's epilogue
template <bool Vnni, typename In>
TP_AVX512BW void linear_s8_packed_avx512(const QuantLinear& layer, const In* x, int rows, int ldx, int32_t x_zero,
                                         const QuantOutput& f, int8_t* y, int64_t row_stride, int64_t col_stride) {
  const RequantLanes<int32_t> lanes(nullptr, layer.requant, layer.out);
  linear_rows_packed_avx512<Vnni>(layer, x, rows, ldx, x_zero,
                                  StoreS8{lanes.m, lanes.right, f.zero_point, f.min - f.zero_point, f.max - f.zero_point,
                                          y, row_stride, col_stride});
}

// A Q3.12 (int16) output layer with packed weights: the products above, the requantization in
// vectors
template <bool Vnni, typename In>
TP_AVX512BW void linear_q12_packed_avx512(const QuantLinear& layer, const In* x, int rows, int ldx, int32_t x_zero,
                                          int16_t* y, int ldy) {
  if (layer.out > kMaxLaneOutputs) {
    linear_rows_packed_avx512<Vnni>(layer, x, rows, ldx, x_zero, y, ldy,
                                    [&](int32_t acc, int o) { return output_q12(acc, layer.requant[o]); });
    return;
  }
  const RequantLanes<int32_t> lanes(nullptr, layer.requant, layer.out);
  linear_rows_packed_avx512<Vnni>(layer, x, rows, ldx, x_zero, StoreQ12{lanes.m, lanes.right, y, ldy});
}

// requantize_wide on eight int64 accumulators (right = 31 - shift and m per lane): the same
// 32-bit split of a * m, so the same bits, before its saturation (int64 lanes; beyond int32 they
// saturate alike whether or not z was clamped)
TP_AVX512BW __m512i requantize_wide_x8(__m512i acc, __m512i m, __m512i right) {
  const __m512i one = _mm512_set1_epi64(1), mask32 = _mm512_set1_epi64(0xffffffffLL);
  const __m512i high = _mm512_srai_epi64(acc, 32), low = _mm512_and_si512(acc, mask32);
  const __m512i t = _mm512_add_epi64(_mm512_mul_epu32(low, m), _mm512_sllv_epi64(one, _mm512_sub_epi64(right, one)));
  const __m512i z = _mm512_add_epi64(_mm512_mul_epi32(high, m), _mm512_srli_epi64(t, 32));
  const __m512i t_low = _mm512_and_si512(t, mask32);
  const __m512i k32 = _mm512_set1_epi64(32);
  // right >= 32: z >> (right - 32); else clamp(z, +-2^32) * 2^(32 - right) + (t_low >> right)
  const __mmask8 wide = _mm512_cmpge_epi64_mask(right, k32);
  const __m512i v_wide = _mm512_srav_epi64(z, _mm512_max_epi64(_mm512_sub_epi64(right, k32), _mm512_setzero_si512()));
  const __m512i limit = _mm512_set1_epi64(int64_t(1) << 32);
  const __m512i zc = _mm512_max_epi64(_mm512_min_epi64(z, limit), _mm512_sub_epi64(_mm512_setzero_si512(), limit));
  const __m512i v_narrow = _mm512_add_epi64(_mm512_sllv_epi64(zc, _mm512_max_epi64(_mm512_sub_epi64(k32, right), _mm512_setzero_si512())),
                                            _mm512_srlv_epi64(t_low, right));
  return _mm512_mask_blend_epi64(wide, v_narrow, v_wide);
}

// The wide epilogues' tables: per output its int64 bias, multiplier and right shift (31 - shift),
// padded to 16 lanes (out <= kMaxLaneOutputs), and requantize_wide of bias + an exact sum on eight
// outputs at a time, before the saturation (int64 lanes)
struct WideRequantLanes : RequantLanes<int64_t> {
  using RequantLanes<int64_t>::RequantLanes;
  // outputs o .. o + 7 of an int64 sum without its bias
  TP_AVX512BW __m512i requantize_sum_x8(__m512i sum, int o) const {
    return requantize_wide_x8(_mm512_add_epi64(_mm512_load_si512(bias + o), sum), _mm512_load_si512(m + o),
                              _mm512_load_si512(right + o));
  }
  // the same of an int32 one
  TP_AVX512BW __m512i requantize_x8(__m256i acc, int o) const {
    return requantize_sum_x8(_mm512_cvtepi32_epi64(acc), o);
  }
};

// A split layer (w = 256 hi + lo) with both halves packed, in <= 256 and out <= kMaxLaneOutputs:
// per block of 16 outputs, four rows at a time, one broadcast input pair feeds the hi and the lo
// sums (exact in int32: the same dot products as the two-pass form), then 256 hi + lo in int64
// lanes and the wide epilogue in vectors (WideRequantLanes). The inputs are read in place (the
// pad of an odd row is not read).
template <bool Vnni>
TP_AVX512BW void linear_split_packed_avx512(const QuantLinearSplit& layer, const int16_t* x, int rows, int ldx,
                                            int16_t* y, int ldy) {
  const int in = layer.in, full = in / 2, pairs = (in + 1) / 2, blocks = (layer.out + 15) / 16;
  const WideRequantLanes lanes(layer.bias, layer.requant, layer.out);
  for (int b = 0; b < blocks; ++b) {
    const int o0 = b * 16, live = layer.out - o0 < 16 ? layer.out - o0 : 16;
    const __mmask16 mask = __mmask16((1u << live) - 1u);
    const int8_t* wh = layer.packed_hi + int64_t(b) * pairs * 32;
    const int8_t* wl = layer.packed_lo + int64_t(b) * pairs * 32;
    const int8_t* const w[2] = {wh, wl};
    for (int r0 = 0; r0 < rows; r0 += 4) {
      const int nr = rows - r0 < 4 ? rows - r0 : 4;
      __m512i acc[2][4];
      const int16_t* xr[4];
      for (int rr = 0; rr < 4; ++rr) {
        acc[0][rr] = acc[1][rr] = _mm512_setzero_si512();
        xr[rr] = x + int64_t(r0 + (rr < nr ? rr : 0)) * ldx;
      }
      dot_pairs_rows<2, Vnni>(nr, xr, full, in % 2 != 0, w, acc);
      for (int rr = 0; rr < nr; ++rr) {
        // 256 hi + lo, eight int64 lanes at a time
        const __m256i h[2] = {_mm512_castsi512_si256(acc[0][rr]), _mm512_extracti64x4_epi64(acc[0][rr], 1)};
        const __m256i l[2] = {_mm512_castsi512_si256(acc[1][rr]), _mm512_extracti64x4_epi64(acc[1][rr], 1)};
        __m128i v[2];
        for (int half = 0; half < 2; ++half) {
          const __m512i sum =
              _mm512_add_epi64(_mm512_slli_epi64(_mm512_cvtepi32_epi64(h[half]), 8), _mm512_cvtepi32_epi64(l[half]));
          v[half] = _mm512_cvtsepi64_epi16(lanes.requantize_sum_x8(sum, o0 + 8 * half));
        }
        _mm256_mask_storeu_epi16(y + int64_t(r0 + rr) * ldy + o0, mask,
                                 _mm256_inserti128_si256(_mm256_castsi128_si256(v[0]), v[1], 1));
      }
    }
  }
}

// The products of int16 pair-packed weights (pack_weight_pairs_s16): tiles of NR <= 4 rows x
// NB <= 6 blocks of 16 outputs. Per input pair, NB weight loads (no sign extension) and NR
// broadcasts feed NR * NB vpdpwssd (or vpmaddwd + vpaddd), so the 4 x 6 tile issues 24 products
// per 10 loads; its 24 accumulators keep vpdpwssd's latency off the critical path. The sums are
// the exact int32 sums of the other kernels, so the bits are the same.
template <int NR, int NB, bool Vnni, typename Epilogue>
TP_AVX512BW inline void pairs16_tile(const int16_t* x, int ldx, int r0, const int16_t* w, int64_t block_stride,
                                     int full, bool odd, int o0, int out, const Epilogue& epilogue) {
  const int16_t* xr[NR];
  for (int r = 0; r < NR; ++r) xr[r] = x + int64_t(r0 + r) * ldx;
  __m512i acc[NB][NR];
  for (int b = 0; b < NB; ++b)
    for (int r = 0; r < NR; ++r) acc[b][r] = _mm512_setzero_si512();
  for (int p = 0; p < full; ++p) {
    __m512i wv[NB];
    for (int b = 0; b < NB; ++b) wv[b] = _mm512_loadu_si512(w + b * block_stride + int64_t(p) * 32);
    for (int r = 0; r < NR; ++r) {
      int32_t pair;
      std::memcpy(&pair, xr[r] + 2 * p, sizeof pair);
      const __m512i xv = _mm512_set1_epi32(pair);
      for (int b = 0; b < NB; ++b) acc[b][r] = dot_acc<Vnni>(acc[b][r], xv, wv[b]);
    }
  }
  if (odd) {  // the last input alone, its partner 0 (the packed pad is 0 too), never read past the row
    __m512i wv[NB];
    for (int b = 0; b < NB; ++b) wv[b] = _mm512_loadu_si512(w + b * block_stride + int64_t(full) * 32);
    for (int r = 0; r < NR; ++r) {
      const __m512i xv = _mm512_set1_epi32(int32_t(uint16_t(xr[r][2 * full])));
      for (int b = 0; b < NB; ++b) acc[b][r] = dot_acc<Vnni>(acc[b][r], xv, wv[b]);
    }
  }
  for (int b = 0; b < NB; ++b) {
    const int o = o0 + 16 * b, live = out - o < 16 ? out - o : 16;
    for (int r = 0; r < NR; ++r) epilogue(acc[b][r], o, live, r0 + r);
  }
}

template <int NB, bool Vnni, typename Epilogue>
TP_AVX512BW void pairs16_rows(const int16_t* x, int ldx, int rows, const int16_t* w, int64_t block_stride, int full,
                              bool odd, int o0, int out, const Epilogue& epilogue) {
  int r0 = 0;
  for (; r0 + 4 <= rows; r0 += 4)
    pairs16_tile<4, NB, Vnni>(x, ldx, r0, w, block_stride, full, odd, o0, out, epilogue);
  switch (rows - r0) {
    case 3: pairs16_tile<3, NB, Vnni>(x, ldx, r0, w, block_stride, full, odd, o0, out, epilogue); break;
    case 2: pairs16_tile<2, NB, Vnni>(x, ldx, r0, w, block_stride, full, odd, o0, out, epilogue); break;
    case 1: pairs16_tile<1, NB, Vnni>(x, ldx, r0, w, block_stride, full, odd, o0, out, epilogue); break;
    default: break;
  }
}

// y = epilogue(x W^T) over `rows` int16 rows with W in pack_weight_pairs_s16's layout: groups of
// six blocks (96 outputs), each over every row, so a group's weights (12 KB at 64 inputs) stay
// in L1 while the rows stream past
template <bool Vnni, typename Epilogue>
TP_AVX512BW void linear_pairs16_avx512(const int16_t* packed, int out, int in, const int16_t* x, int rows, int ldx,
                                       const Epilogue& epilogue) {
  const int full = in / 2, pairs = (in + 1) / 2, blocks = (out + 15) / 16;
  const bool odd = in % 2 != 0;
  const int64_t stride = int64_t(pairs) * 32;
  for (int b0 = 0; b0 < blocks; b0 += 6) {
    const int16_t* w = packed + b0 * stride;
    const int o0 = b0 * 16;
    switch (blocks - b0 < 6 ? blocks - b0 : 6) {
      case 6: pairs16_rows<6, Vnni>(x, ldx, rows, w, stride, full, odd, o0, out, epilogue); break;
      case 5: pairs16_rows<5, Vnni>(x, ldx, rows, w, stride, full, odd, o0, out, epilogue); break;
      case 4: pairs16_rows<4, Vnni>(x, ldx, rows, w, stride, full, odd, o0, out, epilogue); break;
      case 3: pairs16_rows<3, Vnni>(x, ldx, rows, w, stride, full, odd, o0, out, epilogue); break;
      case 2: pairs16_rows<2, Vnni>(x, ldx, rows, w, stride, full, odd, o0, out, epilogue); break;
      default: pairs16_rows<1, Vnni>(x, ldx, rows, w, stride, full, odd, o0, out, epilogue); break;
    }
  }
}

// an epilogue after the int32 bias (nullable) is added to the sums: the reference's accumulator,
// bias + sum, in another order (int32 sums are exact, or wrap alike in any order)
template <typename Epilogue>
struct BiasThen {
  const int32_t* bias;
  Epilogue epilogue;
  TP_AVX512BW void operator()(__m512i acc, int o0, int live, int row) const {
    if (bias != nullptr) acc = _mm512_add_epi32(acc, _mm512_maskz_loadu_epi32(__mmask16((1u << live) - 1u), bias + o0));
    epilogue(acc, o0, live, row);
  }
};

// the split layer's epilogue on a narrow layer's exact int32 sums: saturate_int16(requantize_wide(
// bias + acc))
struct StoreWideS16 {
  const WideRequantLanes& lanes;
  int16_t* y;
  int ldy;
  TP_AVX512BW void operator()(__m512i acc, int o0, int live, int row) const {
    const __m128i lo = _mm512_cvtsepi64_epi16(lanes.requantize_x8(_mm512_castsi512_si256(acc), o0));
    const __m128i hi = _mm512_cvtsepi64_epi16(lanes.requantize_x8(_mm512_extracti64x4_epi64(acc, 1), o0 + 8));
    _mm256_mask_storeu_epi16(y + int64_t(row) * ldy + o0, __mmask16((1u << live) - 1u),
                             _mm256_inserti128_si256(_mm256_castsi128_si256(lo), hi, 1));
  }
};

// linear_s32_wide's epilogue on a narrow layer's exact int32 sums: saturate_int32(before +
// requantize_wide(bias + acc)), `before` the output's value with `accumulate`, else 0
struct StoreWideS32 {
  const WideRequantLanes& lanes;
  int32_t* y;
  int ldy;
  bool accumulate;
  TP_AVX512BW __m256i half(__m256i acc, __m256i before, int o) const {
    const __m256i q = _mm512_cvtsepi64_epi32(lanes.requantize_x8(acc, o));
    return _mm512_cvtsepi64_epi32(_mm512_add_epi64(_mm512_cvtepi32_epi64(before), _mm512_cvtepi32_epi64(q)));
  }
  TP_AVX512BW void operator()(__m512i acc, int o0, int live, int row) const {
    int32_t* out = y + int64_t(row) * ldy + o0;
    const __mmask16 mask = __mmask16((1u << live) - 1u);
    const __m512i before = accumulate ? _mm512_maskz_loadu_epi32(mask, out) : _mm512_setzero_si512();
    const __m256i lo = half(_mm512_castsi512_si256(acc), _mm512_castsi512_si256(before), o0);
    const __m256i hi = half(_mm512_extracti64x4_epi64(acc, 1), _mm512_extracti64x4_epi64(before, 1), o0 + 8);
    _mm512_mask_storeu_epi32(out, mask, _mm512_inserti64x4(_mm512_castsi256_si512(lo), hi, 1));
  }
};

// A narrow split layer (packed_narrow, out <= kMaxLaneOutputs): one pass of int16 x int16
// products, exact in int32 by narrow_weight_max, then StoreWideS16
template <bool Vnni>
TP_AVX512BW void linear_narrow_avx512(const QuantLinearSplit& layer, const int16_t* x, int rows, int ldx, int16_t* y,
                                      int ldy) {
  const WideRequantLanes lanes(layer.bias, layer.requant, layer.out);
  linear_pairs16_avx512<Vnni>(layer.packed_narrow, layer.out, layer.in, x, rows, ldx, StoreWideS16{lanes, y, ldy});
}

// A narrow wide layer (QuantLinearWide::packed_narrow, out <= kMaxLaneOutputs): the same pass,
// then StoreWideS32
template <bool Vnni>
TP_AVX512BW void linear_s32_narrow_avx512(const QuantLinearWide& layer, const int16_t* x, int rows, int ldx, int32_t* y,
                                          int ldy, bool accumulate) {
  const WideRequantLanes lanes(layer.bias, layer.requant, layer.out);
  linear_pairs16_avx512<Vnni>(layer.packed_narrow, layer.out, layer.in, x, rows, ldx,
                              StoreWideS32{lanes, y, ldy, accumulate});
}

// Rows four at a time (a 4 x 4 tile of rows and outputs, the rows widened once per block of
// columns), then one at a time; outputs four at a time, the rest by the reference's accumulator.
template <bool Vnni, typename In, typename Out, typename Store>
TP_AVX512BW void linear_rows_avx512(const QuantLinear& layer, const In* x, int rows, int ldx, int32_t x_zero,
                                    Out* y, int ldy, Store store) {
  alignas(64) int16_t x16[4 * kBlock];
  const int64_t in = layer.in;
  const bool one_block = layer.in <= kBlock;  // then the rows are widened once, not per outputs
  int r = 0;
  for (; r + 4 <= rows; r += 4) {
    const In* xr = x + int64_t(r) * ldx;
    if (one_block)
      for (int rr = 0; rr < 4; ++rr) widen_row(xr + int64_t(rr) * ldx, layer.in, x_zero, x16 + rr * kBlock);
    int o = 0;
    for (; o + 4 <= layer.out; o += 4) {
      int32_t acc[4][4];
      for (int rr = 0; rr < 4; ++rr)
        for (int i = 0; i < 4; ++i) acc[rr][i] = layer.bias != nullptr ? layer.bias[o + i] : 0;
      const int8_t* w = layer.weight + int64_t(o) * in;
      for (int k0 = 0; k0 < layer.in; k0 += kBlock) {
        const int n = layer.in - k0 < kBlock ? layer.in - k0 : kBlock;
        if (!one_block)
          for (int rr = 0; rr < 4; ++rr) widen_row(xr + int64_t(rr) * ldx + k0, n, x_zero, x16 + rr * kBlock);
        const int8_t* const wk[4] = {w + k0, w + in + k0, w + 2 * in + k0, w + 3 * in + k0};
        dot4x4<Vnni>(x16, n, wk, acc);
      }
      for (int rr = 0; rr < 4; ++rr)
        for (int i = 0; i < 4; ++i) y[int64_t(r + rr) * ldy + o + i] = store(acc[rr][i], o + i);
    }
    for (; o < layer.out; ++o)
      for (int rr = 0; rr < 4; ++rr)
        y[int64_t(r + rr) * ldy + o] = store(linear_accumulator(layer, xr + int64_t(rr) * ldx, x_zero, o), o);
  }
  for (; r < rows; ++r) {
    const In* xr = x + int64_t(r) * ldx;
    Out* yr = y + int64_t(r) * ldy;
    if (one_block) widen_row(xr, layer.in, x_zero, x16);
    int o = 0;
    for (; o + 4 <= layer.out; o += 4) {
      int32_t acc[4];
      for (int i = 0; i < 4; ++i) acc[i] = layer.bias != nullptr ? layer.bias[o + i] : 0;
      const int8_t* w = layer.weight + int64_t(o) * in;
      for (int k0 = 0; k0 < layer.in; k0 += kBlock) {
        const int n = layer.in - k0 < kBlock ? layer.in - k0 : kBlock;
        if (!one_block) widen_row(xr + k0, n, x_zero, x16);
        dot4<Vnni>(x16, n, w + k0, w + in + k0, w + 2 * in + k0, w + 3 * in + k0, acc);
      }
      for (int i = 0; i < 4; ++i) yr[o + i] = store(acc[i], o + i);
    }
    for (; o < layer.out; ++o) yr[o] = store(linear_accumulator(layer, xr, x_zero, o), o);
  }
}

// linear_accumulator(QuantLinearWide) in vectors: 32 inputs per vpmaddwd, each int32 lane the
// exact sum of two int16 products except where both are (-32768)^2: 2^31 wraps to INT32_MIN, a
// value no other pair of products reaches (their sums are above -2^31), so such a lane gets 2^32
// back as it is widened; the lanes are summed in int64 (exact, as the reference's sum)
TP_AVX512BW int64_t wide_accumulator_avx512(const QuantLinearWide& layer, const int16_t* x, int o) {
  const int16_t* w = layer.weight + int64_t(o) * layer.in;
  const __m512i wrapped = _mm512_set1_epi32(INT32_MIN), two32 = _mm512_set1_epi64(int64_t(1) << 32);
  __m512i lo = _mm512_setzero_si512(), hi = lo;
  for (int k = 0; k < layer.in; k += 32) {
    const int left = layer.in - k;
    const __mmask32 mask = left >= 32 ? __mmask32(0xFFFFFFFFu) : __mmask32((1u << left) - 1u);
    const __m512i p = _mm512_madd_epi16(_mm512_maskz_loadu_epi16(mask, x + k), _mm512_maskz_loadu_epi16(mask, w + k));
    const __mmask16 fix = _mm512_cmpeq_epi32_mask(p, wrapped);
    const __m512i p_lo = _mm512_cvtepi32_epi64(_mm512_castsi512_si256(p));
    const __m512i p_hi = _mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64(p, 1));
    lo = _mm512_add_epi64(lo, _mm512_mask_add_epi64(p_lo, __mmask8(fix), p_lo, two32));
    hi = _mm512_add_epi64(hi, _mm512_mask_add_epi64(p_hi, __mmask8(fix >> 8), p_hi, two32));
  }
  return (layer.bias != nullptr ? layer.bias[o] : 0) + _mm512_reduce_add_epi64(_mm512_add_epi64(lo, hi));
}

// sigmoid_q15 / tanh_q15 (fixed_point.cpp's interpolate) on 32 int16 lanes without gathers: the
// 512 intervals of a table as its left values and its steps t[i + 1] - t[i], 16 vectors each,
// read by eight two-register permutes (64 entries each) and blends on bits 6..8 of the index;
// the interpolation (d * frac + 64) >> 7 is vpmulhrsw of d and frac << 8, the same floor (a
// lookup of gathers took 5 times as long here)
struct LutTable {
  alignas(64) int16_t value[512];
  alignas(64) int16_t step[512];
};
struct LutTables {
  LutTable sigmoid, tanh;
};

void fill_lut(const int16_t* table, LutTable* out) {
  for (int i = 0; i < 512; ++i) {
    out->value[i] = table[i];
    out->step[i] = int16_t(table[i + 1] - table[i]);
  }
}

const LutTables& lut_tables() {
  static const LutTables tables = [] {
    LutTables t;
    fill_lut(kSigmoidTable, &t.sigmoid);
    fill_lut(kTanhTable, &t.tanh);
    return t;
  }();
  return tables;
}

// t[i] for i in 0..511 (int16 lanes)
TP_AVX512BW __attribute__((always_inline)) inline __m512i lookup512(const int16_t* table, __m512i i) {
  const __m512i* t = reinterpret_cast<const __m512i*>(table);
  __m512i g[8];
  for (int k = 0; k < 8; ++k)
    g[k] = _mm512_permutex2var_epi16(_mm512_load_si512(t + 2 * k), i, _mm512_load_si512(t + 2 * k + 1));
  const __mmask32 b6 = _mm512_test_epi16_mask(i, _mm512_set1_epi16(64));
  const __mmask32 b7 = _mm512_test_epi16_mask(i, _mm512_set1_epi16(128));
  const __mmask32 b8 = _mm512_test_epi16_mask(i, _mm512_set1_epi16(256));
  for (int k = 0; k < 4; ++k) g[k] = _mm512_mask_blend_epi16(b6, g[2 * k], g[2 * k + 1]);
  for (int k = 0; k < 2; ++k) g[k] = _mm512_mask_blend_epi16(b7, g[2 * k], g[2 * k + 1]);
  return _mm512_mask_blend_epi16(b8, g[0], g[1]);
}

// the interpolated table at 32 Q3.12 inputs (int16 lanes), Q0.15 out
TP_AVX512BW __attribute__((always_inline)) inline __m512i interpolate_x32(const LutTable& table, __m512i x) {
  const __m512i u = _mm512_xor_si512(x, _mm512_set1_epi16(int16_t(0x8000)));  // x + 32768 as uint16
  const __m512i i = _mm512_srli_epi16(u, 7);
  const __m512i frac8 = _mm512_slli_epi16(_mm512_and_si512(u, _mm512_set1_epi16(127)), 8);
  return _mm512_add_epi16(lookup512(table.value, i), _mm512_mulhrs_epi16(lookup512(table.step, i), frac8));
}

// (a * b + 2^14) >> 15 on int32 lanes (rounding_mul_shift(a, b, 15); the products fit in int32)
TP_AVX512BW __m512i mul_q15(__m512i a, __m512i b) {
  return _mm512_srai_epi32(_mm512_add_epi32(_mm512_mullo_epi32(a, b), _mm512_set1_epi32(1 << 14)), 15);
}

// n + rounding_mul_shift(z, h - n, 15), saturated to int16, on 16 lanes (h - n needs 17 bits)
TP_AVX512BW inline __m256i blend_state_x16(__m256i z, __m256i h, __m256i n) {
  const __m512i n32 = _mm512_cvtepi16_epi32(n);
  return _mm512_cvtsepi32_epi16(
      _mm512_add_epi32(n32, mul_q15(_mm512_cvtepi16_epi32(z), _mm512_sub_epi32(_mm512_cvtepi16_epi32(h), n32))));
}

// gru_unit (qkernels_ref.cpp) on 32 lanes: the gate sums saturate in int16 as the reference's do
// (vpaddsw), r * gh_n is vpmulhrsw (r >= 0, so never -32768 * -32768), the state's blend in two
// halves of int32 lanes
TP_AVX512BW void gru_gates_q15_avx512(const int16_t* gi, const int16_t* gh, const int16_t* h_prev, int16_t* h_out,
                                      int batch, int hidden) {
  const LutTables& lut = lut_tables();
  for (int b = 0; b < batch; ++b) {
    const int16_t* i3 = gi + int64_t(b) * 3 * hidden;
    const int16_t* h3 = gh + int64_t(b) * 3 * hidden;
    const int16_t* hp = h_prev + int64_t(b) * hidden;
    int16_t* ho = h_out + int64_t(b) * hidden;
    for (int j = 0; j < hidden; j += 32) {
      const int left = hidden - j;
      const __mmask32 mask = left >= 32 ? __mmask32(0xFFFFFFFFu) : __mmask32((1u << left) - 1u);
      const int16_t *ir = i3 + j, *iz = ir + hidden, *in = iz + hidden;  // gates r, z, n
      const int16_t *hr = h3 + j, *hz = hr + hidden, *hn = hz + hidden;
      const __m512i r = interpolate_x32(
          lut.sigmoid, _mm512_adds_epi16(_mm512_maskz_loadu_epi16(mask, ir), _mm512_maskz_loadu_epi16(mask, hr)));
      const __m512i z = interpolate_x32(
          lut.sigmoid, _mm512_adds_epi16(_mm512_maskz_loadu_epi16(mask, iz), _mm512_maskz_loadu_epi16(mask, hz)));
      const __m512i reset = _mm512_mulhrs_epi16(r, _mm512_maskz_loadu_epi16(mask, hn));  // Q3.12
      const __m512i n = interpolate_x32(lut.tanh, _mm512_adds_epi16(_mm512_maskz_loadu_epi16(mask, in), reset));
      const __m512i h = _mm512_maskz_loadu_epi16(mask, hp + j);
      const __m256i lo =
          blend_state_x16(_mm512_castsi512_si256(z), _mm512_castsi512_si256(h), _mm512_castsi512_si256(n));
      const __m256i hi = blend_state_x16(_mm512_extracti64x4_epi64(z, 1), _mm512_extracti64x4_epi64(h, 1),
                                         _mm512_extracti64x4_epi64(n, 1));
      _mm512_mask_storeu_epi16(ho + j, mask, _mm512_inserti64x4(_mm512_castsi256_si512(lo), hi, 1));
    }
  }
}

// clamp(a + b, lo, hi) of 16 int32 lanes, the sum exact (in int64 lanes), as int32
TP_AVX512BW __m512i add_clamp_x16(__m512i a, __m512i b, int64_t lo, int64_t hi) {
  const __m512i l = _mm512_set1_epi64(lo), h = _mm512_set1_epi64(hi);
  const __m256i v0 = _mm512_cvtepi64_epi32(_mm512_min_epi64(
      _mm512_max_epi64(_mm512_add_epi64(_mm512_cvtepi32_epi64(_mm512_castsi512_si256(a)),
                                        _mm512_cvtepi32_epi64(_mm512_castsi512_si256(b))), l), h));
  const __m256i v1 = _mm512_cvtepi64_epi32(_mm512_min_epi64(
      _mm512_max_epi64(_mm512_add_epi64(_mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64(a, 1)),
                                        _mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64(b, 1))), l), h));
  return _mm512_inserti64x4(_mm512_castsi256_si512(v0), v1, 1);
}

// one message of 16 lanes: value * gate (|value * gate| < 2^30), requantized and clamped
TP_AVX512BW inline __m256i message_x16(__m512i value, __m512i gate, __m256i mult, __m256i right) {
  const __m512i product = _mm512_mullo_epi32(value, gate);
  const __m256i v0 = requantize_x8(_mm512_castsi512_si256(product), mult, right);
  const __m256i v1 = requantize_x8(_mm512_extracti64x4_epi64(product, 1), mult, right);
  const __m512i v = _mm512_min_epi32(_mm512_max_epi32(_mm512_inserti64x4(_mm512_castsi256_si512(v0), v1, 1),
                                                      _mm512_set1_epi32(-32767)),
                                     _mm512_set1_epi32(32767));
  return _mm512_cvtepi32_epi16(v);
}

// gated_pair_messages_s16_ref 32 lanes at a time: the sums in two halves of 16 int32 lanes, the
// gates' table read once for all 32 (interpolate_x32), the same product and requantization
TP_AVX512BW void gated_pair_messages_s16_avx512(const int32_t* src1, const int32_t* dst1, const int32_t* src2,
                                                const int32_t* dst2, int rows_i, int rows_j, int m, Requant message,
                                                int16_t* out) {
  const LutTable& sigmoid = lut_tables().sigmoid;
  const __m256i mult = _mm256_set1_epi32(message.multiplier), right = _mm256_set1_epi32(31 - message.shift);
  for (int j = 0; j < rows_j; ++j) {
    for (int i = 0; i < rows_i; ++i) {
      const int32_t* s1 = src1 + int64_t(i) * m;
      const int32_t* s2 = src2 + int64_t(i) * m;
      const int32_t* d1 = dst1 + int64_t(j) * m;
      const int32_t* d2 = dst2 + int64_t(j) * m;
      int16_t* o = out + (int64_t(j) * rows_i + i) * m;
      for (int k = 0; k < m; k += 32) {
        __m512i value[2], g[2];
        __mmask16 mask[2];
        for (int h = 0; h < 2; ++h) {
          const int left = m - k - 16 * h;
          mask[h] = left >= 16 ? __mmask16(0xFFFF) : left <= 0 ? __mmask16(0) : __mmask16((1u << left) - 1u);
          const int at = k + 16 * h;
          value[h] = add_clamp_x16(_mm512_maskz_loadu_epi32(mask[h], s1 + at),
                                   _mm512_maskz_loadu_epi32(mask[h], d1 + at), -32767, 32767);
          g[h] = add_clamp_x16(_mm512_maskz_loadu_epi32(mask[h], s2 + at), _mm512_maskz_loadu_epi32(mask[h], d2 + at),
                               -32768, 32767);
        }
        const __m512i g16 =
            _mm512_inserti64x4(_mm512_castsi256_si512(_mm512_cvtepi32_epi16(g[0])), _mm512_cvtepi32_epi16(g[1]), 1);
        const __m512i gate = interpolate_x32(sigmoid, g16);
        const __m512i gate_lo = _mm512_cvtepi16_epi32(_mm512_castsi512_si256(gate));
        _mm256_mask_storeu_epi16(o + k, mask[0], message_x16(value[0], gate_lo, mult, right));
        if (mask[1] != 0) {
          const __m512i gate_hi = _mm512_cvtepi16_epi32(_mm512_extracti64x4_epi64(gate, 1));
          _mm256_mask_storeu_epi16(o + k + 16, mask[1], message_x16(value[1], gate_hi, mult, right));
        }
      }
    }
  }
}

// quantize_s8_ref in 8 double lanes: the same product and sums, each rounded (no FMA), floor,
// the clamp (max first: vmaxpd returns its second operand, lo, for a NaN), exact conversions
TP_AVX512BW void quantize_s8_avx512(const float* x, int64_t n, double inv_scale, double zero, int32_t lo, int32_t hi,
                                    int8_t* out) {
  const __m512d inv = _mm512_set1_pd(inv_scale), z = _mm512_set1_pd(zero), half = _mm512_set1_pd(0.5);
  const __m512d l = _mm512_set1_pd(double(lo)), h = _mm512_set1_pd(double(hi));
  for (int64_t i = 0; i < n; i += 8) {
    const int64_t left = n - i;
    const __mmask8 mask = left >= 8 ? __mmask8(0xFF) : __mmask8((1u << left) - 1u);
    const __m512d v = _mm512_cvtps_pd(_mm256_maskz_loadu_ps(mask, x + i));
    const __m512d q = _mm512_roundscale_pd(_mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(v, inv), z), half),
                                             _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    const __m256i q32 = _mm512_cvtpd_epi32(_mm512_min_pd(_mm512_max_pd(q, l), h));
    _mm_mask_storeu_epi8(out + i, mask, _mm256_cvtepi32_epi8(q32));
  }
}

bool avx512bw_supported() {
  static const bool yes = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                          __builtin_cpu_supports("avx512vl");
  return yes;
}

bool avx512vnni_supported() {
  static const bool yes = avx512bw_supported() && __builtin_cpu_supports("avx512vnni");
  return yes;
}

bool avx2_supported() {
  static const bool yes = __builtin_cpu_supports("avx2");
  return yes;
}

// The path that runs for `path`: Best is what best_quant_path() chose; an explicit path the CPU
// lacks falls back to the next one below it that it has (VNNI, AVX-512BW, AVX2, the reference;
// NEON, absent here, to the detected path)
QuantPath resolved_path(QuantPath path) {
  if (path == QuantPath::Best) path = best_quant_path();
  if (path == QuantPath::Neon || path == QuantPath::NeonDot) return best_quant_path();
  if (path == QuantPath::Avx512Vnni && !avx512vnni_supported()) path = QuantPath::Avx512Bw;
  if (path == QuantPath::Avx512Bw && !avx512bw_supported()) path = QuantPath::Avx2;
  if (path == QuantPath::Avx2 && !avx2_supported()) path = QuantPath::Reference;
  return path;
}

// Whether `path` runs the AVX-512 kernels, whether with VNNI, and whether the AVX2 ones
bool use_avx512(QuantPath path) {
  const QuantPath p = resolved_path(path);
  return p == QuantPath::Avx512Bw || p == QuantPath::Avx512Vnni;
}
bool use_vnni(QuantPath path) { return resolved_path(path) == QuantPath::Avx512Vnni; }
bool use_avx2(QuantPath path) { return resolved_path(path) == QuantPath::Avx2; }

// AVX2: the 4 x 4 tiles of linear_rows_avx512 as 2 rows x 4 outputs (AVX2 has 16 vector
// registers), 16 inputs per vpmaddwd; the inputs past the last whole 16 are summed in scalar code
// (no masked loads), the same exact int32 sums.
TP_AVX2 inline int32_t hsum8(__m256i v) {
  const __m128i s = _mm_add_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
  const __m128i t = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0x4E));
  return _mm_cvtsi128_si32(_mm_add_epi32(t, _mm_shuffle_epi32(t, 0xB1)));
}

TP_AVX2 inline __m256i widen16(const int8_t* p) {
  return _mm256_cvtepi8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
}

// acc[r][i] += dot(x16 row r, w_i) for NR = 1 or 2 rows (kBlock apart) and four weight rows
template <int NR>
TP_AVX2 void dot_rows4_avx2(const int16_t* x16, int n, const int8_t* const w[4], int32_t acc[2][4]) {
  __m256i a[NR][4];
  for (int r = 0; r < NR; ++r)
    for (int i = 0; i < 4; ++i) a[r][i] = _mm256_setzero_si256();
  int k = 0;
  for (; k + 16 <= n; k += 16) {
    __m256i wv[4];
    for (int i = 0; i < 4; ++i) wv[i] = widen16(w[i] + k);
    for (int r = 0; r < NR; ++r) {
      const __m256i xv = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(x16 + r * kBlock + k));
      for (int i = 0; i < 4; ++i) a[r][i] = _mm256_add_epi32(a[r][i], _mm256_madd_epi16(xv, wv[i]));
    }
  }
  for (int r = 0; r < NR; ++r)
    for (int i = 0; i < 4; ++i) {
      int32_t tail = 0;
      for (int kk = k; kk < n; ++kk) tail += int32_t(x16[r * kBlock + kk]) * int32_t(w[i][kk]);
      acc[r][i] += hsum8(a[r][i]) + tail;
    }
}

// linear_rows on AVX2: rows two at a time (widened once per block of columns), outputs four at a
// time, the rest of the outputs by the reference's accumulator
template <typename In, typename Out, typename Store>
TP_AVX2 void linear_rows_avx2(const QuantLinear& layer, const In* x, int rows, int ldx, int32_t x_zero, Out* y,
                              int ldy, Store store) {
  alignas(32) int16_t x16[2 * kBlock];
  const int64_t in = layer.in;
  for (int r = 0; r < rows; r += 2) {
    const int nr = rows - r < 2 ? rows - r : 2;
    const In* xr = x + int64_t(r) * ldx;
    int o = 0;
    for (; o + 4 <= layer.out; o += 4) {
      int32_t acc[2][4];
      for (int rr = 0; rr < 2; ++rr)
        for (int i = 0; i < 4; ++i) acc[rr][i] = layer.bias != nullptr ? layer.bias[o + i] : 0;
      const int8_t* w = layer.weight + int64_t(o) * in;
      for (int k0 = 0; k0 < layer.in; k0 += kBlock) {
        const int n = layer.in - k0 < kBlock ? layer.in - k0 : kBlock;
        for (int rr = 0; rr < nr; ++rr) avx2::widen_row(xr + int64_t(rr) * ldx + k0, n, x_zero, x16 + rr * kBlock);
        const int8_t* const wk[4] = {w + k0, w + in + k0, w + 2 * in + k0, w + 3 * in + k0};
        if (nr == 2) dot_rows4_avx2<2>(x16, n, wk, acc);
        else dot_rows4_avx2<1>(x16, n, wk, acc);
      }
      for (int rr = 0; rr < nr; ++rr)
        for (int i = 0; i < 4; ++i) y[int64_t(r + rr) * ldy + o + i] = store(acc[rr][i], o + i);
    }
    for (; o < layer.out; ++o)
      for (int rr = 0; rr < nr; ++rr)
        y[int64_t(r + rr) * ldy + o] = store(linear_accumulator(layer, xr + int64_t(rr) * ldx, x_zero, o), o);
  }
}

#endif

#if TP_HAVE_QKERNELS_NEON

// Arm (NEON is part of every AArch64 CPU): the row minus its zero point widened to int16 once
// per block, each weight row widened 8 at a time, vmlal into int32 lanes (exact).
void widen_row_neon(const int8_t* x, int n, int32_t x_zero, int16_t* x16) {
  const int16x8_t zero = vdupq_n_s16(int16_t(x_zero));
  int k = 0;
  for (; k + 8 <= n; k += 8) vst1q_s16(x16 + k, vsubq_s16(vmovl_s8(vld1_s8(x + k)), zero));
  for (; k < n; ++k) x16[k] = int16_t(int32_t(x[k]) - x_zero);
}

void widen_row_neon(const int16_t* x, int n, int32_t, int16_t* x16) {
  for (int k = 0; k < n; ++k) x16[k] = x[k];
}

int32_t dot_neon(const int16_t* x16, const int8_t* w, int n) {
  int32x4_t lo = vdupq_n_s32(0), hi = vdupq_n_s32(0);
  int k = 0;
  for (; k + 8 <= n; k += 8) {
    const int16x8_t xv = vld1q_s16(x16 + k);
    const int16x8_t wv = vmovl_s8(vld1_s8(w + k));
    lo = vmlal_s16(lo, vget_low_s16(xv), vget_low_s16(wv));
    hi = vmlal_high_s16(hi, xv, wv);
  }
  int32_t acc = vaddvq_s32(vaddq_s32(lo, hi));
  for (; k < n; ++k) acc += int32_t(x16[k]) * int32_t(w[k]);
  return acc;
}

template <typename In, typename Out, typename Store>
void linear_rows_neon(const QuantLinear& layer, const In* x, int rows, int ldx, int32_t x_zero, Out* y,
                      int ldy, Store store) {
  alignas(16) int16_t x16[kBlock];
  const bool one_block = layer.in <= kBlock;  // then each row is widened once
  for (int r = 0; r < rows; ++r) {
    const In* xr = x + int64_t(r) * ldx;
    if (one_block) widen_row_neon(xr, layer.in, x_zero, x16);
    for (int o = 0; o < layer.out; ++o) {
      int32_t acc = layer.bias != nullptr ? layer.bias[o] : 0;
      const int8_t* w = layer.weight + int64_t(o) * layer.in;
      for (int k0 = 0; k0 < layer.in; k0 += kBlock) {
        const int n = layer.in - k0 < kBlock ? layer.in - k0 : kBlock;
        if (!one_block) widen_row_neon(xr + k0, n, x_zero, x16);
        acc += dot_neon(x16, w + k0, n);
      }
      y[int64_t(r) * ldy + o] = store(acc, o);
    }
  }
}

bool neon_dot_supported() {
#if defined(__linux__) && defined(HWCAP_ASIMDDP)
  static const bool yes = (getauxval(AT_HWCAP) & HWCAP_ASIMDDP) != 0;
  return yes;
#else
  return false;
#endif
}

// acc[i] = sum_k x[k] * w_i[k] and wsum[i] = sum_k w_i[k] for four int8 weight rows: sdot takes
// 16 products into four int32 lanes (exact), the weights' sums by sdot against ones; the inputs
// past the last whole 16 in scalar code
TP_NEON_DOT void dot4_sdot(const int8_t* x, int n, const int8_t* const w[4], int32_t acc[4], int32_t wsum[4]) {
  int32x4_t a[4], s[4];
  for (int i = 0; i < 4; ++i) a[i] = s[i] = vdupq_n_s32(0);
  const int8x16_t ones = vdupq_n_s8(1);
  int k = 0;
  for (; k + 16 <= n; k += 16) {
    const int8x16_t xv = vld1q_s8(x + k);
    for (int i = 0; i < 4; ++i) {
      const int8x16_t wv = vld1q_s8(w[i] + k);
      a[i] = vdotq_s32(a[i], xv, wv);
      s[i] = vdotq_s32(s[i], ones, wv);
    }
  }
  for (int i = 0; i < 4; ++i) {
    int32_t tail = 0, tail_sum = 0;
    for (int kk = k; kk < n; ++kk) {
      tail += int32_t(x[kk]) * int32_t(w[i][kk]);
      tail_sum += w[i][kk];
    }
    acc[i] = vaddvq_s32(a[i]) + tail;
    wsum[i] = vaddvq_s32(s[i]) + tail_sum;
  }
}

// linear_rows for int8 inputs on sdot: sum_k (x[k] - z) w[k] = sum_k x[k] w[k] - z sum_k w[k],
// the same integer (int64 here), so the reference's accumulator. Outputs four at a time (a
// partial group repeats its last weight row and stores only its own outputs), rows within each.
template <typename Out, typename Store>
TP_NEON_DOT void linear_rows_neon_dot(const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero,
                                      Out* y, int ldy, Store store) {
  const int64_t in = layer.in;
  for (int o0 = 0; o0 < layer.out; o0 += 4) {
    const int live = layer.out - o0 < 4 ? layer.out - o0 : 4;
    const int8_t* w[4];
    for (int i = 0; i < 4; ++i) w[i] = layer.weight + int64_t(o0 + (i < live ? i : live - 1)) * in;
    for (int r = 0; r < rows; ++r) {
      int32_t dot[4], wsum[4];
      dot4_sdot(x + int64_t(r) * ldx, layer.in, w, dot, wsum);
      for (int i = 0; i < live; ++i) {
        const int64_t acc = int64_t(layer.bias != nullptr ? layer.bias[o0 + i] : 0) + dot[i] - int64_t(x_zero) * wsum[i];
        y[int64_t(r) * ldy + o0 + i] = store(int32_t(acc), o0 + i);
      }
    }
  }
}

#endif

// The kernels of the planner's int16 layers, gates, messages and quantize_s8 for CPUs without
// AVX-512, one signature per kernel: `vec` is this build's (AVX2 on x86, qkernels_avx2.h; NEON on
// AArch64, qkernels_neon.h), use_vec whether `path` runs them. On AArch64 every path but the
// reference does (an x86 path's name, as elsewhere here, runs NEON).
#if TP_HAVE_QKERNELS_AVX512
#define TP_HAVE_QKERNELS_VEC 1
namespace vec = ::tp::fixed::avx2;
bool use_vec(QuantPath path) { return use_avx2(path); }
#elif TP_HAVE_QKERNELS_NEON
#define TP_HAVE_QKERNELS_VEC 1
namespace vec = ::tp::fixed::neon;
bool use_vec(QuantPath path) { return path != QuantPath::Reference; }
#endif

template <typename In, typename Out, typename Store>
void linear_rows(QuantPath path, const QuantLinear& layer, const In* x, int rows, int ldx, int32_t x_zero,
                 Out* y, int ldy, Store store) {
#if TP_HAVE_QKERNELS_AVX512
  if (use_avx512(path)) {
    const bool vnni = use_vnni(path);
    if (layer.packed != nullptr && layer.in < kBlock) {
      if (vnni) linear_rows_packed_avx512<true>(layer, x, rows, ldx, x_zero, y, ldy, store);
      else linear_rows_packed_avx512<false>(layer, x, rows, ldx, x_zero, y, ldy, store);
    } else {
      if (vnni) linear_rows_avx512<true>(layer, x, rows, ldx, x_zero, y, ldy, store);
      else linear_rows_avx512<false>(layer, x, rows, ldx, x_zero, y, ldy, store);
    }
    return;
  }
  if (use_avx2(path)) {
    linear_rows_avx2(layer, x, rows, ldx, x_zero, y, ldy, store);
    return;
  }
#elif TP_HAVE_QKERNELS_NEON
  if (path != QuantPath::Reference) {
    const QuantPath p = path == QuantPath::Best ? best_quant_path() : path;
    if constexpr (std::is_same_v<In, int8_t>) {
      if (p == QuantPath::NeonDot && neon_dot_supported()) {
        linear_rows_neon_dot(layer, x, rows, ldx, x_zero, y, ldy, store);
        return;
      }
    }
    linear_rows_neon(layer, x, rows, ldx, x_zero, y, ldy, store);
    return;
  }
#endif
  (void)path;
  linear_rows_portable(layer, x, rows, ldx, x_zero, y, ldy, store);
}

}  // namespace

std::size_t packed_weight_pairs_size(int out, int in) {
  return std::size_t((out + 15) / 16) * std::size_t((in + 1) / 2) * 32;
}

namespace {

// pack_weight_pairs' layout, int8 or int16 entries
template <typename W, typename P>
void pack_pairs(const W* weight, int out, int in, P* packed) {
  const int pairs = (in + 1) / 2, blocks = (out + 15) / 16;
  for (int b = 0; b < blocks; ++b)
    for (int p = 0; p < pairs; ++p)
      for (int i = 0; i < 16; ++i)
        for (int h = 0; h < 2; ++h) {
          const int o = b * 16 + i, k = 2 * p + h;
          packed[((std::size_t(b) * pairs + p) * 16 + i) * 2 + h] =
              o < out && k < in ? P(weight[std::size_t(o) * in + k]) : P(0);
        }
}

}  // namespace

void pack_weight_pairs(const int8_t* weight, int out, int in, int8_t* packed) { pack_pairs(weight, out, in, packed); }

std::size_t packed_weight_pairs_s16_size(int out, int in) { return packed_weight_pairs_size(out, in); }

void pack_weight_pairs_s16(const int8_t* weight, int out, int in, int16_t* packed) {
  pack_pairs(weight, out, in, packed);
}
void pack_weight_pairs_s16(const int16_t* weight, int out, int in, int16_t* packed) {
  pack_pairs(weight, out, in, packed);
}

bool quant_path_available(QuantPath path) {
  switch (path) {
    case QuantPath::Reference:
    case QuantPath::Best: return true;
#if TP_HAVE_QKERNELS_AVX512
    case QuantPath::Avx512Bw: return avx512bw_supported();
    case QuantPath::Avx512Vnni: return avx512vnni_supported();
    case QuantPath::Avx2: return avx2_supported();
#elif TP_HAVE_QKERNELS_NEON
    case QuantPath::Neon: return true;
    case QuantPath::NeonDot: return neon_dot_supported();
#endif
    default: return false;
  }
}

namespace {

QuantPath detected_quant_path() {
#if TP_HAVE_QKERNELS_AVX512
  if (avx512vnni_supported()) return QuantPath::Avx512Vnni;
  if (avx512bw_supported()) return QuantPath::Avx512Bw;
  if (avx2_supported()) return QuantPath::Avx2;
#elif TP_HAVE_QKERNELS_NEON
  return neon_dot_supported() ? QuantPath::NeonDot : QuantPath::Neon;
#endif
  return QuantPath::Reference;
}

}  // namespace

QuantPath best_quant_path() {
  static const QuantPath best = [] {
    const char* forced = std::getenv(kQuantPathVariable);
    QuantPath p = QuantPath::Best;
    if (forced != nullptr && quant_path_from_name(forced, &p) && p != QuantPath::Best && quant_path_available(p)) return p;
    return detected_quant_path();
  }();
  return best;
}

const char* quant_path_name(QuantPath path) {
  switch (path) {
    case QuantPath::Reference: return "reference";
    case QuantPath::Best: return quant_path_name(best_quant_path());
    case QuantPath::Avx512Bw: return "avx512bw";
    case QuantPath::Neon: return "neon";
    case QuantPath::Avx512Vnni: return "avx512vnni";
    case QuantPath::Avx2: return "avx2";
    case QuantPath::NeonDot: return "neondot";
  }
  return "unknown";
}

bool quant_path_from_name(const char* name, QuantPath* path) {
  for (QuantPath p : {QuantPath::Reference, QuantPath::Best, QuantPath::Avx2, QuantPath::Avx512Bw, QuantPath::Avx512Vnni,
                      QuantPath::Neon, QuantPath::NeonDot}) {
    const char* n = p == QuantPath::Best ? "best" : quant_path_name(p);
    if (std::strcmp(name, n) == 0) {
      *path = p;
      return true;
    }
  }
  return false;
}

bool quant_path_packs_weight_pairs(QuantPath path) {
  if (path == QuantPath::Best) path = best_quant_path();
  return (path == QuantPath::Avx512Bw || path == QuantPath::Avx512Vnni || path == QuantPath::Avx2) &&
         quant_path_available(path);
}

bool quant_path_packs_weight_pairs_s16(QuantPath path) {
  if (path == QuantPath::Best) path = best_quant_path();
  return quant_path_packs_weight_pairs(path) ||
         ((path == QuantPath::Neon || path == QuantPath::NeonDot) && quant_path_available(path));
}

namespace {

#if TP_HAVE_QKERNELS_AVX512
// whether linear_s8 runs linear_s8_packed_avx512 for the layer
bool s8_packed_path(QuantPath path, const QuantLinear& layer) {
  return use_avx512(path) && layer.packed != nullptr && layer.in < kBlock && layer.out <= kMaxLaneOutputs;
}
// whether the AVX2 path runs the layer on its packed int8 pairs (avx2::linear_*_packed)
bool avx2_packed_path(QuantPath path, const QuantLinear& layer) {
  return use_avx2(path) && layer.packed != nullptr && layer.in < avx2::kWidenedColumns && layer.out <= kMaxLaneOutputs;
}
#endif

// a patch row of the k x k kernel (k a compile-time constant where it is one of the networks',
// so that the copies are moves, not calls)
template <int K>
void gather_patches(const Conv2dShape& shape, int k_runtime, const int8_t* input, int8_t* patches) {
  const int k = K > 0 ? K : k_runtime, oh = shape.out_h(), ow = shape.out_w(), cols = shape.in_c * k * k;
  for (int oy = 0; oy < oh; ++oy) {
    for (int ox = 0; ox < ow; ++ox) {
      int8_t* row = patches + std::size_t(oy * ow + ox) * cols;
      for (int c = 0; c < shape.in_c; ++c) {
        for (int ky = 0; ky < k; ++ky) {
          const int8_t* src = input + (std::size_t(c) * shape.in_h + oy * shape.stride + ky) * shape.in_w + ox * shape.stride;
          std::memcpy(row + (c * k + ky) * k, src, std::size_t(K > 0 ? K : k));
        }
      }
    }
  }
}

}  // namespace

void linear_s8(QuantPath path, const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero,
               const QuantOutput& y_format, int8_t* y, int ldy) {
#if TP_HAVE_QKERNELS_AVX512
  if (s8_packed_path(path, layer)) {
    if (use_vnni(path)) linear_s8_packed_avx512<true>(layer, x, rows, ldx, x_zero, y_format, y, ldy, 1);
    else linear_s8_packed_avx512<false>(layer, x, rows, ldx, x_zero, y_format, y, ldy, 1);
    return;
  }
  if (avx2_packed_path(path, layer)) {
    avx2::linear_s8_packed(layer, x, rows, ldx, x_zero, y_format, y, ldy, 1);
    return;
  }
#endif
  linear_rows(path, layer, x, rows, ldx, x_zero, y, ldy,
              [&](int32_t acc, int o) { return output_s8(acc, layer.requant[o], y_format); });
}

void linear_q12_s32(QuantPath path, const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero,
                    int32_t* y, int ldy) {
#if TP_HAVE_QKERNELS_AVX512
  if (avx2_packed_path(path, layer)) {
    avx2::linear_q12_s32_packed(layer, x, rows, ldx, x_zero, y, ldy);
    return;
  }
#endif
  linear_rows(path, layer, x, rows, ldx, x_zero, y, ldy,
              [&](int32_t acc, int o) { return requantize(acc, layer.requant[o]); });
}

std::size_t conv2d_s8_scratch_bytes(const Conv2dShape& shape) {
  const std::size_t pixels = std::size_t(shape.out_h()) * std::size_t(shape.out_w());
  return pixels * (std::size_t(shape.in_c) * shape.kernel * shape.kernel + std::size_t(shape.out_c));
}

void conv2d_s8(QuantPath path, const Conv2dShape& shape, const QuantLinear& weights, const int8_t* input,
               int32_t x_zero, const QuantOutput& y_format, int8_t* output, int8_t* scratch) {
  if (path == QuantPath::Best) path = best_quant_path();
  if (path == QuantPath::Reference) {
    conv2d_s8_ref(shape, weights, input, x_zero, y_format, output);
    return;
  }
  const int k = shape.kernel, cols = shape.in_c * k * k;
  const int pixels = shape.out_h() * shape.out_w();
  int8_t* patches = scratch;                                // [pixels x cols], PyTorch's (c, ky, kx) order
  int8_t* result = scratch + std::size_t(pixels) * cols;    // [pixels x out_c]
  switch (k) {
    case 8: gather_patches<8>(shape, k, input, patches); break;
    case 4: gather_patches<4>(shape, k, input, patches); break;
    case 3: gather_patches<3>(shape, k, input, patches); break;
    default: gather_patches<0>(shape, k, input, patches); break;
  }
#if TP_HAVE_QKERNELS_AVX512
  if (s8_packed_path(path, weights)) {  // the epilogue writes the channel planes: no transpose
    if (use_vnni(path)) linear_s8_packed_avx512<true>(weights, patches, pixels, cols, x_zero, y_format, output, 1, pixels);
    else linear_s8_packed_avx512<false>(weights, patches, pixels, cols, x_zero, y_format, output, 1, pixels);
    return;
  }
  if (avx2_packed_path(path, weights)) {
    avx2::linear_s8_packed(weights, patches, pixels, cols, x_zero, y_format, output, 1, pixels);
    return;
  }
#endif
  linear_s8(path, weights, patches, pixels, cols, x_zero, y_format, result, shape.out_c);
  for (int p = 0; p < pixels; ++p) {
    for (int o = 0; o < shape.out_c; ++o) output[std::size_t(o) * pixels + p] = result[std::size_t(p) * shape.out_c + o];
  }
}

void linear_q12(QuantPath path, const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero,
                int16_t* y, int ldy) {
#if TP_HAVE_QKERNELS_AVX512
  if (use_avx512(path) && layer.packed != nullptr && layer.in < kBlock) {
    if (use_vnni(path)) linear_q12_packed_avx512<true>(layer, x, rows, ldx, x_zero, y, ldy);
    else linear_q12_packed_avx512<false>(layer, x, rows, ldx, x_zero, y, ldy);
    return;
  }
  if (avx2_packed_path(path, layer)) {
    avx2::linear_q12_packed(layer, x, rows, ldx, x_zero, y, ldy);
    return;
  }
#endif
  linear_rows(path, layer, x, rows, ldx, x_zero, y, ldy,
              [&](int32_t acc, int o) { return output_q12(acc, layer.requant[o]); });
}

void linear_q12_s16(QuantPath path, const QuantLinear& layer, const int16_t* x, int rows, int ldx, int16_t* y,
                    int ldy) {
#if TP_HAVE_QKERNELS_AVX512
  if (use_avx512(path) && layer.packed16 != nullptr && layer.in < kBlock && layer.out <= kMaxLaneOutputs) {
    const RequantLanes<int32_t> lanes(nullptr, layer.requant, layer.out);
    const BiasThen<StoreQ12> store{layer.bias, StoreQ12{lanes.m, lanes.right, y, ldy}};
    if (use_vnni(path)) linear_pairs16_avx512<true>(layer.packed16, layer.out, layer.in, x, rows, ldx, store);
    else linear_pairs16_avx512<false>(layer.packed16, layer.out, layer.in, x, rows, ldx, store);
    return;
  }
#endif
#if TP_HAVE_QKERNELS_VEC
  if (use_vec(path) && layer.packed16 != nullptr && layer.out <= kMaxLaneOutputs) {
    vec::linear_q12_pairs16(layer.packed16, layer.bias, layer.requant, layer.out, layer.in, x, rows, ldx, y, ldy);
    return;
  }
#endif
#if TP_HAVE_QKERNELS_AVX512
  if (avx2_packed_path(path, layer)) {
    avx2::linear_q12_packed(layer, x, rows, ldx, y, ldy);
    return;
  }
  if (use_avx512(path) && layer.packed != nullptr && layer.in < kBlock) {
    if (use_vnni(path)) linear_q12_packed_avx512<true>(layer, x, rows, ldx, 0, y, ldy);
    else linear_q12_packed_avx512<false>(layer, x, rows, ldx, 0, y, ldy);
    return;
  }
#endif
  linear_rows(path, layer, x, rows, ldx, 0, y, ldy,
              [&](int32_t acc, int o) { return output_q12(acc, layer.requant[o]); });
}

void linear_q12_s16_split(QuantPath path, const QuantLinearSplit& layer, const int16_t* x, int rows, int ldx,
                          int16_t* y, int ldy, int32_t* scratch) {
  if (path == QuantPath::Reference) {
    linear_q12_s16_split_ref(layer, x, rows, ldx, y, ldy);
    return;
  }
#if TP_HAVE_QKERNELS_AVX512
  if (use_avx512(path) && layer.packed_narrow != nullptr && layer.out <= kMaxLaneOutputs) {
    if (layer.narrow_bias32 != nullptr) {  // bias + sum exact in int32: the 32-bit epilogue
      const RequantLanes<int32_t> lanes(nullptr, layer.requant, layer.out);
      const BiasThen<StoreQ12> store{layer.narrow_bias32, StoreQ12{lanes.m, lanes.right, y, ldy}};
      if (use_vnni(path)) linear_pairs16_avx512<true>(layer.packed_narrow, layer.out, layer.in, x, rows, ldx, store);
      else linear_pairs16_avx512<false>(layer.packed_narrow, layer.out, layer.in, x, rows, ldx, store);
      return;
    }
    if (use_vnni(path)) linear_narrow_avx512<true>(layer, x, rows, ldx, y, ldy);
    else linear_narrow_avx512<false>(layer, x, rows, ldx, y, ldy);
    return;
  }
  if (use_avx512(path) && layer.packed_hi != nullptr && layer.packed_lo != nullptr && layer.in <= 256 &&
      layer.out <= kMaxLaneOutputs) {
    if (use_vnni(path)) linear_split_packed_avx512<true>(layer, x, rows, ldx, y, ldy);
    else linear_split_packed_avx512<false>(layer, x, rows, ldx, y, ldy);
    return;
  }
#endif
#if TP_HAVE_QKERNELS_VEC
  if (use_vec(path) && layer.packed_narrow != nullptr && layer.out <= kMaxLaneOutputs) {
    if (layer.narrow_bias32 != nullptr) {
      vec::linear_q12_pairs16(layer.packed_narrow, layer.narrow_bias32, layer.requant, layer.out, layer.in, x, rows, ldx,
                              y, ldy);
    } else {
      vec::linear_wide_s16_pairs16(layer.packed_narrow, layer.bias, layer.requant, layer.out, layer.in, x, rows, ldx, y,
                                   ldy);
    }
    return;
  }
#endif
  // the two halves' exact int32 sums (no bias, no requantization), then the wide epilogue
  const QuantLinear hi{layer.hi, nullptr, nullptr, layer.out, layer.in, layer.packed_hi};
  const QuantLinear lo{layer.lo, nullptr, nullptr, layer.out, layer.in, layer.packed_lo};
  int32_t* acc_hi = scratch;
  int32_t* acc_lo = scratch + int64_t(kSplitRows) * layer.out;
  const auto raw = [](int32_t acc, int) { return acc; };
  for (int r0 = 0; r0 < rows; r0 += kSplitRows) {
    const int n = rows - r0 < kSplitRows ? rows - r0 : kSplitRows;
    const int16_t* xr = x + int64_t(r0) * ldx;
    linear_rows(path, hi, xr, n, ldx, 0, acc_hi, layer.out, raw);
    linear_rows(path, lo, xr, n, ldx, 0, acc_lo, layer.out, raw);
    for (int r = 0; r < n; ++r) {
      for (int o = 0; o < layer.out; ++o) {
        const int64_t k = int64_t(r) * layer.out + o;
        const int64_t acc = (layer.bias != nullptr ? layer.bias[o] : 0) + 256 * int64_t(acc_hi[k]) + acc_lo[k];
        y[int64_t(r0 + r) * ldy + o] = saturate_int16(requantize_wide(acc, layer.requant[o]));
      }
    }
  }
}

namespace {

// linear_s32_wide_ref's rows with a host path's accumulator (one output's exact int64 sum)
[[maybe_unused]] void wide_rows(const QuantLinearWide& layer, const int16_t* x, int rows, int ldx, int32_t* y, int ldy,
                                bool accumulate, int64_t (*accumulator)(const QuantLinearWide&, const int16_t*, int)) {
  for (int r = 0; r < rows; ++r) {
    for (int o = 0; o < layer.out; ++o) {
      int32_t& out = y[int64_t(r) * ldy + o];
      const int64_t before = accumulate ? out : 0;
      out = saturate_int32(before + requantize_wide(accumulator(layer, x + int64_t(r) * ldx, o), layer.requant[o]));
    }
  }
}

}  // namespace

void linear_s32_wide(QuantPath path, const QuantLinearWide& layer, const int16_t* x, int rows, int ldx, int32_t* y,
                     int ldy, bool accumulate) {
#if TP_HAVE_QKERNELS_AVX512
  if (use_avx512(path) && layer.packed_narrow != nullptr && layer.out <= kMaxLaneOutputs) {
    if (use_vnni(path)) linear_s32_narrow_avx512<true>(layer, x, rows, ldx, y, ldy, accumulate);
    else linear_s32_narrow_avx512<false>(layer, x, rows, ldx, y, ldy, accumulate);
    return;
  }
  if (use_avx512(path)) {
    wide_rows(layer, x, rows, ldx, y, ldy, accumulate, wide_accumulator_avx512);
    return;
  }
#endif
#if TP_HAVE_QKERNELS_VEC
  if (use_vec(path) && layer.packed_narrow != nullptr && layer.out <= kMaxLaneOutputs) {
    vec::linear_wide_s32_pairs16(layer.packed_narrow, layer.bias, layer.requant, layer.out, layer.in, x, rows, ldx, y,
                                 ldy, accumulate);
    return;
  }
  if (use_vec(path)) {
    wide_rows(layer, x, rows, ldx, y, ldy, accumulate, vec::wide_accumulator);
    return;
  }
#endif
  (void)path;
  linear_s32_wide_ref(layer, x, rows, ldx, y, ldy, accumulate);
}

void gru_gates_q15(QuantPath path, const int16_t* gi, const int16_t* gh, const int16_t* h_prev, int16_t* h_out,
                   int batch, int hidden) {
#if TP_HAVE_QKERNELS_AVX512
  if (use_avx512(path)) {
    gru_gates_q15_avx512(gi, gh, h_prev, h_out, batch, hidden);
    return;
  }
#endif
#if TP_HAVE_QKERNELS_VEC
  if (use_vec(path)) {
    vec::gru_gates_q15(gi, gh, h_prev, h_out, batch, hidden);
    return;
  }
#endif
  (void)path;
  gru_gates_q15_ref(gi, gh, h_prev, h_out, batch, hidden);
}

void quantize_s8(QuantPath path, const float* x, int64_t n, double inv_scale, double zero, int32_t lo, int32_t hi,
                 int8_t* out) {
#if TP_HAVE_QKERNELS_AVX512
  if (use_avx512(path)) {
    quantize_s8_avx512(x, n, inv_scale, zero, lo, hi, out);
    return;
  }
#endif
#if TP_HAVE_QKERNELS_VEC
  if (use_vec(path)) {
    vec::quantize_s8(x, n, inv_scale, zero, lo, hi, out);
    return;
  }
#endif
  (void)path;
  quantize_s8_ref(x, n, inv_scale, zero, lo, hi, out);
}

void gated_pair_messages_s16(QuantPath path, const int32_t* src1, const int32_t* dst1, const int32_t* src2,
                             const int32_t* dst2, int rows_i, int rows_j, int m, Requant message, int16_t* out) {
#if TP_HAVE_QKERNELS_AVX512
  if (use_avx512(path)) {
    gated_pair_messages_s16_avx512(src1, dst1, src2, dst2, rows_i, rows_j, m, message, out);
    return;
  }
#endif
#if TP_HAVE_QKERNELS_VEC
  if (use_vec(path)) {
    vec::gated_pair_messages_s16(src1, dst1, src2, dst2, rows_i, rows_j, m, message, out);
    return;
  }
#endif
  (void)path;
  gated_pair_messages_s16_ref(src1, dst1, src2, dst2, rows_i, rows_j, m, message, out);
}

}  // namespace tp::fixed
