// topoplan eval-planner: Acc, PAcc_k and H-SPL (src/train/planner_metrics.h) of the neural
// planner (the runtime's PlannerGnn on a .tpw) and of the symbolic baselines on the uncertain
// graph E: Dijkstra on {E >= tau} and Dijkstra with cost D - lambda log E (eq. 8). Baseline
// hyper-parameters are chosen on the validation split (highest Acc, ties to H-SPL) and reported on
// the evaluation split, with the full sweep; 95 % bootstrap intervals resample graphs.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "data/graph.h"
#include "topoplan/map/symbolic_planners.h"
#include "topoplan/models/planner_gnn.h"
#include "train/planner_metrics.h"
#include "train/plot.h"
#include "train/synthetic_graphs.h"

namespace {

using namespace tp::train;

struct Method {
  std::string name;
  std::string param;  // "tau=0.5"
  double value = 0.0;
  tp::train::SetScores val, test;
};

int argmax_row(const float* row, int n) {
  int best = 0;
  for (int j = 1; j < n; ++j)
    if (row[j] > row[best]) best = j;
  return best;
}

// Scores of a symbolic planner on every graph of a split.
std::vector<GraphScores> score_symbolic(const std::vector<PlanGraph>& graphs, const tp::PlanParams& params,
                                        int capacity, bool* ok, std::string* err) {
  std::vector<GraphScores> out(graphs.size());
  tp::PlanScratch scratch(capacity);
  std::vector<int> pred, next;
  std::vector<float> cost;
  for (std::size_t g = 0; g < graphs.size(); ++g) {
    const PlanGraph& pg = graphs[g];
    const int n = pg.graph.n;
    if (scratch.capacity() < n) scratch.resize(n);
    pred.assign(std::size_t(n) * n, -1);
    next.resize(std::size_t(n));
    cost.resize(std::size_t(n));
    tp::GraphView view;
    view.n = n;
    view.stride = n;
    view.probabilities = pg.graph.edge_probabilities.data();
    view.distances = pg.dist.data();
    for (int t = 0; t < n; ++t) {
      tp::ErrorDetail d;
      if (tp::plan_symbolic(view, t, params, scratch, next.data(), cost.data(), &d) != TP_OK) {
        *ok = false;
        *err = d.text;
        return out;
      }
      std::copy(next.begin(), next.end(), pred.begin() + std::ptrdiff_t(t) * n);
    }
    out[g] = score_graph(pg.truth, pred.data(), capacity);
  }
  return out;
}

// Scores of the neural planner (runtime forward, every target), split over `threads`.
bool score_neural(const tp::PlannerGnn& gnn, const std::vector<PlanGraph>& graphs, int threads,
                  std::vector<GraphScores>* out, std::string* err) {
  out->assign(graphs.size(), GraphScores{});
  const tp::PlannerConfig& c = gnn.config();
  const bool gt_input = c.input_adjacency && !c.input_probabilities;
  std::vector<std::string> errors(static_cast<std::size_t>(threads));
  auto work = [&](int w) {
    std::unique_ptr<tp::PlannerState> state;
    tp::ExecOptions opt;
    tp::ErrorDetail d;
    if (tp::PlannerState::create(gnn, opt, &state, &d) != TP_OK) {
      errors[std::size_t(w)] = d.text;
      return;
    }
    std::vector<float> probs, logits;
    std::vector<int> pred;
    for (std::size_t g = std::size_t(w); g < graphs.size(); g += std::size_t(threads)) {
      const PlanGraph& pg = graphs[g];
      const int n = pg.graph.n;
      probs.resize(std::size_t(n) * n);
      logits.resize(std::size_t(n) * n);
      pred.assign(std::size_t(n) * n, -1);
      for (int t = 0; t < n; ++t) {
        tp::PlannerInput in;
        in.num_nodes = n;
        in.distances = pg.dist.data();
        in.target = t;
        if (gt_input)
          in.adjacency = pg.truth.adj.data();
        else
          in.probabilities = pg.graph.edge_probabilities.data();  // mod-drop models: a = 0 at deployment
        if (gnn.forward(in, *state, probs.data(), logits.data(), &d) != TP_OK) {
          errors[std::size_t(w)] = d.text;
          return;
        }
        for (int i = 0; i < n; ++i) pred[std::size_t(t) * n + i] = argmax_row(logits.data() + std::size_t(i) * n, n);
      }
      (*out)[g] = score_graph(pg.truth, pred.data(), c.N);
    }
  };
  std::vector<std::thread> pool;
  for (int w = 1; w < threads; ++w) pool.emplace_back(work, w);
  work(0);
  for (auto& t : pool) t.join();
  for (auto& e : errors)
    if (!e.empty()) {
      *err = e;
      return false;
    }
  return true;
}

nlohmann::json interval_json(const Interval& i) { return {{"mean", i.mean}, {"lo", i.lo}, {"hi", i.hi}}; }

nlohmann::json scores_json(const SetScores& s) {
  nlohmann::json j = {{"graphs", s.graphs}, {"acc", interval_json(s.acc)}, {"hspl", interval_json(s.hspl)},
                      {"success", interval_json(s.success)}};
  for (int k = kPaccMin; k <= kPaccMax; ++k) j["pacc" + std::to_string(k)] = interval_json(s.pacc[k]);
  return j;
}

std::string fmt_ci(const Interval& i) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.3f [%.3f, %.3f]", i.mean, i.lo, i.hi);
  return buf;
}

