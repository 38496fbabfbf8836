// The fixed-point rules and reference integer kernels against independent formulations: the
// activation tables recomputed from their formulas, every Q3.12 input of sigmoid and tanh against
// the exact functions, requantization against exact long-double arithmetic, linear and conv
// against 64-bit brute force and an explicit im2col, the GRU gates against the float GRU on the
// same (dequantized) values; the host paths bit-exact against the reference.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "nn/fixed_point_tables.h"
#include "topoplan/core/rng.h"
#include "topoplan/nn/fixed_point.h"
#include "topoplan/nn/kernels.h"
#include "topoplan/nn/qkernels.h"

namespace tp::fixed {
namespace {

// Best and every explicit path this CPU runs besides the reference (a VNNI machine tests its
// AVX-512BW kernels too)
std::vector<QuantPath> fast_paths() {
  std::vector<QuantPath> paths{QuantPath::Best};
  for (QuantPath p : {QuantPath::Avx2, QuantPath::Avx512Bw, QuantPath::Avx512Vnni, QuantPath::Neon, QuantPath::NeonDot})
    if (quant_path_available(p)) paths.push_back(p);
  return paths;
}

std::vector<int8_t> random_s8(std::size_t n, uint64_t seed) {
  Rng rng(seed);
  std::vector<int8_t> v(n);
  for (auto& x : v) x = int8_t(int(rng.below(256)) - 128);
  return v;
}

TEST(FixedPoint, TablesAreTheirFormulas) {
  for (int i = 0; i < 513; ++i) {
    const double x = -8.0 + i / 32.0;
    const double s = std::floor(32768.0 / (1.0 + std::exp(-x)) + 0.5);
    const double t = std::floor(32768.0 * std::tanh(x) + 0.5);
    EXPECT_EQ(kSigmoidTable[i], int16_t(std::min(32767.0, s))) << i;
    EXPECT_EQ(kTanhTable[i], int16_t(std::max(-32767.0, std::min(32767.0, t)))) << i;
  }
}

TEST(FixedPoint, SigmoidComplementTableIsItsFormulaAndTracksTheFunction) {
  for (int i = 0; i < 1025; ++i) {
    const double c = std::floor(2147483648.0 / (1.0 + std::exp(-8.0 + i / 32.0)) + 0.5);
    EXPECT_EQ(kSigmoidComplementTable[i], int32_t(std::min(2147483647.0, c))) << i;
  }
  // every Q3.12 step over [-8, 24], and beyond both ends; monotonic
  double worst_abs = 0, worst_rel = 0;
  int32_t last = INT32_MAX;
  for (int32_t x = -9 * 4096; x <= 25 * 4096; ++x) {
    const int32_t got = sigmoid_complement_q31(x);
    ASSERT_LE(got, last) << x;
    last = got;
    const double want = 1.0 / (1.0 + std::exp(double(x) / 4096.0));
    if (x < -8 * 4096 || x > 24 * 4096) continue;
    const double e = std::fabs(double(got) / 2147483648.0 - want);
    worst_abs = std::max(worst_abs, e);
    if (want > 1e-6) worst_rel = std::max(worst_rel, e / want);  // a leak of 1e-6 per step and above
  }
  std::printf("sigmoid complement: worst absolute error %.3g (2^%.1f), relative %.3g\n", worst_abs,
              std::log2(worst_abs), worst_rel);
  EXPECT_LT(worst_abs, 1.0 / 65536.0);  // the interpolation of a step of 1/32: f''/8 * 2^-10
  EXPECT_LT(worst_rel, 0.01);
  EXPECT_EQ(sigmoid_complement_q31(INT32_MIN), kSigmoidComplementTable[0]);
  EXPECT_EQ(sigmoid_complement_q31(INT32_MAX), kSigmoidComplementTable[1024]);
}

TEST(FixedPoint, WideGruGatesFollowTheFloatGruBeyondTheQ12Range) {
  // pre-activations up to +-20, as a recurrent policy's reach: the float GRU within a few LSB,
  // and a unit with z near 1 keeps its state over 500 steps as the float one does
  const int hidden = 64;
  Rng rng(11);
  std::vector<int32_t> gi(3 * hidden), gh(3 * hidden);
  std::vector<int16_t> h(hidden), out(hidden);
  std::vector<float> fgi(gi.size()), fgh(gi.size()), fh(hidden), fout(hidden);
  // the reset gate's sum within +-8 (beyond, r is capped at sigmoid(+-8) as in the int16 rule:
  // up to |gh_n| * 3.4e-4 in n's pre-activation); the update gate and n reach +-32
  for (std::size_t i = 0; i < gi.size(); ++i) {
    const bool reset_gate = i < std::size_t(hidden);
    gi[i] = int32_t(std::floor(rng.uniform(reset_gate ? -4.0f : -20.0f, reset_gate ? 4.0f : 20.0f) * 4096.0f));
    gh[i] = int32_t(std::floor(rng.uniform(reset_gate ? -4.0f : -12.0f, reset_gate ? 4.0f : 12.0f) * 4096.0f));
    fgi[i] = float(gi[i]) / 4096.0f;
    fgh[i] = float(gh[i]) / 4096.0f;
  }
  for (int j = 0; j < hidden; ++j) {
    h[std::size_t(j)] = int16_t(int(rng.below(65535)) - 32767);
    fh[std::size_t(j)] = h[std::size_t(j)] / 32768.0f;
  }
  gru_gates_q15_wide_ref(gi.data(), gh.data(), h.data(), out.data(), 1, hidden);
  gru_gates(fgi.data(), fgh.data(), fh.data(), fout.data(), 1, hidden);
  double worst = 0;
  for (int j = 0; j < hidden; ++j) worst = std::max(worst, std::fabs(out[std::size_t(j)] / 32768.0 - fout[std::size_t(j)]));
  // r's table error (1.26 LSB of Q0.15) times |gh_n| up to 12, plus tanh's 3.8 LSB: a per-step
  // error, not a leak
  EXPECT_LT(worst, 24.0 / 32768.0) << worst * 32768.0 << " LSB";
  // memory: z pre-activation 11 (1 - z = 1.7e-5), n = -1: 500 steps take h from 0.9 to
  // 0.884 in float; the int16 rule, z capped at sigmoid(8), would reach 0.60
  int32_t g3[3] = {0, 11 * 4096, -20 * 4096}, zero3[3] = {0, 0, 0};
  int16_t hq = int16_t(0.9 * 32768);
  double hf = 0.9;
  const double z = 1.0 / (1.0 + std::exp(-11.0)), n = std::tanh(-20.0);
  for (int s = 0; s < 500; ++s) {
    gru_gates_q15_wide_ref(g3, zero3, &hq, &hq, 1, 1);
    hf = z * hf + (1.0 - z) * n;
  }
  EXPECT_NEAR(hq / 32768.0, hf, 2e-3) << "float " << hf;
  // on pre-activations inside the Q3.12 range it stays within a few LSB of the int16 rule
  std::vector<int16_t> gi16(gi.size()), gh16(gi.size()), out16(hidden);
  std::vector<int32_t> gi32(gi.size()), gh32(gi.size());
  for (std::size_t i = 0; i < gi.size(); ++i) {
    gi16[i] = int16_t(gi[i] / 4);
    gh16[i] = int16_t(gh[i] / 4);
    gi32[i] = gi16[i];
    gh32[i] = gh16[i];
  }
  gru_gates_q15_ref(gi16.data(), gh16.data(), h.data(), out16.data(), 1, hidden);
  gru_gates_q15_wide_ref(gi32.data(), gh32.data(), h.data(), out.data(), 1, hidden);
  for (int j = 0; j < hidden; ++j) EXPECT_NEAR(out[std::size_t(j)], out16[std::size_t(j)], 4) << j;
}

TEST(FixedPoint, SigmoidAndTanhOnEveryQ12Input) {
  double worst_sigmoid = 0, worst_tanh = 0;
  int16_t last_s = INT16_MIN, last_t = INT16_MIN;
  for (int q = -32768; q <= 32767; ++q) {
    const double x = q / 4096.0;
    const int16_t s = sigmoid_q15(int16_t(q)), t = tanh_q15(int16_t(q));
    worst_sigmoid = std::max(worst_sigmoid, std::fabs(s - 32768.0 / (1.0 + std::exp(-x))));
    worst_tanh = std::max(worst_tanh, std::fabs(t - 32768.0 * std::tanh(x)));
    ASSERT_GE(s, last_s) << "sigmoid is monotonic, at " << q;
    ASSERT_GE(t, last_t) << "tanh is monotonic, at " << q;
    last_s = s;
    last_t = t;
  }
  // the header's promise (interpolation error plus the tables' rounding), in LSB of Q0.15
  std::printf("worst error: sigmoid %.2f LSB, tanh %.2f LSB\n", worst_sigmoid, worst_tanh);
  EXPECT_LE(worst_sigmoid, 2.0);
  EXPECT_LE(worst_tanh, 4.0);
  EXPECT_EQ(sigmoid_q15(0), 16384);
  EXPECT_EQ(tanh_q15(0), 0);
}

// floor(acc * M + 1/2) in long double: acc * m has at most 62 significant bits, within the
// 64-bit mantissa, so this is exact
int64_t exact_requantize(int32_t acc, Requant r) {
  const long double v = std::ldexp((long double)acc * (long double)r.multiplier, r.shift - 31);
  const long double q = std::floor(v + 0.5L);
  return q > INT32_MAX ? INT32_MAX : q < INT32_MIN ? INT32_MIN : int64_t(q);
}

TEST(FixedPoint, RequantizeIsOneExactRoundingHalfUp) {
  Rng rng(7);
  for (int i = 0; i < 200000; ++i) {
    Requant r;
    r.multiplier = int32_t((1u << 30) + rng.below(1u << 30));
    r.shift = int(rng.below(47)) - 31;
    const int32_t acc = int32_t(uint32_t(rng.next_u64()));
    ASSERT_EQ(requantize(acc, r), exact_requantize(acc, r)) << acc << " m " << r.multiplier << " s " << r.shift;
  }
  const Requant half{1 << 30, 0};  // M = 1/2
  EXPECT_EQ(requantize(3, half), 2);    // 1.5 -> 2
  EXPECT_EQ(requantize(-3, half), -1);  // -1.5 -> -1 (half up, not away from zero)
  EXPECT_EQ(requantize(INT32_MIN, half), -(1 << 30));
  const Requant big{INT32_MAX, 15};  // M just under 2^15: saturates
  EXPECT_EQ(requantize(1 << 20, big), INT32_MAX);
  EXPECT_EQ(requantize(-(1 << 20), big), INT32_MIN);
}

// The wide rule by a 128-bit product (GCC and Clang on 64-bit hosts): the independent reference
// of requantize_wide, which forms the product from 32-bit halves so that Cortex-M gets the bits.
int64_t exact_requantize_wide(int64_t acc, Requant r) {
  const int right = 31 - r.shift;
  const __int128 product = static_cast<__int128>(acc) * r.multiplier;
  const __int128 q = (product + (static_cast<__int128>(1) << (right - 1))) >> right;
  return q > INT32_MAX ? INT32_MAX : q < INT32_MIN ? INT32_MIN : int64_t(q);
}

TEST(FixedPoint, RequantizeWideIsTheSameRuleOn64BitAccumulators) {
  Rng rng(17);
  for (int i = 0; i < 200000; ++i) {
    Requant r;
    r.multiplier = int32_t((1u << 30) + rng.below(1u << 30));
    r.shift = int(rng.below(47)) - 31;
    // int32 accumulators: the narrow rule's bits
    const int32_t small = int32_t(uint32_t(rng.next_u64()));
    ASSERT_EQ(requantize_wide(small, r), requantize(small, r)) << small;
    // up to 2^47 in magnitude (the pair projections' bound), at every magnitude
    const int bits = 1 + int(rng.below(47));
    const int64_t mag = int64_t(rng.next_u64() >> (64 - bits));
    const int64_t acc = rng.below(2) != 0 ? -mag : mag;
    ASSERT_EQ(requantize_wide(acc, r), exact_requantize_wide(acc, r)) << acc << " m " << r.multiplier << " s " << r.shift;
    // and anywhere in int64 (the 32-bit split has no range assumption)
    const int64_t any = int64_t(rng.next_u64()) >> rng.below(64);
    ASSERT_EQ(requantize_wide(any, r), exact_requantize_wide(any, r)) << any << " m " << r.multiplier << " s " << r.shift;
  }
  // the ends of int64 and of the multiplier and shift ranges
  for (const int64_t acc : {INT64_MIN, INT64_MIN + 1, INT64_MAX, int64_t(0), int64_t(1), int64_t(-1),
                            int64_t(1) << 47, -(int64_t(1) << 47), (int64_t(1) << 32) - 1, -(int64_t(1) << 32)}) {
    for (const int32_t m : {int32_t(1) << 30, INT32_MAX}) {
      for (int shift = -31; shift <= 15; ++shift) {
        ASSERT_EQ(requantize_wide(acc, Requant{m, shift}), exact_requantize_wide(acc, Requant{m, shift}))
            << acc << " m " << m << " s " << shift;
      }
    }
  }
  const Requant half{1 << 30, 0};  // M = 1/2
  EXPECT_EQ(requantize_wide(3, half), 2);    // 1.5 -> 2
  EXPECT_EQ(requantize_wide(-3, half), -1);  // -1.5 -> -1 (half up)
  const Requant tiny{1 << 30, -31};          // M = 2^-32
  const int64_t big = int64_t(1) << 46;
  EXPECT_EQ(requantize_wide(big * 3, tiny), 49152);  // 3 * 2^46 * 2^-32 = 3 * 2^14, exact
  EXPECT_EQ(requantize_wide(-(big * 3), tiny), -49152);
  EXPECT_EQ(requantize_wide((int64_t(1) << 31) + 1, Requant{1 << 30, -30}), 1);   // 2^31 + 1 at M = 2^-31: 1.0000x
  EXPECT_EQ(requantize_wide(-(int64_t(1) << 30), Requant{1 << 30, -30}), 0);       // -0.5 -> 0
  EXPECT_EQ(requantize_wide(-(int64_t(1) << 30) - 1, Requant{1 << 30, -30}), -1);  // just below -0.5
  // beyond int32 after scaling: saturates (a narrow accumulator could not even hold the input)
  EXPECT_EQ(requantize_wide(big, Requant{1 << 30, 1}), INT32_MAX);
  EXPECT_EQ(requantize_wide(-big, Requant{1 << 30, 1}), INT32_MIN);
}

TEST(FixedPoint, MakeRequantIsCloseAndRefusesWhatItCannotHold) {
  Rng rng(3);
  for (int i = 0; i < 10000; ++i) {
    const double real = std::ldexp(1.0 + rng.uniform_double(), int(rng.below(46)) - 32);
    Requant r;
    ASSERT_TRUE(make_requant(real, &r)) << real;
    EXPECT_TRUE(requant_valid(r));
    EXPECT_LE(std::fabs(requant_value(r) - real), real * std::ldexp(1.0, -31)) << real;
  }
  Requant r{12345 << 16, 3};
  const Requant before = r;
  for (double bad : {0.0, -1.0, std::ldexp(1.0, 15), std::ldexp(1.0, -33), double(NAN), double(INFINITY)}) {
    EXPECT_FALSE(make_requant(bad, &r)) << bad;
    EXPECT_EQ(r.multiplier, before.multiplier);
    EXPECT_EQ(r.shift, before.shift);
  }
  EXPECT_TRUE(make_requant(1.0, &r));
  EXPECT_EQ(requantize(-77, r), -77);
  EXPECT_FALSE(requant_valid(Requant{(1 << 30) - 1, 0}));
  EXPECT_FALSE(requant_valid(Requant{1 << 30, 16}));
  EXPECT_FALSE(requant_valid(Requant{1 << 30, -32}));
}

struct Layer {
  std::vector<int8_t> w;
  std::vector<int32_t> bias;
  std::vector<Requant> requant;
  QuantLinear view;
};

Layer random_layer(int out, int in, uint64_t seed, double scale_lo) {
  Layer l;
  l.w = random_s8(std::size_t(out) * in, seed);
  Rng rng(seed + 1);
  for (int o = 0; o < out; ++o) {
    l.bias.push_back(int32_t(rng.below(200001)) - 100000);
    Requant r;
    EXPECT_TRUE(make_requant(scale_lo * (1.0 + 3.0 * rng.uniform_double()), &r));
    l.requant.push_back(r);
  }
  l.view = QuantLinear{l.w.data(), l.bias.data(), l.requant.data(), out, in};
  return l;
}

TEST(FixedPoint, LinearIsTheExactSumRequantizedAndClamped) {
  const int rows = 3, out = 7, in = 45;
  Layer l = random_layer(out, in, 11, 1e-4);
  const std::vector<int8_t> x = random_s8(std::size_t(rows) * in, 12);
  const int32_t x_zero = -5;
  const QuantOutput relu{-20, -20, 127};  // a fused ReLU: clamp at the zero point
  std::vector<int8_t> y(std::size_t(rows) * out);
  std::vector<int16_t> y12(std::size_t(rows) * out);
  linear_s8_ref(l.view, x.data(), rows, in, x_zero, relu, y.data(), out);
  linear_q12_ref(l.view, x.data(), rows, in, x_zero, y12.data(), out);
  int clamped = 0;
  for (int r = 0; r < rows; ++r) {
    for (int o = 0; o < out; ++o) {
      int64_t acc = l.bias[std::size_t(o)];
      for (int k = 0; k < in; ++k) acc += int64_t(x[std::size_t(r * in + k)] + 5) * l.w[std::size_t(o * in + k)];
      const int64_t q = exact_requantize(int32_t(acc), l.requant[std::size_t(o)]);
      const int64_t want = std::min<int64_t>(127, std::max<int64_t>(-20, q - 20));
      clamped += want != q - 20;
      EXPECT_EQ(y[std::size_t(r * out + o)], want) << r << "," << o;
      EXPECT_EQ(y12[std::size_t(r * out + o)], std::min<int64_t>(32767, std::max<int64_t>(-32768, q))) << r << "," << o;
    }
  }
  EXPECT_GT(clamped, 0) << "the case exercises the clamp";
  EXPECT_LT(clamped, rows * out) << "and values inside it";
}

std::vector<int16_t> random_s16(std::size_t n, uint64_t seed) {
  Rng rng(seed);
  std::vector<int16_t> v(n);
  for (auto& x : v) x = int16_t(int(rng.below(65535)) - 32767);
  return v;
}

// int16 inputs (16x8): the 64-bit sum requantized; at 256 inputs of the extreme magnitude
// (|x| = 32767, |w| = 128) with the largest bias allowed (2^29) the int32 sum still holds
TEST(FixedPoint, Int16InputLinearIsTheExactSum) {
  const int rows = 3, out = 5, in = 256;
  Layer l = random_layer(out, in, 21, 1e-7);
  std::vector<int16_t> x = random_s16(std::size_t(rows) * in, 22);
  for (int k = 0; k < in; ++k) x[std::size_t(k)] = 32767;  // row 0 at the extreme
  for (int k = 0; k < in; ++k) l.w[std::size_t(k)] = -128;  // output 0 at the extreme
  l.bias[0] = -(int32_t(1) << 29);
  std::vector<int16_t> y(std::size_t(rows) * out);
  linear_q12_s16_ref(l.view, x.data(), rows, in, y.data(), out);
  for (int r = 0; r < rows; ++r) {
    for (int o = 0; o < out; ++o) {
      int64_t acc = l.bias[std::size_t(o)];
      for (int k = 0; k < in; ++k) acc += int64_t(x[std::size_t(r * in + k)]) * l.w[std::size_t(o * in + k)];
      ASSERT_GE(acc, INT32_MIN);
      const int64_t q = exact_requantize(int32_t(acc), l.requant[std::size_t(o)]);
      EXPECT_EQ(y[std::size_t(r * out + o)], std::min<int64_t>(32767, std::max<int64_t>(-32768, q))) << r << "," << o;
    }
  }
}

// int16 weights over int16 inputs (the pair projections), on every path: the exact int64 sum,
// requantized by the wide rule, added to what y holds (accumulate) and saturated. The extreme row
// (|x| = |w| = 32767 over 300 inputs, bias 2^46) is beyond int32 by far; row 1 x output 1 is
// -32768 x -32768 throughout (each pair of products 2^31: the one sum a vpmaddwd lane cannot
// hold); the multipliers put most results inside int32 and a few outside (saturated).
TEST(FixedPoint, WideLinearIsTheExactSumRequantized) {
  const int rows = 4, out = 6, in = 300;
  Rng rng(41);
  std::vector<int16_t> w = random_s16(std::size_t(out) * in, 42), x = random_s16(std::size_t(rows) * in, 43);
  for (int k = 0; k < in; ++k) x[std::size_t(k)] = 32767, w[std::size_t(k)] = -32767;  // row 0 x output 0
  for (int k = 0; k < in; ++k) x[std::size_t(in + k)] = -32768, w[std::size_t(in + k)] = -32768;  // row 1 x output 1
  std::vector<int64_t> bias(static_cast<std::size_t>(out));
  std::vector<Requant> requant(static_cast<std::size_t>(out));
  for (int o = 0; o < out; ++o) {
    bias[std::size_t(o)] = int64_t(rng.next_u64() >> 20) - (int64_t(1) << 43);
    ASSERT_TRUE(make_requant(std::ldexp(1.0 + rng.uniform_double(), -20 - int(rng.below(4))), &requant[std::size_t(o)]));
  }
  bias[0] = -(int64_t(1) << 46);
  bias[5] = int64_t(1) << 45;  // output 5: 2^45 at M = 2^-10 is 2^35, beyond int32 on every row
  ASSERT_TRUE(make_requant(std::ldexp(1.0, -10), &requant[5]));
  const QuantLinearWide layer{w.data(), bias.data(), requant.data(), out, in};
  std::vector<int32_t> y(static_cast<std::size_t>(rows * out)), before(static_cast<std::size_t>(rows * out));
  for (auto& v : before) v = int32_t(rng.below(2000001)) - 1000000;
  before[1] = INT32_MAX - 5;  // the sum saturates, not wraps
  int saturated = 0, inside = 0;
  std::vector<QuantPath> paths{QuantPath::Reference};
  for (QuantPath p : fast_paths()) paths.push_back(p);
  for (int form = 0; form < 2 * int(paths.size()); ++form) {
    const QuantPath path = paths[std::size_t(form / 2)];
    const bool accumulate = form % 2 == 1;
    y = before;
    if (path == QuantPath::Reference) linear_s32_wide_ref(layer, x.data(), rows, in, y.data(), out, accumulate);
    else linear_s32_wide(path, layer, x.data(), rows, in, y.data(), out, accumulate);
    for (int r = 0; r < rows; ++r) {
      for (int o = 0; o < out; ++o) {
        int64_t acc = bias[std::size_t(o)];
        for (int k = 0; k < in; ++k) acc += int64_t(x[std::size_t(r * in + k)]) * w[std::size_t(o * in + k)];
        if (r == 0 && o == 0) {
          ASSERT_LT(acc, int64_t(INT32_MIN) * 100);  // far beyond int32
        }
        const int64_t q = exact_requantize_wide(acc, requant[std::size_t(o)]);
        const int64_t sum = q + (accumulate ? before[std::size_t(r * out + o)] : 0);
        const int64_t want = std::min<int64_t>(INT32_MAX, std::max<int64_t>(INT32_MIN, sum));
        EXPECT_EQ(y[std::size_t(r * out + o)], want)
            << quant_path_name(path) << " " << r << "," << o << " accumulate " << accumulate;
        (want != sum ? saturated : inside) += 1;
      }
    }
  }
  EXPECT_GT(saturated, 0) << "the case exercises the saturation";
  EXPECT_GT(inside, rows * out) << "and sums inside int32";
  // a row of zeros gives the bias alone
  const std::vector<int16_t> zeros(std::size_t(in), 0);
  std::vector<int32_t> y0(static_cast<std::size_t>(out));
  linear_s32_wide_ref(layer, zeros.data(), 1, in, y0.data(), out, false);
  for (int o = 0; o < out; ++o) EXPECT_EQ(y0[std::size_t(o)], exact_requantize_wide(bias[std::size_t(o)], requant[std::size_t(o)]));
}

// int16 weights as two int8 halves (the GRU input projection, MLP and head of the planner): every
// path against the brute-force int64 sum of the recombined weights w = 256 hi + lo, requantized
// by the wide rule and saturated to int16. 150 rows (more than kSplitRows: the chunks), 7 outputs
// (not a multiple of the host paths' 4), 256 inputs (the exactness bound of the halves' int32
// sums) with an extreme row and output (|x| = 32767, hi = lo = -128). The loader also splits an
// i16 weight and recombines it exactly (every |w| <= kSplitWeightMax).
// One split layer against the brute force on every path; the count of saturated outputs.
int check_split(const std::vector<int8_t>& hi, const std::vector<int8_t>& lo, const std::vector<int16_t>& x,
                const std::vector<int64_t>& bias, const std::vector<Requant>& requant, int rows, int out, int in) {
  const QuantLinearSplit layer{hi.data(), lo.data(), bias.data(), requant.data(), out, in};
  std::vector<int16_t> want(static_cast<std::size_t>(rows * out));
  int saturated = 0;
  for (int r = 0; r < rows; ++r) {
    for (int o = 0; o < out; ++o) {
      int64_t acc = bias[std::size_t(o)];
      for (int k = 0; k < in; ++k) {
        const int32_t w = 256 * int32_t(hi[std::size_t(o * in + k)]) + lo[std::size_t(o * in + k)];
        acc += int64_t(x[std::size_t(r * in + k)]) * w;
      }
      const int64_t q = exact_requantize_wide(acc, requant[std::size_t(o)]);
      want[std::size_t(r * out + o)] = int16_t(std::min<int64_t>(32767, std::max<int64_t>(-32768, q)));
      saturated += q > 32767 || q < -32768;
    }
  }
  std::vector<int32_t> scratch(static_cast<std::size_t>(2 * kSplitRows * out));
  // the halves packed as the loader packs them for the AVX-512 path (one fused pass, the wide
  // epilogue in vectors); elsewhere Best ignores them
  std::vector<int8_t> packed_hi(packed_weight_pairs_size(out, in)), packed_lo(packed_hi.size());
  pack_weight_pairs(hi.data(), out, in, packed_hi.data());
  pack_weight_pairs(lo.data(), out, in, packed_lo.data());
  QuantLinearSplit packed = layer;
  packed.packed_hi = packed_hi.data();
  packed.packed_lo = packed_lo.data();
  // a narrow layer also whole, as the loader packs it (one int16 pass on the AVX-512 path)
  const bool narrow = split_layer_is_narrow(layer);
  std::vector<int16_t> whole(hi.size()), packed_whole(packed_weight_pairs_s16_size(out, in));
  for (std::size_t k = 0; k < hi.size(); ++k) whole[k] = int16_t(256 * int32_t(hi[k]) + lo[k]);
  pack_weight_pairs_s16(whole.data(), out, in, packed_whole.data());
  QuantLinearSplit packed_narrow = layer;
  packed_narrow.packed_narrow = packed_whole.data();
  // and with the 32-bit epilogue where bias + sum is certified to fit int32
  const bool fits32 = narrow && split_sums_fit_int32(layer);
  std::vector<int32_t> bias32(bias.begin(), bias.end());
  QuantLinearSplit narrow32 = packed_narrow;
  narrow32.narrow_bias32 = bias32.data();
  enum Form { Plain, Halves, Whole, Whole32 };
  const char* form_name[4] = {" ", " packed halves ", " packed whole ", " packed whole, int32 epilogue "};
  std::vector<std::pair<QuantPath, Form>> forms{{QuantPath::Reference, Plain}};
  for (QuantPath p : fast_paths()) {
    forms.insert(forms.end(), {{p, Plain}, {p, Halves}});
    if (narrow) forms.push_back({p, Whole});
    if (fits32) forms.push_back({p, Whole32});
  }
  for (const auto& [path, form] : forms) {
    std::vector<int16_t> y(static_cast<std::size_t>(rows * (out + 2)), int16_t(-7));  // ldy > out
    const QuantLinearSplit& l = form == Plain ? layer : form == Halves ? packed : form == Whole ? packed_narrow : narrow32;
    linear_q12_s16_split(path, l, x.data(), rows, in, y.data(), out + 2, scratch.data());
    for (int r = 0; r < rows; ++r) {
      for (int o = 0; o < out; ++o) {
        EXPECT_EQ(y[std::size_t(r * (out + 2) + o)], want[std::size_t(r * out + o)])
            << quant_path_name(path) << form_name[form] << r << "," << o;
      }
      EXPECT_EQ(y[std::size_t(r * (out + 2) + out)], -7) << "writes only its outputs";
    }
  }
  std::vector<int16_t> yref(static_cast<std::size_t>(rows * out));
  linear_q12_s16_split_ref(layer, x.data(), rows, in, yref.data(), out);
  EXPECT_EQ(yref, want);
  return saturated;
}

// int16 weights as two int8 halves (the GRU input projection, MLP and head of the planner): every
// path against the brute-force int64 sum of the recombined weights w = 256 hi + lo, requantized
// by the wide rule and saturated to int16. 150 rows (more than kSplitRows: the chunks), 7 outputs
// (not a multiple of the host paths' 4), 256 inputs (the exactness bound of the halves' int32
// sums). Case 1: full-range inputs with an extreme row and output (|x| = 32767, hi = lo = -128),
// multipliers near 2^-21 (the saturation exercised); case 2: inputs in [-1, 1] and multipliers
// in [1/2, 1), so that an accumulator off by one changes the output. The loader's split of every
// i16 weight |w| <= kSplitWeightMax recombines exactly.
TEST(FixedPoint, SplitLinearIsTheWideSumOnEveryPath) {
  const int rows = 150, out = 7, in = 256;
  for (int32_t v = -kSplitWeightMax; v <= kSplitWeightMax; ++v) {
    const int32_t l = ((v + 128) & 255) - 128, h = (v - l) / 256;
    ASSERT_TRUE(l >= -128 && l <= 127 && h >= -128 && h <= 127 && 256 * h + l == v) << v;
  }
  Rng rng(51);
  std::vector<int8_t> hi = random_s8(static_cast<std::size_t>(out * in), 53), lo = random_s8(hi.size(), 54);
  for (int k = 0; k < in; ++k) hi[std::size_t(k)] = lo[std::size_t(k)] = -128;
  std::vector<int16_t> x = random_s16(std::size_t(rows) * in, 52);
  for (int k = 0; k < in; ++k) x[std::size_t(k)] = 32767;
  std::vector<int64_t> bias(static_cast<std::size_t>(out));
  std::vector<Requant> requant(static_cast<std::size_t>(out));
  for (int o = 0; o < out; ++o) {
    bias[std::size_t(o)] = int64_t(rng.next_u64() >> 30) - (int64_t(1) << 33);
    ASSERT_TRUE(make_requant(std::ldexp(1.0 + rng.uniform_double(), -21 - int(rng.below(2))), &requant[std::size_t(o)]));
  }
  const int saturated = check_split(hi, lo, x, bias, requant, rows, out, in);
  EXPECT_GT(saturated, 0) << "the case exercises the saturation";
  EXPECT_LT(saturated, rows * out / 2) << "and values inside it";
  // case 2: small sums at multipliers near 1; hi mostly 0 (then w = lo), a few +-1
  for (auto& v : hi) v = int8_t(rng.below(16) == 0 ? int(rng.below(3)) - 1 : 0);
  for (auto& v : x) v = int16_t(int(rng.below(3)) - 1);
  for (int o = 0; o < out; ++o) {
    bias[std::size_t(o)] = int64_t(rng.below(2001)) - 1000;
    ASSERT_TRUE(make_requant(0.5 + 0.5 * rng.uniform_double(), &requant[std::size_t(o)]));
  }
  EXPECT_LT(check_split(hi, lo, x, bias, requant, rows, out, in), rows * out / 10);
  // case 3: an odd row (the packed path's last input pair has no partner), 19 outputs (two
  // blocks of 16, the second partial) and 6 rows (not a multiple of four)
  const int in3 = 37, out3 = 19, rows3 = 6;
  const std::vector<int8_t> hi3 = random_s8(std::size_t(out3 * in3), 61), lo3 = random_s8(hi3.size(), 62);
  const std::vector<int16_t> x3 = random_s16(std::size_t(rows3) * in3, 63);
  std::vector<int64_t> bias3(static_cast<std::size_t>(out3));
  std::vector<Requant> requant3(static_cast<std::size_t>(out3));
  for (int o = 0; o < out3; ++o) {
    bias3[std::size_t(o)] = int64_t(rng.next_u64() >> 34) - (int64_t(1) << 29);
    ASSERT_TRUE(make_requant(std::ldexp(1.0 + rng.uniform_double(), -16 - int(rng.below(12))), &requant3[std::size_t(o)]));
  }
  check_split(hi3, lo3, x3, bias3, requant3, rows3, out3, in3);
}

// The pair projections' layer when narrow (every |w| <= narrow_weight_max(in), as `topoplan
// quantize` writes the embedded planner's pair segments): packed whole, the AVX-512 path runs it
// in one int16 pass, many rows at a time, and must give the brute force's bits, with and without
// accumulating into the output. Row 0 is -32768 throughout against output 0 at +limit and output
// 1 at -limit (the bound's extreme); output 2's bias of 2^45 saturates every row; one output's
// `before` sits next to INT32_MAX. 64 inputs with 19 outputs (a partial second block) and 9 rows
// (a tail of one row), then 1 input (the one-column segment of the planner, odd). Then the same
// with multipliers from 1/2 to 2^14 (right shifts of 31 down to 17: requantize_wide's other
// branch), small inputs and biases below the extreme row, so that most outputs stay inside int32.
TEST(FixedPoint, NarrowWideLinearIsTheExactSumInOnePass) {
  Rng rng(81);
  for (const bool large_multipliers : {false, true})
  for (const int in : {64, 1, 37}) {
    const int rows = 9, out = 19, limit = narrow_weight_max(in);
    std::vector<int16_t> w(static_cast<std::size_t>(out * in)), x = random_s16(std::size_t(rows) * in, 82 + uint64_t(in));
    if (large_multipliers)
      for (auto& v : x) v = int16_t(int(rng.below(7)) - 3);
    for (auto& v : w) v = int16_t(int32_t(rng.below(uint32_t(2 * limit + 1))) - limit);
    for (int k = 0; k < in; ++k) {
      w[std::size_t(k)] = int16_t(limit);
      w[std::size_t(in + k)] = int16_t(-limit);
      x[std::size_t(k)] = -32768;
    }
    std::vector<int64_t> bias(static_cast<std::size_t>(out));
    std::vector<Requant> requant(static_cast<std::size_t>(out));
    for (int o = 0; o < out; ++o) {
      if (large_multipliers) {
        bias[std::size_t(o)] = int64_t(rng.below(20001)) - 10000;
        ASSERT_TRUE(make_requant(std::ldexp(1.0 + rng.uniform_double(), -1 + int(rng.below(15))), &requant[std::size_t(o)]));
        ASSERT_GE(31 - requant[std::size_t(o)].shift, 17);
        ASSERT_LE(31 - requant[std::size_t(o)].shift, 31);
      } else {
        bias[std::size_t(o)] = int64_t(rng.next_u64() >> 30) - (int64_t(1) << 33);
        ASSERT_TRUE(make_requant(std::ldexp(1.0 + rng.uniform_double(), -10 - int(rng.below(8))), &requant[std::size_t(o)]));
      }
    }
    bias[2] = int64_t(1) << 45;
    const QuantLinearWide plain{w.data(), bias.data(), requant.data(), out, in};
    ASSERT_TRUE(wide_layer_is_narrow(plain));
    std::vector<int16_t> packed(packed_weight_pairs_s16_size(out, in));
    pack_weight_pairs_s16(w.data(), out, in, packed.data());
    QuantLinearWide layer = plain;
    layer.packed_narrow = packed.data();
    std::vector<int32_t> before(static_cast<std::size_t>(rows * out));
    for (auto& v : before) v = int32_t(rng.below(2000001)) - 1000000;
    before[3] = INT32_MAX - 5;
    int inside = 0;
    for (QuantPath path : fast_paths()) {
      for (bool accumulate : {false, true}) {
        std::vector<int32_t> y = before;
        linear_s32_wide(path, layer, x.data(), rows, in, y.data(), out, accumulate);
        for (int r = 0; r < rows; ++r) {
          for (int o = 0; o < out; ++o) {
            int64_t acc = bias[std::size_t(o)];
            for (int k = 0; k < in; ++k) acc += int64_t(x[std::size_t(r * in + k)]) * w[std::size_t(o * in + k)];
            const int64_t q = std::min<int64_t>(INT32_MAX, std::max<int64_t>(INT32_MIN, exact_requantize_wide(acc, requant[std::size_t(o)])));
            const int64_t sum = q + (accumulate ? before[std::size_t(r * out + o)] : 0);
            ASSERT_EQ(y[std::size_t(r * out + o)], std::min<int64_t>(INT32_MAX, std::max<int64_t>(INT32_MIN, sum)))
                << quant_path_name(path) << " in " << in << " row " << r << " output " << o << " accumulate " << accumulate;
            inside += q > INT32_MIN && q < INT32_MAX && q != 0;
          }
        }
      }
    }
    EXPECT_GT(inside, 0) << "in " << in << ": outputs inside int32, not only saturated ones";
    // one weight a step beyond the bound is not narrow (the loader leaves it unpacked)
    if (limit < 32767) {
      std::vector<int16_t> w2 = w;
      w2[std::size_t(in)] = int16_t(limit + 1);
      EXPECT_FALSE(wide_layer_is_narrow(QuantLinearWide{w2.data(), bias.data(), requant.data(), out, in}));
    }
  }
}

// A narrow split layer (every |w| <= narrow_weight_max(in): what `topoplan quantize` writes for
// the embedded planner's layers) runs on the AVX-512 path in one int16 pass, and must give the
// brute force's bits there too, with the 64-bit epilogue and, where bias + sum is certified to fit
// int32 (split_sums_fit_int32), the 32-bit one. The bound is tight: an extreme row of -32768 against weights of
// +-narrow_weight_max(in) reaches within 2^21 of 2^31 without wrapping. Shapes: 64 inputs (the
// planner's) with 192 outputs (two groups of six blocks) and 32 rows (the planner's n), 37 inputs
// (odd) with 19 outputs and 6 rows; a layer one step over the bound is not narrow.
TEST(FixedPoint, NarrowSplitLayerIsTheWideSumInOnePass) {
  EXPECT_EQ(narrow_weight_max(64), 1023);
  EXPECT_EQ(narrow_weight_max(256), 255);
  EXPECT_EQ(narrow_weight_max(1), 32767);
  EXPECT_EQ(narrow_weight_max(0), 0);
  for (int in : {1, 37, 64, 200, 256, 65536}) {
    EXPECT_LE(int64_t(in) * 32768 * narrow_weight_max(in), int64_t(2147483647)) << in;
    if (narrow_weight_max(in) < 32767) {
      EXPECT_GT(int64_t(in) * 32768 * (narrow_weight_max(in) + 1), int64_t(2147483647)) << in;
    }
  }
  Rng rng(71);
  struct Shape {
    int rows, out, in;
  };
  for (const Shape& sh : {Shape{32, 192, 64}, Shape{6, 19, 37}, Shape{9, 64, 64}}) {
    const int limit = narrow_weight_max(sh.in);
    std::vector<int8_t> hi(static_cast<std::size_t>(sh.out * sh.in)), lo(hi.size());
    auto set = [&](std::size_t k, int32_t w) {
      const int32_t l = ((w + 128) & 255) - 128;
      lo[k] = int8_t(l);
      hi[k] = int8_t((w - l) / 256);
    };
    for (std::size_t k = 0; k < hi.size(); ++k) set(k, int32_t(rng.below(uint32_t(2 * limit + 1))) - limit);
    // output 0: every weight +limit, output 1: every weight -limit
    for (int k = 0; k < sh.in; ++k) {
      set(std::size_t(k), limit);
      set(std::size_t(sh.in + k), -limit);
    }
    std::vector<int16_t> x = random_s16(std::size_t(sh.rows) * sh.in, 72 + uint64_t(sh.in));
    for (int k = 0; k < sh.in; ++k) x[std::size_t(k)] = -32768;  // row 0: the extreme
    std::vector<int64_t> bias(static_cast<std::size_t>(sh.out));
    std::vector<Requant> requant(static_cast<std::size_t>(sh.out));
    for (int o = 0; o < sh.out; ++o) {
      bias[std::size_t(o)] = int64_t(rng.next_u64() >> 34) - (int64_t(1) << 29);
      ASSERT_TRUE(make_requant(std::ldexp(1.0 + rng.uniform_double(), -16 - int(rng.below(12))), &requant[std::size_t(o)]));
    }
    bias[0] = int64_t(1) << 25;  // with output 0's extreme weights (the bound itself), beyond int32
    const QuantLinearSplit layer{hi.data(), lo.data(), bias.data(), requant.data(), sh.out, sh.in};
    ASSERT_TRUE(split_layer_is_narrow(layer));
    EXPECT_FALSE(split_sums_fit_int32(layer));
    check_split(hi, lo, x, bias, requant, sh.rows, sh.out, sh.in);
    // the weights a quarter as large and the bias below 2^24: bias + sum fits int32 (the 32-bit
    // epilogue of check_split runs too)
    std::vector<int8_t> hi4(hi.size()), lo4(lo.size());
    for (std::size_t k = 0; k < hi.size(); ++k) {
      const int32_t w = (256 * int32_t(hi[k]) + lo[k]) / 4, l = ((w + 128) & 255) - 128;
      lo4[k] = int8_t(l);
      hi4[k] = int8_t((w - l) / 256);
    }
    std::vector<int64_t> small_bias(bias.size());
    for (std::size_t o = 0; o < bias.size(); ++o) small_bias[o] = bias[o] % (int64_t(1) << 24);
    ASSERT_TRUE(split_sums_fit_int32(QuantLinearSplit{hi4.data(), lo4.data(), small_bias.data(), requant.data(), sh.out, sh.in}));
    check_split(hi4, lo4, x, small_bias, requant, sh.rows, sh.out, sh.in);
    // one weight a step beyond the bound: not narrow (the loader packs its halves instead)
    std::vector<int8_t> hi2 = hi, lo2 = lo;
    const int32_t over = limit + 1, l = ((over + 128) & 255) - 128;
    lo2[std::size_t(sh.in)] = int8_t(l);
    hi2[std::size_t(sh.in)] = int8_t((over - l) / 256);
    EXPECT_FALSE(split_layer_is_narrow(QuantLinearSplit{hi2.data(), lo2.data(), bias.data(), requant.data(), sh.out, sh.in}));
  }
}

// m = value * sigmoid(gate) against the float formula: the value is exact, the gate's Q3.12
// input exact (integers in Q3.12 units), the table's error at most 1.26 LSB of Q0.15 (measured
// above) and one rounding of the product (half a step of the output): |err| <= 0.5 s_out +
// |value| s_value * 1.26 / 2^15 (+ the multiplier's relative error of 2^-30, negligible)
TEST(FixedPoint, GatedPairMessagesFollowTheFloatFormula) {
  const int rows_i = 5, rows_j = 4, m = 24;
  Rng rng(31);
  auto fill = [&](int n, int lo, int hi) {
    std::vector<int32_t> v(static_cast<std::size_t>(n));
    for (auto& x : v) x = lo + int32_t(rng.below(uint64_t(hi - lo + 1)));
    return v;
  };
  // values around the int16 limit (so that the clamp is exercised), gates across [-10, 10]
  const std::vector<int32_t> s1 = fill(rows_i * m, -20000, 20000), d1 = fill(rows_j * m, -20000, 20000);
  const std::vector<int32_t> s2 = fill(rows_i * m, -41000, 41000), d2 = fill(rows_j * m, -41000, 41000);
  const double s_value = 1e-3, s_out = 2e-3;
  Requant r;
  ASSERT_TRUE(make_requant(s_value / (32768.0 * s_out), &r));
  std::vector<int16_t> out(std::size_t(rows_i) * rows_j * m);
  gated_pair_messages_s16_ref(s1.data(), d1.data(), s2.data(), d2.data(), rows_i, rows_j, m, r, out.data());
  int clamped = 0;
  for (int j = 0; j < rows_j; ++j) {
    for (int i = 0; i < rows_i; ++i) {
      for (int k = 0; k < m; ++k) {
        const int64_t v = int64_t(s1[std::size_t(i * m + k)]) + d1[std::size_t(j * m + k)];
        const int64_t vc = std::min<int64_t>(32767, std::max<int64_t>(-32767, v));
        clamped += vc != v;
        const int64_t g = std::min<int64_t>(32767, std::max<int64_t>(-32768, int64_t(s2[std::size_t(i * m + k)]) + d2[std::size_t(j * m + k)]));
        const double want = double(vc) * s_value / (1.0 + std::exp(-double(g) / 4096.0));
        const double got = double(out[std::size_t((j * rows_i + i) * m + k)]) * s_out;
        EXPECT_LE(std::fabs(got - want), 0.5 * s_out + std::fabs(double(vc)) * s_value * 1.26 / 32768.0 + 1e-9)
            << i << "," << j << "," << k;
      }
    }
  }
  EXPECT_GT(clamped, 0) << "the case exercises the value clamp";
}

TEST(FixedPoint, ConvIsLinearOverAnIm2col) {
  Conv2dShape shape;
  shape.in_c = 3, shape.in_h = 9, shape.in_w = 11, shape.out_c = 5, shape.kernel = 3, shape.stride = 2;
  const int cols = shape.in_c * 9, oh = shape.out_h(), ow = shape.out_w();
  Layer l = random_layer(shape.out_c, cols, 21, 2e-4);
  const std::vector<int8_t> input = random_s8(std::size_t(shape.in_c) * shape.in_h * shape.in_w, 22);
  const QuantOutput fmt{3, -128, 127};
  std::vector<int8_t> out(std::size_t(shape.out_c) * oh * ow);
  conv2d_s8_ref(shape, l.view, input.data(), 7, fmt, out.data());
  // im2col by hand: one row of in_c * k * k inputs per output pixel
  std::vector<int8_t> patches(std::size_t(oh) * ow * cols);
  for (int oy = 0; oy < oh; ++oy)
    for (int ox = 0; ox < ow; ++ox)
      for (int c = 0; c < shape.in_c; ++c)
        for (int ky = 0; ky < 3; ++ky)
          for (int kx = 0; kx < 3; ++kx)
            patches[std::size_t((oy * ow + ox) * cols + (c * 3 + ky) * 3 + kx)] =
                input[std::size_t((c * shape.in_h + oy * 2 + ky) * shape.in_w + ox * 2 + kx)];
  std::vector<int8_t> by_pixel(std::size_t(oh) * ow * shape.out_c);
  linear_s8_ref(l.view, patches.data(), oh * ow, cols, 7, fmt, by_pixel.data(), shape.out_c);
  for (int o = 0; o < shape.out_c; ++o)
    for (int p = 0; p < oh * ow; ++p)
      ASSERT_EQ(out[std::size_t(o * oh * ow + p)], by_pixel[std::size_t(p * shape.out_c + o)]) << o << "," << p;
}

TEST(FixedPoint, ConvHostPathIsBitExactWithTheReference) {
  // the im2col + linear_s8 path of conv2d_s8 (the link encoder's and the policy's stack) against
  // the direct reference, with and without packed weights, on the stack's shapes and odd ones
  struct Case {
    Conv2dShape shape;
    int32_t zero;
  };
  const Case cases[] = {{{4, 64, 64, 32, 8, 4}, 0}, {{32, 15, 15, 64, 4, 2}, -128}, {{64, 6, 6, 64, 3, 1}, 0},
                        {{3, 9, 11, 5, 3, 2}, 7},  {{1, 5, 5, 17, 5, 1}, -3}};
  for (const Case& c : cases) {
    const Conv2dShape& shape = c.shape;
    const int cols = shape.in_c * shape.kernel * shape.kernel;
    for (bool with_packed : {false, true}) {
      Layer l = random_layer(shape.out_c, cols, uint64_t(cols * 7 + shape.out_c), 2e-4);
      std::vector<int8_t> packed(packed_weight_pairs_size(shape.out_c, cols));
      if (with_packed) {
        pack_weight_pairs(l.w.data(), shape.out_c, cols, packed.data());
        l.view.packed = packed.data();
      }
      const std::vector<int8_t> input = random_s8(std::size_t(shape.in_c) * shape.in_h * shape.in_w, uint64_t(cols));
      const QuantOutput fmt{-128, -128, 127};
      std::vector<int8_t> ref(std::size_t(shape.out_c) * shape.out_h() * shape.out_w()), fast(ref.size(), 0);
      std::vector<int8_t> scratch(conv2d_s8_scratch_bytes(shape));
      conv2d_s8_ref(shape, l.view, input.data(), c.zero, fmt, ref.data());
      for (QuantPath path : fast_paths()) {
        std::fill(fast.begin(), fast.end(), int8_t(0));
        conv2d_s8(path, shape, l.view, input.data(), c.zero, fmt, fast.data(), scratch.data());
        ASSERT_EQ(ref, fast) << quant_path_name(path) << " in_c " << shape.in_c << " out_c " << shape.out_c
                             << " packed " << with_packed;
      }
      std::fill(fast.begin(), fast.end(), int8_t(0));
      conv2d_s8(QuantPath::Reference, shape, l.view, input.data(), c.zero, fmt, fast.data(), nullptr);
      ASSERT_EQ(ref, fast);
      int distinct = 0;
      for (std::size_t k = 1; k < ref.size(); ++k) distinct += ref[k] != ref[0];
      EXPECT_GT(distinct, 0) << "the case's outputs are not all one value";
    }
  }
}

TEST(FixedPoint, GruGatesFollowTheFloatGru) {
  const int batch = 4, hidden = 37;
  Rng rng(5);
  std::vector<int16_t> gi(std::size_t(batch) * 3 * hidden), gh(gi.size()), h(std::size_t(batch) * hidden), out(h.size());
  std::vector<float> fgi(gi.size()), fgh(gi.size()), fh(h.size()), fout(h.size());
  for (std::size_t i = 0; i < gi.size(); ++i) {
    gi[i] = quantize_q12(rng.uniform(-6.0f, 6.0f));
    gh[i] = quantize_q12(rng.uniform(-3.0f, 3.0f));
    fgi[i] = gi[i] / 4096.0f;
    fgh[i] = gh[i] / 4096.0f;
  }
  for (std::size_t i = 0; i < h.size(); ++i) {
    h[i] = int16_t(int(rng.below(65535)) - 32767);
    fh[i] = h[i] / 32768.0f;
  }
  gru_gates_q15_ref(gi.data(), gh.data(), h.data(), out.data(), batch, hidden);
  gru_gates(fgi.data(), fgh.data(), fh.data(), fout.data(), batch, hidden);
  double worst = 0;
  for (std::size_t i = 0; i < h.size(); ++i) worst = std::max(worst, std::fabs(out[i] / 32768.0 - fout[i]));
  // table error (a few 2^-15) carried through the reset product and the blend
  EXPECT_LT(worst, 6.0 / 32768.0) << worst * 32768.0 << " LSB";
  // in place, as the float kernel allows
  gru_gates_q15_ref(gi.data(), gh.data(), h.data(), h.data(), batch, hidden);
  EXPECT_EQ(h, out);
}

// The gates on every path against the reference, over the whole int16 range of every input (the
// saturating sums, both table ends, the blend's extremes), with a partial last vector (37) and
// full ones (64), in place and not.
TEST(FixedPoint, GruGatesAreBitExactOnEveryPath) {
  Rng rng(7);
  for (int hidden : {1, 16, 37, 64}) {
    const int batch = 5;
    std::vector<int16_t> gi(std::size_t(batch) * 3 * hidden), gh(gi.size()), h(std::size_t(batch) * hidden);
    for (auto& v : gi) v = int16_t(int(rng.below(65536)) - 32768);
    for (auto& v : gh) v = int16_t(int(rng.below(65536)) - 32768);
    for (auto& v : h) v = int16_t(int(rng.below(65536)) - 32768);
    gi[0] = gh[0] = 32767;  // the sums saturate both ways
    gi[1] = gh[1] = -32768;
    h[0] = -32768;
    std::vector<int16_t> want(h.size());
    gru_gates_q15_ref(gi.data(), gh.data(), h.data(), want.data(), batch, hidden);
    for (QuantPath path : fast_paths()) {
      std::vector<int16_t> got(h.size(), int16_t(-5)), in_place = h;
      gru_gates_q15(path, gi.data(), gh.data(), h.data(), got.data(), batch, hidden);
      EXPECT_EQ(got, want) << quant_path_name(path) << " hidden " << hidden;
      gru_gates_q15(path, gi.data(), gh.data(), in_place.data(), in_place.data(), batch, hidden);
      EXPECT_EQ(in_place, want) << quant_path_name(path) << " in place, hidden " << hidden;
    }
  }
  // every Q3.12 input into each table (the host path reads them by permutes, not the
  // reference's loads): 65,536 units, gate r at x, z at -1 - x, n's sum at x + 12345 (mod 2^16)
  const int hidden = 65536;
  std::vector<int16_t> gi(3 * std::size_t(hidden)), gh(gi.size(), int16_t(0)), h(static_cast<std::size_t>(hidden));
  for (int x = 0; x < hidden; ++x) {
    gi[std::size_t(x)] = int16_t(x - 32768);
    gi[std::size_t(hidden + x)] = int16_t(-1 - (x - 32768));
    gi[std::size_t(2 * hidden + x)] = int16_t(uint16_t(x + 12345));
    h[std::size_t(x)] = int16_t(int(rng.below(65536)) - 32768);
  }
  std::vector<int16_t> want(h.size()), got(h.size());
  gru_gates_q15_ref(gi.data(), gh.data(), h.data(), want.data(), 1, hidden);
  for (QuantPath path : fast_paths()) {
    gru_gates_q15(path, gi.data(), gh.data(), h.data(), got.data(), 1, hidden);
    EXPECT_EQ(got, want) << quant_path_name(path) << ": every table input";
  }
}

// The gated messages on every path against the reference: int32 projections anywhere in their
// range (sums that only int64 holds, both clamps, the gate's table ends), m = 37 (a partial last
// vector) and 64, a multiplier near 1 and one that saturates.
TEST(FixedPoint, GatedPairMessagesAreBitExactOnEveryPath) {
  Rng rng(9);
  for (int m : {1, 37, 64}) {
    const int rows_i = 3, rows_j = 4;
    std::vector<int32_t> s1(std::size_t(rows_i) * m), s2(s1.size()), d1(std::size_t(rows_j) * m), d2(d1.size());
    for (auto* v : {&s1, &s2, &d1, &d2}) {
      for (auto& e : *v) {
        const int bits = 1 + int(rng.below(31));
        e = int32_t(uint32_t(rng.next_u64())) >> (32 - bits);
      }
    }
    // sums that need 33 bits, both signs, in lanes of both halves of a vector (pair (0, 0) and
    // pair (1, 1))
    for (int k : {0, 5, m - 1}) {
      if (k >= m) continue;
      s1[std::size_t(k)] = d1[std::size_t(k)] = INT32_MAX;
      s2[std::size_t(k)] = d2[std::size_t(k)] = INT32_MIN;
      s1[std::size_t(m + k)] = d1[std::size_t(m + k)] = INT32_MIN;
      s2[std::size_t(m + k)] = d2[std::size_t(m + k)] = INT32_MAX;
    }
    // the planner's kind of multiplier (s_value / (2^15 s_out), about 2^-15: most outputs inside
    // the int16 range) and large ones (most saturated)
    for (double real : {0.75, 3.0, 1.3 / 32768}) {
      Requant message;
      ASSERT_TRUE(make_requant(real, &message));
      std::vector<int16_t> want(std::size_t(rows_i) * rows_j * m);
      gated_pair_messages_s16_ref(s1.data(), d1.data(), s2.data(), d2.data(), rows_i, rows_j, m, message, want.data());
      for (QuantPath path : fast_paths()) {
        std::vector<int16_t> got(want.size(), int16_t(-5));
        gated_pair_messages_s16(path, s1.data(), d1.data(), s2.data(), d2.data(), rows_i, rows_j, m, message,
                                got.data());
        EXPECT_EQ(got, want) << quant_path_name(path) << " m " << m << " multiplier " << real;
      }
    }
  }
}

TEST(FixedPoint, StateToInt8AndArgmax) {
  const int16_t h[] = {-32768, -129, -128, -1, 0, 127, 128, 383, 384, 32767};
  int8_t q[10];
  q15_to_s8(h, q, 10);
  const int8_t want[] = {-128, -1, 0, 0, 0, 0, 1, 1, 2, 127};
  for (int i = 0; i < 10; ++i) EXPECT_EQ(q[i], want[i]) << h[i];
  const int8_t x[] = {-3, 9, 9, -128, 2};
  EXPECT_EQ(argmax_s8(x, 5), 1);
  EXPECT_EQ(argmax_s8(x, 0), -1);
}

TEST(FixedPoint, HostPathsAreBitExactWithTheReference) {
  if (best_quant_path() == QuantPath::Reference) GTEST_SKIP() << "this CPU has no host integer path";
  std::printf("host integer path: %s\n", quant_path_name(QuantPath::Best));
  for (int in : {1, 31, 32, 33, 100, 1023, 1024, 1025, 2047, 2048, 2100}) {
    for (int out : {1, 3, 4, 9, 16, 17, 48}) {
     // each layer as it is and with its weights packed (pack_weight_pairs: the AVX-512 path
     // without horizontal sums, in < 2048 inputs; a longer row falls back)
     std::vector<int8_t> packed(packed_weight_pairs_size(out, in));
     for (bool with_packed : {false, true}) {
      Layer l = random_layer(out, in, uint64_t(in * 131 + out), 1e-4);
      if (out == 3) l.view.bias = nullptr;
      if (with_packed) {
        pack_weight_pairs(l.w.data(), out, in, packed.data());
        l.view.packed = packed.data();
      }
      for (int rows : {1, 3, 4, 9}) {
        const std::vector<int8_t> x = random_s8(std::size_t(rows) * (in + 5), uint64_t(in + out + rows));
        for (int32_t zero : {0, -128, 127}) {
          // a ReLU clamp at the zero point, and a zero point inside a narrower clamp
          const QuantOutput fmt = zero == 127 ? QuantOutput{5, -100, 90} : QuantOutput{-2, -2, 127};
          std::vector<int8_t> ref(std::size_t(rows) * out), fast(ref.size());
          std::vector<int16_t> ref12(ref.size()), fast12(ref.size());
          linear_s8_ref(l.view, x.data(), rows, in + 5, zero, fmt, ref.data(), out);
          linear_q12_ref(l.view, x.data(), rows, in + 5, zero, ref12.data(), out);
          for (QuantPath path : fast_paths()) {
            linear_s8(path, l.view, x.data(), rows, in + 5, zero, fmt, fast.data(), out);
            linear_q12(path, l.view, x.data(), rows, in + 5, zero, fast12.data(), out);
            ASSERT_EQ(ref, fast) << quant_path_name(path) << " in " << in << " out " << out << " rows " << rows
                                 << " zero " << zero;
            ASSERT_EQ(ref12, fast12) << quant_path_name(path) << " in " << in << " out " << out << " rows " << rows
                                     << " zero " << zero;
          }
        }
        // the int16-input layer (in <= 256 is its exact range; longer rows still match the
        // reference's int32 arithmetic bit for bit while their sums do not overflow)
        if (in <= 256) {
          const std::vector<int16_t> x16 = random_s16(std::size_t(rows) * (in + 5), uint64_t(in + out + rows + 7));
          std::vector<int16_t> ref16(std::size_t(rows) * out), fast16(ref16.size());
          linear_q12_s16_ref(l.view, x16.data(), rows, in + 5, ref16.data(), out);
          for (QuantPath path : fast_paths()) {
            linear_q12_s16(path, l.view, x16.data(), rows, in + 5, fast16.data(), out);
            ASSERT_EQ(ref16, fast16) << quant_path_name(path) << " int16 input: in " << in << " out " << out
                                     << " rows " << rows << " packed " << with_packed;
          }
          // the weights widened once (QuantLinear::packed16, the planner's recurrent product)
          std::vector<int16_t> widened(packed_weight_pairs_s16_size(out, in));
          pack_weight_pairs_s16(l.w.data(), out, in, widened.data());
          QuantLinear wide_view = l.view;
          wide_view.packed16 = widened.data();
          for (QuantPath path : fast_paths()) {
            std::fill(fast16.begin(), fast16.end(), int16_t(0));
            linear_q12_s16(path, wide_view, x16.data(), rows, in + 5, fast16.data(), out);
            ASSERT_EQ(ref16, fast16) << quant_path_name(path) << " int16 input, widened weights: in " << in << " out "
                                     << out << " rows " << rows;
          }
        }
      }
     }
    }
  }
}

// The path names (TOPOPLAN_INT_PATH's values) read back as their paths; what Best resolves to is
// a path this CPU runs and packs for when its kernels read packed weights
TEST(FixedPoint, PathNamesAndAvailability) {
  for (QuantPath p : {QuantPath::Reference, QuantPath::Avx2, QuantPath::Avx512Bw, QuantPath::Avx512Vnni, QuantPath::Neon,
                      QuantPath::NeonDot}) {
    QuantPath back = QuantPath::Best;
    ASSERT_TRUE(quant_path_from_name(quant_path_name(p), &back)) << quant_path_name(p);
    EXPECT_EQ(back, p);
  }
  QuantPath p = QuantPath::Reference;
  EXPECT_TRUE(quant_path_from_name("best", &p));
  EXPECT_EQ(p, QuantPath::Best);
  EXPECT_FALSE(quant_path_from_name("sse2", &p));
  EXPECT_EQ(p, QuantPath::Best) << "an unknown name leaves the path as it was";
  EXPECT_TRUE(quant_path_available(QuantPath::Reference));
  EXPECT_TRUE(quant_path_available(best_quant_path()));
  EXPECT_NE(best_quant_path(), QuantPath::Best);
  EXPECT_FALSE(quant_path_packs_weight_pairs(QuantPath::Reference));
  EXPECT_EQ(quant_path_packs_weight_pairs(QuantPath::Avx512Vnni), quant_path_available(QuantPath::Avx512Vnni));
  // VNNI is a superset of AVX-512BW here, and AVX-512BW of AVX2: a CPU with one has the next
  if (quant_path_available(QuantPath::Avx512Vnni)) {
    EXPECT_TRUE(quant_path_available(QuantPath::Avx512Bw));
  }
  if (quant_path_available(QuantPath::Avx512Bw)) {
    EXPECT_TRUE(quant_path_available(QuantPath::Avx2));
  }
  if (quant_path_available(QuantPath::NeonDot)) {  // and the dot-product instructions extend NEON
    EXPECT_TRUE(quant_path_available(QuantPath::Neon));
  }
  EXPECT_EQ(quant_path_packs_weight_pairs(QuantPath::Avx2), quant_path_available(QuantPath::Avx2))
      << "AVX2 reads the packed layouts too";
  EXPECT_EQ(quant_path_packs_weight_pairs(QuantPath::Avx512Bw), quant_path_available(QuantPath::Avx512Bw));
  EXPECT_FALSE(quant_path_packs_weight_pairs(QuantPath::Neon)) << "NEON reads the int8 weights as they are";
  EXPECT_FALSE(quant_path_packs_weight_pairs(QuantPath::NeonDot));
  // the int16 pairs: wherever the int8 ones are packed, and on NEON (its int16-input products)
  EXPECT_FALSE(quant_path_packs_weight_pairs_s16(QuantPath::Reference));
  for (QuantPath p : {QuantPath::Avx2, QuantPath::Avx512Bw, QuantPath::Avx512Vnni, QuantPath::Neon, QuantPath::NeonDot})
    EXPECT_EQ(quant_path_packs_weight_pairs_s16(p), quant_path_available(p)) << quant_path_name(p);
  EXPECT_EQ(quant_path_packs_weight_pairs_s16(QuantPath::Best), best_quant_path() != QuantPath::Reference);
}

TEST(FixedPoint, PackedWeightPairsLayout) {
  const int8_t w[3 * 3] = {1, 2, 3, 4, 5, 6, 7, 8, 9};  // 3 outputs x 3 inputs
  ASSERT_EQ(packed_weight_pairs_size(3, 3), 2u * 32u);  // one block of 16 outputs, two input pairs
  std::vector<int8_t> p(packed_weight_pairs_size(3, 3), -1);
  pack_weight_pairs(w, 3, 3, p.data());
  // pair 0: (w[o,0], w[o,1]) for o = 0..2, then zeros for outputs 3..15
  EXPECT_EQ(p[0], 1);
  EXPECT_EQ(p[1], 2);
  EXPECT_EQ(p[2], 4);
  EXPECT_EQ(p[3], 5);
  EXPECT_EQ(p[4], 7);
  EXPECT_EQ(p[5], 8);
  for (int k = 6; k < 32; ++k) EXPECT_EQ(p[std::size_t(k)], 0);
  // pair 1: (w[o,2], 0): the odd input's pad is 0
  EXPECT_EQ(p[32], 3);
  EXPECT_EQ(p[33], 0);
  EXPECT_EQ(p[34], 6);
  EXPECT_EQ(p[36], 9);
  EXPECT_EQ(p[37], 0);
}


// The integer engine's promise across CPUs: the same inputs give the same bits on x86, AArch64
// and Cortex-M. A hash of reference outputs (linear, Q3.12 linear, conv, 20 GRU steps) on seeded
// inputs; the constant was computed on x86-64 and the aarch64 preset (under qemu) checks it.
uint64_t fnv1a(uint64_t h, const void* data, std::size_t bytes) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * 1099511628211ull;
  return h;
}

TEST(FixedPoint, SameBitsOnEveryPlatform) {
  uint64_t h = 14695981039346656037ull;
  Layer l = random_layer(48, 200, 99, 3e-4);
  const std::vector<int8_t> x = random_s8(5 * 200, 98);
  std::vector<int8_t> y(5 * 48);
  std::vector<int16_t> y12(5 * 48);
  linear_s8(QuantPath::Best, l.view, x.data(), 5, 200, 4, QuantOutput{-9, -9, 127}, y.data(), 48);
  linear_q12(QuantPath::Best, l.view, x.data(), 5, 200, 4, y12.data(), 48);
  h = fnv1a(h, y.data(), y.size());
  h = fnv1a(h, y12.data(), y12.size() * 2);
  Conv2dShape shape;
  shape.in_c = 4, shape.in_h = 12, shape.in_w = 12, shape.out_c = 6, shape.kernel = 5, shape.stride = 1;
  Layer c = random_layer(6, 4 * 25, 97, 2e-4);
  const std::vector<int8_t> image = random_s8(4 * 144, 96);
  std::vector<int8_t> fmap(6 * 64);
  conv2d_s8_ref(shape, c.view, image.data(), -3, QuantOutput{5, 5, 127}, fmap.data());
  h = fnv1a(h, fmap.data(), fmap.size());
  // a small GRU: gi from the linear above, gh = W_h h8, 20 steps
  const int hidden = 16;
  Layer wi = random_layer(3 * hidden, 200, 95, 2e-3), wh = random_layer(3 * hidden, hidden, 94, 2e-2);
  std::vector<int16_t> gi(3 * hidden), gh(3 * hidden), state(hidden, 0);
  std::vector<int8_t> h8(hidden);
  for (int t = 0; t < 20; ++t) {
    linear_q12(QuantPath::Best, wi.view, x.data() + (t % 5) * 200, 1, 200, 4, gi.data(), 3 * hidden);
    q15_to_s8(state.data(), h8.data(), hidden);
    linear_q12(QuantPath::Best, wh.view, h8.data(), 1, hidden, 0, gh.data(), 3 * hidden);
    gru_gates_q15_ref(gi.data(), gh.data(), state.data(), state.data(), 1, hidden);
  }
  int distinct = 0;
  for (int j = 1; j < hidden; ++j) distinct += state[std::size_t(j)] != state[0];
  EXPECT_GT(distinct, hidden / 2) << "the GRU state is not stuck";
  h = fnv1a(h, state.data(), state.size() * 2);
  std::printf("hash %016llx (%s)\n", (unsigned long long)h, quant_path_name(QuantPath::Best));
  EXPECT_EQ(h, 0xb2f0d448e419ea2aull);
}

// The int8 conv stack's and the policy's kernels on the path this CPU takes (AVX-512 here, NEON
// under qemu-aarch64): the bits recorded on x86.
TEST(FixedPoint, ConvAndPolicyGruSameBitsOnEveryPlatform) {
  auto run = [](QuantPath path) {
    uint64_t h = 14695981039346656037ull;
    const Conv2dShape shape{4, 20, 20, 8, 8, 4};
    Layer c = random_layer(8, 4 * 64, 93, 2e-4);
    std::vector<int8_t> packed(packed_weight_pairs_size(8, 4 * 64));
    pack_weight_pairs(c.w.data(), 8, 4 * 64, packed.data());
    c.view.packed = quant_path_packs_weight_pairs(QuantPath::Best) ? packed.data() : nullptr;
    const std::vector<int8_t> image = random_s8(4 * 400, 92);
    std::vector<int8_t> fmap(8 * 16), scratch(conv2d_s8_scratch_bytes(shape));
    conv2d_s8(path, shape, c.view, image.data(), 0, QuantOutput{-128, -128, 127}, fmap.data(), scratch.data());
    h = fnv1a(h, fmap.data(), fmap.size());
    // the policy's GRU: int32 pre-activations (some beyond int16), 1 - z in Q0.31, 30 steps
    const int hidden = 16;
    Layer wi = random_layer(3 * hidden, 128, 91, 0.3), wh = random_layer(3 * hidden, hidden, 90, 0.5);
    const std::vector<int8_t> x = random_s8(5 * 128, 89);
    std::vector<int32_t> gi(3 * hidden), gh(3 * hidden);
    std::vector<int16_t> state(hidden, 0);
    std::vector<int8_t> h8(hidden);
    int wide = 0;
    for (int t = 0; t < 30; ++t) {
      linear_q12_s32(path, wi.view, x.data() + (t % 5) * 128, 1, 128, 0, gi.data(), 3 * hidden);
      q15_to_s8(state.data(), h8.data(), hidden);
      linear_q12_s32(path, wh.view, h8.data(), 1, hidden, 0, gh.data(), 3 * hidden);
      for (int k = 0; k < 3 * hidden; ++k) wide += gi[std::size_t(k)] > 32767 || gi[std::size_t(k)] < -32768;
      gru_gates_q15_wide_ref(gi.data(), gh.data(), state.data(), state.data(), 1, hidden);
    }
    EXPECT_GT(wide, 0) << "some pre-activations are beyond the int16 range";
    int distinct = 0;
    for (int j = 1; j < hidden; ++j) distinct += state[std::size_t(j)] != state[0];
    EXPECT_GT(distinct, hidden / 2) << "the GRU state is not stuck";
    return fnv1a(h, state.data(), state.size() * 2);
  };
  const uint64_t best = run(QuantPath::Best), reference = run(QuantPath::Reference);
  std::printf("hash %016llx (%s)\n", (unsigned long long)best, quant_path_name(QuantPath::Best));
  EXPECT_EQ(best, reference);
  for (QuantPath path : fast_paths()) EXPECT_EQ(run(path), reference) << quant_path_name(path);
  EXPECT_EQ(best, 0x11a835654721eeb2ull);
}

TEST(FixedPoint, QuantizeToInt8IsOneRuleOnEveryPath) {
  // the rule, by hand: floor(x / s + z + 0.5) clamped, a NaN to lo
  const float x[] = {0.0f, 0.25f, 0.375f, -0.375f, 100.0f, -100.0f, std::nanf(""), 0.126f, 1.0f};
  const int8_t want[] = {-128, -126, -125, -128, 127, -128, -128, -127, -120};
  int8_t got[9];
  quantize_s8_ref(x, 9, 8.0, -128.0, -128, 127, got);
  for (int i = 0; i < 9; ++i) EXPECT_EQ(got[i], want[i]) << "x " << x[i];
  // the host path against the reference on every tail length and on values around each step's
  // rounding point (x s^-1 + z = k + 0.5, give or take an ulp of x)
  Rng rng(77);
  std::vector<float> v(203);
  for (std::size_t i = 0; i < v.size(); ++i) {
    const double k = std::floor(rng.uniform() * 300.0 - 150.0) + 0.5;
    float f = float((k - 3.0) / 41.3);
    if (i % 3 == 1) f = std::nextafter(f, 1e9f);
    if (i % 3 == 2) f = std::nextafter(f, -1e9f);
    v[i] = i % 17 == 0 ? std::nanf("") : f;
  }
  for (int n : {0, 1, 7, 8, 9, 64, 203}) {
    std::vector<int8_t> ref(std::size_t(n) + 1, 55);
    quantize_s8_ref(v.data(), n, 41.3, 3.0, -127, 127, ref.data());
    for (QuantPath path : fast_paths()) {
      std::vector<int8_t> fast(std::size_t(n) + 1, 55);
      quantize_s8(path, v.data(), n, 41.3, 3.0, -127, 127, fast.data());
      ASSERT_EQ(ref, fast) << quant_path_name(path) << " n " << n;  // the byte past n stays untouched in both
    }
  }
  // products that a fused multiply-add would round differently: x * inv within half an ulp
  // below t + 0.5 rounds up to it on its own (then floor gives t + 1 - 128), while fma(x, inv,
  // -128) keeps the difference (t - 128); a path built with FMA contraction fails here
  int fused_differs = 0;
  for (int t = 128; t < 250; ++t) {
    for (int xi = 3; xi < 40; ++xi) {
      const float xv = float(xi) * 0.37f;
      double inv = (double(t) + 0.5) / double(xv);
      inv = std::nextafter(inv, 0.0);
      for (int j = 0; j < 4; ++j, inv = std::nextafter(inv, 1e9)) {
        int8_t r = 0;
        quantize_s8_ref(&xv, 1, inv, -128.0, -128, 127, &r);
        const float xs[8] = {xv, xv, xv, xv, xv, xv, xv, xv};  // a whole vector of each path
        for (QuantPath path : fast_paths()) {
          int8_t f[8];
          quantize_s8(path, xs, 8, inv, -128.0, -128, 127, f);
          for (int8_t fi : f) ASSERT_EQ(r, fi) << quant_path_name(path) << " x " << xv << " inv " << inv;
        }
        fused_differs += std::floor(std::fma(double(xv), inv, -128.0) + 0.5) != double(r);
      }
    }
  }
  EXPECT_GT(fused_differs, 0) << "no case tells a fused multiply-add from the rule";
}

}  // namespace
}  // namespace tp::fixed
