// Post-training quantization of the link classifier and the policy
// (topoplan/models/conv_quant.h): activation ranges calibrated by running the float model on
// real observations (a gen-data split's node and target views and its pairs for f_link; the
// float policy's own point-goal episodes in the simulator for the policy), then per-output-channel
// int8 weights with their inputs' steps folded in, written as a quantized .tpw. The policy's
// agreement check drives the float policy and runs the int8 one on the same observations.
// `topoplan quantize` is a thin command over this.
#pragma once

#include <cstdint>
#include <vector>

#include "data/exploration_set.h"
#include "sim/env.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/conv_quant.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/models/policy.h"
#include "train/quantize_common.h"

namespace tp::train {

struct ConvCalibration {
  ActRange act[kLinkActCount];  // ConvAct order (a policy leaves LinkHidden at 0)
  std::vector<ActRange> input;  // per observation channel
  std::vector<ActRange> aux;    // per pose (link) or goal (policy) component
  int64_t observations = 0;     // encoder passes or policy steps
  int64_t pairs = 0;            // f_link passes
};

// The steps written to a quantized file: an activation's largest value over 255 steps (int8 with
// zero point -128; 1/255 for one never above 0), the same per observation channel, and the aux
// components' largest |value| over 127 (symmetric).
std::vector<float> act_steps(const ConvCalibration& calib, int count);
std::vector<float> input_steps(const ConvCalibration& calib);
std::vector<float> aux_steps(const ConvCalibration& calib);

// The float `model` on every view (nodes and target views) and every sampled pair of `worlds`.
// TP_ERR_INVALID_ARGUMENT for an int8 model, TP_ERR_SIZE_MISMATCH for images of another size.
Status calibrate_link(const LinkClassifier& model, const data::ExplorationHeader& header,
                      const std::vector<data::ExplorationWorld>& worlds, ConvCalibration* out, ErrorDetail* detail);

// The float `model` driving `episodes` point-goal episodes (evaluate_point_goal, greedy, seeds
// seed .. seed + episodes - 1).
Status calibrate_policy(const Policy& model, const sim::EnvConfig& env, int episodes, uint64_t seed,
                        ConvCalibration* out, ErrorDetail* detail);

// The quantized file of the float file `file`: link_int8_spec's / policy_int8_spec's tensors,
// every weight matrix as i8 with q[o, k] = round(w[o, k] s_x[k] / scale[o]), scale[o] = max_k
// |w[o, k] s_x[k]| / 127 (at least 2^-8 of the matrix's largest over 127, as the planner's),
// biases copied, the calibrated steps, quant = kConvQuantScheme. The result loads as an int8
// model or the call fails (the same checks).
Status quantize_link(const WeightFile& file, const LinkConfig& config, const ConvCalibration& calib,
                     WeightWriter* out, ErrorDetail* detail);
Status quantize_policy(const WeightFile& file, const PolicyConfig& config, const ConvCalibration& calib,
                       WeightWriter* out, ErrorDetail* detail);

struct PolicyAgreement {
  int64_t steps = 0;
  double action_agreement = 0.0;  // steps where both greedy actions are the same
  double max_logit_error = 0.0;   // largest |int8 logit - float logit|
  double mean_logit_error = 0.0;
};

// `reference` drives `episodes` point-goal episodes greedily (seeds seed ..); `other` is stepped
// on the same observations and goals with its own hidden state, and its greedy action compared.
Status compare_policies(const Policy& reference, const Policy& other, const sim::EnvConfig& env, int episodes,
                        uint64_t seed, PolicyAgreement* out, ErrorDetail* detail);

}  // namespace tp::train
