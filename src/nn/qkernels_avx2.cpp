// The AVX2 kernels of the planner's int16-input layers, GRU gates and gated messages, the int8
// pair-packed products of all three networks, and the float inputs' quantization
// (qkernels_avx2.h). AVX2 has 16 vector registers of 8 int32 lanes, no 64-bit arithmetic shift,
// min or max, and no masked loads; the helpers below build those from what it has, and tails are
// copied through small zero-padded buffers, never read past a row. Every sum is the reference's
// exact integer sum and every rounding its rule, so the bits are the reference's.
#include "nn/qkernels_avx2.h"

#if defined(__x86_64__) && defined(__GNUC__)

#include <immintrin.h>

#include <cstring>

#include "nn/fixed_point_tables.h"
#include "nn/requant_lanes.h"

#define TP_AVX2 __attribute__((target("avx2")))

namespace tp::fixed::avx2 {
namespace {

// ---- lane helpers -------------------------------------------------------------------------

// x >> n per int64 lane, arithmetic (n in 0..63): the logical shift of x's magnitude bits
TP_AVX2 inline __m256i sra_epi64(__m256i x, __m256i n) {
  const __m256i sign = _mm256_cmpgt_epi64(_mm256_setzero_si256(), x);
  return _mm256_xor_si256(_mm256_srlv_epi64(_mm256_xor_si256(x, sign), n), sign);
}

TP_AVX2 inline __m256i clamp_epi64(__m256i x, __m256i lo, __m256i hi) {
  x = _mm256_blendv_epi8(x, lo, _mm256_cmpgt_epi64(lo, x));
  return _mm256_blendv_epi8(x, hi, _mm256_cmpgt_epi64(x, hi));
}

TP_AVX2 inline __m256i clamp_epi32(__m256i x, int32_t lo, int32_t hi) {
  return _mm256_min_epi32(_mm256_max_epi32(x, _mm256_set1_epi32(lo)), _mm256_set1_epi32(hi));
}

// clamp(a + b, lo, hi) of int32 lanes with the sum taken exactly: where a + b wraps, the true
// sum lies beyond int32 on a's side, so it clamps to that end
TP_AVX2 inline __m256i add_clamp_x8(__m256i a, __m256i b, int32_t lo, int32_t hi) {
  const __m256i sum = _mm256_add_epi32(a, b);
  const __m256i wrapped = _mm256_srai_epi32(_mm256_and_si256(_mm256_xor_si256(a, sum), _mm256_xor_si256(b, sum)), 31);
  const __m256i l = _mm256_set1_epi32(lo), h = _mm256_set1_epi32(hi);
  const __m256i inside = _mm256_min_epi32(_mm256_max_epi32(sum, l), h);
  const __m256i beyond = _mm256_blendv_epi8(h, l, _mm256_srai_epi32(a, 31));
  return _mm256_blendv_epi8(inside, beyond, wrapped);
}

// 8 int32 lanes as 8 int16, saturated
TP_AVX2 inline __m128i pack_s16(__m256i v) {
  return _mm_packs_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
}

// the low 32 bits of two sets of four int64 lanes as eight int32 lanes (lo's first)
TP_AVX2 inline __m256i low32_x8(__m256i lo, __m256i hi) {
  const __m256i even = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
  return _mm256_inserti128_si256(_mm256_castsi128_si256(_mm256_castsi256_si128(_mm256_permutevar8x32_epi32(lo, even))),
                                 _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(hi, even)), 1);
}

// the first `live` (1..8) values of p, the rest 0
TP_AVX2 inline __m128i load_s16(const int16_t* p, int live) {
  if (live == 8) return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
  alignas(16) int16_t t[8] = {};
  std::memcpy(t, p, sizeof(int16_t) * std::size_t(live));
  return _mm_load_si128(reinterpret_cast<const __m128i*>(t));
}
TP_AVX2 inline __m256i load_s32(const int32_t* p, int live) {
  if (live == 8) return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
  alignas(32) int32_t t[8] = {};
  std::memcpy(t, p, sizeof(int32_t) * std::size_t(live));
  return _mm256_load_si256(reinterpret_cast<const __m256i*>(t));
}
TP_AVX2 inline void store_s16(int16_t* p, __m128i v, int live) {
  if (live == 8) {
    _mm_storeu_si128(reinterpret_cast<__m128i*>(p), v);
    return;
  }
  alignas(16) int16_t t[8];
  _mm_store_si128(reinterpret_cast<__m128i*>(t), v);
  std::memcpy(p, t, sizeof(int16_t) * std::size_t(live));
}
TP_AVX2 inline void store_s32(int32_t* p, __m256i v, int live) {
  if (live == 8) {
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), v);
    return;
  }
  alignas(32) int32_t t[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(t), v);
  std::memcpy(p, t, sizeof(int32_t) * std::size_t(live));
}

