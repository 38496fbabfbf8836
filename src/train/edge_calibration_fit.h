// Fitting the planner's edge calibration (topoplan/map/edge_calibration.h) on training graphs:
// the logistic model of E*_ij given phi_ij(E, D), over every unordered pair i < j of every graph,
// by Newton's method on the mean log loss plus (ridge / 2) |w|^2 on every weight but the bias.
// Deterministic: double sums in graph and pair order, one thread. The trainer fits it once,
// before the first step, and keeps it frozen (train-planner --edge-calibration).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "topoplan/core/error.h"
#include "topoplan/map/edge_calibration.h"
#include "train/synthetic_graphs.h"

namespace tp::train {

struct EdgeCalibrationFit {
  int64_t pairs = 0;           // unordered pairs i < j of the graphs
  double positive_share = 0;   // the share of them in E*
  double loss_default = 0;     // mean log loss at the default weights (the two directions' mean)
  double loss = 0;             // mean log loss at the fitted weights (the ridge term left out)
  int iterations = 0;          // Newton iterations taken
  bool converged = false;      // the last one improved the objective by less than 1e-10
};

constexpr double kEdgeCalibrationRidge = 1e-6;
constexpr int kEdgeCalibrationMaxIterations = 30;

// Fits weights[kEdgeCalibrationFeatures] on `graphs` (each with E, D and E*). on_iteration
// (optional) sees each iteration's number and objective. TP_ERR_INVALID_ARGUMENT when the graphs
// have no pair, or no edge or no non-edge in E* (nothing to fit); `weights` and `report` are
// written on success only.
Status fit_edge_calibration(const std::vector<PlanGraph>& graphs, float* weights, EdgeCalibrationFit* report,
                            ErrorDetail* detail, const std::function<void(int, double)>& on_iteration = {});

}  // namespace tp::train
