// The int8 link classifier and int8 policy: what a quantized file of either holds, and the
// calibration tap of their float forward that `topoplan quantize` reads activation ranges from.
//
// A quantized link classifier or policy file (docs/tpw-format.md, "Quantized link classifier
// and policy") is the float file's model with
//   - the hyper-parameter "quant" = 1 (kConvQuantScheme; absent or 0: a float file);
//   - every weight matrix (the conv kernels [out_c, in_c, k, k], fc, link.0 / link.2,
//     gru.weight_ih_l0 / gru.weight_hh_l0, actor, critic) as i8 with symmetric per-output-channel
//     parameters (axis 0, zero point 0), under the float name and shape. Unlike the planner's,
//     scale[o] is the real value of one step of output o's accumulator: the weight's own step
//     times its input's step, so that a pre-activation is scale[o] * sum_k q_w[o, k] (q_x[k] -
//     z_x[k]) + bias[o] with each input column k in its own format (the observation's channels,
//     and [v_i, v_j, pose] or [z, goal], have different steps): q_w[o, k] = round(w[o, k] s_x[k] /
//     scale[o]);
//   - every bias as f32, as in the float file (the loader rounds it to its accumulator's step and
//     folds the input zero points into it, so the kernels run with x_zero = 0);
//   - "quant.input_scale" f32 [channels]: the observation's step per channel. The observation is
//     int8 with zero point -128: q = clamp(round(x / s_c) - 128, -128, 127); it is non-negative
//     (RGB in [0, 1], depth in metres), a negative value reads as 0;
//   - "quant.act_scale" f32 [5 for the link classifier, 4 for the policy]: the step of each ReLU
//     activation, ConvAct order. They are int8 with zero point -128 (real = s (q + 128)), which
//     the fused ReLU clamps at;
//   - "quant.aux_scale" f32 [4] for the link classifier (the relative pose, kRelativePoseDim) and
//     [goal_dim] for a policy with a goal (none for goal_dim 0): int8, symmetric, one step per
//     component.
// The loader derives every requantization from these scales (fixed_point.h) and refuses a file
// whose scales, multipliers or biases cannot be represented with TP_ERR_BAD_QUANTIZATION.
//
// The integer forward (src/models/conv_int8.cpp):
//   observation      int8 per channel (above)
//   conv1..3, fc     int8 x int8 -> int32, requantized to int8 with ReLU (zero point -128)
//   link.0           [v_i, v_j, pose] -> int8 hidden with ReLU; link.2 -> the logit as
//                    scale * accumulator in float, sigmoid in float (the float tail)
//   policy GRU       gi = W_ih [z, goal] + b_ih and gh = W_hh h8 + b_hh requantized to Q3.12 units
//                    in int32 (qkernels.h linear_q12_s32), h8 = the state rounded to int8 (step
//                    2^-7, q15_to_s8); the gates as the planner's but for two things
//                    (gru_gates_q15_wide_ref): sums saturate to int16 only where they enter a table,
//                    and h' = h + (1 - z)(n - h) with 1 - z in Q0.31. On a DAgger point-goal policy
//                    (30 test worlds, 8,163 steps) greedy-action agreement with float was 0.923 with int16
//                    pre-activations and a Q0.15 z, 0.961 with the int32 sums, 0.994 with both; the
//                    caller's float state is the Q0.15 value / 32768 (exact in float)
//   actor, critic    W h8 + b: the accumulators as floats (the float tail: argmax or sampling)
// Every product is exact in int32 (inputs <= 65536 columns), so each host path gives the
// reference kernels' bits.
#pragma once

#include <cstdint>

#include "topoplan/core/tpw.h"
#include "topoplan/models/model_spec.h"

namespace tp {

struct LinkConfig;
struct PolicyConfig;

constexpr int kConvQuantScheme = 1;
constexpr const char* kConvQuantKey = "quant";
constexpr const char* kConvInputScaleTensor = "quant.input_scale";
constexpr const char* kConvActScaleTensor = "quant.act_scale";
constexpr const char* kConvAuxScaleTensor = "quant.aux_scale";
constexpr int32_t kConvActZeroPoint = -128;  // every ReLU activation and the observation

// The activations with a calibrated step: the conv stack's three planes and its fc output (the
// link classifier's node feature v, the policy's z), and f_link's hidden layer.
enum class ConvAct : int { Conv1 = 0, Conv2 = 1, Conv3 = 2, Feature = 3, LinkHidden = 4 };
constexpr int kLinkActCount = 5;
constexpr int kPolicyActCount = 4;
const char* conv_act_name(ConvAct act);  // "conv1", ..., "feature", "link_hidden"

// The value of "quant" in `file` (0 when absent).
int64_t conv_quant_scheme(const WeightFile& file);

// The tensors of a quantized file of `config` (above) and its hyper-parameters (the float ones
// and quant = kConvQuantScheme).
ModelSpec link_int8_spec(const LinkConfig& config);
ModelSpec policy_int8_spec(const PolicyConfig& config);

// What the float forward shows a calibration tap: each ConvAct's values after its ReLU, n floats.
class ConvTap {
 public:
  virtual ~ConvTap() = default;
  virtual void values(ConvAct act, const float* data, int64_t n) = 0;
};

}  // namespace tp
