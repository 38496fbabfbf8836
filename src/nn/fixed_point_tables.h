// The sigmoid and tanh tables of the fixed-point activations (src/nn/fixed_point_tables.cpp).
#pragma once

#include <cstdint>

namespace tp::fixed {

extern const int16_t kSigmoidTable[513];  // 32768 * sigmoid(-8 + i/32)
extern const int16_t kTanhTable[513];     // 32768 * tanh(-8 + i/32)
extern const int32_t kSigmoidComplementTable[1025];  // 2^31 * (1 - sigmoid(-8 + i/32))

}  // namespace tp::fixed