// ---- requantization ----------------------------------------------------------------------

// (product + 2^(right - 1)) >> right per int64 lane (requantize's rounding half up)
TP_AVX2 inline __m256i round_shift_x4(__m256i product, __m256i right) {
  const __m256i one = _mm256_set1_epi64x(1);
  return sra_epi64(_mm256_add_epi64(product, _mm256_sllv_epi64(one, _mm256_sub_epi64(right, one))), right);
}

// requantize(acc, r) clamped to [lo, hi] (int64 lanes of a range inside int32, so the
// reference's int32 saturation before the clamp changes nothing) on 8 int32 lanes, with the
// multiplier m and right = 31 - shift per lane: the exact 64-bit products of the even lanes,
// then of the odd ones
TP_AVX2 inline __m256i requantize_clamp_x8(__m256i acc, __m256i m, __m256i right, __m256i lo, __m256i hi) {
  const __m256i low32 = _mm256_set1_epi64x(0xffffffffLL);
  const __m256i even = round_shift_x4(_mm256_mul_epi32(acc, m), _mm256_and_si256(right, low32));
  const __m256i odd = round_shift_x4(_mm256_mul_epi32(_mm256_srli_epi64(acc, 32), _mm256_srli_epi64(m, 32)),
                                     _mm256_srli_epi64(right, 32));
  return _mm256_blend_epi32(clamp_epi64(even, lo, hi), _mm256_slli_epi64(clamp_epi64(odd, lo, hi), 32), 0xAA);
}

// requantize_wide on four int64 lanes (m and right = 31 - shift per lane), before its int32
// saturation: fixed_point.h's split of a * m into z * 2^32 + t, the same steps lane by lane
TP_AVX2 inline __m256i requantize_wide_x4(__m256i acc, __m256i m, __m256i right) {
  const __m256i one = _mm256_set1_epi64x(1), mask32 = _mm256_set1_epi64x(0xffffffffLL);
  const __m256i k32 = _mm256_set1_epi64x(32), zero = _mm256_setzero_si256();
  const __m256i high = sra_epi64(acc, k32), low = _mm256_and_si256(acc, mask32);
  const __m256i t = _mm256_add_epi64(_mm256_mul_epu32(low, m), _mm256_sllv_epi64(one, _mm256_sub_epi64(right, one)));
  const __m256i z = _mm256_add_epi64(_mm256_mul_epi32(high, m), _mm256_srli_epi64(t, 32));
  const __m256i t_low = _mm256_and_si256(t, mask32);
  // right >= 32: z >> (right - 32); else clamp(z, +-2^32) * 2^(32 - right) + (t_low >> right).
  // The shift counts are small int64 values, so a max of their 32-bit halves with 0 is their max
  // with 0
  const __m256i v_wide = sra_epi64(z, _mm256_max_epi32(_mm256_sub_epi64(right, k32), zero));
  const __m256i limit = _mm256_set1_epi64x(int64_t(1) << 32);
  const __m256i zc = clamp_epi64(z, _mm256_sub_epi64(zero, limit), limit);
  const __m256i v_narrow = _mm256_add_epi64(_mm256_sllv_epi64(zc, _mm256_max_epi32(_mm256_sub_epi64(k32, right), zero)),
                                            _mm256_srlv_epi64(t_low, right));
  return _mm256_blendv_epi8(v_narrow, v_wide, _mm256_cmpgt_epi64(right, _mm256_set1_epi64x(31)));
}

