// The NEON kernels of the planner's int16-input layers, GRU gates and gated messages, the wide
// layers' exact sums and the float inputs' quantization (qkernels_neon.h). NEON has 32 vector
// registers of 128 bits, widening multiply-adds (vmlal: one int32 lane per product, no pairwise
// sums), a rounding shift by a per-lane count (vrshl, which is requantize's rounding half up),
// saturating narrows, and no gather: the tables are read one lane at a time. Tails are copied
// through small zero-padded buffers, never read past a row. Every sum is the reference's exact
// integer sum and every rounding its rule, so the bits are the reference's.
#include "nn/qkernels_neon.h"

#if defined(__aarch64__)

#include <arm_neon.h>

#include <cstring>

#include "nn/fixed_point_tables.h"
#include "nn/requant_lanes.h"

namespace tp::fixed::neon {
namespace {

// ---- partial vectors ----------------------------------------------------------------------

// the first `live` (1..8) values of p, the rest 0
inline int16x8_t load_s16(const int16_t* p, int live) {
  if (live == 8) return vld1q_s16(p);
  int16_t t[8] = {};
  std::memcpy(t, p, sizeof(int16_t) * std::size_t(live));
  return vld1q_s16(t);
}
inline void store_s16(int16_t* p, int16x8_t v, int live) {
  if (live == 8) {
    vst1q_s16(p, v);
    return;
  }
  int16_t t[8];
  vst1q_s16(t, v);
  std::memcpy(p, t, sizeof(int16_t) * std::size_t(live));
}
inline void store_s16x4(int16_t* p, int16x4_t v, int live) {
  if (live == 4) {
    vst1_s16(p, v);
    return;
  }
  int16_t t[4];
  vst1_s16(t, v);
  std::memcpy(p, t, sizeof(int16_t) * std::size_t(live));
}
// 8 int32 values (live of them, the rest 0) as two vectors
struct S32x8 {
  int32x4_t lo, hi;
};
inline S32x8 load_s32x8(const int32_t* p, int live) {
  if (live == 8) return {vld1q_s32(p), vld1q_s32(p + 4)};
  int32_t t[8] = {};
  std::memcpy(t, p, sizeof(int32_t) * std::size_t(live));
  return {vld1q_s32(t), vld1q_s32(t + 4)};
}

// ---- requantization -----------------------------------------------------------------------

// requantize(acc, r) on 4 int32 lanes with the multiplier m and right = 31 - shift per lane: the
// exact 64-bit products, one rounding shift right (vrshl by -right adds 2^(right - 1) first, in
// more than 64 bits), saturated to int32
inline int32x4_t requantize_x4(int32x4_t acc, int32x4_t m, int32x4_t right) {
  const int64x2_t lo = vrshlq_s64(vmull_s32(vget_low_s32(acc), vget_low_s32(m)), vnegq_s64(vmovl_s32(vget_low_s32(right))));
  const int64x2_t hi = vrshlq_s64(vmull_high_s32(acc, m), vnegq_s64(vmovl_high_s32(right)));
  return vcombine_s32(vqmovn_s64(lo), vqmovn_s64(hi));
}

// The epilogues, on the exact int32 sums of outputs o .. o + 3 of one row (`live` of them stored)

// output_q12(bias + acc)
struct StoreQ12 {
  const RequantLanes<int32_t>& lanes;
  int16_t* y;
  int ldy;
  void operator()(int32x4_t acc, int o, int live, int row) const {
    const int32x4_t a = vaddq_s32(acc, vld1q_s32(lanes.bias + o));
    const int32x4_t q = requantize_x4(a, vld1q_s32(lanes.m + o), vld1q_s32(lanes.right + o));
    store_s16x4(y + int64_t(row) * ldy + o, vqmovn_s32(q), live);
  }
};

// The wide rule's epilogues lane by lane: they serve the pair projections, once per node and
// step, and split layers whose bias leaves int32 (none of the shipped planners'), not the GRU's
// products per pair, so requantize_wide itself runs here.

// saturate_int16(requantize_wide(bias + acc))
struct StoreWideS16 {
  const int64_t* bias;
  const Requant* requant;
  int16_t* y;
  int ldy;
  void operator()(int32x4_t acc, int o, int live, int row) const {
    int32_t s[4];
    vst1q_s32(s, acc);
    for (int i = 0; i < live; ++i) {
      const int64_t a = (bias != nullptr ? bias[o + i] : 0) + s[i];
      y[int64_t(row) * ldy + o + i] = saturate_int16(requantize_wide(a, requant[o + i]));
    }
  }
};

// saturate_int32(before + requantize_wide(bias + acc)), `before` the output's value with
// `accumulate`, else 0
struct StoreWideS32 {
  const int64_t* bias;
  const Requant* requant;
  int32_t* y;
  int ldy;
  bool accumulate;
  void operator()(int32x4_t acc, int o, int live, int row) const {
    int32_t s[4];
    vst1q_s32(s, acc);
    for (int i = 0; i < live; ++i) {
      int32_t& out = y[int64_t(row) * ldy + o + i];
      const int64_t a = (bias != nullptr ? bias[o + i] : 0) + s[i];
      out = saturate_int32((accumulate ? int64_t(out) : 0) + requantize_wide(a, requant[o + i]));
    }
  }
};

// ---- products of pair-packed int16 weights ------------------------------------------------

// acc[0..7] += the products of one input pair (xv = x0, x1, x0, x1, ...) with a block's 16
// outputs (w[q] = outputs 4q .. 4q + 3, each as its two weights): lane 2i + h of acc[2q + h / 2]
// holds output 4q + i's products with input h of the pair
inline void pair_products(int32x4_t acc[8], const int16x8_t w[4], int16x8_t xv) {
  for (int q = 0; q < 4; ++q) {
    acc[2 * q] = vmlal_s16(acc[2 * q], vget_low_s16(w[q]), vget_low_s16(xv));
    acc[2 * q + 1] = vmlal_high_s16(acc[2 * q + 1], w[q], xv);
  }
}

// The sums of one tile: NR <= 2 rows x one block of 16 outputs, into sums[r][0..15]. Per input
// pair, four weight loads and one broadcast of the pair per row feed 8 NR vmlal, one int32 lane
// per (output, input of the pair), modulo 2^32 as the x86 paths' sums (exact: no sum here leaves
// int32, the callers' weights are int8 or narrow); adjacent lanes are added at the end. Kept apart
// from the epilogue (noinline), so that the 16 accumulators stay in registers through the loop.
template <int NR>
__attribute__((noinline)) void pairs_sums(const int16_t* x, int64_t ldx, const int16_t* w, int full, bool odd,
                                          int32_t (*sums)[16]) {
  int32x4_t acc[NR][8];
  for (int r = 0; r < NR; ++r)
    for (int i = 0; i < 8; ++i) acc[r][i] = vdupq_n_s32(0);
  for (int p = 0; p < full; ++p) {
    const int16_t* wp = w + int64_t(p) * 32;
    const int16x8_t wv[4] = {vld1q_s16(wp), vld1q_s16(wp + 8), vld1q_s16(wp + 16), vld1q_s16(wp + 24)};
    for (int r = 0; r < NR; ++r) {
      int32_t pair;
      std::memcpy(&pair, x + r * ldx + 2 * p, sizeof pair);
      pair_products(acc[r], wv, vreinterpretq_s16_s32(vdupq_n_s32(pair)));
    }
  }
  if (odd) {  // the last input alone, its partner 0 (the packed pad is 0 too), never read past the row
    const int16_t* wp = w + int64_t(full) * 32;
    const int16x8_t wv[4] = {vld1q_s16(wp), vld1q_s16(wp + 8), vld1q_s16(wp + 16), vld1q_s16(wp + 24)};
    for (int r = 0; r < NR; ++r) {
      const int32_t pair = int32_t(uint16_t(x[r * ldx + 2 * full]));
      pair_products(acc[r], wv, vreinterpretq_s16_s32(vdupq_n_s32(pair)));
    }
  }
  for (int r = 0; r < NR; ++r)
    for (int q = 0; q < 4; ++q) vst1q_s32(sums[r] + 4 * q, vpaddq_s32(acc[r][2 * q], acc[r][2 * q + 1]));
}

// one tile's sums, then the epilogue of its outputs o0 .. o0 + 15 (those below `out`)
template <int NR, typename Epilogue>
inline void pairs_tile(const int16_t* x, int64_t ldx, int r0, const int16_t* w, int full, bool odd, int o0, int out,
                       const Epilogue& epilogue) {
  alignas(16) int32_t sums[NR][16];
  pairs_sums<NR>(x + int64_t(r0) * ldx, ldx, w, full, odd, sums);
  for (int q = 0; q < 4; ++q) {
    const int o = o0 + 4 * q, live = out - o < 4 ? out - o : 4;
    if (live <= 0) break;
    for (int r = 0; r < NR; ++r) epilogue(vld1q_s32(sums[r] + 4 * q), o, live, r0 + r);
  }
}

// epilogue(x W^T) over `rows` int16 rows, W in pack_weight_pairs_s16's layout: block by block of
// 16 outputs (2 KB of weights at 64 inputs, in L1 while the rows pass), two rows at a time
template <typename Epilogue>
void linear_pairs16(const int16_t* packed, int out, int in, const int16_t* x, int rows, int ldx,
                    const Epilogue& epilogue) {
  const int full = in / 2, pairs = (in + 1) / 2, blocks = (out + 15) / 16;
  const bool odd = in % 2 != 0;
  for (int b = 0; b < blocks; ++b) {
    const int16_t* w = packed + int64_t(b) * pairs * 32;
    int r0 = 0;
    for (; r0 + 2 <= rows; r0 += 2) pairs_tile<2>(x, ldx, r0, w, full, odd, b * 16, out, epilogue);
    if (r0 < rows) pairs_tile<1>(x, ldx, r0, w, full, odd, b * 16, out, epilogue);
  }
}

// ---- tables, one lane at a time (fixed_point_tables.h's paired entries) --------------------

// fixed_point.cpp's interpolate at 8 Q3.12 inputs, Q0.15 out: u = x + 32768 (the sign bit
// flipped), entry u >> 7 (its value and step), then value + ((step * frac + 64) >> 7) in int32
// lanes (vrshr: the + 64 and the arithmetic shift), as the reference computes it; the result
// lies between two entries, so the narrowing keeps it
inline int16x8_t interpolate_x8(const int32_t* table, int16x8_t x) {
  const uint16x8_t u = vreinterpretq_u16_s16(veorq_s16(x, vdupq_n_s16(int16_t(-32768))));
  const uint16x8_t index = vshrq_n_u16(u, 7);
  const int16x8_t frac = vreinterpretq_s16_u16(vandq_u16(u, vdupq_n_u16(127)));
  int32x4_t e0 = vdupq_n_s32(0), e1 = e0;
  e0 = vld1q_lane_s32(table + vgetq_lane_u16(index, 0), e0, 0);
  e0 = vld1q_lane_s32(table + vgetq_lane_u16(index, 1), e0, 1);
  e0 = vld1q_lane_s32(table + vgetq_lane_u16(index, 2), e0, 2);
  e0 = vld1q_lane_s32(table + vgetq_lane_u16(index, 3), e0, 3);
  e1 = vld1q_lane_s32(table + vgetq_lane_u16(index, 4), e1, 0);
  e1 = vld1q_lane_s32(table + vgetq_lane_u16(index, 5), e1, 1);
  e1 = vld1q_lane_s32(table + vgetq_lane_u16(index, 6), e1, 2);
  e1 = vld1q_lane_s32(table + vgetq_lane_u16(index, 7), e1, 3);
  // each entry's low half is the value, its high half the step
  const int16x8_t value = vuzp1q_s16(vreinterpretq_s16_s32(e0), vreinterpretq_s16_s32(e1));
  const int16x8_t step = vuzp2q_s16(vreinterpretq_s16_s32(e0), vreinterpretq_s16_s32(e1));
  const int32x4_t lo = vaddw_s16(vrshrq_n_s32(vmull_s16(vget_low_s16(step), vget_low_s16(frac)), 7), vget_low_s16(value));
  const int32x4_t hi = vaddw_high_s16(vrshrq_n_s32(vmull_high_s16(step, frac), 7), value);
  return vcombine_s16(vmovn_s32(lo), vmovn_s32(hi));
}

// gru_unit (qkernels_ref.cpp) on 8 units: the gate sums saturate in int16 (vqadd, as
// saturate_int16 of the exact int16 + int16); r * gh_n rounded by vqrdmulh ((2ab + 2^15) >> 16 =
// (ab + 2^14) >> 15, r in [0, 32767] so it never saturates); z * (h - n) in int32 lanes (z in
// [0, 32767], |h - n| < 2^16)
inline int16x8_t gru_units_x8(const PairedTables& t, int16x8_t ir, int16x8_t iz, int16x8_t in, int16x8_t hr,
                              int16x8_t hz, int16x8_t hn, int16x8_t h) {
  const int16x8_t r = interpolate_x8(t.sigmoid, vqaddq_s16(ir, hr));
  const int16x8_t z = interpolate_x8(t.sigmoid, vqaddq_s16(iz, hz));
  const int16x8_t reset = vqrdmulhq_s16(r, hn);  // Q3.12
  const int16x8_t n = interpolate_x8(t.tanh, vqaddq_s16(in, reset));
  const int32x4_t dlo = vsubl_s16(vget_low_s16(h), vget_low_s16(n)), dhi = vsubl_high_s16(h, n);
  const int32x4_t plo = vrshrq_n_s32(vmulq_s32(vmovl_s16(vget_low_s16(z)), dlo), 15);
  const int32x4_t phi = vrshrq_n_s32(vmulq_s32(vmovl_high_s16(z), dhi), 15);
  return vcombine_s16(vqmovn_s32(vaddw_s16(plo, vget_low_s16(n))), vqmovn_s32(vaddw_high_s16(phi, n)));
}

// clamp(v, -32767, 32767) of 4 int32 lanes, narrowed (the messages' symmetric int16 range)
inline int16x4_t clamp_symmetric_s16(int32x4_t v) {
  return vmovn_s32(vmaxq_s32(vminq_s32(v, vdupq_n_s32(32767)), vdupq_n_s32(-32767)));
}

}  // namespace

void linear_q12_pairs16(const int16_t* packed, const int32_t* bias, const Requant* requant, int out, int in,
                        const int16_t* x, int rows, int ldx, int16_t* y, int ldy) {
  const RequantLanes<int32_t> lanes(bias, requant, out);
  linear_pairs16(packed, out, in, x, rows, ldx, StoreQ12{lanes, y, ldy});
}

void linear_wide_s16_pairs16(const int16_t* packed, const int64_t* bias, const Requant* requant, int out, int in,
                             const int16_t* x, int rows, int ldx, int16_t* y, int ldy) {
  linear_pairs16(packed, out, in, x, rows, ldx, StoreWideS16{bias, requant, y, ldy});
}

void linear_wide_s32_pairs16(const int16_t* packed, const int64_t* bias, const Requant* requant, int out, int in,
                             const int16_t* x, int rows, int ldx, int32_t* y, int ldy, bool accumulate) {
  linear_pairs16(packed, out, in, x, rows, ldx, StoreWideS32{bias, requant, y, ldy, accumulate});
}

int64_t wide_accumulator(const QuantLinearWide& layer, const int16_t* x, int o) {
  const int16_t* w = layer.weight + int64_t(o) * layer.in;
  int64x2_t sum = vdupq_n_s64(0);
  int k = 0;
  for (; k + 8 <= layer.in; k += 8) {
    const int16x8_t xv = vld1q_s16(x + k), wv = vld1q_s16(w + k);
    // each product is at most 2^30 in magnitude ((-32768)^2 included): exact in its int32 lane,
    // then added pairwise into the int64 lanes
    sum = vpadalq_s32(sum, vmull_s16(vget_low_s16(xv), vget_low_s16(wv)));
    sum = vpadalq_s32(sum, vmull_high_s16(xv, wv));
  }
  int64_t acc = (layer.bias != nullptr ? layer.bias[o] : 0) + vaddvq_s64(sum);
  for (; k < layer.in; ++k) acc += int64_t(x[k]) * w[k];
  return acc;
}

void gru_gates_q15(const int16_t* gi, const int16_t* gh, const int16_t* h_prev, int16_t* h_out, int batch, int hidden) {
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
      const int16x8_t v = gru_units_x8(t, load_s16(ir, live), load_s16(iz, live), load_s16(in, live), load_s16(hr, live),
                                       load_s16(hz, live), load_s16(hn, live), load_s16(hp + j, live));
      store_s16(ho + j, v, live);
    }
  }
}

