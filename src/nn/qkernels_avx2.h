// Internal: the AVX2 kernels of the pair-packed products (the planner's int16-input layers, the
// int8 layers of all three networks), the planner's element-wise steps and the float inputs'
// quantization to int8, chosen at run time by qkernels_host.cpp for QuantPath::Avx2 (x86 hosts
// without AVX-512BW). Every function gives the reference's bits (qkernels_ref.cpp,
// fixed_point.h); tests/nn/fixed_point_test.cpp runs each on the AVX2 path of an x86 machine.
//
// The products read the AVX-512 path's layouts (qkernels.h): a block of 16 outputs and one input
// pair (64 bytes in pack_weight_pairs_s16's, 32 in pack_weight_pairs') is two vectors of 8
// outputs, so one packing serves both paths.
#pragma once

#include <cstdint>

#include "topoplan/nn/fixed_point.h"
#include "topoplan/nn/qkernels.h"

namespace tp::fixed::avx2 {

// The most inputs + 1 of the int8 pair-packed products (four rows and their pads are widened to
// int16 on the stack).
constexpr int kWidenedColumns = 2048;

// x minus its zero point as int16 (an int16 row as it is)
void widen_row(const int8_t* x, int n, int32_t x_zero, int16_t* x16);
void widen_row(const int16_t* x, int n, int32_t x_zero, int16_t* x16);

// linear_s8, linear_q12 (int8 or int16 inputs) and linear_q12_s32 on int8 weights in
// pack_weight_pairs' layout (QuantLinear::packed), in < kWidenedColumns and out <=
// kMaxLaneOutputs: tiles of 4 rows x 16 outputs without horizontal sums. linear_s8_packed writes
// output o of row r at y[r * row_stride + o * col_stride] (a convolution's channel planes: 1 and
// its pixels).
void linear_s8_packed(const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero, const QuantOutput& f,
                      int8_t* y, int64_t row_stride, int64_t col_stride);
void linear_q12_packed(const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero, int16_t* y, int ldy);
void linear_q12_packed(const QuantLinear& layer, const int16_t* x, int rows, int ldx, int16_t* y, int ldy);
void linear_q12_s32_packed(const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero, int32_t* y,
                           int ldy);

// y[r * ldy + o] = output_q12(bias[o] + x_r . w_o, requant[o]) for W [out x in] packed by
// pack_weight_pairs_s16, int32 sums (exact: |w| <= 128, or a narrow layer's weights); bias may be
// null. out <= kMaxLaneOutputs (requant_lanes.h) here and below.
void linear_q12_pairs16(const int16_t* packed, const int32_t* bias, const Requant* requant, int out, int in,
                        const int16_t* x, int rows, int ldx, int16_t* y, int ldy);
// y = saturate_int16(requantize_wide(bias[o] + x_r . w_o, requant[o])), bias int64 (nullable): a
// narrow split layer (split_layer_is_narrow) whose bias + sum may leave int32.
void linear_wide_s16_pairs16(const int16_t* packed, const int64_t* bias, const Requant* requant, int out, int in,
                             const int16_t* x, int rows, int ldx, int16_t* y, int ldy);
// y = saturate_int32((accumulate ? y : 0) + requantize_wide(bias[o] + x_r . w_o, requant[o])): a
// narrow QuantLinearWide (wide_layer_is_narrow).
void linear_wide_s32_pairs16(const int16_t* packed, const int64_t* bias, const Requant* requant, int out, int in,
                             const int16_t* x, int rows, int ldx, int32_t* y, int ldy, bool accumulate);
// linear_accumulator(layer, x, o) of any QuantLinearWide (every int16 weight, -32768 included).
int64_t wide_accumulator(const QuantLinearWide& layer, const int16_t* x, int o);

// gru_gates_q15_ref and gated_pair_messages_s16_ref, 8 lanes at a time, the tables read by gathers.
void gru_gates_q15(const int16_t* gi, const int16_t* gh, const int16_t* h_prev, int16_t* h_out, int batch, int hidden);
void gated_pair_messages_s16(const int32_t* src1, const int32_t* dst1, const int32_t* src2, const int32_t* dst2,
                             int rows_i, int rows_j, int m, Requant message, int16_t* out);
// quantize_s8_ref in 4 double lanes (the file is built without FMA contraction, as the reference is).
void quantize_s8(const float* x, int64_t n, double inv_scale, double zero, int32_t lo, int32_t hi, int8_t* out);

}  // namespace tp::fixed::avx2