// clamp(requantize(bias + acc), lo, hi) of outputs o .. o + 7 from the 32-bit tables
TP_AVX2 inline __m256i requantize_lanes_x8(const RequantLanes<int32_t>& lanes, __m256i acc, int o, int64_t lo,
                                           int64_t hi) {
  const __m256i a = _mm256_add_epi32(acc, _mm256_load_si256(reinterpret_cast<const __m256i*>(lanes.bias + o)));
  return requantize_clamp_x8(a, _mm256_load_si256(reinterpret_cast<const __m256i*>(lanes.m + o)),
                             _mm256_load_si256(reinterpret_cast<const __m256i*>(lanes.right + o)),
                             _mm256_set1_epi64x(lo), _mm256_set1_epi64x(hi));
}

// requantize_wide's per-output tables (requant_lanes.h) and the epilogue step on them
struct WideLanes : RequantLanes<int64_t> {
  using RequantLanes<int64_t>::RequantLanes;
  // requantize_wide(bias + acc) of outputs o .. o + 3 (int64 lanes, before the saturation)
  TP_AVX2 __m256i requantize_x4(__m256i acc, int o) const {
    const __m256i a = _mm256_add_epi64(_mm256_load_si256(reinterpret_cast<const __m256i*>(bias + o)), acc);
    return requantize_wide_x4(a, _mm256_load_si256(reinterpret_cast<const __m256i*>(m + o)),
                              _mm256_load_si256(reinterpret_cast<const __m256i*>(right + o)));
  }
};

// The epilogues, on the exact int32 sums of outputs o .. o + 7 of one row (`live` of them stored)

// output_q12(bias + acc)
struct StoreQ12 {
  const RequantLanes<int32_t>& lanes;
  int16_t* y;
  int ldy;
  TP_AVX2 void operator()(__m256i acc, int o, int live, int row) const {
    const __m256i v = requantize_lanes_x8(lanes, acc, o, -32768, 32767);
    store_s16(y + int64_t(row) * ldy + o, pack_s16(v), live);
  }
};

// output_s8(bias + acc): requantize, + zero point, clamp; the clamp taken before the zero point
// is added, clamp(v + z, lo, hi) = clamp(v, lo - z, hi - z) + z. Output o of row `row` goes to
// y[row * row_stride + o * col_stride] (col_stride 1: a row-major layer; `pixels`: a
// convolution's channel planes).
struct StoreS8 {
  const RequantLanes<int32_t>& lanes;
  int32_t zero, lo, hi;  // lo, hi: the clamp minus the zero point
  int8_t* y;
  int64_t row_stride, col_stride;
  TP_AVX2 void operator()(__m256i acc, int o, int live, int row) const {
    const __m256i v = _mm256_add_epi32(requantize_lanes_x8(lanes, acc, o, lo, hi), _mm256_set1_epi32(zero));
    const __m128i v16 = pack_s16(v);  // within int8: no saturation
    alignas(16) int8_t bytes[16];
    _mm_store_si128(reinterpret_cast<__m128i*>(bytes), _mm_packs_epi16(v16, v16));
    int8_t* dst = y + int64_t(row) * row_stride + int64_t(o) * col_stride;
    if (col_stride == 1) {
      std::memcpy(dst, bytes, std::size_t(live));
      return;
    }
    for (int i = 0; i < live; ++i) dst[int64_t(i) * col_stride] = bytes[i];
  }
};

// requantize(bias + acc), saturated to int32 (linear_q12_s32)
struct StoreS32 {
  const RequantLanes<int32_t>& lanes;
  int32_t* y;
  int ldy;
  TP_AVX2 void operator()(__m256i acc, int o, int live, int row) const {
    const __m256i v = requantize_lanes_x8(lanes, acc, o, INT32_MIN, INT32_MAX);
    store_s32(y + int64_t(row) * ldy + o, v, live);
  }
};

