// Reference integer kernels: the specification of the fixed-point engine, in plain C++ with the
// rules of topoplan/nn/fixed_point.h only. Optimized kernels are tested bit-exact against these.
//
// The GRU in fixed point (gates r, z, n as in the float kernels, PyTorch semantics):
//   gi = W_i x + b_i and gh = W_h h8 + b_h, requantized straight to Q3.12 (int16), where h8 is
//   the state rounded to int8 (scale 2^-7, zero point 0; q15_to_s8) for the recurrent product;
//   r = sigmoid(gi_r + gh_r), z = sigmoid(gi_z + gh_z)            (Q3.12 sums saturate to int16)
//   n = tanh(gi_n + r * gh_n)                                     (Q0.15 x Q3.12 >> 15 -> Q3.12)
//   h' = n + z * (h - n)                                          (Q0.15, rounded half up)
// The state h stays int16 Q0.15 between steps.
#pragma once

#include <cstddef>
#include <cstdint>

#include "topoplan/nn/fixed_point.h"
#include "topoplan/nn/kernels.h"

namespace tp::fixed {

// A linear layer with int8 weights [out x in] (row-major, symmetric, one scale per output row),
// an int32 bias per output (scale s_x * s_w[o]; may be null) and one requantization per output:
//   int8 output:  requant[o] = s_x * s_w[o] / s_y
//   Q3.12 output: requant[o] = s_x * s_w[o] * 4096
struct QuantLinear {
  const int8_t* weight = nullptr;
  const int32_t* bias = nullptr;
  const Requant* requant = nullptr;
  int out = 0, in = 0;
  // optional: the same weights in pack_weight_pairs' layout, which the AVX-512 and AVX2 paths
  // widen to int16 as they read them and multiply without horizontal sums (null: they read
  // `weight`); the bits are the same
  const int8_t* packed = nullptr;
  // optional, int16-input layers only (linear_q12_s16): the same weights already widened, in
  // pack_weight_pairs_s16's layout. Twice the bytes of `packed`, so worth it where the weights
  // stay in cache and many rows share them (the planner's recurrent product: 32 rows per call);
  // where it is set the AVX-512, AVX2 and NEON paths read it first. The bits are the same.
  const int16_t* packed16 = nullptr;
};

// The AVX-512 layout of a layer's weights: for each block of 16 outputs and each pair of inputs
// (k = 2p, 2p + 1), 16 x 2 int8 values w[o, 2p], w[o, 2p + 1] for o in the block (32 bytes, one
// sign extension to the 32 int16 lanes of one vpmaddwd); outputs past `out` and the input past an
// odd `in` are 0. packed_weight_pairs_size() values: as many bytes as the weights, rounded up.
std::size_t packed_weight_pairs_size(int out, int in);
void pack_weight_pairs(const int8_t* weight, int out, int in, int8_t* packed);
// The same layout with int16 entries (64 bytes per block and pair, one load per vpmaddwd /
// vpdpwssd with no sign extension), from int8 weights (widened) or int16 ones;
// packed_weight_pairs_s16_size() int16 values.
std::size_t packed_weight_pairs_s16_size(int out, int in);
void pack_weight_pairs_s16(const int8_t* weight, int out, int in, int16_t* packed);
void pack_weight_pairs_s16(const int16_t* weight, int out, int in, int16_t* packed);

// An int8 activation's zero point and the clamp of its quantized values (a fused ReLU clamps at
// the zero point).
struct QuantOutput {
  int32_t zero_point = 0;
  int32_t min = -128, max = 127;
};

// The exact accumulator of one output: bias[o] + sum_k (x[k] - x_zero) * w[o, k]. Exact in int32
// for in <= 65536 inputs (each product is below 2^15 in magnitude) with a bias below 2^30.
int32_t linear_accumulator(const QuantLinear& layer, const int8_t* x, int32_t x_zero, int o);

// The epilogues, shared by every path: an accumulator to an int8 output and to Q3.12.
inline int8_t output_s8(int32_t acc, Requant r, const QuantOutput& f) {
  const int64_t v = int64_t(requantize(acc, r)) + f.zero_point;
  return int8_t(v < f.min ? f.min : v > f.max ? f.max : v);
}
inline int16_t output_q12(int32_t acc, Requant r) { return saturate_int16(requantize(acc, r)); }

// y[r, o] = clamp(requantize(acc(r, o), requant[o]) + y.zero_point, y.min, y.max) for `rows`
// input rows x[r * ldx ...]; y[r * ldy + o].
void linear_s8_ref(const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero,
                   const QuantOutput& y_format, int8_t* y, int ldy);
// The same accumulators requantized to Q3.12, saturated to int16 (GRU and gate pre-activations).
void linear_q12_ref(const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero,
                    int16_t* y, int ldy);

// The same layer over int16 inputs (symmetric, zero point 0; int8 weights and int16
// activations, TFLite's "16x8" scheme): the accumulator is exact in int32 for in <= 256 with
// |bias| <= 2^29 (each product is at most 2^22 in magnitude). The output is int16 saturated, in
// Q3.12 or any int16 format: the requantization sets its scale.
int32_t linear_accumulator(const QuantLinear& layer, const int16_t* x, int32_t x_zero, int o);
void linear_q12_s16_ref(const QuantLinear& layer, const int16_t* x, int rows, int ldx, int16_t* y, int ldy);

// The narrow case of the int16-weight layers below: where every |w| <= narrow_weight_max(in),
// the dot product itself is exact in int32 for any int16 inputs (in * 32768 * max|w| < 2^31;
// -32768 included), so one int16 x int16 pass (vpdpwssd) gives the exact accumulator, the bias
// added in int64 after it. In = 64 (the embedded planner's layers) allows |w| <= 1023, 11-bit
// weights; `topoplan quantize` writes such layers narrow (planner_quant.h).
constexpr int32_t narrow_weight_max(int in) {
  if (in < 1) return 0;
  const int64_t m = int64_t(2147483647) / (int64_t(32768) * in);
  return m > 32767 ? 32767 : int32_t(m);
}

// A linear layer with int16 weights [out x in] (symmetric, one scale per output row) over int16
// inputs (symmetric), its accumulator int64: bias[o] + sum_k x[k] * w[o, k], exact for
// in <= 65536 with |bias| <= 2^46 (each product is at most 2^30 in magnitude, the sum below
// 2^47). The planner's pair projections use it (their int8 weights cost a next-hop agreement of
// 0.984 against float on the shipped GT planner, planner_quant.h); they run once per node and
// step, not per pair. The host path is AVX-512 (linear_s32_wide; elsewhere the reference).
//   y[r * ldy + o] = saturate_int32((accumulate ? y[r * ldy + o] : 0) + requantize_wide(acc, requant[o]))
struct QuantLinearWide {
  const int16_t* weight = nullptr;
  const int64_t* bias = nullptr;  // may be null
  const Requant* requant = nullptr;
  int out = 0, in = 0;
  // optional: for a narrow layer (wide_layer_is_narrow) the weights in pack_weight_pairs_s16's
  // layout, which the AVX-512, AVX2 and NEON paths run in one int16 pass, many rows at a time;
  // the same bits
  const int16_t* packed_narrow = nullptr;
};
bool wide_layer_is_narrow(const QuantLinearWide& layer);
int64_t linear_accumulator(const QuantLinearWide& layer, const int16_t* x, int o);
void linear_s32_wide_ref(const QuantLinearWide& layer, const int16_t* x, int rows, int ldx, int32_t* y, int ldy,
                         bool accumulate);

// A linear layer with int16 weights w = 256 hi + lo (hi, lo int8 [out x in]; |w| <= 32639 =
// kSplitWeightMax, so that every such w splits) over int16 inputs, with an int16 output: the
// accumulator is QuantLinearWide's, bias[o] + sum_k x[k] * w[o, k] exact in int64, and
//   y[r * ldy + o] = saturate_int16(requantize_wide(acc, requant[o]))
// for in <= 256. The optimized paths get the exact accumulator from two int8-weight passes of
// linear_rows (the same dot products as linear_q12_s16, exact in int32 for in <= 256 inputs),
// 256 * hi-sum + lo-sum + bias, so every path gives the reference's bits. The planner's GRU input
// projection, MLP and head use it (planner_quant.h: their int8 weights cost agreement with the
// float planner); `scratch` holds 2 * kSplitRows * out int32 (rows go kSplitRows at a time).
constexpr int32_t kSplitWeightMax = 127 * 257;  // 32639: 256 * 127 + 127
constexpr int kSplitRows = 64;
struct QuantLinearSplit {
  const int8_t* hi = nullptr;
  const int8_t* lo = nullptr;
  const int64_t* bias = nullptr;  // may be null; |bias| <= 2^46
  const Requant* requant = nullptr;
  int out = 0, in = 0;
  const int8_t* packed_hi = nullptr;  // optional, as QuantLinear::packed
  const int8_t* packed_lo = nullptr;
  // optional: w = 256 hi + lo whole, in pack_weight_pairs_s16's layout; only for a narrow layer
  // (every |w| <= narrow_weight_max(in): the loader checks), which the AVX-512, AVX2 and NEON
  // paths then run in one pass instead of two. The bits are the same.
  const int16_t* packed_narrow = nullptr;
  // optional, with packed_narrow: the bias as int32 (zeros for a layer without one), set only
  // where split_sums_fit_int32 holds, so that bias + sum is exact in int32 for any input and the
  // host paths requantize it by the 32-bit rule (the same value: requantize and
  // requantize_wide are one rule) instead of in int64 lanes
  const int32_t* narrow_bias32 = nullptr;
};
// weight k (row-major: o * in + column) of a split layer, recombined: 256 hi + lo
inline int32_t split_weight(const QuantLinearSplit& layer, int64_t k) {
  return 256 * int32_t(layer.hi[k]) + int32_t(layer.lo[k]);
}
// whether every weight of the split layer is within narrow_weight_max(in)
bool split_layer_is_narrow(const QuantLinearSplit& layer);
// whether |bias[o]| + 32768 * sum_k |w[o, k]| < 2^31 for every output o: then bias + the dot
// product of any int16 input row is exact in int32
bool split_sums_fit_int32(const QuantLinearSplit& layer);
void linear_q12_s16_split_ref(const QuantLinearSplit& layer, const int16_t* x, int rows, int ldx, int16_t* y, int ldy);

// Which implementation runs a linear layer: the reference, or the best the CPU has (chosen at
// run time; AVX-512 VNNI, else AVX-512BW, else AVX2 on x86 hosts that have them, NEON with the
// dot-product instructions, else NEON, on AArch64, else the reference). Every path gives the reference's bits. An explicit path the CPU lacks runs
// the best one below it (x86: VNNI, AVX-512BW, AVX2, the reference). AVX2 runs in 256-bit vectors
// the int8-weight products (linear_s8, linear_q12, linear_q12_s16, linear_q12_s32, conv2d_s8 and
// the split layers' halves), the int16 pair-packed products (packed16, packed_narrow), the wide
// layers, the GRU gates, the gated messages and quantize_s8. On AArch64, Neon runs the
// int8-weight products on vmlal, and the int16 pair-packed products, the wide layers, the GRU
// gates, the gated messages and quantize_s8 in 128-bit vectors; NeonDot runs the int8-input
// products (linear_s8, linear_q12, linear_q12_s32, conv2d_s8) on the dot-product instructions
// (sdot, 16 int8 products per instruction), where the CPU has them, and everything else as Neon
// does.
enum class QuantPath : uint8_t { Reference, Best, Avx512Bw, Neon, Avx512Vnni, Avx2, NeonDot };
// What Best resolves to: the detected path, or the one the environment variable
// TOPOPLAN_INT_PATH names (reference, avx2, avx512bw, avx512vnni, neon, neondot) where this CPU has it, so
// that a benchmark can force a slower path; read once per process.
constexpr const char* kQuantPathVariable = "TOPOPLAN_INT_PATH";
QuantPath best_quant_path();
bool quant_path_available(QuantPath path);  // whether this CPU and build run `path` itself
const char* quant_path_name(QuantPath path);  // Best: the name of what it resolves to
bool quant_path_from_name(const char* name, QuantPath* path);  // the names above and "best"
// whether the path's kernels read the packed layouts, so loaders pack them: pack_weight_pairs'
// int8 pairs (QuantLinear::packed, QuantLinearSplit::packed_hi / packed_lo) on the AVX-512 and
// AVX2 paths; pack_weight_pairs_s16's int16 pairs (QuantLinear::packed16,
// QuantLinearSplit::packed_narrow, QuantLinearWide::packed_narrow) on those and on NEON
bool quant_path_packs_weight_pairs(QuantPath path);
bool quant_path_packs_weight_pairs_s16(QuantPath path);
void linear_s8(QuantPath path, const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero,
               const QuantOutput& y_format, int8_t* y, int ldy);
void linear_q12(QuantPath path, const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero,
                int16_t* y, int ldy);
void linear_q12_s16(QuantPath path, const QuantLinear& layer, const int16_t* x, int rows, int ldx, int16_t* y,
                    int ldy);
// linear_q12's accumulators requantized to Q3.12 units without the int16 saturation (int32,
// saturated there): the input of gru_gates_q15_wide_ref.
void linear_q12_s32(QuantPath path, const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero,
                    int32_t* y, int ldy);
void linear_q12_s16_split(QuantPath path, const QuantLinearSplit& layer, const int16_t* x, int rows, int ldx,
                          int16_t* y, int ldy, int32_t* scratch);

// 2-D convolution with int8 input [in_c x in_h x in_w] (zero point x_zero), weights as a
// QuantLinear of out = out_c rows and in = in_c * k * k columns (PyTorch's [out_c, in_c, k, k]
// flattened), valid padding, square stride; output [out_c x oh * ow].
void conv2d_s8_ref(const Conv2dShape& shape, const QuantLinear& weights, const int8_t* input,
                   int32_t x_zero, const QuantOutput& y_format, int8_t* output);
// The same convolution on the path's kernels: the input patches gathered into rows (im2col,
// [oh * ow x in_c * k * k]), multiplied by linear_s8, the [pixel x channel] result transposed
// to [out_c x oh * ow]. `scratch` holds conv2d_s8_scratch_bytes(shape) bytes (the reference path
// reads none of it). The reference's bits.
std::size_t conv2d_s8_scratch_bytes(const Conv2dShape& shape);
void conv2d_s8(QuantPath path, const Conv2dShape& shape, const QuantLinear& weights, const int8_t* input,
               int32_t x_zero, const QuantOutput& y_format, int8_t* output, int8_t* scratch);

// linear_s32_wide_ref on the path's kernels (AVX-512: 32 products per vpmaddwd, AVX2: 16, NEON:
// 8 per vmull pair, summed in int64; a narrow layer in one int16 pass; the reference's bits for every input, -32768
// included).
void linear_s32_wide(QuantPath path, const QuantLinearWide& layer, const int16_t* x, int rows, int ldx, int32_t* y,
                     int ldy, bool accumulate);

// One GRU step's element-wise part (header comment): gi, gh [batch x 3H] Q3.12 (gates r, z, n),
// h_prev [batch x H] Q0.15 -> h_out [batch x H] Q0.15 (may alias h_prev).
void gru_gates_q15_ref(const int16_t* gi, const int16_t* gh, const int16_t* h_prev, int16_t* h_out,
                       int batch, int hidden);
// The policy's GRU step: pre-activations kept in int32 (Q3.12 units, linear_q12_s32), each sum
// saturated to int16 only where it enters a Q3.12 table (a gh beyond +-8 that gi cancels is not
// lost), and the blend h' = h + (1 - z)(n - h) with 1 - z in Q0.31 (sigmoid_complement_q31).
// Both matter for a recurrent policy that runs hundreds of steps: in a DAgger point-goal policy
// 0.5 % of the recurrent pre-activations lie beyond +-8 and 3.6 % of the update gates' beyond 8,
// where z capped at sigmoid(8) leaks a unit's memory 50 times faster than the float GRU does.
void gru_gates_q15_wide_ref(const int32_t* gi, const int32_t* gh, const int16_t* h_prev, int16_t* h_out,
                            int batch, int hidden);
// The same on the path's kernels (AVX-512: 32 lanes, the tables read by permutes; AVX2: 8 lanes,
// by gathers; NEON: 8 lanes, the tables read lane by lane; elsewhere the reference); the
// reference's bits.
void gru_gates_q15(QuantPath path, const int16_t* gi, const int16_t* gh, const int16_t* h_prev, int16_t* h_out,
                   int batch, int hidden);

// The gated pair messages of eq. (1) in fixed point, for rows_i nodes i and rows_j nodes j:
//   value = clamp(src1[i] + dst1[j], -32767, 32767)      (int16 range at the value's scale)
//   gate  = sigmoid_q15(sat16(src2[i] + dst2[j]))        (Q3.12 in, Q0.15 out)
//   out[j * rows_i + i] = clamp(requantize(value * gate, message), -32767, 32767)
// src1/dst1 are int32 at the value's scale, src2/dst2 int32 in Q3.12 units, each [rows x m];
// the messages are int16, symmetric; `message` is s_value / (2^15 s_out). (int8 messages lost
// too much: next-hop agreement 0.83 against float on the shipped planner, int16 ones are read
// by linear_q12_s16.)
void gated_pair_messages_s16_ref(const int32_t* src1, const int32_t* dst1, const int32_t* src2, const int32_t* dst2,
                                 int rows_i, int rows_j, int m, Requant message, int16_t* out);
// The same on the path's kernels (AVX-512: the sums in 16 lanes, the gate's table read for 32 at a
// time by permutes; AVX2: 8 lanes, by gathers; NEON: 8 lanes, lane by lane; elsewhere the
// reference); the reference's bits.
void gated_pair_messages_s16(QuantPath path, const int32_t* src1, const int32_t* dst1, const int32_t* src2,
                             const int32_t* dst2, int rows_i, int rows_j, int m, Requant message, int16_t* out);

// Q0.15 -> int8 with scale 2^-7: round(h / 256) half up, saturated (the recurrent GEMM's input).
void q15_to_s8(const int16_t* h, int8_t* out, int64_t n);

// Float values to int8 (an observation's pixels, a feature): out[i] = clamp(floor((x[i] *
// inv_scale + zero) + 0.5), lo, hi) in double, each operation rounded on its own (the file is
// built without FMA contraction, tools/cmake/runtime_sources.cmake, so that every target gives the
// same bits), a NaN to lo; the AVX-512 path does the same in 8 double lanes, AVX2 in 4, NEON in 2.
void quantize_s8_ref(const float* x, int64_t n, double inv_scale, double zero, int32_t lo, int32_t hi, int8_t* out);
void quantize_s8(QuantPath path, const float* x, int64_t n, double inv_scale, double zero, int32_t lo, int32_t hi,
                 int8_t* out);

// The index of the largest of x[0 .. n) (the first on ties); -1 for n < 1. Softmax is monotonic,
// so a next hop needs no float tail; probabilities, where asked for, are computed in float from
// the dequantized logits.
int argmax_s8(const int8_t* x, int n);

}  // namespace tp::fixed
