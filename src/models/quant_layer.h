// Internal: one linear layer's integer tables, as every integer model's loader builds them from a
// quantized file's per-channel tensors (the planner, planner_int8.h; the link classifier and the
// policy, conv_int8.h): weights, integer biases and one requantization per output channel, each
// checked so that the kernels' exactness bounds hold (topoplan/nn/qkernels.h).
#pragma once

#include <cstdint>
#include <vector>

#include "topoplan/core/status.h"
#include "topoplan/core/tpw.h"
#include "topoplan/nn/qkernels.h"

namespace tp {

// One linear layer's integer form: weights [out x in] contiguous, bias and requantization per
// output (the requantization maps the accumulator to the layer's output format).
struct QuantLayer {
  std::vector<int8_t> weight;
  std::vector<int32_t> bias;  // empty: no bias
  std::vector<fixed::Requant> requant;
  std::vector<int8_t> packed;  // pack_weight_pairs of `weight` where the AVX-512 path runs, else empty
  std::vector<int16_t> packed16;  // pack_weight_pairs_s16 of `weight` (pack_widened_for_host), else empty
  int out = 0, in = 0;
  fixed::QuantLinear view() const {
    return {weight.data(), bias.empty() ? nullptr : bias.data(), requant.data(), out, in,
            packed.empty() ? nullptr : packed.data(), packed16.empty() ? nullptr : packed16.data()};
  }
};

// The same with int16 weights and int64 biases (the pair projections: fixed::QuantLinearWide).
struct QuantLayerWide {
  std::vector<int16_t> weight;
  std::vector<int64_t> bias;  // empty: no bias
  std::vector<fixed::Requant> requant;
  std::vector<int16_t> packed_narrow;  // a narrow layer's weights (pack_for_host), else empty
  int out = 0, in = 0;
  fixed::QuantLinearWide view() const {
    return {weight.data(), bias.empty() ? nullptr : bias.data(), requant.data(), out, in,
            packed_narrow.empty() ? nullptr : packed_narrow.data()};
  }
};

// An int16-weight layer with int16 outputs (fixed::QuantLinearSplit): w = 256 hi + lo, the
// int64 bias and one requantization per output at the accumulator's scale s_in * s_w[o].
struct QuantLayerSplit {
  std::vector<int8_t> hi, lo;
  std::vector<int64_t> bias;  // empty: no bias
  std::vector<fixed::Requant> requant;
  std::vector<int8_t> packed_hi, packed_lo;  // as QuantLayer::packed
  std::vector<int16_t> packed_narrow;         // a narrow layer's whole weights (pack_for_host), else empty
  std::vector<int32_t> narrow_bias32;         // its bias in int32 where fixed::split_sums_fit_int32 holds
  int out = 0, in = 0;
  fixed::QuantLinearSplit view() const {
    return {hi.data(), lo.data(), bias.empty() ? nullptr : bias.data(), requant.data(), out, in,
            packed_hi.empty() ? nullptr : packed_hi.data(), packed_lo.empty() ? nullptr : packed_lo.data(),
            packed_narrow.empty() ? nullptr : packed_narrow.data(),
            narrow_bias32.empty() ? nullptr : narrow_bias32.data()};
  }
};

// The per-channel matrix `w` (i8 for a QuantLayer, i16 for a QuantLayerWide; the spec checked
// the dtype) as one layer: the accumulator of output o has scale in_scale * s_w[o] and is
// requantized by in_scale * s_w[o] * out_factor; the f32 bias (nullable) is rounded to that scale.
// TP_ERR_BAD_QUANTIZATION for a multiplier outside make_requant's range or a bias beyond the
// accumulator's bound (2^29 for a QuantLayer, 2^46 for a QuantLayerWide).
template <typename Layer>
Status make_layer(const TensorInfo& w, const TensorInfo* bias, double in_scale, double out_factor, Layer* out,
                  ErrorDetail* detail);

// An i16 per-channel matrix as a split layer (fixed::QuantLinearSplit): the wide layer's
// requantizations and bias, the weights split as w = 256 hi + lo (lo = w mod 256 in [-128, 127]);
// a weight beyond +-kSplitWeightMax does not split: TP_ERR_BAD_QUANTIZATION.
Status make_split_layer(const TensorInfo& w, const TensorInfo* bias, double in_scale, double out_factor,
                        QuantLayerSplit* out, ErrorDetail* detail);

// Folds input zero points into the bias, so that the kernels run with x_zero = 0 on inputs whose
// columns have different zero points: bias[o] -= sum_k zero[k] * w[o, k] (`zero` has `in`
// entries). TP_ERR_BAD_QUANTIZATION (`name` in the message) when a bias leaves +-2^29.
Status fold_input_zero_points(const char* name, const int32_t* zero, QuantLayer* layer, ErrorDetail* detail);

// The AVX-512 and AVX2 paths' weight layout (fixed::pack_weight_pairs) for the layer, where one
// of them runs; elsewhere nothing (the kernels read the int8 weights as they are). A split layer
// that is narrow (fixed::split_layer_is_narrow) gets its whole int16 weights packed instead
// (pack_weight_pairs_s16), which those paths and NEON run in one pass, and its bias in int32
// where fixed::split_sums_fit_int32 holds; so does a narrow wide layer. (The int16 layouts are
// packed where fixed::quant_path_packs_weight_pairs_s16 holds, the int8 ones where
// fixed::quant_path_packs_weight_pairs does.)
void pack_for_host(QuantLayer* layer);
void pack_for_host(QuantLayerSplit* layer);
void pack_for_host(QuantLayerWide* layer);  // a narrow one (fixed::wide_layer_is_narrow) only
// The same layout widened to int16 (QuantLinear::packed16: no sign extension per product, twice
// the bytes), where the AVX-512, AVX2 or NEON path runs: for an int16-input layer whose weights
// stay in cache across many rows (the planner's recurrent product).
void pack_widened_for_host(QuantLayer* layer);

}  // namespace tp
