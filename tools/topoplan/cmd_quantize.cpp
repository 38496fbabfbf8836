// topoplan quantize: the int8 planner of a float planner file (src/train/planner_quantize.h),
// calibrated on graphs, written as a quantized .tpw; with --eval, an accuracy report of the int8
// file against the float one on evaluation graphs: next-hop agreement and the evaluator's Acc
// and H-SPL (src/train/planner_eval.h) for both.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "train/planner_eval.h"
#include "train/planner_graph_set.h"
#include "train/planner_quantize.h"
#include "train/planner_report.h"

namespace {

using namespace tp::train;

constexpr const char* kCmd = "quantize";
constexpr const char* kUsage =
    "usage: topoplan quantize --weights F.tpw --calib GRAPHS --out Q.tpw [--calib-split val] [--max-calib G]\n"
    "         [--eval GRAPHS] [--split test] [--max-graphs G] [--threads 2] [--resamples 1000] [--json]\n"
    "Writes the integer planner of a float planner file: per-output-channel symmetric int16 weights\n"
    "(int8 for the GRU's recurrent ones) and int16 activation scales calibrated by running the float\n"
    "model on every target of the calibration graphs (GRAPHS: a graph file, or a directory whose\n"
    "<split>.tpg is read). --eval adds a report of the integer file against the float one on the\n"
    "evaluation graphs: next-hop agreement over every (node, target) pair, and Acc / H-SPL of both\n"
    "(95 % bootstrap intervals over graphs).\n";

std::string split_path(const std::string& graphs, const std::string& split) {
  return std::filesystem::is_directory(graphs) ? graphs + "/" + split + ".tpg" : graphs;
}

struct Scored {
  SetScores scores;
  std::vector<GraphPlans> plans;
};

bool score(const tp::PlannerGnn& model, const std::vector<PlanGraph>& graphs, int threads, int resamples, Scored* out,
           std::string* err) {
  tp::PlanOptions options;
  options.planner = tp::PlannerKind::Neural;
  std::vector<GraphScores> per_graph;
  tp::ErrorDetail d;
  if (evaluate_planner_on(&model, graphs, options, threads, &per_graph, &out->plans, &d) != TP_OK) {
    *err = d.text;
    return false;
  }
  out->scores = aggregate_scores(per_graph, resamples);
  return true;
}

int run_quantize(const std::vector<std::string>& argv) {
  tp::cli::Args args(argv, {"json", "help"});
  if (args.has("help")) {
    std::printf("%s", kUsage);
    return 0;
  }
  const auto unknown = args.unknown({"weights", "calib", "calib-split", "max-calib", "out", "eval", "split",
                                     "max-graphs", "threads", "resamples", "json", "help"});
  if (!unknown.empty()) return tp::cli::usage_error(kCmd, "unknown option --" + unknown[0]);
  const std::string weights = args.get("weights"), calib_graphs = args.get("calib"), out = args.get("out");
  const std::string eval_graphs = args.get("eval"), calib_split = args.get("calib-split", "val");
  const std::string split = args.get("split", "test");
  const int max_calib = args.get_int32("max-calib", -1), max_graphs = args.get_int32("max-graphs", -1);
  const int threads = args.get_int32("threads", 2), resamples = args.get_int32("resamples", 1000);
  if (!args.ok()) return tp::cli::usage_error(kCmd, args.error());
  if (weights.empty() || calib_graphs.empty() || out.empty())
    return tp::cli::usage_error(kCmd, "--weights, --calib and --out are required");
  if (threads < 1 || threads > 64 || resamples < 0) return tp::cli::usage_error(kCmd, "--threads 1..64, --resamples >= 0");
  if (max_calib == 0 || max_graphs == 0) return tp::cli::usage_error(kCmd, "--max-calib and --max-graphs must be > 0");

  // the float model
  tp::ErrorDetail d;
  tp::WeightFile file;
  std::unique_ptr<tp::PlannerGnn> model;
  if (tp::WeightFile::open(weights.c_str(), &file, &d) != TP_OK || tp::PlannerGnn::load(file, &model, &d) != TP_OK)
    return tp::cli::failure(kCmd, weights + ": " + d.text);
  if (model->quantized()) return tp::cli::failure(kCmd, weights + ": already quantized");
  const tp::PlannerConfig& c = model->config();
  const PlannerGraphRequirements needs{true, c.N, c.use_visual ? c.K : -1};

  // calibrate, quantize, write, and load the result as the runtime will
  std::vector<PlanGraph> calib;
  const std::string cpath = split_path(calib_graphs, calib_split);
  if (load_planner_graph_set(cpath, max_calib, needs, &calib, &d) != TP_OK) return tp::cli::failure(kCmd, d.text);
  PlannerCalibration cal;
  tp::WeightWriter writer(tp::ModelKind::Planner);
  if (calibrate_planner(*model, calib, &cal, &d) != TP_OK || quantize_planner(file, c, cal, &writer, &d) != TP_OK ||
      writer.write(out, &d) != TP_OK)
    return tp::cli::failure(kCmd, d.text);
  tp::WeightFile qfile;
  std::unique_ptr<tp::PlannerGnn> qmodel;
  if (tp::WeightFile::open(out.c_str(), &qfile, &d) != TP_OK || tp::PlannerGnn::load(qfile, &qmodel, &d) != TP_OK)
    return tp::cli::failure(kCmd, out + ": " + d.text);

  float scale[tp::kPlannerActCount];
  planner_act_scales(cal, scale);
  nlohmann::json report = {{"weights", weights},     {"out", out},
                           {"calib", cpath},         {"calib_graphs", calib.size()},
                           {"calib_passes", cal.passes}, {"file_bytes", qfile.file_bytes()},
                           {"float_file_bytes", file.file_bytes()}};
  nlohmann::json acts = nlohmann::json::array();
  for (int a = 0; a < tp::kPlannerActCount; ++a)
    acts.push_back({{"name", tp::planner_act_name(tp::PlannerAct(a))},
                    {"lo", cal.range[a].lo}, {"hi", cal.range[a].hi}, {"scale", scale[a]}});
  report["activations"] = acts;

  // the accuracy report
  if (!eval_graphs.empty()) {
    std::vector<PlanGraph> test;
    const std::string epath = split_path(eval_graphs, split);
    if (load_planner_graph_set(epath, max_graphs, needs, &test, &d) != TP_OK) return tp::cli::failure(kCmd, d.text);
    Scored f, q;
    std::string err;
    if (!score(*model, test, threads, resamples, &f, &err) || !score(*qmodel, test, threads, resamples, &q, &err))
      return tp::cli::failure(kCmd, err);
    int64_t pairs = 0;
    const double agreement = next_hop_agreement(f.plans, q.plans, &pairs);
    report["eval"] = {{"graphs", epath},
                      {"eval_graphs", test.size()},
                      {"pairs", pairs},
                      {"next_hop_agreement", agreement},
                      {"float", scores_json(f.scores)},
                      {"int8", scores_json(q.scores)},
                      {"acc_delta", q.scores.acc.mean - f.scores.acc.mean},
                      {"hspl_delta", q.scores.hspl.mean - f.scores.hspl.mean}};
  }

  if (args.has("json")) {
    std::printf("%s\n", report.dump().c_str());
    return 0;
  }
  std::printf("%s: int8 planner of %s (%zu bytes, float %zu), calibrated on %zu graphs (%lld passes)\n", out.c_str(),
              weights.c_str(), qfile.file_bytes(), file.file_bytes(), calib.size(), (long long)cal.passes);
  std::printf("activations (int16, symmetric):\n  %-10s %12s %12s %12s\n", "name", "lo", "hi", "scale");
  for (const auto& a : acts)
    std::printf("  %-10s %12.5g %12.5g %12.5g\n", a["name"].get<std::string>().c_str(), a["lo"].get<double>(),
                a["hi"].get<double>(), a["scale"].get<double>());
  if (report.contains("eval")) {
    const auto& e = report["eval"];
    std::printf("evaluation on %s (%zu graphs, %lld (node, target) pairs):\n", e["graphs"].get<std::string>().c_str(),
                e["eval_graphs"].get<std::size_t>(), (long long)e["pairs"].get<int64_t>());
    std::printf("  next-hop agreement int8 vs float: %.4f\n", e["next_hop_agreement"].get<double>());
    std::printf("  | model | Acc | H-SPL |\n  |---|---|---|\n");
    for (const char* k : {"float", "int8"})
      std::printf("  | %s | %.4f [%.4f, %.4f] | %.4f [%.4f, %.4f] |\n", k, e[k]["acc"]["mean"].get<double>(),
                  e[k]["acc"]["lo"].get<double>(), e[k]["acc"]["hi"].get<double>(), e[k]["hspl"]["mean"].get<double>(),
                  e[k]["hspl"]["lo"].get<double>(), e[k]["hspl"]["hi"].get<double>());
    std::printf("  int8 - float: Acc %+.4f, H-SPL %+.4f\n", e["acc_delta"].get<double>(), e["hspl_delta"].get<double>());
  }
  return 0;
}

tp::cli::Registration reg{"quantize", "the int8 planner of a float planner file, calibrated on graphs, with an accuracy report",
                          run_quantize};

}  // namespace