// saturate_int16(requantize_wide(bias + acc))
struct StoreWideS16 {
  const WideLanes& lanes;
  int16_t* y;
  int ldy;
  TP_AVX2 void operator()(__m256i acc, int o, int live, int row) const {
    const __m256i lo = _mm256_set1_epi64x(-32768), hi = _mm256_set1_epi64x(32767);
    const __m256i v0 = clamp_epi64(lanes.requantize_x4(_mm256_cvtepi32_epi64(_mm256_castsi256_si128(acc)), o), lo, hi);
    const __m256i v1 = clamp_epi64(lanes.requantize_x4(_mm256_cvtepi32_epi64(_mm256_extracti128_si256(acc, 1)), o + 4), lo, hi);
    store_s16(y + int64_t(row) * ldy + o, pack_s16(low32_x8(v0, v1)), live);
  }
};

// saturate_int32(before + saturate_int32(requantize_wide(bias + acc))), `before` the output's
// value with `accumulate`, else 0
struct StoreWideS32 {
  const WideLanes& lanes;
  int32_t* y;
  int ldy;
  bool accumulate;
  TP_AVX2 __m256i half(__m256i acc64, __m128i before, int o) const {
    const __m256i lo = _mm256_set1_epi64x(INT32_MIN), hi = _mm256_set1_epi64x(INT32_MAX);
    const __m256i q = clamp_epi64(lanes.requantize_x4(acc64, o), lo, hi);
    return clamp_epi64(_mm256_add_epi64(_mm256_cvtepi32_epi64(before), q), lo, hi);
  }
  TP_AVX2 void operator()(__m256i acc, int o, int live, int row) const {
    int32_t* out = y + int64_t(row) * ldy + o;
    const __m256i before = accumulate ? load_s32(out, live) : _mm256_setzero_si256();
    const __m256i v0 = half(_mm256_cvtepi32_epi64(_mm256_castsi256_si128(acc)), _mm256_castsi256_si128(before), o);
    const __m256i v1 = half(_mm256_cvtepi32_epi64(_mm256_extracti128_si256(acc, 1)), _mm256_extracti128_si256(before, 1), o + 4);
    store_s32(out, low32_x8(v0, v1), live);
  }
};

// ---- products of pair-packed weights (int16 or int8) --------------------------------------

// 8 outputs' weight pairs of a packed block as 16 int16 lanes: int16 pairs as they are, int8 ones
// (pack_weight_pairs: 16 bytes per 8 outputs) sign-extended
TP_AVX2 inline __m256i load_pairs(const int16_t* w) { return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(w)); }
TP_AVX2 inline __m256i load_pairs(const int8_t* w) {
  return _mm256_cvtepi8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(w)));
}

// The sums of one tile: NR <= 4 rows x one block of 16 outputs (two vectors of 8), into
// sums[r][0..15]. Per input pair, two weight loads and NR broadcasts feed 2 NR vpmaddwd (exact:
// no pair of products here reaches 2^31, the callers' weights are int8 or narrow), each added
// into its int32 accumulator. Kept apart from the epilogue (noinline), so that the eight
// accumulators stay in registers through the loop.
template <int NR, typename W>
TP_AVX2 __attribute__((noinline)) void pairs_sums(const int16_t* x, int64_t ldx, const W* w, int full, bool odd,
                                                  int32_t (*sums)[16]) {
  __m256i acc[NR][2];
  for (int r = 0; r < NR; ++r) acc[r][0] = acc[r][1] = _mm256_setzero_si256();
  for (int p = 0; p < full; ++p) {
    const __m256i w0 = load_pairs(w + int64_t(p) * 32);
    const __m256i w1 = load_pairs(w + int64_t(p) * 32 + 16);
    for (int r = 0; r < NR; ++r) {
      int32_t pair;
      std::memcpy(&pair, x + r * ldx + 2 * p, sizeof pair);
      const __m256i xv = _mm256_set1_epi32(pair);
      acc[r][0] = _mm256_add_epi32(acc[r][0], _mm256_madd_epi16(xv, w0));
      acc[r][1] = _mm256_add_epi32(acc[r][1], _mm256_madd_epi16(xv, w1));
    }
  }
  if (odd) {  // the last input alone, its partner 0 (the packed pad is 0 too), never read past the row
    const __m256i w0 = load_pairs(w + int64_t(full) * 32);
    const __m256i w1 = load_pairs(w + int64_t(full) * 32 + 16);
    for (int r = 0; r < NR; ++r) {
      const __m256i xv = _mm256_set1_epi32(int32_t(uint16_t(x[r * ldx + 2 * full])));
      acc[r][0] = _mm256_add_epi32(acc[r][0], _mm256_madd_epi16(xv, w0));
      acc[r][1] = _mm256_add_epi32(acc[r][1], _mm256_madd_epi16(xv, w1));
    }
  }
  for (int r = 0; r < NR; ++r) {
    _mm256_store_si256(reinterpret_cast<__m256i*>(sums[r]), acc[r][0]);
    _mm256_store_si256(reinterpret_cast<__m256i*>(sums[r] + 8), acc[r][1]);
  }
}