void gated_pair_messages_s16(const int32_t* src1, const int32_t* dst1, const int32_t* src2, const int32_t* dst2,
                             int rows_i, int rows_j, int m, Requant message, int16_t* out) {
  const int32_t* sigmoid = paired_tables().sigmoid;
  const int32x4_t mult = vdupq_n_s32(message.multiplier), right = vdupq_n_s32(31 - message.shift);
  for (int j = 0; j < rows_j; ++j) {
    for (int i = 0; i < rows_i; ++i) {
      const int32_t* s1 = src1 + int64_t(i) * m;
      const int32_t* s2 = src2 + int64_t(i) * m;
      const int32_t* d1 = dst1 + int64_t(j) * m;
      const int32_t* d2 = dst2 + int64_t(j) * m;
      int16_t* o = out + (int64_t(j) * rows_i + i) * m;
      for (int k = 0; k < m; k += 8) {
        const int live = m - k < 8 ? m - k : 8;
        const S32x8 a1 = load_s32x8(s1 + k, live), b1 = load_s32x8(d1 + k, live);
        const S32x8 a2 = load_s32x8(s2 + k, live), b2 = load_s32x8(d2 + k, live);
        // the sums saturate in int32 (vqadd), which keeps the clamps' results of the exact sums
        const int32x4_t vmax = vdupq_n_s32(32767), vmin = vdupq_n_s32(-32767);
        const int32x4_t value_lo = vmaxq_s32(vminq_s32(vqaddq_s32(a1.lo, b1.lo), vmax), vmin);
        const int32x4_t value_hi = vmaxq_s32(vminq_s32(vqaddq_s32(a1.hi, b1.hi), vmax), vmin);
        const int16x8_t g = vcombine_s16(vqmovn_s32(vqaddq_s32(a2.lo, b2.lo)), vqmovn_s32(vqaddq_s32(a2.hi, b2.hi)));
        const int16x8_t gate = interpolate_x8(sigmoid, g);
        // |value * gate| < 2^30
        const int32x4_t p_lo = vmulq_s32(value_lo, vmovl_s16(vget_low_s16(gate)));
        const int32x4_t p_hi = vmulq_s32(value_hi, vmovl_high_s16(gate));
        const int16x8_t v = vcombine_s16(clamp_symmetric_s16(requantize_x4(p_lo, mult, right)),
                                         clamp_symmetric_s16(requantize_x4(p_hi, mult, right)));
        store_s16(o + k, v, live);
      }
    }
  }
}

