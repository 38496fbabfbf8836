// The int8 planner: what a quantized planner file holds, and the calibration tap of the float
// planner that `topoplan quantize` reads activation ranges from.
//
// A quantized planner file (docs/tpw-format.md, "Quantized planner") is a planner file with
//   - the hyper-parameter "quant" = 1 (the scheme below; absent or 0: a float file);
//   - every weight matrix of the float planner under the same name and shape as i8 with
//     symmetric per-output-channel parameters (axis 0, scale[o] > 0, zero point 0);
//   - every bias as f32, as in the float file (the loader quantizes it to int32 with the scale
//     of its layer's accumulator);
//   - "quant.act_scale" f32 [kPlannerActCount] and "quant.act_zero" i32 [kPlannerActCount]: the
//     scale and zero point of each activation in PlannerAct order.
// The loader derives every requantization multiplier (fixed_point.h) from these scales and
// refuses a file whose scales, zero points, multipliers or biases cannot be represented with
// TP_ERR_BAD_QUANTIZATION. Only GRU aggregation has an integer forward.
//
// The integer forward (src/models/planner_int8.cpp) keeps these formats:
//   x              int8, act Input (affine)
//   pair parts     int32: W1-side at act PairGate's scale, W2-side in Q3.12 units
//   gate value     int16, act PairGate (symmetric): clamp(src1_i + dst1_j)
//   gate           Q0.15: sigmoid_q15(sat16(src2_i + dst2_j))
//   message m_ij   int8, act Message: value x gate, requantized
//   GRU            gates Q3.12, state Q0.15 (qkernels.h); the recurrent and next-layer input is
//                  the state rounded to int8 with scale 2^-7
//   MLP hidden     int8, act Mlp0 (ReLU: clamped at its zero point)
//   r              int8, act Node (ReLU)
//   logits         int16, act Logits (symmetric); softmax is a float tail over the dequantized
//                  logits (argmax needs none: it is monotonic)
#pragma once

#include <cstddef>

#include "topoplan/core/tpw.h"
#include "topoplan/models/model_spec.h"

namespace tp {

struct PlannerConfig;

constexpr int kPlannerQuantScheme = 1;
constexpr const char* kPlannerQuantKey = "quant";
constexpr const char* kPlannerActScaleTensor = "quant.act_scale";
constexpr const char* kPlannerActZeroTensor = "quant.act_zero";

enum class PlannerAct : int { Input = 0, PairGate = 1, Message = 2, Mlp0 = 3, Node = 4, Logits = 5 };
constexpr int kPlannerActCount = 6;
const char* planner_act_name(PlannerAct act);  // "input", "pair_gate", ...
// PairGate and Logits are int16 (symmetric: zero point 0); the others int8.
bool planner_act_is_int16(PlannerAct act);

// The value of "quant" in `file` (0 when absent).
int64_t planner_quant_scheme(const WeightFile& file);

// The tensors of a quantized planner file of `config` (the float spec's names and shapes, i8
// per-channel weights, f32 biases, the two activation tensors) and its hyper-parameters (the
// float ones and quant = 1).
ModelSpec planner_int8_spec(const PlannerConfig& config);

// What the float forward shows a calibration tap (PlannerState::set_tap), for valid nodes only:
// values(act, ...) for Input (x), Message, Mlp0, Node and Logits (valid columns), a rows x cols
// block `ld` floats apart; pair_sums for PairGate: every src[i] + dst[j] of the W1 side.
class PlannerTap {
 public:
  virtual ~PlannerTap() = default;
  virtual void values(PlannerAct act, const float* data, int rows, int cols, int ld) = 0;
  virtual void pair_sums(const float* src, int rows_i, const float* dst, int rows_j, int cols) = 0;
};

}  // namespace tp
