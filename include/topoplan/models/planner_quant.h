// The int8 planner: what a quantized planner file holds, and the calibration tap of the float
// planner that `topoplan quantize` reads activation ranges from.
//
// A quantized planner file (docs/tpw-format.md, "Quantized planner") is a planner file with
//   - the hyper-parameter "quant" = 2 (the scheme below; absent or 0: a float file; 1 was the
//     same scheme with i8 pair weights, no longer read);
//   - every weight matrix of the float planner as i8 with symmetric per-output-channel
//     parameters (axis 0, scale[o] > 0, zero point 0), under the same name and shape, except the
//     pair weights msg_w1 / msg_w2 [M x 2F]: they are i16 (same per-channel parameters), stored
//     by input segment, "msg_w1.weight.<segment>" [M x width] (planner_pair_segments), each with
//     its own per-row scales, because the segments' magnitudes differ (one-hot ids against node
//     states: one scale per row over all of 2F gave a next-hop agreement of 0.969 instead of
//     0.983 on the shipped GT planner, 10 test graphs). They are i16 because their rounding was
//     the largest loss: int8 pair weights alone (everything else float) gave an agreement of
//     0.984 with the float GT planner, int8 GRU input weights alone 0.994, every activation
//     format together 0.998 (12 test graphs; docs/tpw-format.md gives the measurement). They
//     run once per node and step (not per pair): the int64 accumulation costs little;
//   - every bias as f32, as in the float file (the loader rounds it to the int32 scale of its
//     layer's accumulator);
//   - "quant.act_scale" f32 [kPlannerActCount]: the scale of each activation, PlannerAct order.
//     Activations are int16, symmetric (zero point 0): int8 ones lost too much (messages in
//     int8: next-hop agreement 0.83 against the float planner).
// The loader derives every requantization multiplier (fixed_point.h) from these scales and
// refuses a file whose scales, multipliers or biases cannot be represented with
// TP_ERR_BAD_QUANTIZATION (the tensors' own checks: validate_tensors). Only GRU aggregation
// with M, H, R <= 256 has an integer forward.
//
// The integer forward (src/models/planner_int8.cpp), int8 weights and int16 activations:
//   x              int16, act Input
//   pair parts     int32: W1 side at act PairGate's scale, W2 side in Q3.12 units; int16
//                  weights x int16 inputs summed exactly in int64 (fixed::QuantLinearWide), one
//                  requantization (requantize_wide) per segment, summed
//   gate value     int16, act PairGate: clamp(src1_i + dst1_j)
//   gate           Q0.15: sigmoid_q15(sat16(src2_i + dst2_j))
//   message m_ij   int16, act Message: value x gate, requantized
//   GRU            gates Q3.12, state Q0.15 (qkernels.h); the recurrent and next-layer input is
//                  the Q0.15 state itself
//   MLP hidden     int16, act Mlp0, ReLU
//   r              int16, act Node, ReLU
//   logits         int16, act Logits; softmax is a float tail over the dequantized logits
//                  (argmax needs none: it is monotonic)
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "topoplan/core/tpw.h"
#include "topoplan/models/model_spec.h"

namespace tp {

struct PlannerConfig;

constexpr int kPlannerQuantScheme = 2;
constexpr const char* kPlannerQuantKey = "quant";
constexpr const char* kPlannerActScaleTensor = "quant.act_scale";

enum class PlannerAct : int { Input = 0, PairGate = 1, Message = 2, Mlp0 = 3, Node = 4, Logits = 5 };
constexpr int kPlannerActCount = 6;
const char* planner_act_name(PlannerAct act);  // "input", "pair_gate", ...

// One input segment of the pair weights [M x 2F]: columns [col, col + width) of W, the
// segment `part` of x (v, e, a, t, d, s) or r, of node i (dst = false) or j.
struct PlannerPairSegment {
  std::string name;  // "v_i", "e_i", ..., "r_j"
  int col = 0, width = 0;
  int x_col = 0;     // its first column inside x (x segments) or r (r segments: 0)
  bool node_state = false;  // reads r, not x
  bool dst = false;
};
std::vector<PlannerPairSegment> planner_pair_segments(const PlannerConfig& config);

// The value of "quant" in `file` (0 when absent).
int64_t planner_quant_scheme(const WeightFile& file);

// The tensors of a quantized planner file of `config` (above) and its hyper-parameters (the
// float ones and quant = kPlannerQuantScheme).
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
