// The metrics of a binary classifier (f_link), defined once for train-link's validation,
// eval-link and the data statistics' E calibration:
//   accuracy     fraction with (p >= 0.5) == label, p = sigmoid(logit) as LinkClassifier computes it
//   loss         mean binary cross-entropy of the logits
//   ROC AUC      probability that a random positive scores above a random negative (ties 1/2),
//                from the rank sum (Mann-Whitney U) with tied scores given their mean rank
//   calibration  `bins` equal-width bins of p over [0, 1] (p = 1 in the last): per bin the count,
//                the mean p (confidence) and the fraction of positives (accuracy);
//                ECE = sum_b (count_b / count) |accuracy_b - confidence_b|
#pragma once

#include <cstdint>
#include <vector>

#include <nlohmann/json.hpp>

namespace tp::train {

struct Calibration {
  std::vector<int64_t> count;
  std::vector<double> confidence, accuracy;
  double ece = 0.0;
};

struct BinaryScores {
  int64_t count = 0, positives = 0;
  double loss = 0.0, accuracy = 0.0, auc = 0.5;
  Calibration calibration;
  std::vector<double> roc_fpr, roc_tpr;  // the ROC curve, at most ~256 points from (0, 0) to (1, 1)
  nlohmann::json to_json(bool curves = false) const;
};

float link_probability_of(float logit);  // 1 / (1 + exp(-logit)) in float, as the runtime's f_link
BinaryScores score_binary(const std::vector<float>& logits, const std::vector<uint8_t>& labels, int bins = 10);

}  // namespace tp::train
