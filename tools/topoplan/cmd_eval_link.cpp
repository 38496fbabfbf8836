// topoplan eval-link: a link classifier (.tpw, loaded as the runtime loads it) on a split of an
// exploration data set: pair accuracy, ROC AUC, ECE and the reliability diagram, accuracy per pair
// kind, E calibration over every node pair, and top-1 retrieval of a node from its target view
// (src/train/link_eval.h defines each).
#include <cstdio>
#include <string>
#include <vector>

#include "cli.h"
#include "link_report.h"
#include "sim/exploration_dataset.h"

namespace {

int run_eval_link(const std::vector<std::string>& argv) {
  const char* cmd = "eval-link";
  tp::cli::Args args(argv, {"json", "help"});
  const std::vector<std::string> known = {"weights", "data", "split", "out", "max-worlds", "threads", "json", "help"};
  if (args.has("help")) {
    std::printf(
        "usage: topoplan eval-link --weights LINK.tpw --data DIR [--split test] [--out DIR] [--max-worlds W]\n"
        "         [--threads 2] [--json]\n"
        "Evaluates the link classifier on DIR/<split>.tpx (a gen-data set). --out writes eval.json,\n"
        "reliability.png and roc.png.\n");
    return 0;
  }
  const auto unknown = args.unknown(known);
  if (!unknown.empty()) return tp::cli::usage_error(cmd, "unknown option --" + unknown[0]);
  const std::string weights = args.get("weights"), dir = args.get("data"), out = args.get("out");
  if (weights.empty() || dir.empty()) return tp::cli::usage_error(cmd, "--weights LINK.tpw and --data DIR are required");
  int split = 2;
  if (!tp::sim::parse_split(args.get("split", "test"), &split)) return tp::cli::usage_error(cmd, "--split train|val|test");
  const int max_worlds = int(args.get_int("max-worlds", -1)), threads = int(args.get_int("threads", 2));
  if (!args.ok()) return tp::cli::usage_error(cmd, args.error());
  if (threads < 1 || threads > 256) return tp::cli::usage_error(cmd, "--threads must be in 1..256");
  tp::train::LinkEvaluation e;
  tp::ErrorDetail d;
  const std::string path = tp::sim::split_path(dir, split);
  if (tp::cli::evaluate_link_file(weights, path, max_worlds, threads, &e, &d) != TP_OK)
    return tp::cli::failure(cmd, d.text);
  const nlohmann::json extra = {{"weights", weights}, {"data", path}};
  if (!out.empty() && tp::cli::write_link_report(out, e, extra, &d) != TP_OK) return tp::cli::failure(cmd, d.text);
  if (args.has("json")) {
    nlohmann::json j = e.to_json(false);
    for (auto it = extra.begin(); it != extra.end(); ++it) j[it.key()] = it.value();
    std::printf("%s\n", j.dump().c_str());
  } else {
    tp::cli::print_link_evaluation(path.c_str(), e);
  }
  return 0;
}

tp::cli::Registration reg{"eval-link", "evaluate f_link and its encoder on a gen-data split (AUC, ECE, retrieval)",
                          run_eval_link};

}  // namespace
