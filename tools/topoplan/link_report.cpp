#include "link_report.h"

#include <cstdio>
#include <memory>

#include "data/directories.h"
#include "topoplan/core/file_io.h"
#include "topoplan/core/worker_pool.h"
#include "viz/plot.h"

namespace tp::cli {
namespace {

viz::PlotSeries diagonal() { return viz::PlotSeries{"ideal", {0.0, 1.0}, {0.0, 1.0}, {}, {}}; }

viz::PlotSeries reliability_series(const std::string& label, const train::BinaryScores& s) {
  viz::PlotSeries p{label, {}, {}, {}, {}};
  for (std::size_t b = 0; b < s.calibration.count.size(); ++b) {
    if (s.calibration.count[b] == 0) continue;
    p.x.push_back(s.calibration.confidence[b]);
    p.y.push_back(s.calibration.accuracy[b]);
  }
  return p;
}

}  // namespace

Status evaluate_link_file(const std::string& weights, const std::string& split_path, int max_worlds, int threads,
                          train::LinkEvaluation* out, ErrorDetail* detail) {
  WeightFile file;
  TP_RETURN_IF_ERROR(WeightFile::open(weights.c_str(), &file, detail));
  std::unique_ptr<LinkClassifier> model;
  TP_RETURN_IF_ERROR(LinkClassifier::load(file, &model, detail));
  data::ExplorationHeader header;
  std::vector<data::ExplorationWorld> worlds;
  TP_RETURN_IF_ERROR(data::read_exploration_file(split_path, &header, &worlds, detail, max_worlds));
  WorkerPool pool;
  if (!pool.start(threads)) return fail(detail, TP_ERR_OUT_OF_MEMORY, "cannot start %d threads", threads);
  return train::evaluate_link(*model, header, worlds, train::LinkEvalOptions(), &pool, out, detail);
}

Status write_link_report(const std::string& dir, const train::LinkEvaluation& e, const nlohmann::json& extra,
                         ErrorDetail* detail) {
  TP_RETURN_IF_ERROR(data::make_directories(dir, detail));
  nlohmann::json j = e.to_json(true);
  for (auto it = extra.begin(); it != extra.end(); ++it) j[it.key()] = it.value();
  const std::string text = j.dump(1) + "\n";
  TP_RETURN_IF_ERROR(write_file_atomically(dir + "/eval.json", text.data(), text.size(), detail));
  char title[160];
  std::snprintf(title, sizeof title, "f_link reliability (ECE: pairs %.3f, all node pairs %.3f)", e.pairs.calibration.ece,
                e.all_pairs.calibration.ece);
  std::vector<viz::PlotSeries> rel = {diagonal(), reliability_series("sampled pairs", e.pairs)};
  if (e.all_pairs.count > 0) rel.push_back(reliability_series("all node pairs (E vs E*)", e.all_pairs));
  TP_RETURN_IF_ERROR(viz::plot_lines(dir + "/reliability.png", title, "predicted probability (fraction of positives on y)",
                                     rel, detail));
  std::snprintf(title, sizeof title, "f_link ROC (AUC: pairs %.3f, all node pairs %.3f)", e.pairs.auc, e.all_pairs.auc);
  std::vector<viz::PlotSeries> roc = {diagonal(), {"sampled pairs", e.pairs.roc_fpr, e.pairs.roc_tpr, {}, {}}};
  if (e.all_pairs.count > 0) roc.push_back({"all node pairs", e.all_pairs.roc_fpr, e.all_pairs.roc_tpr, {}, {}});
  return viz::plot_lines(dir + "/roc.png", title, "false positive rate (true positive rate on y)", roc, detail);
}

void print_link_evaluation(const char* title, const train::LinkEvaluation& e) {
  std::printf("%s: %lld worlds\n", title, (long long)e.worlds);
  std::printf("  pairs      %7lld  accuracy %.4f  AUC %.4f  ECE %.4f  loss %.4f\n", (long long)e.pairs.count,
              e.pairs.accuracy, e.pairs.auc, e.pairs.calibration.ece, e.pairs.loss);
  std::printf("  by kind   ");
  for (int k = 0; k < data::kPairKindCount; ++k)
    std::printf(" %s %.3f (%lld)", data::pair_kind_name(data::PairKind(k)), e.kind_accuracy[k], (long long)e.kind_count[k]);
  std::printf("\n");
  if (e.all_pairs.count > 0)
    std::printf("  all pairs  %7lld  accuracy %.4f  AUC %.4f  ECE %.4f  (E calibration: every node pair vs E*)\n",
                (long long)e.all_pairs.count, e.all_pairs.accuracy, e.all_pairs.auc, e.all_pairs.calibration.ece);
  std::printf("  retrieval  %7lld  top-1 %.4f  (chance %.4f)\n", (long long)e.retrieval_queries, e.retrieval_top1,
              e.retrieval_chance);
}

}  // namespace tp::cli
