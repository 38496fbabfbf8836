// The sigmoid and tanh tables of the fixed-point activations (src/nn/fixed_point_tables.cpp).
#pragma once

#include <cstdint>

namespace tp::fixed {

extern const int16_t kSigmoidTable[513];  // 32768 * sigmoid(-8 + i/32)
extern const int16_t kTanhTable[513];     // 32768 * tanh(-8 + i/32)
extern const int32_t kSigmoidComplementTable[1025];  // 2^31 * (1 - sigmoid(-8 + i/32))

// sigmoid_q15's and tanh_q15's tables for one load per lookup (the vector paths' gathers):
// entry i holds t[i] in its low 16 bits and the step t[i + 1] - t[i] (within int16) in its high
// 16; built once, on first use
struct PairedTables {
  alignas(32) int32_t sigmoid[512];
  alignas(32) int32_t tanh[512];
};
const PairedTables& paired_tables();

}  // namespace tp::fixed
