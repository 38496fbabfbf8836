// f_link and its encoder evaluated on the worlds of an exploration data set, with the runtime's
// LinkClassifier (what a robot runs; train-link's validation, eval-link and the E calibration of
// data-stats all call this):
//   pairs       the data set's sampled pairs (balanced; hard negatives, positives over low
//               obstacles): link_metrics.h's scores, and the accuracy per pair kind
//   all pairs   every ordered node pair of every world against E*: the calibration of E as a
//               map built from these nodes would hold it (not balanced: most pairs are negative)
//   retrieval   each target view's encoder features against the world's node features through
//               TopoMap::find_target (cosine similarity, one target image): top-1 is a hit when
//               it names the node the view was taken at; chance is the mean of 1/n
#pragma once

#include <vector>

#include <nlohmann/json.hpp>

#include "data/exploration_set.h"
#include "topoplan/core/worker_pool.h"
#include "topoplan/models/link_classifier.h"
#include "train/link_metrics.h"

namespace tp::train {

struct LinkEvalOptions {
  bool all_pairs = true;
  bool retrieval = true;
  int bins = 10;
};

struct LinkEvaluation {
  int64_t worlds = 0;
  BinaryScores pairs;
  int64_t kind_count[data::kPairKindCount] = {0, 0, 0, 0, 0};
  double kind_accuracy[data::kPairKindCount] = {0, 0, 0, 0, 0};
  BinaryScores all_pairs;
  int64_t retrieval_queries = 0;
  double retrieval_top1 = 0.0, retrieval_chance = 0.0;
  nlohmann::json to_json(bool curves = false) const;
};

// Errors: TP_ERR_SIZE_MISMATCH when the data's images are not the model's; the model's own.
Status evaluate_link(const LinkClassifier& model, const data::ExplorationHeader& header,
                     const std::vector<data::ExplorationWorld>& worlds, const LinkEvalOptions& options,
                     WorkerPool* pool, LinkEvaluation* out, ErrorDetail* detail);

}  // namespace tp::train
