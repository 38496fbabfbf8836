// Fitting the edge calibration (src/train/edge_calibration_fit.cpp): on graphs whose E* is drawn
// from a known logistic model of the features, the fit finds that model; at the fit the
// objective's gradient, summed independently here in double, is zero; the fit repeats bit for
// bit; graphs with nothing to fit are refused with nothing written.
#include "train/edge_calibration_fit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "topoplan/core/rng.h"
#include "train_test_helpers.h"

namespace tp::train {
namespace {

constexpr int F = kEdgeCalibrationFeatures;

// sigmoid(w . phi) in double
double logistic(const std::vector<float>& w, const float* phi) {
  double z = 0.0;
  for (int k = 0; k < F; ++k) z += double(w[std::size_t(k)]) * phi[k];
  return 1.0 / (1.0 + std::exp(-z));
}

// Synthetic graphs (train/synthetic_graphs.h: positions, E, D) whose E* is redrawn, symmetric, from
// sigmoid(w . phi_ij(E, D)).
std::vector<PlanGraph> graphs_from_model(const std::vector<float>& w, int count, uint64_t seed) {
  std::vector<PlanGraph> graphs = testing::tiny_graphs(count, seed, 10, 16);
  Rng rng(seed);
  for (PlanGraph& g : graphs) {
    const int n = g.graph.n;
    float phi[F];
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        edge_calibration_features(n, g.graph.edge_probabilities.data(), g.dist.data(), i, j, phi);
        const float y = rng.uniform() < logistic(w, phi) ? 1.f : 0.f;
        g.graph.ground_truth_adjacency[std::size_t(i) * n + j] = y;
        g.graph.ground_truth_adjacency[std::size_t(j) * n + i] = y;
      }
    }
  }
  return graphs;
}

// visit(phi, y) for every unordered pair i < j of every graph: its features and its E*
template <typename Visit>
void for_each_pair(const std::vector<PlanGraph>& graphs, Visit&& visit) {
  float phi[F];
  for (const PlanGraph& g : graphs) {
    const int n = g.graph.n;
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) {
        edge_calibration_features(n, g.graph.edge_probabilities.data(), g.dist.data(), i, j, phi);
        visit(phi, double(g.graph.adjacency(i, j)));
      }
  }
}

std::vector<float> known_model() {
  std::vector<float> w(F, 0.f);
  w[0] = -0.5f;    // bias
  w[1] = 0.8f;     // a + b
  w[2] = -0.3f;    // |a - b|
  w[3 + 5] = -1.5f;  // d >= 3 m
  w[17] = 1.2f;    // the corridor's mean support
  w[19] = -0.7f;   // the neighbourhoods
  return w;
}

TEST(EdgeCalibrationFit, RecoversTheModelThatDrewTheEdgesAndRepeats) {
  const std::vector<float> truth = known_model();
  const auto graphs = graphs_from_model(truth, 400, 5);
  std::vector<float> w(F, -9.f), again(F, -9.f);
  EdgeCalibrationFit fit, fit2;
  ErrorDetail d;
  int calls = 0;
  ASSERT_EQ(fit_edge_calibration(graphs, w.data(), &fit, &d, [&](int, double) { ++calls; }), TP_OK) << d.text;
  EXPECT_TRUE(fit.converged);
  EXPECT_EQ(calls, fit.iterations);
  EXPECT_LT(fit.loss, fit.loss_default);
  EXPECT_GT(fit.pairs, 20000);
  // the maximum-likelihood property: no worse on this sample than the model that drew it; and
  // the probabilities come back (single weights of features that are rare or collinear in these
  // graphs, like the corridor's, are not identified well enough to compare one by one)
  double loss_truth = 0.0, gap = 0.0, count = 0.0;
  for_each_pair(graphs, [&](const float* phi, double y) {
    const double pt = logistic(truth, phi), pf = logistic(w, phi);
    loss_truth -= y > 0.5 ? std::log(pt) : std::log(1.0 - pt);
    gap += std::fabs(pt - pf);
    count += 1.0;
  });
  EXPECT_LE(fit.loss, loss_truth / count + 1e-6);
  EXPECT_LT(gap / count, 0.02);
  for (int k : {0, 1}) EXPECT_NEAR(w[std::size_t(k)], truth[std::size_t(k)], 0.25) << "feature " << k;
  ASSERT_EQ(fit_edge_calibration(graphs, again.data(), &fit2, &d), TP_OK);
  EXPECT_EQ(w, again);
  EXPECT_EQ(fit.loss, fit2.loss);

  // optimality: mean (sigmoid(w . phi) - y) phi + ridge w (not on the bias) = 0, summed here
  // independently in double (float weights: to within their rounding)
  std::vector<double> grad(F, 0.0);
  double pairs = 0.0;
  for_each_pair(graphs, [&](const float* phi, double y) {
    const double r = logistic(w, phi) - y;
    for (int k = 0; k < F; ++k) grad[std::size_t(k)] += r * phi[k];
    pairs += 1.0;
  });
  for (int k = 0; k < F; ++k) {
    const double gk = grad[std::size_t(k)] / pairs + (k > 0 ? kEdgeCalibrationRidge * w[std::size_t(k)] : 0.0);
    EXPECT_NEAR(gk, 0.0, 2e-5) << "feature " << k;
  }
}

TEST(EdgeCalibrationFit, GraphsWithNothingToFitAreRefusedAndNothingIsWritten) {
  auto graphs = testing::tiny_graphs(3, 2);
  std::vector<float> w(F, 7.f);
  const std::vector<float> before = w;
  EdgeCalibrationFit fit;
  fit.pairs = -1;
  ErrorDetail d;
  EXPECT_EQ(fit_edge_calibration({}, w.data(), &fit, &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(d.text).find("no pair"), std::string::npos) << d.text;
  for (PlanGraph& g : graphs) std::fill(g.graph.ground_truth_adjacency.begin(), g.graph.ground_truth_adjacency.end(), 0.f);
  EXPECT_EQ(fit_edge_calibration(graphs, w.data(), &fit, &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(d.text).find("non-edges"), std::string::npos) << d.text;
  graphs[0].graph.ground_truth_adjacency.clear();
  EXPECT_EQ(fit_edge_calibration(graphs, w.data(), &fit, &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(d.text).find("ground truth"), std::string::npos) << d.text;
  EXPECT_EQ(w, before);
  EXPECT_EQ(fit.pairs, -1);
}

}  // namespace
}  // namespace tp::train