bool load(const std::string& path, int limit, std::vector<PlanGraph>* out, std::string* err) {
  std::vector<tp::data::Graph> g;
  tp::ErrorDetail d;
  if (tp::data::read_graphs(path, &g, &d) != TP_OK) {
    *err = d.text;
    return false;
  }
  for (const auto& x : g)
    if (!x.has_ground_truth()) {
      *err = path + ": graph '" + x.name + "' has no ground_truth_adjacency (needed for the metrics)";
      return false;
    }
  if (limit >= 0 && int(g.size()) > limit) g.resize(std::size_t(limit));
  *out = prepare_graphs(std::move(g));
  return true;
}

std::vector<double> parse_list(const std::string& s) {
  std::vector<double> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) v.push_back(std::atof(item.c_str()));
  return v;
}

int run_eval_planner(const std::vector<std::string>& argv) {
  const char* cmd = "eval-planner";
  tp::cli::Args args(argv, {"json", "help", "no-baselines"});
  const std::vector<std::string> known = {"graphs", "weights", "split",  "val-split",  "thresholds", "lambdas",
                                          "resamples", "out",  "json",   "help",       "max-graphs", "threads",
                                          "no-baselines", "seed"};
  if (args.has("help")) {
    std::printf(
        "usage: topoplan eval-planner --graphs DIR [--weights F.tpw] [--split test] [--val-split val]\n"
        "         [--thresholds 0.1,...,0.9] [--lambdas 0.05,...,64] [--resamples 1000] [--max-graphs G]\n"
        "         [--threads 2] [--no-baselines] [--out REPORTDIR] [--json]\n"
        "Metrics: Acc, PAcc_2..6, H-SPL (graph level, 95 %% bootstrap CIs over graphs). Symbolic\n"
        "baselines on E pick tau / lambda on the val split by Acc; the full sweep is reported.\n"
        "--out writes REPORTDIR/report.md, sweep_threshold.png, sweep_custom_cost.png.\n");
    return 0;
  }
  const auto unknown = args.unknown(known);
  if (!unknown.empty()) return tp::cli::usage_error(cmd, "unknown option --" + unknown[0]);
  const std::string dir = args.get("graphs"), weights = args.get("weights"), out = args.get("out");
  if (dir.empty()) return tp::cli::usage_error(cmd, "--graphs DIR is required");
  const std::string split = args.get("split", "test"), vsplit = args.get("val-split", "val");
  const int resamples = int(args.get_int("resamples", 1000));
  const int max_graphs = int(args.get_int("max-graphs", -1));
  const int threads = int(args.get_int("threads", 2));
  const uint64_t seed = uint64_t(args.get_int("seed", 1));
  std::vector<double> taus = parse_list(args.get("thresholds", "0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8,0.9"));
  std::vector<double> lambdas = parse_list(args.get("lambdas", "0.05,0.1,0.25,0.5,1,2,4,8,16,32,64"));
  if (!args.ok()) return tp::cli::usage_error(cmd, args.error());
  if (threads < 1 || threads > 64 || resamples < 0) return tp::cli::usage_error(cmd, "--threads 1..64, --resamples >= 0");
  for (double t : taus)
    if (!(t >= 0 && t <= 1)) return tp::cli::usage_error(cmd, "--thresholds must be in [0, 1]");
  for (double l : lambdas)
    if (!(l >= 0) || !std::isfinite(l)) return tp::cli::usage_error(cmd, "--lambdas must be finite and >= 0");
  const bool baselines = !args.has("no-baselines");

  std::vector<PlanGraph> test, val;
  std::string err;
  const std::string tpath = std::filesystem::is_directory(dir) ? dir + "/" + split + ".tpg" : dir;
  if (!load(tpath, max_graphs, &test, &err)) return tp::cli::failure(cmd, err);
  if (baselines && std::filesystem::exists(dir + "/" + vsplit + ".tpg")) {
    if (!load(dir + "/" + vsplit + ".tpg", max_graphs, &val, &err)) return tp::cli::failure(cmd, err);
  }
  int capacity = 32;
  std::vector<Method> methods;
  nlohmann::json report = {{"graphs", dir}, {"split", split}, {"test_graphs", test.size()}, {"val_graphs", val.size()},
                           {"resamples", resamples}};

  // neural planner
  if (!weights.empty()) {
    tp::WeightFile file;
    tp::ErrorDetail d;
    if (tp::WeightFile::open(weights.c_str(), &file, &d) != TP_OK) return tp::cli::failure(cmd, d.text);
    std::unique_ptr<tp::PlannerGnn> gnn;
    if (tp::PlannerGnn::load(file, &gnn, &d) != TP_OK) return tp::cli::failure(cmd, d.text);
    if (gnn->config().use_visual) return tp::cli::failure(cmd, "these graphs have no features; the planner needs them");
    capacity = gnn->config().N;
    for (const auto& g : test)
      if (g.graph.n > capacity) return tp::cli::failure(cmd, "a graph has more nodes than the planner's N");
    std::vector<GraphScores> s;
    tp::cli::Progress progress("eval-planner (neural)", 1, "sets");
    if (!score_neural(*gnn, test, threads, &s, &err)) return tp::cli::failure(cmd, err);
    progress.finish();
    Method m;
    m.name = std::string("neural (") + (gnn->config().input_adjacency && !gnn->config().input_probabilities ? "GT adjacency input" : "E input") + ")";
    m.test = aggregate_scores(s, resamples, seed);
    methods.push_back(m);
    report["weights"] = weights;
  }
  // oracle: Dijkstra on E* (sanity: 1.0 / 1.0)
  {
    std::vector<GraphScores> s;
    for (const auto& g : test) s.push_back(score_graph(g.truth, g.truth.next.data(), capacity));
    Method m;
    m.name = "Dijkstra on E* (oracle)";
    m.test = aggregate_scores(s, resamples, seed);
    methods.push_back(m);
  }
  nlohmann::json sweeps = nlohmann::json::object();
  PlotSeries sweep_plots[2][2];  // [planner][acc, hspl]
  if (baselines) {
    const int64_t total = int64_t(taus.size() + lambdas.size());
    tp::cli::Progress progress("eval-planner (baselines)", total, "settings");
    int64_t done = 0;
    for (int which = 0; which < 2; ++which) {
      const std::vector<double>& grid = which == 0 ? taus : lambdas;
      Method best;
      double best_key = -1, best_key2 = -1;
      nlohmann::json sweep = nlohmann::json::array();
      sweep_plots[which][0].label = "test Acc";
      sweep_plots[which][1].label = "test H-SPL";
      for (double v : grid) {
        tp::PlanParams p;
        p.planner = which == 0 ? tp::SymbolicPlanner::Threshold : tp::SymbolicPlanner::CustomCost;
        p.threshold = float(v);
        p.lambda = float(v);
        bool ok = true;
        Method m;
        m.name = which == 0 ? "threshold Dijkstra on E" : "custom cost D - lambda log E";
        m.value = v;
        char buf[32];
        std::snprintf(buf, sizeof(buf), which == 0 ? "tau=%g" : "lambda=%g", v);
        m.param = buf;
        const auto ts = score_symbolic(test, p, capacity, &ok, &err);
        if (!ok) return tp::cli::failure(cmd, err);
        m.test = aggregate_scores(ts, resamples, seed);
        if (!val.empty()) {
          const auto vs = score_symbolic(val, p, capacity, &ok, &err);
          if (!ok) return tp::cli::failure(cmd, err);
          m.val = aggregate_scores(vs, 0);
        }
        const double key = val.empty() ? m.test.acc.mean : m.val.acc.mean;
        const double key2 = val.empty() ? m.test.hspl.mean : m.val.hspl.mean;
        if (key > best_key || (key == best_key && key2 > best_key2)) {
          best_key = key;
          best_key2 = key2;
          best = m;
        }
        sweep.push_back({{"value", v}, {"val", scores_json(m.val)}, {"test", scores_json(m.test)}});
        sweep_plots[which][0].x.push_back(v);
        sweep_plots[which][0].y.push_back(m.test.acc.mean);
        sweep_plots[which][0].lo.push_back(m.test.acc.lo);
        sweep_plots[which][0].hi.push_back(m.test.acc.hi);
        sweep_plots[which][1].x.push_back(v);
        sweep_plots[which][1].y.push_back(m.test.hspl.mean);
        sweep_plots[which][1].lo.push_back(m.test.hspl.lo);
        sweep_plots[which][1].hi.push_back(m.test.hspl.hi);
        progress.update(++done);
      }
      if (!grid.empty()) {
        best.name += val.empty() ? " (chosen on the evaluation split: no val split)" : " (chosen on val)";
        methods.push_back(best);
      }
      sweeps[which == 0 ? "threshold" : "custom_cost"] = sweep;
    }
    progress.finish();
  }

  // table
  std::ostringstream md;
  md << "| method | setting | Acc | PAcc_2 | PAcc_3 | PAcc_4 | PAcc_5 | PAcc_6+ | H-SPL |\n";
  md << "|---|---|---|---|---|---|---|---|---|\n";
  nlohmann::json mj = nlohmann::json::array();
  for (const Method& m : methods) {
    md << "| " << m.name << " | " << (m.param.empty() ? "-" : m.param) << " | " << fmt_ci(m.test.acc);
    for (int k = kPaccMin; k <= kPaccMax; ++k) {
      char buf[16];
      std::snprintf(buf, sizeof(buf), "%.3f", m.test.pacc[k].mean);
      md << " | " << buf;
    }
    md << " | " << fmt_ci(m.test.hspl) << " |\n";
    mj.push_back({{"method", m.name}, {"setting", m.param}, {"test", scores_json(m.test)}});
  }
  md << "\n" << test.size() << " graphs (" << split << "), 95 % bootstrap intervals over graphs (" << resamples
     << " resamples); PAcc_k columns are means.\n";
  if (baselines) {
    md << "\nSweeps (test split; the chosen setting maximises val Acc):\n\n| planner | setting | val Acc | test Acc | test H-SPL |\n|---|---|---|---|---|\n";
    for (const char* key : {"threshold", "custom_cost"})
      for (const auto& row : sweeps[key]) {
        char buf[160];
        std::snprintf(buf, sizeof(buf), "| %s | %g | %.3f | %.3f | %.3f |\n", key, row["value"].get<double>(),
                      row["val"]["acc"]["mean"].get<double>(), row["test"]["acc"]["mean"].get<double>(),
                      row["test"]["hspl"]["mean"].get<double>());
        md << buf;
      }
  }
  report["methods"] = mj;
  report["sweeps"] = sweeps;
  if (!out.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(out, ec);
    const std::string text = md.str();
    tp::ErrorDetail d;
    if (tp::write_file_atomically(out + "/report.md", text.data(), text.size(), &d) != TP_OK)
      return tp::cli::failure(cmd, d.text);
    const std::string js = report.dump(1) + "\n";
    tp::write_file_atomically(out + "/report.json", js.data(), js.size(), &d);
    if (baselines) {
      if (!taus.empty())
        plot_lines(out + "/sweep_threshold.png", "threshold Dijkstra on E (test, 95% CI)", "tau",
                   {sweep_plots[0][0], sweep_plots[0][1]}, &d);
      if (!lambdas.empty())
        plot_lines(out + "/sweep_custom_cost.png", "custom cost D - lambda log E (test, 95% CI)", "lambda",
                   {sweep_plots[1][0], sweep_plots[1][1]}, &d);
    }
  }
  if (args.has("json"))
    std::printf("%s\n", report.dump().c_str());
  else
    std::printf("%s", md.str().c_str());
  return 0;
}

tp::cli::Registration reg{"eval-planner", "Acc / PAcc_k / H-SPL of a planner and the symbolic baselines, with CIs",
                          run_eval_planner};

}  // namespace