// one tile's sums, then the epilogue of its outputs o0 .. o0 + 15 (those below `out`); row r0 + r
// of the tile is x[(r0 + r) * ldx ...] and is stored as row `row0 + r`
template <int NR, typename W, typename Epilogue>
TP_AVX2 inline void pairs_tile(const int16_t* x, int64_t ldx, int r0, int row0, const W* w, int full, bool odd, int o0,
                               int out, const Epilogue& epilogue) {
  alignas(32) int32_t sums[NR][16];
  pairs_sums<NR>(x + int64_t(r0) * ldx, ldx, w, full, odd, sums);
  for (int h = 0; h < 2; ++h) {
    const int o = o0 + 8 * h, live = out - o < 8 ? out - o : 8;
    if (live <= 0) break;
    for (int r = 0; r < NR; ++r)
      epilogue(_mm256_load_si256(reinterpret_cast<const __m256i*>(sums[r] + 8 * h)), o, live, row0 + r);
  }
}

// NR = 1..4 rows of tiles, chosen at run time
template <typename W, typename Epilogue>
TP_AVX2 inline void pairs_tiles(int nr, const int16_t* x, int64_t ldx, int r0, int row0, const W* w, int full, bool odd,
                                int o0, int out, const Epilogue& epilogue) {
  switch (nr) {
    case 4: pairs_tile<4>(x, ldx, r0, row0, w, full, odd, o0, out, epilogue); break;
    case 3: pairs_tile<3>(x, ldx, r0, row0, w, full, odd, o0, out, epilogue); break;
    case 2: pairs_tile<2>(x, ldx, r0, row0, w, full, odd, o0, out, epilogue); break;
    default: pairs_tile<1>(x, ldx, r0, row0, w, full, odd, o0, out, epilogue); break;
  }
}

// epilogue(x W^T) over `rows` int16 rows, W in pack_weight_pairs_s16's layout: block by block of
// 16 outputs (2 KB of weights at 64 inputs, in L1 while the rows pass), four rows at a time
template <typename Epilogue>
TP_AVX2 void linear_pairs16(const int16_t* packed, int out, int in, const int16_t* x, int rows, int ldx,
                            const Epilogue& epilogue) {
  const int full = in / 2, pairs = (in + 1) / 2, blocks = (out + 15) / 16;
  const bool odd = in % 2 != 0;
  for (int b = 0; b < blocks; ++b) {
    const int16_t* w = packed + int64_t(b) * pairs * 32;
    const int o0 = b * 16;
    for (int r0 = 0; r0 < rows; r0 += 4)
      pairs_tiles(rows - r0 < 4 ? rows - r0 : 4, x, ldx, r0, r0, w, full, odd, o0, out, epilogue);
  }
}

// epilogue(x W^T) with int8 weights in pack_weight_pairs' layout (in < kWidenedColumns): four rows
// at a time widened to int16 (minus the zero point; an odd row's pad set to 0), then every block
// of 16 outputs over them
template <typename In, typename Epilogue>
TP_AVX2 void linear_pairs8(const QuantLinear& layer, const In* x, int rows, int ldx, int32_t x_zero,
                           const Epilogue& epilogue) {
  alignas(32) int16_t x16[4 * kWidenedColumns];
  const int pairs = (layer.in + 1) / 2, blocks = (layer.out + 15) / 16;
  for (int r0 = 0; r0 < rows; r0 += 4) {
    const int nr = rows - r0 < 4 ? rows - r0 : 4;
    for (int rr = 0; rr < nr; ++rr) {
      int16_t* row = x16 + rr * kWidenedColumns;
      widen_row(x + int64_t(r0 + rr) * ldx, layer.in, x_zero, row);
      row[layer.in] = 0;
    }
    for (int b = 0; b < blocks; ++b)
      pairs_tiles(nr, x16, kWidenedColumns, 0, r0, layer.packed + int64_t(b) * pairs * 32, pairs, false, b * 16,
                  layer.out, epilogue);
  }
}

