// Internal: the per-output tables that the vector epilogues of the integer host paths read
// (qkernels_host.cpp's AVX-512 kernels, qkernels_avx2.cpp's AVX2 ones).
#pragma once

#include <cstdint>

#include "topoplan/nn/fixed_point.h"

namespace tp::fixed {

// The most outputs a layer may have for the vector epilogues (the tables live on the stack; a
// wider layer takes the scalar epilogue).
constexpr int kMaxLaneOutputs = 1024;

// Per output of a layer: its bias, multiplier and right shift 31 - shift, padded to whole vectors
// of 16 (the pad lanes get Requant{} and bias 0, and are never stored). T is int32_t for the
// 32-bit epilogues, int64_t for requantize_wide's; a null bias reads as 0. out <= kMaxLaneOutputs.
template <typename T>
struct RequantLanes {
  alignas(64) T bias[kMaxLaneOutputs];
  alignas(64) T m[kMaxLaneOutputs];
  alignas(64) T right[kMaxLaneOutputs];
  RequantLanes(const T* layer_bias, const Requant* requant, int out) {
    const int padded = (out + 15) / 16 * 16;
    for (int o = 0; o < padded; ++o) {
      const Requant q = o < out ? requant[o] : Requant{};
      m[o] = q.multiplier;
      right[o] = 31 - q.shift;
      bias[o] = o < out && layer_bias != nullptr ? layer_bias[o] : 0;
    }
  }
};

}  // namespace tp::fixed
