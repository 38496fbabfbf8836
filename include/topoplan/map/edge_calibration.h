// Edge calibration: f_link's E read in the context of its graph (a variant beyond the paper; the
// planner's edge_calibration flag, include/topoplan/models/planner_gnn.h).
//
// Why: f_link sees two observations and their relative pose, one pair at a time. Its E is
// calibrated on the kind of pairs it was trained on, not on all the pairs of a map:
// pairs beyond the range of E* are never edges though E can be high there, E_ij and E_ji are two
// estimates of one symmetric fact, and line of sight implies a pair's edge when the nodes on the
// segment between them see both ends (docs/exploration-data.md, "Edge calibration"). A
// logistic model of 23 features of the pair in its graph, fitted on the training graphs' E*
// (train/edge_calibration_fit.h), reads all three:
//
//   E'_ij = E'_ji = sigmoid(w . phi_ij(E, D)),   E'_ii = E_ii,
//
// with, for the pair i < j, a = logit E_ij, b = logit E_ji (E clamped to [1e-4, 1 - 1e-4]),
// d = D_ij, S(p, q) = (E_pq + E_qp) / 2, and the corridor C = {k != i, j : D_ik + D_kj - d < 0.15 m}
// (the nodes near the segment i-j):
//   phi_0  = 1
//   phi_1  = a + b,  phi_2 = |a - b|
//   phi_3..14  = [d >= 0.5 m], [d >= 1 m], ..., [d >= 6 m]      (a step per half metre)
//   phi_15 = [C not empty]
//   phi_16 = logit min_{k in C} min(S(i, k), S(k, j))           (0 when C is empty)
//   phi_17 = mean_{k in C} min(S(i, k), S(k, j))                 (0 when C is empty)
//   phi_18 = min(|C|, 5) / 5
//   phi_19 = mean_{k != i, j} S(i, k) + mean_{k != i, j} S(j, k)  (0 when n = 2)
//   phi_20..22 = (a + b) [d >= 1 m], (a + b) [d >= 2 m], (a + b) [d >= 3 m]
// Distances are metres, as in every map. The features are computed in float with every
// operation rounded on its own (no contraction), in one fixed order, so every build computes the
// same E' bits from the same E and D. O(n^3) per map; no allocation.
#pragma once

namespace tp {

constexpr int kEdgeCalibrationFeatures = 23;
// The feature of a + b: the default weights (1/2 there, 0 elsewhere) give E' =
// sigmoid((logit E_ij + logit E_ji) / 2), the two directions' mean in logit space.
constexpr int kEdgeCalibrationLogitSum = 1;

// phi_ij of the pair (i, j), i != j, of an n-node graph (E and D row-major n x n, D symmetric)
// into out[kEdgeCalibrationFeatures]. phi_ij = phi_ji.
void edge_calibration_features(int n, const float* probabilities, const float* distances, int i, int j,
                               float* out);

// E' of the whole graph into `out` (n x n, row-major; it may not alias `probabilities`), from
// weights[kEdgeCalibrationFeatures]. The caller has checked E in [0, 1] and D finite, >= 0. E'
// is always in [0, 1]: finite weights so large that w . phi overflows to a value that is not a
// number give E' = 0 (no edge), never a NaN.
void calibrate_edges(int n, const float* probabilities, const float* distances, const float* weights, float* out);

}  // namespace tp
