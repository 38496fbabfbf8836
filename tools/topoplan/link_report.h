// What train-link and eval-link print and write about an f_link evaluation (train/link_eval.h):
// DIR/eval.json (scores, calibration bins, ROC curve), DIR/reliability.png (the reliability
// diagram of the sampled pairs and of all node pairs) and DIR/roc.png.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "topoplan/core/error.h"
#include "train/link_eval.h"

namespace tp::cli {

// Loads a link classifier .tpw the way the runtime does and evaluates it on a split file.
// `file` keeps the mapping the model reads. Errors: the file's, the data's, TP_ERR_WRONG_MODEL_KIND.
Status evaluate_link_file(const std::string& weights, const std::string& split_path, int max_worlds, int threads,
                          train::LinkEvaluation* out, ErrorDetail* detail);
// Writes eval.json, reliability.png and roc.png into `dir` (made when missing); `extra` is merged
// into eval.json (command, weights, data).
Status write_link_report(const std::string& dir, const train::LinkEvaluation& eval, const nlohmann::json& extra,
                         ErrorDetail* detail);
// A few lines of text: the pairs' scores, accuracy per kind, E calibration over all pairs, retrieval.
void print_link_evaluation(const char* title, const train::LinkEvaluation& eval);

}  // namespace tp::cli
