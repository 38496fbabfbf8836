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

// The signatures and contracts of qkernels_avx2.h's kernels of the same names (qkernels_host.cpp
// calls this build's set through one alias), so they are stated there once: the int16
// pair-packed products with the Q3.12, the wide int16 and the wide int32 epilogue (out <=
// kMaxLaneOutputs), the exact sum of any QuantLinearWide row, the GRU gates, the gated messages
// (8 lanes; the tables read lane by lane, NEON has no gather) and quantize_s8 (2 double lanes).
void linear_q12_pairs16(const int16_t* packed, const int32_t* bias, const Requant* requant, int out, int in,
                        const int16_t* x, int rows, int ldx, int16_t* y, int ldy);
void linear_wide_s16_pairs16(const int16_t* packed, const int64_t* bias, const Requant* requant, int out, int in,
                             const int16_t* x, int rows, int ldx, int16_t* y, int ldy);
void linear_wide_s32_pairs16(const int16_t* packed, const int64_t* bias, const Requant* requant, int out, int in,
                             const int16_t* x, int rows, int ldx, int32_t* y, int ldy, bool accumulate);
int64_t wide_accumulator(const QuantLinearWide& layer, const int16_t* x, int o);
void gru_gates_q15(const int16_t* gi, const int16_t* gh, const int16_t* h_prev, int16_t* h_out, int batch, int hidden);
void gated_pair_messages_s16(const int32_t* src1, const int32_t* dst1, const int32_t* src2, const int32_t* dst2,
                             int rows_i, int rows_j, int m, Requant message, int16_t* out);
void quantize_s8(const float* x, int64_t n, double inv_scale, double zero, int32_t lo, int32_t hi, int8_t* out);

}  // namespace tp::fixed::neon
