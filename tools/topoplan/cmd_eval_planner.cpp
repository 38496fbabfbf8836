// topoplan eval-planner: Acc, PAcc_k and H-SPL (src/train/planner_metrics.h) of the neural
// planner (a .tpw) and of the symbolic baselines on the uncertain graph E: Dijkstra on {E >= tau}
// and Dijkstra with cost D - lambda log E (eq. 8). Every prediction goes through the one planning
// path (src/train/planner_eval.h). Baseline hyper-parameters are chosen on the validation split
// (highest Acc, ties to H-SPL) and reported on the evaluation split with the full sweep; 95 %
// bootstrap intervals resample graphs.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "data/directories.h"
#include "planner_pictures.h"
#include "train/planner_eval.h"
#include "train/planner_graph_set.h"
#include "train/planner_report.h"
#include "viz/plot.h"

namespace {

using namespace tp::train;
using tp::viz::PlotSeries;

constexpr const char* kCmd = "eval-planner";
constexpr const char* kUsage =
    "usage: topoplan eval-planner --graphs DIR [--weights F.tpw[,G.tpw...]] [--split test] [--val-split val]\n"
    "         [--thresholds 0.1,...,0.9] [--lambdas 0.05,...,64] [--fallback custom-cost --lambda L]\n"
    "         [--resamples 1000] [--max-graphs G] [--threads 2] [--no-baselines] [--out REPORTDIR]\n"
    "         [--plans-out F.jsonl] [--pictures 4] [--bf16] [--certain-map] [--calibrated-baselines] [--json]\n"
    "Metrics: Acc, PAcc_2..6, H-SPL (graph level, 95 % bootstrap CIs over graphs). Symbolic\n"
    "baselines on E pick tau / lambda on the val split by Acc; the full sweep is reported.\n"
    "--fallback F adds a row: the neural planner with F's next hop where its argmax chain loops\n"
    "(--threshold / --lambda give F's parameter). Several --weights files give one neural row each,\n"
    "named by the file, on the same graphs. --out writes REPORTDIR/report.md, report.json,\n"
    "sweep_threshold.png, sweep_custom_cost.png, frontier.png (each sweep's test H-SPL against its\n"
    "test Acc, each neural file a point) and map_K.png: --pictures of the first graphs (0: none),\n"
    "each with its longest true path and every planner's walk, shown in report.md. --plans-out writes every method's next hops and\n"
    "loop flags, one JSON object per (method, graph, target). --bf16 adds a row: the float model with\n"
    "its GRU in bf16 (AVX512-BF16 CPUs), and its next-hop agreement with the fp32 row.\n"
    "--certain-map: every method plans on the certain map, E = E* (each edge known to exist or not,\n"
    "val and test): the Table 2b question asked of a model that reads E; threshold Dijkstra is then\n"
    "Dijkstra on E*.\n"
    "--calibrated-baselines: both sweeps again on E', the map the first --weights file with an edge\n"
    "calibration (train-planner --edge-calibration) reads: what that calibration alone gives the\n"
    "symbolic planners, beside the neural rows.\n";

bool load(const std::string& path, int limit, std::vector<PlanGraph>* out, std::string* err) {
  tp::ErrorDetail d;
  if (load_planner_graph_set(path, limit, PlannerGraphRequirements{}, out, &d) != TP_OK) {
    *err = d.text;
    return false;
  }
  return true;
}

// A row's name for files[f]: its stem, or parent/stem when another file has the same stem
std::string short_name(const std::vector<std::string>& files, std::size_t f) {
  const std::filesystem::path p(files[f]);
  for (std::size_t g = 0; g < files.size(); ++g)
    if (g != f && std::filesystem::path(files[g]).stem() == p.stem())
      return (p.parent_path().filename() / p.stem()).generic_string();
  return p.stem().string();
}

// A comma-separated list of numbers (tp::cli::split_list); false for an item that is not one.
bool parse_numbers(const std::string& s, std::vector<double>* out, std::string* bad) {
  out->clear();
  for (const std::string& item : tp::cli::split_list(s)) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (end == item.c_str() || *end != '\0') {
      *bad = item;
      return false;
    }
    out->push_back(v);
  }
  return true;
}

