#include "train/edge_calibration_fit.h"

#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Core>


namespace tp::train {
namespace {

constexpr int F = kEdgeCalibrationFeatures;
using Vec = Eigen::Matrix<double, F, 1>;
using Mat = Eigen::Matrix<double, F, F>;

struct Pass {
  double loss = 0.0;  // mean log loss
  Vec grad = Vec::Zero();
  Mat hess = Mat::Zero();
};

// The mean log loss at w over every pair, with its gradient and Hessian when `derivatives`.
Pass evaluate(const std::vector<PlanGraph>& graphs, const Vec& w, int64_t pairs, bool derivatives) {
  Pass p;
  float phi[F];
  for (const PlanGraph& g : graphs) {
    const int n = g.graph.n;
    const float* E = g.graph.edge_probabilities.data();
    const float* D = g.dist.data();
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        edge_calibration_features(n, E, D, i, j, phi);
        Vec x;
        for (int k = 0; k < F; ++k) x[k] = phi[k];
        const double z = x.dot(w), y = g.graph.adjacency(i, j);
        // log(1 + e^-|z|) form: no overflow for any z
        const double softplus = std::log1p(std::exp(-std::fabs(z)));
        p.loss += (y > 0.5 ? std::max(-z, 0.0) : std::max(z, 0.0)) + softplus;
        if (!derivatives) continue;
        const double s = 1.0 / (1.0 + std::exp(-z));
        p.grad += (s - y) * x;
        p.hess.selfadjointView<Eigen::Lower>().rankUpdate(x, s * (1.0 - s));
      }
    }
  }
  const double inv = 1.0 / double(pairs);
  p.loss *= inv;
  p.grad *= inv;
  p.hess = Mat(p.hess.selfadjointView<Eigen::Lower>()) * inv;
  return p;
}

double penalty(const Vec& w) { return 0.5 * kEdgeCalibrationRidge * w.tail(F - 1).squaredNorm(); }

}  // namespace

Status fit_edge_calibration(const std::vector<PlanGraph>& graphs, float* weights, EdgeCalibrationFit* report,
                            ErrorDetail* detail, const std::function<void(int, double)>& on_iteration) {
  if (weights == nullptr || report == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output weights");
  int64_t pairs = 0;
  double positives = 0.0;
  for (const PlanGraph& g : graphs) {
    if (!g.graph.has_ground_truth()) {
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "graph '%s' has no ground truth (E*) to fit the edge calibration on",
                  g.graph.name.c_str());
    }
    const int n = g.graph.n;
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) positives += g.graph.adjacency(i, j);
    pairs += int64_t(n) * (n - 1) / 2;
  }
  if (pairs == 0) return fail(detail, TP_ERR_INVALID_ARGUMENT, "the graphs have no pair of nodes to fit the edge calibration on");
  if (positives == 0.0 || positives == double(pairs)) {
    return fail(detail, TP_ERR_INVALID_ARGUMENT,
                "the edge calibration needs edges and non-edges in E*; these %lld pairs are all %s",
                static_cast<long long>(pairs), positives == 0.0 ? "non-edges" : "edges");
  }
  // start at the default weights (InitKind::EdgeCalibration)
  Vec w = Vec::Zero();
  w[kEdgeCalibrationLogitSum] = 0.5;
  EdgeCalibrationFit out;
  out.pairs = pairs;
  out.positive_share = positives / double(pairs);
  Pass at = evaluate(graphs, w, pairs, true);
  out.loss_default = at.loss;
  double objective = at.loss + penalty(w);
  Mat ridge = Mat::Identity() * kEdgeCalibrationRidge;
  ridge(0, 0) = 0.0;
  for (int it = 1; it <= kEdgeCalibrationMaxIterations; ++it) {
    Vec g = at.grad;
    g.tail(F - 1) += kEdgeCalibrationRidge * w.tail(F - 1);
    const Vec step = (at.hess + ridge).ldlt().solve(g);
    // a Newton step, halved while it does not lower the objective
    Vec next = w - step;
    Pass there = evaluate(graphs, next, pairs, true);
    double value = there.loss + penalty(next);
    for (int half = 0; half < 20 && !(value <= objective); ++half) {
      next = 0.5 * (w + next);
      there = evaluate(graphs, next, pairs, true);
      value = there.loss + penalty(next);
    }
    if (!std::isfinite(value)) return fail(detail, TP_ERR_NOT_FINITE, "the edge calibration fit diverged");
    const double gain = objective - value;
    out.iterations = it;
    if (value <= objective) {
      w = next;
      at = there;
      objective = value;
    }
    if (on_iteration) on_iteration(it, objective);
    if (!(gain >= 1e-10)) {
      out.converged = true;
      break;
    }
  }
  for (int k = 0; k < F; ++k) weights[k] = float(w[k]);
  out.loss = at.loss;
  *report = out;
  return TP_OK;
}

}  // namespace tp::train
