// Post-training quantization of the planner (topoplan/models/planner_quant.h): activation
// ranges calibrated by running the float model on real graphs, then per-output-channel
// symmetric int8 weights and the activation formats written as a quantized .tpw. `topoplan
// quantize` is a thin command over this.
#pragma once

#include <cstdint>
#include <vector>

#include "topoplan/core/tpw.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/planner_quant.h"
#include "train/quantize_common.h"
#include "train/synthetic_graphs.h"

namespace tp::train {

struct PlannerCalibration {
  ActRange range[kPlannerActCount];
  int64_t passes = 0;  // forward passes run
};

// Runs the float `model` once per (graph, target) of `graphs`, on the inputs the one planning
// path feeds it (pack_planner_input; E* for a model that reads ground truth only, as
// evaluate_planner_on plans it), and records the range of each activation over the valid nodes.
// TP_ERR_INVALID_ARGUMENT for an int8 model; the first failing pass's status otherwise.
Status calibrate_planner(const PlannerGnn& model, const std::vector<PlanGraph>& graphs, PlannerCalibration* out,
                         ErrorDetail* detail);

// The scale of each activation (int16, symmetric) from its calibrated range: max |.| with 25 %
// headroom over 32767 steps (1/32767 for a range that is all zero).
void planner_act_scales(const PlannerCalibration& calib, float* scale);

// The quantized file of the float planner file `file` (config `config`), planner_int8_spec's
// tensors: every weight matrix as i8 with scale[o] = max_k |W[o, k]| / 127, the pair weights
// (one input segment at a time) as i16 with max / 32767, each scale at least 2^-8 of the
// matrix's largest |W| / levels (a dead row's requantization and bias stay representable;
// 1/levels for a matrix of zeros), biases copied, the activation scales of `calib`,
// hyper-parameters with quant = kPlannerQuantScheme. The result loads as an int8 PlannerGnn or
// the call fails (the same checks).
Status quantize_planner(const WeightFile& file, const PlannerConfig& config, const PlannerCalibration& calib,
                        WeightWriter* out, ErrorDetail* detail);

}  // namespace tp::train