// The evaluation data and how to run a method on it.
struct Eval {
  const tp::PlannerGnn* model = nullptr;
  std::vector<PlanGraph> test, val;
  int threads = 2, resamples = 1000;
  uint64_t seed = 1;
  bool keep_plans = false;
  // test (and, with a val split, val) scores of `m`; false with *err on failure
  // keep: the test plans in m->plans whatever keep_plans says
  bool run(Method* m, bool on_val, std::string* err, tp::GemmPrecision gru = tp::GemmPrecision::F32,
           bool keep = false) const {
    std::vector<GraphScores> s;
    tp::ErrorDetail d;
    if (evaluate_planner_on(model, test, m->options, threads, &s, keep_plans || keep ? &m->plans : nullptr, &d, gru) !=
        TP_OK) {
      *err = m->name + ": " + d.text;
      return false;
    }
    m->test = aggregate_scores(s, resamples, seed);
    if (on_val && !val.empty()) {
      if (evaluate_planner_on(model, val, m->options, threads, &s, nullptr, &d) != TP_OK) {
        *err = m->name + " (val): " + d.text;
        return false;
      }
      m->val = aggregate_scores(s, 0);
    }
    return true;
  }
};

// A sweep of one symbolic planner's parameter: every setting scored, the best on val kept.
// `map` names the E the planners search in the rows' names ("E", or E' for --calibrated-baselines).
bool sweep(const Eval& ev, tp::PlannerKind kind, const std::vector<double>& grid, const std::string& map, Method* best,
           nlohmann::json* rows, PlotSeries plots[2], tp::cli::Progress& progress, int64_t* done, std::string* err) {
  const bool threshold = kind == tp::PlannerKind::Threshold;
  double best_key = -1, best_key2 = -1;
  plots[0].label = "test Acc";
  plots[1].label = "test H-SPL";
  for (double v : grid) {
    Method m;
    m.name = (threshold ? "threshold Dijkstra on " : "custom cost D - lambda log ") + map;
    m.options.planner = kind;
    m.options.threshold = m.options.lambda = float(v);
    char buf[32];
    std::snprintf(buf, sizeof(buf), threshold ? "tau=%g" : "lambda=%g", v);
    m.param = buf;
    if (!ev.run(&m, true, err)) return false;
    const SetScores& key = ev.val.empty() ? m.test : m.val;
    if (key.acc.mean > best_key || (key.acc.mean == best_key && key.hspl.mean > best_key2)) {
      best_key = key.acc.mean;
      best_key2 = key.hspl.mean;
      *best = m;
    }
    rows->push_back({{"value", v}, {"val", scores_json(m.val)}, {"test", scores_json(m.test)}});
    const Interval* iv[2] = {&m.test.acc, &m.test.hspl};
    for (int k = 0; k < 2; ++k) {
      plots[k].x.push_back(v);
      plots[k].y.push_back(iv[k]->mean);
      plots[k].lo.push_back(iv[k]->lo);
      plots[k].hi.push_back(iv[k]->hi);
    }
    progress.update(++*done);
  }
  best->name += ev.val.empty() ? " (chosen on the evaluation split: no val split)" : " (chosen on val)";
  return true;
}

