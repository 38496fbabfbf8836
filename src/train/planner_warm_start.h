// Warm starts of the planner trainer (train-planner --init): a planner file as the first weights
// of a run, also across input modes, so that a probability or mod-drop model can start from a
// ground-truth model (issue lever: "warm-starting the probability model from the ground-truth
// model") and a model with visual features from one without.
#pragma once

#include "topoplan/core/error.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/planner_gnn.h"
#include "train/planner_train.h"

namespace tp::train {

// Copies the planner of `file` into `params` (whose config is `to` below). Every hyper-parameter
// must be equal except the inputs the model reads (use_visual with K, input_probs, input_adj,
// pair_inputs, symbolic_inputs, edge_calibration): else
// TP_ERR_BAD_HYPERPARAMETER, naming the first that differs. Tensors are copied whole, except the
// two pair layers (msg_w1, msg_w2, whose columns follow [x_i, r_i, x_j, r_j]): there each block
// of x (PlannerConfig::input_block) present in both configs and r are copied, and the columns of
// blocks only `to` has start at zero, so the new input is ignored at first and the model starts
// as the file's. The pair-input weights (msg_w1.pair, msg_w2.pair) keep the entries of p_ij both
// configs read, the others at zero (all of them from a model without pair inputs); the votes of
// symbolic_inputs (head.symbolic) start at zero from a model without them, and the edge
// calibration at its default (InitKind::EdgeCalibration), for the trainer to fit. Nothing
// changes on error.
Status warm_start_planner(const WeightFile& file, PlannerParams* params, ErrorDetail* detail);

}  // namespace tp::train