// ---- tables by gathers (fixed_point_tables.h's paired entries) --------------------------

// fixed_point.cpp's interpolate at 8 Q3.12 inputs (int32 lanes in the int16 range), Q0.15 out:
// a + ((b - a) * frac + 64) >> 7 in int32 lanes, as the reference computes it
TP_AVX2 inline __m256i interpolate_x8(const int32_t* table, __m256i x) {
  const __m256i u = _mm256_add_epi32(x, _mm256_set1_epi32(32768));
  const __m256i e = _mm256_i32gather_epi32(table, _mm256_srli_epi32(u, 7), 4);
  const __m256i value = _mm256_srai_epi32(_mm256_slli_epi32(e, 16), 16), step = _mm256_srai_epi32(e, 16);
  const __m256i frac = _mm256_and_si256(u, _mm256_set1_epi32(127));
  return _mm256_add_epi32(
      value, _mm256_srai_epi32(_mm256_add_epi32(_mm256_mullo_epi32(step, frac), _mm256_set1_epi32(64)), 7));
}

// rounding_mul_shift(a, b, 15) on int32 lanes whose products fit int32 (with the 2^14 added)
TP_AVX2 inline __m256i mul_q15(__m256i a, __m256i b) {
  return _mm256_srai_epi32(_mm256_add_epi32(_mm256_mullo_epi32(a, b), _mm256_set1_epi32(1 << 14)), 15);
}

TP_AVX2 inline __m256i widen(__m128i v) { return _mm256_cvtepi16_epi32(v); }

// gru_unit (qkernels_ref.cpp) on 8 units: the gate sums saturate in int16 (vpaddsw, as
// saturate_int16 of the exact int16 + int16), r * gh_n and z * (h - n) fit int32 (r, z in
// [0, 32767], |h - n| < 2^16)
TP_AVX2 inline __m128i gru_units_x8(const PairedTables& t, __m128i ir, __m128i iz, __m128i in, __m128i hr, __m128i hz,
                                    __m128i hn, __m128i hp) {
  const __m256i r = interpolate_x8(t.sigmoid, widen(_mm_adds_epi16(ir, hr)));
  const __m256i z = interpolate_x8(t.sigmoid, widen(_mm_adds_epi16(iz, hz)));
  const __m256i reset = mul_q15(r, widen(hn));  // Q3.12, |reset| <= 32768
  const __m256i n = interpolate_x8(t.tanh, clamp_epi32(_mm256_add_epi32(widen(in), reset), -32768, 32767));
  const __m256i h = widen(hp);
  return pack_s16(_mm256_add_epi32(n, mul_q15(z, _mm256_sub_epi32(h, n))));
}

}  // namespace

TP_AVX2 void widen_row(const int8_t* x, int n, int32_t x_zero, int16_t* x16) {
  const __m256i zero = _mm256_set1_epi16(int16_t(x_zero));
  int k = 0;
  for (; k + 16 <= n; k += 16) {
    const __m256i v = _mm256_cvtepi8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(x + k)));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(x16 + k), _mm256_sub_epi16(v, zero));
  }
  for (; k < n; ++k) x16[k] = int16_t(int32_t(x[k]) - x_zero);
}
void widen_row(const int16_t* x, int n, int32_t, int16_t* x16) { std::memcpy(x16, x, sizeof(int16_t) * std::size_t(n)); }

void linear_s8_packed(const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero, const QuantOutput& f,
                      int8_t* y, int64_t row_stride, int64_t col_stride) {
  const RequantLanes<int32_t> lanes(layer.bias, layer.requant, layer.out);
  linear_pairs8(layer, x, rows, ldx, x_zero,
                StoreS8{lanes, f.zero_point, f.min - f.zero_point, f.max - f.zero_point, y, row_stride, col_stride});
}