int run_eval_planner(const std::vector<std::string>& argv) {
  tp::cli::Args args(argv, {"json", "help", "no-baselines", "bf16", "certain-map", "calibrated-baselines"});
  if (args.has("help")) {
    std::printf("%s", kUsage);
    return 0;
  }
  const auto unknown = args.unknown({"graphs", "weights", "split", "val-split", "thresholds", "lambdas", "resamples",
                                     "out", "json", "help", "max-graphs", "threads", "no-baselines", "seed", "fallback",
                                     "threshold", "lambda", "plans-out", "pictures", "bf16", "certain-map",
                                     "calibrated-baselines"});
  if (!unknown.empty()) return tp::cli::usage_error(kCmd, "unknown option --" + unknown[0]);
  const std::string dir = args.get("graphs"), weights = args.get("weights"), out = args.get("out");
  if (dir.empty()) return tp::cli::usage_error(kCmd, "--graphs DIR is required");
  const std::string split = args.get("split", "test"), vsplit = args.get("val-split", "val");
  const std::string plans_out = args.get("plans-out"), fallback = args.get("fallback", "none");
  Eval ev;
  ev.resamples = args.get_int32("resamples", 1000);
  ev.threads = args.get_int32("threads", 2);
  ev.seed = uint64_t(args.get_int("seed", 1));
  const int pictures = out.empty() ? 0 : args.get_int32("pictures", 4);
  ev.keep_plans = !plans_out.empty() || pictures > 0;
  const int max_graphs = args.get_int32("max-graphs", -1);
  std::vector<double> taus, lambdas;
  std::string bad;
  if (!parse_numbers(args.get("thresholds", "0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8,0.9"), &taus, &bad))
    return tp::cli::usage_error(kCmd, "--thresholds: '" + bad + "' is not a number");
  if (!parse_numbers(args.get("lambdas", "0.05,0.1,0.25,0.5,1,2,4,8,16,32,64"), &lambdas, &bad))
    return tp::cli::usage_error(kCmd, "--lambdas: '" + bad + "' is not a number");
  Method fb;
  fb.options.planner = tp::PlannerKind::Neural;
  fb.options.threshold = float(args.get_double("threshold", 0.5));
  fb.options.lambda = float(args.get_double("lambda", 1.0));
  if (!args.ok()) return tp::cli::usage_error(kCmd, args.error());
  if (ev.threads < 1 || ev.threads > 64 || ev.resamples < 0 || pictures < 0)
    return tp::cli::usage_error(kCmd, "--threads 1..64, --resamples >= 0, --pictures >= 0");
  for (double t : taus)
    if (!(t >= 0 && t <= 1)) return tp::cli::usage_error(kCmd, "--thresholds must be in [0, 1]");
  for (double l : lambdas)
    if (!(l >= 0) || !std::isfinite(l)) return tp::cli::usage_error(kCmd, "--lambdas must be finite and >= 0");
  if (!tp::parse_loop_fallback(fallback.c_str(), &fb.options.fallback))
    return tp::cli::usage_error(kCmd, "--fallback must be none, sample, threshold, custom-cost or bellman-ford");
  if (fb.options.fallback == tp::LoopFallback::Sample)
    return tp::cli::usage_error(kCmd, "--fallback sample is random: the metrics take deterministic planners");
  if (fb.options.fallback != tp::LoopFallback::None && weights.empty())
    return tp::cli::usage_error(kCmd, "--fallback needs --weights (it falls back from the neural planner)");
  tp::ErrorDetail d;
  if (fb.options.validate(&d) != TP_OK) return tp::cli::usage_error(kCmd, d.text);
  const bool baselines = !args.has("no-baselines");

  std::string err;
  const std::string tpath = std::filesystem::is_directory(dir) ? dir + "/" + split + ".tpg" : dir;
  if (!load(tpath, max_graphs, &ev.test, &err)) return tp::cli::failure(kCmd, err);
  if (baselines && std::filesystem::exists(dir + "/" + vsplit + ".tpg") &&
      !load(dir + "/" + vsplit + ".tpg", max_graphs, &ev.val, &err))
    return tp::cli::failure(kCmd, err);
  const bool certain = args.has("certain-map");
  if (certain) {
    make_maps_certain(&ev.test);
    make_maps_certain(&ev.val);
  }
  std::vector<Method> methods;
  nlohmann::json report = {{"graphs", dir},          {"split", split},         {"test_graphs", ev.test.size()},
                           {"val_graphs", ev.val.size()}, {"resamples", ev.resamples}, {"certain_map", certain}};

  // each neural planner, alone and with the loop fallback (rows named by their file when several)
  const std::vector<std::string> files = tp::cli::split_list(weights);
  const bool bf16 = args.has("bf16");
  if (bf16 && !files.empty()) {  // the CPU question, once for every file
    tp::GemmContext probe;
    probe.set_gru_precision(tp::GemmPrecision::Bf16);
    if (!probe.gru_bf16_active()) return tp::cli::failure(kCmd, "--bf16 needs a CPU with AVX512-BF16 (and oneDNN)");
  }
  std::vector<PlotSeries> points;  // each neural row's (Acc, H-SPL) for frontier.png
  const bool calibrated_baselines = args.has("calibrated-baselines");
  if (calibrated_baselines && (files.empty() || !baselines))
    return tp::cli::usage_error(kCmd, "--calibrated-baselines needs --weights (a planner with an edge calibration) and the baselines");
  std::vector<float> calibration;  // the first file's edge calibration, for --calibrated-baselines
  std::string calibration_file;
  for (std::size_t f = 0; f < files.size(); ++f) {
    const std::string& file = files[f];
    tp::WeightFile wfile;
    std::unique_ptr<tp::PlannerGnn> gnn;  // used by this file's rows only (the baselines need no model)
    if (tp::WeightFile::open(file.c_str(), &wfile, &d) != TP_OK) return tp::cli::failure(kCmd, file + ": " + d.text);
    if (tp::PlannerGnn::load(wfile, &gnn, &d) != TP_OK) return tp::cli::failure(kCmd, file + ": " + d.text);
    ev.model = gnn.get();
    if (calibration.empty() && gnn->edge_calibration() != nullptr) {
      calibration.assign(gnn->edge_calibration(), gnn->edge_calibration() + tp::kEdgeCalibrationFeatures);
      calibration_file = file;
    }
    const bool gt = reads_ground_truth_only(gnn->config());
    Method m;
    m.name = std::string("neural (") + (gt ? "GT adjacency input" : "E input") + ")";
    const std::string stem = short_name(files, f);
    if (files.size() > 1) m.name += " " + stem;
    m.options.planner = tp::PlannerKind::Neural;
    if (bf16 && gnn->quantized()) return tp::cli::usage_error(kCmd, "--bf16 takes a float planner file");
    tp::cli::Progress progress("eval-planner (neural " + stem + ")", 1, "sets");
    if (!ev.run(&m, false, &err, tp::GemmPrecision::F32, bf16)) return tp::cli::failure(kCmd, err);
    methods.push_back(m);
    PlotSeries pt;
    pt.label = files.size() > 1 ? stem : "neural";
    pt.x = {m.test.acc.mean};
    pt.y = {m.test.hspl.mean};
    pt.lo = {m.test.hspl.lo};
    pt.hi = {m.test.hspl.hi};
    points.push_back(pt);
    if (bf16) {
      Method b = m;
      b.name = m.name + ", GRU in bf16";
      if (!ev.run(&b, false, &err, tp::GemmPrecision::Bf16, true)) return tp::cli::failure(kCmd, err);
      int64_t pairs = 0;
      const double agreement = next_hop_agreement(m.plans, b.plans, &pairs);
      const std::string key = files.size() > 1 ? "bf16_next_hop_agreement " + stem : "bf16_next_hop_agreement";
      report[key] = agreement;
      report[files.size() > 1 ? "bf16_pairs " + stem : "bf16_pairs"] = pairs;
      std::fprintf(stderr, "eval-planner: bf16 GRU chose the fp32 next hop on %.4f of %lld (node, target) pairs\n",
                   agreement, (long long)pairs);
      methods.push_back(b);
    }
    if (fb.options.fallback != tp::LoopFallback::None) {
      fb.name = m.name + " + " + tp::loop_fallback_name(fb.options.fallback) + " where it loops";
      char buf[32];
      if (fb.options.fallback == tp::LoopFallback::Threshold)
        std::snprintf(buf, sizeof buf, "tau=%g", double(fb.options.threshold));
      else
        std::snprintf(buf, sizeof buf, "lambda=%g", double(fb.options.lambda));
      fb.param = buf;
      if (!ev.run(&fb, false, &err)) return tp::cli::failure(kCmd, err);
      methods.push_back(fb);
    }
    progress.finish();
    ev.model = nullptr;
  }
  if (!weights.empty()) report["weights"] = weights;
  // oracle: Dijkstra on E* (sanity: 1.0 / 1.0)
  {
    Method m;
    m.name = "Dijkstra on E* (oracle)";
    m.options.planner = tp::PlannerKind::Threshold;
    m.options.use_ground_truth = true;
    if (!ev.run(&m, false, &err)) return tp::cli::failure(kCmd, err);
    methods.push_back(m);
  }
  if (calibrated_baselines && calibration.empty())
    return tp::cli::usage_error(kCmd, "--calibrated-baselines: no --weights file has an edge calibration");
  nlohmann::json sweeps = nlohmann::json::object();
  // [map][planner][acc, hspl]: map 0 is E, map 1 the calibrated E' (--calibrated-baselines)
  PlotSeries plots[2][2][2];
  Eval calibrated;
  if (calibrated_baselines) {
    calibrated = ev;  // the same options and graphs, then E' for E
    calibrate_map_edges(&calibrated.test, calibration.data());
    calibrate_map_edges(&calibrated.val, calibration.data());
    report["calibrated_baselines"] = calibration_file;
  }
  for (int map = 0; map < (calibrated_baselines ? 2 : 1) && baselines; ++map) {
    const Eval& on = map == 0 ? ev : calibrated;
    tp::cli::Progress progress(map == 0 ? "eval-planner (baselines)" : "eval-planner (baselines on E')",
                               int64_t(taus.size() + lambdas.size()), "settings");
    int64_t done = 0;
    const tp::PlannerKind kinds[2] = {tp::PlannerKind::Threshold, tp::PlannerKind::CustomCost};
    const std::vector<double>* grids[2] = {&taus, &lambdas};
    for (int k = 0; k < 2; ++k) {
      if (grids[k]->empty()) continue;
      Method best;
      nlohmann::json rows = nlohmann::json::array();
      if (!sweep(on, kinds[k], *grids[k], map == 0 ? "E" : "E' (edge calibration)", &best, &rows, plots[map][k],
                 progress, &done, &err))
        return tp::cli::failure(kCmd, err);
      methods.push_back(best);
      sweeps[std::string(k == 0 ? "threshold" : "custom_cost") + (map == 1 ? "_calibrated" : "")] = rows;
    }
    progress.finish();
  }

  std::string md = report_markdown(methods, sweeps, ev.test.size(), split, ev.resamples);
  if (certain)
    md = "Every method planned on the certain map (`--certain-map`): E = E*, each edge known to exist or not.\n\n" +
         md;
  nlohmann::json mj = nlohmann::json::array();
  for (const Method& m : methods) mj.push_back({{"method", m.name}, {"setting", m.param}, {"test", scores_json(m.test)}});
  report["methods"] = mj;
  report["sweeps"] = sweeps;
  if (!plans_out.empty() && write_plans_jsonl(plans_out, methods, &d) != TP_OK) return tp::cli::failure(kCmd, d.text);
  if (!out.empty()) {
    if (tp::data::make_directories(out, &d) != TP_OK) return tp::cli::failure(kCmd, d.text);
    if (baselines && (!plots[0][0][0].x.empty() || !plots[0][1][0].x.empty()))
      md += std::string("\n## The symbolic sweeps and the neural rows\n\n![Acc and H-SPL frontier](frontier.png)\n\n") +
            (plots[0][0][0].x.empty() ? "" : "![threshold sweep](sweep_threshold.png) ") +
            (plots[0][1][0].x.empty() ? "" : "![custom-cost sweep](sweep_custom_cost.png)") + "\n\n";
    if (tp::cli::write_plan_pictures(out, ev.test, methods, pictures, &md, &d) != TP_OK) return tp::cli::failure(kCmd, d.text);
    const std::string js = report.dump(1) + "\n";
    if (tp::write_file_atomically(out + "/report.md", md.data(), md.size(), &d) != TP_OK ||
        tp::write_file_atomically(out + "/report.json", js.data(), js.size(), &d) != TP_OK)
      return tp::cli::failure(kCmd, d.text);
    const char* titles[2] = {"threshold Dijkstra on E (test, 95% CI)", "custom cost D - lambda log E (test, 95% CI)"};
    const char* pngs[2] = {"/sweep_threshold.png", "/sweep_custom_cost.png"};
    const char* axes[2] = {"tau", "lambda"};
    for (int k = 0; k < 2; ++k)
      if (baselines && !plots[0][k][0].x.empty() &&
          tp::viz::plot_lines(out + pngs[k], titles[k], axes[k], {plots[0][k][0], plots[0][k][1]}, &d) != TP_OK)
        return tp::cli::failure(kCmd, d.text);
    // the frontier: each sweep as a curve through its settings, each neural file as a point
    std::vector<PlotSeries> frontier;
    const char* names[2][2] = {{"threshold (tau sweep)", "custom cost (lambda sweep)"},
                               {"threshold on E' (tau sweep)", "custom cost on E' (lambda sweep)"}};
    for (int map = 0; map < 2; ++map)
      for (int k = 0; k < 2; ++k) {
        if (!baselines || plots[map][k][0].x.empty()) continue;
        PlotSeries c;
        c.label = names[map][k];
        c.x = plots[map][k][0].y;
        c.y = plots[map][k][1].y;
        c.lo = plots[map][k][1].lo;
        c.hi = plots[map][k][1].hi;
        frontier.push_back(c);
      }
    frontier.insert(frontier.end(), points.begin(), points.end());
    if (frontier.size() > points.size() &&
        tp::viz::plot_lines(out + "/frontier.png", "test H-SPL (y, 95% CI) against test Acc (x)", "test Acc", frontier,
                            &d) != TP_OK)
      return tp::cli::failure(kCmd, d.text);
  }
  if (args.has("json"))
    std::printf("%s\n", report.dump().c_str());
  else
    std::printf("%s", md.c_str());
  return 0;
}

tp::cli::Registration reg{"eval-planner", "Acc / PAcc_k / H-SPL of a planner and the symbolic baselines, with CIs",
                          run_eval_planner};

}  // namespace
