// The fixed-point number formats and arithmetic rules of the integer engine. The reference
// kernels (topoplan/nn/qkernels.h) are written with these functions only, and every optimized
// kernel must give the same bits.
//
// Formats:
//   - int8 tensor q with scale s and zero point z: real = s * (q - z). Weights are symmetric
//     (z = 0) with one scale per output channel; activations carry one (s, z) per tensor.
//   - int16 Q3.12: real = q / 4096, range [-8, 8): the pre-activations of sigmoid and tanh.
//   - int16 Q0.15: real = q / 32768, range [-1, 1): sigmoid and tanh outputs, the GRU state.
//   - int32 accumulators: the exact sum of int8 x int8 (or int16 x int8) products plus an int32
//     bias quantized with scale s_x * s_w; int64 ones for int16 x int16 products (int16
//     weights, the planner's pair projections) with an int64 bias.
//
// Requantization (the one rule): an int32 accumulator a is scaled by a real multiplier
// M = m * 2^(shift - 31) (m in [2^30, 2^31), shift in [-31, 15]) as
//   requantize(a) = floor((a * m + 2^(30 - shift)) / 2^(31 - shift))
// computed exactly in 64 bits: one rounding, half up (towards +infinity on ties). This is not
// TFLite's two-step rule (a doubling high multiply, then a rounding shift, each rounding once);
// one rounding is simpler to reproduce with SIMD and on Cortex-M (one 32 x 32 -> 64 multiply).
#pragma once

#include <cstdint>

namespace tp::fixed {

struct Requant {
  int32_t multiplier = 1 << 30;  // m in [2^30, 2^31)
  int32_t shift = 1;             // M = m * 2^(shift - 31); the default is M = 1
};

// The (m, shift) closest to `real`, for real in [2^-32, 2^15); false (and `out` untouched)
// outside that range, for NaN and for infinity.
bool make_requant(double real, Requant* out);

// The multiplier a Requant stands for, as a double (exact).
double requant_value(Requant r);

// True if (m, shift) is in the ranges the kernels accept (a .tpw file's values are checked).
inline bool requant_valid(Requant r) {
  return r.multiplier >= (int32_t(1) << 30) && r.shift >= -31 && r.shift <= 15;
}

inline int32_t saturate_int32(int64_t v) {
  return v > INT32_MAX ? INT32_MAX : v < INT32_MIN ? INT32_MIN : int32_t(v);
}

// The rule above; the result saturates to int32.
inline int32_t requantize(int32_t acc, Requant r) {
  const int right = 31 - r.shift;  // 16 .. 62
  const int64_t product = int64_t(acc) * int64_t(r.multiplier);  // |product| <= 2^62
  // |product| + 2^61 < 2^63: no overflow; >> on a negative int64 is an arithmetic shift (C++20
  // defines it, and every compiler the project supports does it in C++17)
  return saturate_int32((product + (int64_t(1) << (right - 1))) >> right);
}

// The same rule for a 64-bit accumulator (the int16-weight pair projections, qkernels.h
// QuantLinearWide): a * m is formed exactly (up to 2^94 in magnitude) as z * 2^32 + t with t in
// [0, 2^32) from 32 x 32-bit products, so 32-bit targets without a 128-bit type (Cortex-M) give
// the same bits; then one rounding half up, saturated to int32. For |a| < 2^31 it equals
// requantize(a, r); tests/nn/fixed_point_test.cpp checks it against a 128-bit product.
inline int32_t requantize_wide(int64_t acc, Requant r) {
  const int right = 31 - r.shift;  // 16 .. 62
  const int64_t high = acc >> 32;  // in [-2^31, 2^31): |high * m| < 2^62
  const uint64_t low = uint64_t(acc) & 0xffffffffu;
  const uint64_t m = uint64_t(r.multiplier);  // < 2^31
  // a * m + 2^(right - 1) = (high * m) * 2^32 + t, t = low * m + 2^(right - 1) < 2^63 + 2^61
  const uint64_t t = low * m + (uint64_t(1) << (right - 1));
  const int64_t z = high * int64_t(m) + int64_t(t >> 32);
  const uint32_t t_low = uint32_t(t);
  int64_t v;
  if (right >= 32) {
    v = z >> (right - 32);  // t_low / 2^right < 1 adds nothing to the floor
  } else {
    // floor((z * 2^32 + t_low) / 2^right) = z * 2^(32 - right) + (t_low >> right); beyond
    // |z| = 2^32 the result saturates either way, so z is clamped first (no overflow)
    const int64_t zc = z > (int64_t(1) << 32) ? (int64_t(1) << 32) : z < -(int64_t(1) << 32) ? -(int64_t(1) << 32) : z;
    v = zc * (int64_t(1) << (32 - right)) + int64_t(t_low >> right);
  }
  return saturate_int32(v);
}

inline int8_t saturate_int8(int32_t v) { return int8_t(v > 127 ? 127 : v < -128 ? -128 : v); }
inline int16_t saturate_int16(int32_t v) {
  return int16_t(v > 32767 ? 32767 : v < -32768 ? -32768 : v);
}

// a * b / 2^shift rounded half up, for shift in 1..30 (Q-format products).
inline int32_t rounding_mul_shift(int32_t a, int32_t b, int shift) {
  const int64_t p = int64_t(a) * int64_t(b);
  return saturate_int32((p + (int64_t(1) << (shift - 1))) >> shift);
}

// sigmoid and tanh: Q3.12 in, Q0.15 out, from 513-entry tables over [-8, 8) with linear
// interpolation between neighbouring entries (7 fractional bits). Error against the exact
// functions, measured on every input by tests/nn/fixed_point_test.cpp: at most 1.26 LSB of Q0.15
// for sigmoid and 3.80 for tanh. Both are monotonic.
int16_t sigmoid_q15(int16_t x_q12);
int16_t tanh_q15(int16_t x_q12);
// 1 - sigmoid(x) in Q0.31 for x in Q3.12 units held in int32 (any value): a 1025-entry table
// over [-8, 24] with the same interpolation, the end values beyond. Near 1 a Q0.15 sigmoid
// cannot tell 0.99966 (x = 8) from 0.999994 (x = 12); the complement keeps that difference,
// which is a GRU unit's memory over hundreds of steps. Error, measured over [-8, 24] by
// tests/nn/fixed_point_test.cpp: 1.2e-5 absolute (2^-16.4, the interpolation), 0.05 % relative
// where the complement is above 1e-6.
int32_t sigmoid_complement_q31(int32_t x_q12);

// Rounds a real to the nearest int8 / int16 step of `scale` around `zero_point`, saturating
// (calibration and tests; not used by the kernels).
int8_t quantize_int8(float real, float scale, int32_t zero_point);
int16_t quantize_q12(float real);

}  // namespace tp::fixed