// quantize_s8_ref 8 values at a time in four vectors of 2 doubles: the same product and sums,
// each rounded on its own (the file is built without FMA contraction), floor (vrndm), the clamp
// (lo where q >= lo fails, which a NaN fails too), exact conversions; the tail by the reference
// itself
void quantize_s8(const float* x, int64_t n, double inv_scale, double zero, int32_t lo, int32_t hi, int8_t* out) {
  const float64x2_t inv = vdupq_n_f64(inv_scale), z = vdupq_n_f64(zero), half = vdupq_n_f64(0.5);
  const float64x2_t l = vdupq_n_f64(double(lo)), h = vdupq_n_f64(double(hi));
  const auto one = [&](float64x2_t v) {
    const float64x2_t q = vrndmq_f64(vaddq_f64(vaddq_f64(vmulq_f64(v, inv), z), half));
    return vmovn_s64(vcvtq_s64_f64(vbslq_f64(vcgeq_f64(q, l), vminq_f64(q, h), l)));
  };
  int64_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const float32x4_t a = vld1q_f32(x + i), b = vld1q_f32(x + i + 4);
    const int32x4_t qa = vcombine_s32(one(vcvt_f64_f32(vget_low_f32(a))), one(vcvt_high_f64_f32(a)));
    const int32x4_t qb = vcombine_s32(one(vcvt_f64_f32(vget_low_f32(b))), one(vcvt_high_f64_f32(b)));
    // within int8 already: the narrowings keep every value
    vst1_s8(out + i, vmovn_s16(vcombine_s16(vmovn_s32(qa), vmovn_s32(qb))));
  }
  quantize_s8_ref(x + i, n - i, inv_scale, zero, lo, hi, out + i);
}

}  // namespace tp::fixed::neon

#endif
