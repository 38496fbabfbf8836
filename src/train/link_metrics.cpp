#include "train/link_metrics.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace tp::train {

float link_probability_of(float logit) { return 1.0f / (1.0f + std::exp(-logit)); }

BinaryScores score_binary(const std::vector<float>& logits, const std::vector<uint8_t>& labels, int bins) {
  BinaryScores s;
  const std::size_t n = logits.size();
  s.count = int64_t(n);
  s.calibration.count.assign(std::size_t(bins), 0);
  s.calibration.confidence.assign(std::size_t(bins), 0.0);
  s.calibration.accuracy.assign(std::size_t(bins), 0.0);
  if (n == 0) return s;
  double loss = 0.0;
  int64_t correct = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const float l = logits[k], p = link_probability_of(l);
    const bool y = labels[k] != 0;
    s.positives += y;
    correct += (p >= 0.5f) == y;
    loss += double(std::max(l, 0.f)) - (y ? double(l) : 0.0) + std::log1p(std::exp(-double(std::fabs(l))));
    const int b = std::min(bins - 1, int(double(p) * bins));
    ++s.calibration.count[std::size_t(b)];
    s.calibration.confidence[std::size_t(b)] += p;
    s.calibration.accuracy[std::size_t(b)] += y;
  }
  s.loss = loss / double(n);
  s.accuracy = double(correct) / double(n);
  for (int b = 0; b < bins; ++b) {
    const int64_t c = s.calibration.count[std::size_t(b)];
    if (c == 0) continue;
    s.calibration.confidence[std::size_t(b)] /= double(c);
    s.calibration.accuracy[std::size_t(b)] /= double(c);
    s.calibration.ece += double(c) / double(n) *
                         std::fabs(s.calibration.accuracy[std::size_t(b)] - s.calibration.confidence[std::size_t(b)]);
  }
  // ROC AUC from the rank sum, tied scores sharing their mean rank; the curve from the same order
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t(0));
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return logits[a] < logits[b] || (logits[a] == logits[b] && a < b);
  });
  const int64_t P = s.positives, N = s.count - s.positives;
  double rank_sum = 0.0;
  for (std::size_t k = 0; k < n;) {
    std::size_t e = k;
    while (e < n && logits[order[e]] == logits[order[k]]) ++e;
    const double mean_rank = 0.5 * double(k + 1 + e);
    for (std::size_t q = k; q < e; ++q) rank_sum += labels[order[q]] ? mean_rank : 0.0;
    k = e;
  }
  if (P > 0 && N > 0) s.auc = (rank_sum - 0.5 * double(P) * double(P + 1)) / (double(P) * double(N));
  // the curve: thresholds from high to low, one point per tie group, thinned to ~256 points
  if (P > 0 && N > 0) {
    int64_t tp = 0, fp = 0;
    const std::size_t stride = std::max<std::size_t>(1, n / 256);
    s.roc_fpr.push_back(0.0);
    s.roc_tpr.push_back(0.0);
    std::size_t since = 0;
    for (std::size_t k = n; k > 0;) {
      std::size_t e = k;
      while (e > 0 && logits[order[e - 1]] == logits[order[k - 1]]) --e;
      for (std::size_t q = e; q < k; ++q) (labels[order[q]] ? tp : fp) += 1;
      since += k - e;
      k = e;
      if (since >= stride || k == 0) {
        s.roc_fpr.push_back(double(fp) / double(N));
        s.roc_tpr.push_back(double(tp) / double(P));
        since = 0;
      }
    }
  }
  return s;
}

nlohmann::json BinaryScores::to_json(bool curves) const {
  nlohmann::json j = {{"count", count},
                      {"positives", positives},
                      {"loss", loss},
                      {"accuracy", accuracy},
                      {"auc", auc},
                      {"ece", calibration.ece}};
  if (curves) {
    j["calibration"] = {{"count", calibration.count},
                        {"confidence", calibration.confidence},
                        {"accuracy", calibration.accuracy}};
    j["roc"] = {{"fpr", roc_fpr}, {"tpr", roc_tpr}};
  }
  return j;
}

}  // namespace tp::train
