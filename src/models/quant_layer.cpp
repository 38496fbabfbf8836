#include "models/quant_layer.h"

#include <cmath>
#include <string>

namespace tp {
namespace {

constexpr double kMaxBias16 = 536870912.0;         // 2^29: the exactness bound of int16 inputs (int8 weights)
constexpr double kMaxBiasWide = 70368744177664.0;  // 2^46: the same for int16 weights (QuantLinearWide)

template <typename Layer>
struct LayerTraits;
template <>
struct LayerTraits<QuantLayer> {
  using Weight = int8_t;
  static constexpr double kMaxBias = kMaxBias16;
  static constexpr const char* kBound = "2^29";
};
template <>
struct LayerTraits<QuantLayerWide> {
  using Weight = int16_t;
  static constexpr double kMaxBias = kMaxBiasWide;
  static constexpr const char* kBound = "2^46";
};

}  // namespace

template <typename Layer>
Status make_layer(const TensorInfo& w, const TensorInfo* bias, double in_scale, double out_factor, Layer* out,
                  ErrorDetail* detail) {
  using Traits = LayerTraits<Layer>;
  const int rows = int(w.shape[0]), cols = int(w.numel() / w.shape[0]);  // a conv kernel: in_c * k * k
  const auto* q = static_cast<const typename Traits::Weight*>(w.data);
  out->out = rows;
  out->in = cols;
  out->weight.assign(q, q + std::size_t(rows) * cols);
  out->requant.resize(std::size_t(rows));
  out->bias.assign(bias != nullptr ? std::size_t(rows) : 0, 0);
  for (int o = 0; o < rows; ++o) {
    const double acc_scale = in_scale * double(w.quant.scale[o]);
    fixed::Requant r;
    if (!fixed::make_requant(acc_scale * out_factor, &r) || !fixed::requant_valid(r)) {
      return fail(detail, TP_ERR_BAD_QUANTIZATION,
                  "tensor %s, channel %d: requantization multiplier %g is outside [2^-32, 2^15)", w.name.c_str(), o,
                  acc_scale * out_factor);
    }
    out->requant[std::size_t(o)] = r;
    if (bias != nullptr) {
      const double b = double(bias->f32()[o]) / acc_scale;
      if (!std::isfinite(b) || std::fabs(b) > Traits::kMaxBias) {
        return fail(detail, TP_ERR_BAD_QUANTIZATION, "tensor %s, channel %d: the bias does not fit the accumulator (|b| / scale > %s)",
                    bias->name.c_str(), o, Traits::kBound);
      }
      out->bias[std::size_t(o)] = typename decltype(out->bias)::value_type(std::llround(b));
    }
  }
  return TP_OK;
}

template Status make_layer<QuantLayer>(const TensorInfo&, const TensorInfo*, double, double, QuantLayer*,
                                       ErrorDetail*);
template Status make_layer<QuantLayerWide>(const TensorInfo&, const TensorInfo*, double, double, QuantLayerWide*,
                                           ErrorDetail*);

Status make_split_layer(const TensorInfo& w, const TensorInfo* bias, double in_scale, double out_factor,
                        QuantLayerSplit* out, ErrorDetail* detail) {
  QuantLayerWide wide;
  TP_RETURN_IF_ERROR(make_layer(w, bias, in_scale, out_factor, &wide, detail));
  out->out = wide.out;
  out->in = wide.in;
  out->hi.resize(wide.weight.size());
  out->lo.resize(wide.weight.size());
  for (std::size_t k = 0; k < wide.weight.size(); ++k) {
    const int32_t v = wide.weight[k];
    if (v > fixed::kSplitWeightMax || v < -fixed::kSplitWeightMax) {
      return fail(detail, TP_ERR_BAD_QUANTIZATION, "tensor %s, channel %d: weight %d is outside +-%d", w.name.c_str(),
                  int(k / std::size_t(wide.in)), int(v), int(fixed::kSplitWeightMax));
    }
    const int32_t lo = ((v + 128) & 255) - 128;
    out->lo[k] = int8_t(lo);
    out->hi[k] = int8_t((v - lo) / 256);
  }
  out->bias = std::move(wide.bias);
  out->requant = std::move(wide.requant);
  return TP_OK;
}


Status fold_input_zero_points(const char* name, const int32_t* zero, QuantLayer* layer, ErrorDetail* detail) {
  if (layer->bias.empty()) layer->bias.assign(std::size_t(layer->out), 0);
  for (int o = 0; o < layer->out; ++o) {
    const int8_t* w = layer->weight.data() + std::size_t(o) * std::size_t(layer->in);
    int64_t b = layer->bias[std::size_t(o)];
    for (int k = 0; k < layer->in; ++k) b -= int64_t(zero[k]) * w[k];
    if (b > int64_t(kMaxBias16) || b < -int64_t(kMaxBias16)) {
      return fail(detail, TP_ERR_BAD_QUANTIZATION,
                  "tensor %s, channel %d: the bias with the input zero points folded in leaves +-2^29", name, o);
    }
    layer->bias[std::size_t(o)] = int32_t(b);
  }
  return TP_OK;
}

namespace {

void pack(const std::vector<int8_t>& w, int out, int in, std::vector<int8_t>* packed) {
  packed->resize(fixed::packed_weight_pairs_size(out, in));
  fixed::pack_weight_pairs(w.data(), out, in, packed->data());
}

}  // namespace

void pack_for_host(QuantLayer* layer) {
  if (fixed::quant_path_packs_weight_pairs(fixed::QuantPath::Best)) pack(layer->weight, layer->out, layer->in, &layer->packed);
}

void pack_for_host(QuantLayerSplit* layer) {
  if (!fixed::quant_path_packs_weight_pairs_s16(fixed::QuantPath::Best)) return;  // (and then no int8 pairs either)
  const fixed::QuantLinearSplit view = layer->view();
  if (fixed::split_layer_is_narrow(view)) {
    std::vector<int16_t> w(layer->hi.size());
    for (std::size_t k = 0; k < w.size(); ++k) w[k] = int16_t(fixed::split_weight(view, int64_t(k)));
    layer->packed_narrow.resize(fixed::packed_weight_pairs_s16_size(layer->out, layer->in));
    fixed::pack_weight_pairs_s16(w.data(), layer->out, layer->in, layer->packed_narrow.data());
    if (fixed::split_sums_fit_int32(view)) {
      layer->narrow_bias32.assign(std::size_t(layer->out), 0);
      for (std::size_t o = 0; o < layer->bias.size(); ++o) layer->narrow_bias32[o] = int32_t(layer->bias[o]);
    }
    return;
  }
  if (!fixed::quant_path_packs_weight_pairs(fixed::QuantPath::Best)) return;
  pack(layer->hi, layer->out, layer->in, &layer->packed_hi);
  pack(layer->lo, layer->out, layer->in, &layer->packed_lo);
}

void pack_for_host(QuantLayerWide* layer) {
  if (!fixed::quant_path_packs_weight_pairs_s16(fixed::QuantPath::Best) || !fixed::wide_layer_is_narrow(layer->view())) return;
  layer->packed_narrow.resize(fixed::packed_weight_pairs_s16_size(layer->out, layer->in));
  fixed::pack_weight_pairs_s16(layer->weight.data(), layer->out, layer->in, layer->packed_narrow.data());
}

void pack_widened_for_host(QuantLayer* layer) {
  if (!fixed::quant_path_packs_weight_pairs_s16(fixed::QuantPath::Best)) return;
  layer->packed16.resize(fixed::packed_weight_pairs_s16_size(layer->out, layer->in));
  fixed::pack_weight_pairs_s16(layer->weight.data(), layer->out, layer->in, layer->packed16.data());
}

}  // namespace tp
