// The int8 planner: what a quantized planner file holds, and the calibration tap of the float
// planner that `topoplan quantize` reads activation ranges from.
//
// A quantized planner file (docs/tpw-format.md, "Quantized planner") is a planner file with
//   - the hyper-parameter "quant" = 2 (the scheme below; absent or 0: a float file; 1 was the
//     same layout with every weight i8, no longer read: TP_ERR_BAD_HYPERPARAMETER);
//   - the GRU's recurrent weights gru.weight_hh_l* as i8 with symmetric per-output-channel
//     parameters (axis 0, scale[o] > 0, zero point 0), under the float name and shape;
//   - every other weight matrix as i16 with the same kind of parameters: gru.weight_ih_l*,
//     mlp.0/2.weight and head.weight with |q| <= fixed::kSplitWeightMax = 32639 (they run as two
//     int8 halves on the int8 kernels, qkernels.h QuantLinearSplit; a layer whose weights are all
//     within fixed::narrow_weight_max(in) runs in one int16 pass on the AVX-512 path, the same
//     bits, and `topoplan quantize` writes them so where that leaves kPlannerNarrowLevels levels:
//     planner_int16_levels), and the pair weights
//     msg_w1 / msg_w2 [M x 2F] with |q| <= 32767, stored by input segment,
//     "msg_w1.weight.<segment>" [M x width] (planner_pair_segments), each with its own per-row
//     scales, because the segments' magnitudes differ (one-hot ids against node states: one
//     scale per row over all of 2F gave a next-hop agreement of 0.969 instead of 0.983 on the
//     shipped GT planner, 10 test graphs, when they were i8);
//     why i16 (measured by quantizing one part at a time, the rest float, 12 test graphs of
//     gs2026_q; docs/tpw-format.md): with int8 weights the pair weights alone cost the GT planner
//     1.6 % of next-hop agreement, the GRU input weights 0.6 %, the head 0.6 %, the MLP 0.5 %,
//     the GRU recurrent weights 0.2 %, every activation format together 0.2 %; the probabilities
//     planner (flatter logits: 11 % of its (node, target) pairs have a top-2 logit margin under
//     0.1) lost 2.3 % to the head, 1.2 % to the MLP, 1.1 % to the GRU input, 0.5 % to the
//     recurrent weights, 0.2 % to the activations. The recurrent product (n steps of n nodes, the
//     inner loop) stays int8;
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
// The integer forward (src/models/planner_int8.cpp), int16 weights (int8 recurrent ones) and int16
// activations:
//   x              int16, act Input
//   pair parts     int32: W1 side at act PairGate's scale, W2 side in Q3.12 units; int16
//                  weights x int16 inputs summed exactly in int64 (fixed::QuantLinearWide), one
//                  requantization (requantize_wide) per segment, summed
//   gate value     int16, act PairGate: clamp(src1_i + dst1_j)
//   gate           Q0.15: sigmoid_q15(sat16(src2_i + dst2_j))
//   message m_ij   int16, act Message: value x gate, requantized
//   GRU            gates Q3.12, state Q0.15 (qkernels.h); the recurrent and next-layer input is
//                  the Q0.15 state itself; the input projection W_ih m (int16 weights, split) and
//                  the recurrent one W_hh h (int8 weights) each requantized straight to Q3.12
//   MLP hidden     int16, act Mlp0, ReLU (int16 weights, split)
//   r              int16, act Node, ReLU (int16 weights, split)
//   logits         int16, act Logits (int16 weights, split); softmax is a float tail over the dequantized logits
//                  (with symbolic_inputs, plus the methods' votes in float)
//                  (argmax needs none: it is monotonic)
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "topoplan/core/error.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/model_spec.h"

namespace tp {

struct PlannerConfig;

constexpr int kPlannerQuantScheme = 2;

// The levels `topoplan quantize` gives an int16 weight matrix of `in` inputs (a split layer or
// one segment of the pair weights): fixed::narrow_weight_max(in) where that is at least
// kPlannerNarrowLevels (in <= 64: 1023 levels, 11-bit weights, one int16 pass on the host path),
// else the most its kernel takes (fixed::kSplitWeightMax for a split layer, 32767 for a pair
// segment). Measured on the 100 test graphs of the 10,000-apartment set (planner_sim_embedded.tpw,
// docs/tpw-format.md), next-hop agreement with float with the split layers at 32639 / 1023 / 511
// / 255 levels: 0.9908 / 0.9906 / 0.9893 / 0.9844; with the pair segments narrow too, 0.9906.
constexpr int32_t kPlannerNarrowLevels = 1023;
int32_t planner_int16_levels(int in, bool pair_segment);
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

// TP_OK when `config` has an integer forward: GRU aggregation, M, H, R <= 256, no pair_inputs
// (a variant beyond the paper). Else TP_ERR_UNSUPPORTED, saying why. The one check of the
// loader, the calibration and the quantizer. symbolic_inputs (the other variant) quantizes: its
// block is part of x (int16 at the input's scale, its own pair segments sym_i and sym_j), and the
// head's votes are added in float after the int16 logits, as the float pass adds them.
Status planner_int8_supported(const PlannerConfig& config, ErrorDetail* detail);

// What the float forward shows a calibration tap (PlannerState::set_tap), for valid nodes only:
// values(act, ...) for Input (x), Message, Mlp0, Node and Logits (valid columns; the head's own,
// before symbolic_inputs' votes), a rows x cols
// block `ld` floats apart; pair_sums for PairGate: every src[i] + dst[j] of the W1 side.
class PlannerTap {
 public:
  virtual ~PlannerTap() = default;
  virtual void values(PlannerAct act, const float* data, int rows, int cols, int ld) = 0;
  virtual void pair_sums(const float* src, int rows_i, const float* dst, int rows_j, int cols) = 0;
};

}  // namespace tp