void linear_q12_packed(const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero, int16_t* y,
                       int ldy) {
  const RequantLanes<int32_t> lanes(layer.bias, layer.requant, layer.out);
  linear_pairs8(layer, x, rows, ldx, x_zero, StoreQ12{lanes, y, ldy});
}

void linear_q12_packed(const QuantLinear& layer, const int16_t* x, int rows, int ldx, int16_t* y, int ldy) {
  const RequantLanes<int32_t> lanes(layer.bias, layer.requant, layer.out);
  linear_pairs8(layer, x, rows, ldx, 0, StoreQ12{lanes, y, ldy});
}

void linear_q12_s32_packed(const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero, int32_t* y,
                           int ldy) {
  const RequantLanes<int32_t> lanes(layer.bias, layer.requant, layer.out);
  linear_pairs8(layer, x, rows, ldx, x_zero, StoreS32{lanes, y, ldy});
}

void linear_q12_pairs16(const int16_t* packed, const int32_t* bias, const Requant* requant, int out, int in,
                        const int16_t* x, int rows, int ldx, int16_t* y, int ldy) {
  const RequantLanes<int32_t> lanes(bias, requant, out);
  linear_pairs16(packed, out, in, x, rows, ldx, StoreQ12{lanes, y, ldy});
}

void linear_wide_s16_pairs16(const int16_t* packed, const int64_t* bias, const Requant* requant, int out, int in,
                             const int16_t* x, int rows, int ldx, int16_t* y, int ldy) {
  const WideLanes lanes(bias, requant, out);
  linear_pairs16(packed, out, in, x, rows, ldx, StoreWideS16{lanes, y, ldy});
}

void linear_wide_s32_pairs16(const int16_t* packed, const int64_t* bias, const Requant* requant, int out, int in,
                             const int16_t* x, int rows, int ldx, int32_t* y, int ldy, bool accumulate) {
  const WideLanes lanes(bias, requant, out);
  linear_pairs16(packed, out, in, x, rows, ldx, StoreWideS32{lanes, y, ldy, accumulate});
}

// 16 inputs per vpmaddwd; a lane where both products are (-32768)^2 wraps to INT32_MIN, a value
// no other pair reaches (their sums are above -2^31), and gets 2^32 back as it is widened; the
// lanes and the scalar tail are summed in int64
TP_AVX2 int64_t wide_accumulator(const QuantLinearWide& layer, const int16_t* x, int o) {
  const int16_t* w = layer.weight + int64_t(o) * layer.in;
  const __m256i wrapped = _mm256_set1_epi32(INT32_MIN), two32 = _mm256_set1_epi64x(int64_t(1) << 32);
  __m256i sum = _mm256_setzero_si256();
  int k = 0;
  for (; k + 16 <= layer.in; k += 16) {
    const __m256i p = _mm256_madd_epi16(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(x + k)),
                                        _mm256_loadu_si256(reinterpret_cast<const __m256i*>(w + k)));
    const __m256i fix = _mm256_cmpeq_epi32(p, wrapped);
    for (int h = 0; h < 2; ++h) {
      const __m128i ph = h == 0 ? _mm256_castsi256_si128(p) : _mm256_extracti128_si256(p, 1);
      const __m128i fh = h == 0 ? _mm256_castsi256_si128(fix) : _mm256_extracti128_si256(fix, 1);
      sum = _mm256_add_epi64(sum, _mm256_add_epi64(_mm256_cvtepi32_epi64(ph),
                                                   _mm256_and_si256(_mm256_cvtepi32_epi64(fh), two32)));
    }
  }
  alignas(32) int64_t lanes[4];
  _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), sum);
  int64_t acc = (layer.bias != nullptr ? layer.bias[o] : 0) + lanes[0] + lanes[1] + lanes[2] + lanes[3];
  for (; k < layer.in; ++k) acc += int64_t(x[k]) * w[k];
  return acc;
}

