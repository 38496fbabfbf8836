// Internal: the integer tables of a quantized link classifier or policy (formats in
// topoplan/models/conv_quant.h), derived and checked at load, and their integer forward passes.
// Used by LinkClassifier and Policy when the file is quantized; every buffer comes from the
// caller's arena, so a pass allocates nothing.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "models/conv_stack.h"
#include "models/quant_layer.h"
#include "topoplan/core/arena.h"
#include "topoplan/models/conv_quant.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/models/policy.h"

namespace tp {

// The conv stack: three convs and the fc layer, each requantized to an int8 ReLU activation.
struct ConvStackInt8 {
  detail::ConvStackShape shape;
  QuantLayer conv[3];
  QuantLayer fc;
  std::vector<float> input_scale;  // [channels]
  float act[kPolicyActCount] = {};  // conv1..3 and the feature's steps
};

struct LinkInt8 {
  ConvStackInt8 stack;
  QuantLayer link0;  // -> int8 hidden (ReLU)
  QuantLayer link1;  // -> the logit's accumulator
  float hidden_scale = 0.0f;
  float logit_scale = 0.0f;  // link.2's accumulator step
  float pose_scale[kRelativePoseDim] = {};
  fixed::QuantPath path = fixed::QuantPath::Best;
  // The tables of a quantized file: its tensors checked (validate_tensors against
  // link_int8_spec), then TP_ERR_BAD_QUANTIZATION for a step that is not positive and finite, a
  // requantization outside make_requant's range or a bias that does not fit its accumulator.
  static Status from_file(const LinkConfig& config, const WeightFile& file, std::shared_ptr<const LinkInt8>* out,
                          ErrorDetail* detail);
};

struct PolicyInt8 {
  ConvStackInt8 stack;
  QuantLayer gru_ih, gru_hh;  // -> Q3.12
  QuantLayer actor, critic;   // -> accumulators
  std::vector<float> goal_scale;  // [goal_dim]
  float actor_scale[kNumActions] = {};  // the heads' accumulator steps
  float critic_scale = 0.0f;
  fixed::QuantPath path = fixed::QuantPath::Best;
  static Status from_file(const PolicyConfig& config, const WeightFile& file, std::shared_ptr<const PolicyInt8>* out,
                          ErrorDetail* detail);
};

// Model::load for the link classifier and the policy: a float file as every model loads
// (load_model), a file with quant = kConvQuantScheme as the int8 model through `Tables`, any
// other scheme TP_ERR_BAD_HYPERPARAMETER. `out` is only written on success.
template <typename Model, typename Tables>
Status load_conv_model(const WeightFile& file, const char* what, std::unique_ptr<Model>* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output model");
  const int64_t scheme = conv_quant_scheme(file);
  if (scheme == 0) return load_model(file, out, detail);
  if (scheme != kConvQuantScheme) {
    return fail(detail, TP_ERR_BAD_HYPERPARAMETER,
                "hyper-parameter quant = %lld: this runtime knows 0 (float) and %d (the int8 %s)", (long long)scheme,
                kConvQuantScheme, what);
  }
  typename Model::Config config;
  TP_RETURN_IF_ERROR(Model::Config::from_file(file, &config, detail));
  std::shared_ptr<const Tables> tables;
  TP_RETURN_IF_ERROR(Tables::from_file(config, file, &tables, detail));
  out->reset(new Model(config, std::move(tables)));
  return TP_OK;
}

// Arena bytes of one integer pass.
std::size_t link_int8_encode_bytes(const LinkConfig& config);
std::size_t link_int8_head_bytes(const LinkConfig& config);
std::size_t policy_int8_step_bytes(const PolicyConfig& config);

// The node feature v (K floats, s (q + 128)); false if the arena is too small (nothing written).
bool link_int8_encode(const LinkInt8& q, const float* obs, Arena& arena, float* features);
// f_link's logit from two features (as link_int8_encode gives them) and a relative pose.
bool link_int8_logit(const LinkInt8& q, const float* feature_i, const float* feature_j,
                     const float pose_ij[kRelativePoseDim], Arena& arena, float* logit);
// One step; `hidden` (hidden floats, Q0.15 values / 32768) is read and written only on success.
bool policy_int8_step(const PolicyInt8& q, const PolicyConfig& config, const float* obs, const float* goal,
                      float* hidden, Arena& arena, PolicyOutput* out);

}  // namespace tp
