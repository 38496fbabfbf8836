// Internal: the NEON kernels of the planner's int16-input layers, its GRU gates and gated messages,
// the wide layers' exact sums and the float inputs' quantization to int8, chosen at run time by
// qkernels_host.cpp on AArch64 for QuantPath::Neon and QuantPath::NeonDot (NEON is part of every
// AArch64 CPU). Every function gives the reference's bits (qkernels_ref.cpp, fixed_point.h);
// tests/nn/fixed_point_test.cpp runs each on both paths under qemu-aarch64
// (tools/check-aarch64.sh).
//
// The products read the x86 paths' int16 layout (qkernels.h pack_weight_pairs_s16): a block of
// 16 outputs and one input pair is four vectors of 4 outputs x 2 inputs, so the loaders pack for
// NEON as they do for AVX-512 and AVX2 (quant_path_packs_weight_pairs_s16).
#pragma once

#include <cstdint>

#include "topoplan/nn/fixed_point.h"
#include "topoplan/nn/qkernels.h"

namespace tp::fixed::neon {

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

// gru_gates_q15_ref and gated_pair_messages_s16_ref, 8 lanes at a time, the tables read one lane
// at a time (NEON has no gather).
void gru_gates_q15(const int16_t* gi, const int16_t* gh, const int16_t* h_prev, int16_t* h_out, int batch, int hidden);
void gated_pair_messages_s16(const int32_t* src1, const int32_t* dst1, const int32_t* src2, const int32_t* dst2,
                             int rows_i, int rows_j, int m, Requant message, int16_t* out);
// quantize_s8_ref in 2 double lanes (the file is built without FMA contraction, as the reference is).
void quantize_s8(const float* x, int64_t n, double inv_scale, double zero, int32_t lo, int32_t hi, int8_t* out);

}  // namespace tp::fixed::neon