TP_AVX2 void gru_gates_q15(const int16_t* gi, const int16_t* gh, const int16_t* h_prev, int16_t* h_out, int batch,
                           int hidden) {
  const PairedTables& t = paired_tables();
  for (int b = 0; b < batch; ++b) {
    const int16_t* i3 = gi + int64_t(b) * 3 * hidden;
    const int16_t* h3 = gh + int64_t(b) * 3 * hidden;
    const int16_t* hp = h_prev + int64_t(b) * hidden;
    int16_t* ho = h_out + int64_t(b) * hidden;
    for (int j = 0; j < hidden; j += 8) {
      const int live = hidden - j < 8 ? hidden - j : 8;
      const int16_t *ir = i3 + j, *iz = ir + hidden, *in = iz + hidden;  // gates r, z, n
      const int16_t *hr = h3 + j, *hz = hr + hidden, *hn = hz + hidden;
      // every input is read before the output is written (h_out may alias h_prev)
      const __m128i v = gru_units_x8(t, load_s16(ir, live), load_s16(iz, live), load_s16(in, live), load_s16(hr, live),
                                     load_s16(hz, live), load_s16(hn, live), load_s16(hp + j, live));
      store_s16(ho + j, v, live);
    }
  }
}

TP_AVX2 void gated_pair_messages_s16(const int32_t* src1, const int32_t* dst1, const int32_t* src2,
                                     const int32_t* dst2, int rows_i, int rows_j, int m, Requant message,
                                     int16_t* out) {
  const int32_t* sigmoid = paired_tables().sigmoid;
  const __m256i mult = _mm256_set1_epi32(message.multiplier), right = _mm256_set1_epi32(31 - message.shift);
  const __m256i lo = _mm256_set1_epi64x(-32767), hi = _mm256_set1_epi64x(32767);
  for (int j = 0; j < rows_j; ++j) {
    for (int i = 0; i < rows_i; ++i) {
      const int32_t* s1 = src1 + int64_t(i) * m;
      const int32_t* s2 = src2 + int64_t(i) * m;
      const int32_t* d1 = dst1 + int64_t(j) * m;
      const int32_t* d2 = dst2 + int64_t(j) * m;
      int16_t* o = out + (int64_t(j) * rows_i + i) * m;
      for (int k = 0; k < m; k += 8) {
        const int live = m - k < 8 ? m - k : 8;
        const __m256i value = add_clamp_x8(load_s32(s1 + k, live), load_s32(d1 + k, live), -32767, 32767);
        const __m256i g = add_clamp_x8(load_s32(s2 + k, live), load_s32(d2 + k, live), -32768, 32767);
        const __m256i product = _mm256_mullo_epi32(value, interpolate_x8(sigmoid, g));  // |product| < 2^30
        store_s16(o + k, pack_s16(requantize_clamp_x8(product, mult, right, lo, hi)), live);
      }
    }
  }
}

// quantize_s8_ref 8 values at a time in two vectors of 4 doubles: the same product and sums,
// each rounded on its own (the file is built without FMA contraction), floor, the clamp (max
// first: vmaxpd returns its second operand, lo, for a NaN), exact conversions; the tail by the
// reference itself
TP_AVX2 void quantize_s8(const float* x, int64_t n, double inv_scale, double zero, int32_t lo, int32_t hi, int8_t* out) {
  const __m256d inv = _mm256_set1_pd(inv_scale), z = _mm256_set1_pd(zero), half = _mm256_set1_pd(0.5);
  const __m256d l = _mm256_set1_pd(double(lo)), h = _mm256_set1_pd(double(hi));
  int64_t i = 0;
  for (; i + 8 <= n; i += 8) {
    __m128i q32[2];
    for (int k = 0; k < 2; ++k) {
      const __m256d v = _mm256_cvtps_pd(_mm_loadu_ps(x + i + 4 * k));
      const __m256d q = _mm256_floor_pd(_mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(v, inv), z), half));
      q32[k] = _mm256_cvtpd_epi32(_mm256_min_pd(_mm256_max_pd(q, l), h));
    }
    const __m128i q16 = _mm_packs_epi32(q32[0], q32[1]);  // within int8 already: no saturation
    _mm_storel_epi64(reinterpret_cast<__m128i*>(out + i), _mm_packs_epi16(q16, q16));
  }
  quantize_s8_ref(x + i, n - i, inv_scale, zero, lo, hi, out + i);
}

}  // namespace tp::fixed::avx2

#endif
