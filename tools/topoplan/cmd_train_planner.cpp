// topoplan train-planner: supervised training of the planner GNN on graph sets (the paper's
// recipe, src/train/planner_trainer.h), resumable, with a progress bar, a JSONL metrics log,
// PNG curves and .tpw exports of the best (val PAcc_2) and the last weights.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "training_job.h"
#include "data/directories.h"
#include "dist/communicator.h"
#include "topoplan/core/file_io.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/planner_gnn.h"
#include "train/planner_graph_set.h"
#include "train/planner_trainer.h"
#include "train/planner_warm_start.h"
#include "viz/plot.h"

namespace {

using namespace tp::train;

// loss.png and val.png from the metrics rows so far (drawn by topoplan_viz: the trainer has no
// picture code); a plot that cannot be written does not stop the run
void rewrite_curves(const std::string& dir, const std::vector<nlohmann::json>& rows) {
  using tp::viz::PlotSeries;
  PlotSeries loss{"train loss", {}, {}, {}, {}}, acc{"val Acc", {}, {}, {}, {}}, p2{"val PAcc_2", {}, {}, {}, {}},
      hspl{"val H-SPL", {}, {}, {}, {}};
  for (const auto& r : rows) {
    const double e = r["epoch"].get<double>();
    loss.x.push_back(e);
    loss.y.push_back(r["train_loss"].get<double>());
    if (r.contains("val_acc")) {
      acc.x.push_back(e);
      acc.y.push_back(r["val_acc"].get<double>());
      p2.x.push_back(e);
      p2.y.push_back(r["val_pacc2"].get<double>());
      hspl.x.push_back(e);
      hspl.y.push_back(r["val_hspl"].get<double>());
    }
  }
  tp::ErrorDetail d;
  tp::viz::plot_lines(dir + "/loss.png", "training loss (weighted CE)", "epoch", {loss}, &d);
  if (!acc.x.empty()) tp::viz::plot_lines(dir + "/val.png", "validation", "epoch", {acc, p2, hspl}, &d);
}

int run_train_planner(const std::vector<std::string>& argv) {
  const char* cmd = "train-planner";
  tp::cli::Args args(argv, {"json", "help", "resume", "carry-off", "pair-inputs", "symbolic-inputs", "edge-calibration"});
  const std::vector<std::string> known = {
      "graphs", "out",     "config",   "input",      "aggregation", "epochs",        "batch",     "lr",
      "wd",     "clip",    "lr-step",  "lr-gamma",   "threads",     "seed",          "max-train", "max-val",
      "resume", "json",    "help",     "checkpoint-every",          "time-limit-min", "amsgrad",  "taper",
      "steps",  "width",   "carry-off", "pair-inputs", "symbolic-inputs", "edge-calibration", "node-weights", "weight-clip", "detour-temperature", "certain-map-share", "precision", "gemm", "init", "kill-rank-at", "hang-rank-at", "rank-timeout-min"};
  if (args.has("help")) {
    std::printf(
        "usage: topoplan train-planner --graphs DIR --out RUNDIR [--config embedded|paper]\n"
        "         [--input gt|probs|moddrop] [--aggregation gru|sum|mean] [--epochs 500] [--batch 32]\n"
        "         [--lr 1e-3] [--wd 1e-4] [--clip 2] [--lr-step 120] [--lr-gamma 0.1] [--amsgrad 0|1]\n"
        "         [--taper 0.5] [--threads 2] [--seed 1] [--max-train G] [--max-val V] [--steps k]\n"
        "         [--width W] [--carry-off] [--pair-inputs] [--symbolic-inputs] [--edge-calibration]\n"
        "         [--node-weights hop|uniform] [--weight-clip 1000] [--detour-temperature T]\n"
        "         [--certain-map-share P]\n"
        "         [--precision fp32|bf16] [--gemm eigen|dnnl]\n"
        "         [--checkpoint-every S] [--time-limit-min M] [--resume] [--init F.tpw] [--json]\n"
        "Reads DIR/train.tpg and DIR/val.tpg. Writes RUNDIR/checkpoint.safetensors, metrics.jsonl,\n"
        "loss.png, val.png, best.tpw (model selection on val PAcc_2), last.tpw and run.json.\n"
        "--time-limit-min stops cleanly at a checkpoint; --resume continues it exactly (with the same\n"
        "options and --threads) from checkpoint.safetensors, or from checkpoint.prev.safetensors (the one\n"
        "before) when the newest is damaged; without a checkpoint it starts from the beginning.\n"
        "--init F.tpw starts from a planner file (warm start): the same architecture, and the inputs x_i\n"
        "holds may differ (--input, visual features): a ground-truth model can start a mod-drop or\n"
        "probability run, the columns of inputs it lacks starting at zero.\n"
        "--pair-inputs: the variant beyond the paper whose messages also read the pair's own e_ij, a_ij\n"
        "and d_ij (PlannerConfig::pair_inputs; float only, the int8 planner refuses it).\n"
        "--symbolic-inputs: the variant beyond the paper whose x_i also holds the costs and next hops of\n"
        "eight symbolic planners on e (threshold 0.3..0.9, custom cost 1..64; PlannerConfig::\n"
        "symbolic_inputs); it needs --input probs or moddrop.\n"
        "--edge-calibration: the variant beyond the paper whose e (and symbolic planners) read E\n"
        "calibrated in its graph's context (PlannerConfig::edge_calibration): a logistic model of 23\n"
        "features of each pair (both directions of E, distance steps, the nodes on the segment between\n"
        "them), fitted on the training graphs' E* before the first step (unless --init brings one) and\n"
        "then frozen; it needs --input probs or moddrop.\n"
        "--detour-temperature T: a training target beyond the paper: instead of the one-hot true next\n"
        "hop, soft targets over every true edge toward the target, q(v) ~ exp(-detour_v / (T c_i)),\n"
        "detour_v = d_iv + c_v - c_i on E*, c_i the cost to go; 0 (the default): the one-hot hop.\n"
        "--certain-map-share P (in [0, 1], a model that reads e): that share of the examples, drawn per\n"
        "example, sees the certain map e = E* in place of E, so one model also learns the ground-truth\n"
        "case of Table 2b (eval-planner --certain-map scores it); 0 (the default): E always.\n"
        "Matrix products of the training step: --gemm eigen (fp32, the default), --gemm dnnl (fp32 on\n"
        "oneDNN), --precision bf16 (bf16 inputs, fp32 sums and master weights; AMX where present).\n"
        "Under mpirun -np P (docs/scale-out.md): data parallel, --threads per rank; P ranks x T threads\n"
        "give the weights of one process with P*T threads, bit for bit; rank 0 writes every file.\n"
        "--rank-timeout-min M: a rank waiting M minutes for the others ends the job (a hung rank).\n"
        "--kill-rank-at R:S, --hang-rank-at R:S (tests): rank R kills itself (SIGKILL) or stops (SIGSTOP)\n"
        "after step S, as a lost or a hung machine would.\n");
    return 0;
  }
  const auto unknown = args.unknown(known);
  if (!unknown.empty()) return tp::cli::usage_error(cmd, "unknown option --" + unknown[0]);
  const std::string gdir = args.get("graphs"), out = args.get("out");
  if (gdir.empty() || out.empty()) return tp::cli::usage_error(cmd, "--graphs DIR and --out RUNDIR are required");

  PlannerTrainOptions o;
  const std::string cfg_name = args.get("config", "embedded");
  if (!tp::PlannerConfig::named(cfg_name.c_str(), &o.config)) return tp::cli::usage_error(cmd, "--config embedded|paper");
  if (!parse_input_mode(args.get("input", "gt"), &o.mode)) return tp::cli::usage_error(cmd, "--input gt|probs|moddrop");
  const std::string agg = args.get("aggregation", "gru");
  if (agg == "gru") o.config.aggregation = tp::Aggregation::Gru;
  else if (agg == "sum") o.config.aggregation = tp::Aggregation::Sum;
  else if (agg == "mean") o.config.aggregation = tp::Aggregation::Mean;
  else return tp::cli::usage_error(cmd, "--aggregation gru|sum|mean");
  o.epochs = args.get_int32("epochs", 500);
  o.batch = args.get_int32("batch", 32);
  o.adam.lr = float(args.get_double("lr", 1e-3));
  o.lr.base = o.adam.lr;
  o.adam.weight_decay = float(args.get_double("wd", 1e-4));
  o.adam.amsgrad = args.get_int("amsgrad", 0) != 0;
  o.clip = float(args.get_double("clip", 2.0));
  o.lr.step_size = args.get_int32("lr-step", 120);
  o.lr.gamma = float(args.get_double("lr-gamma", 0.1));
  o.moddrop_taper_fraction = float(args.get_double("taper", 0.5));
  const std::string node_weights = args.get("node-weights", "hop");
  if (node_weights != "hop" && node_weights != "uniform") return tp::cli::usage_error(cmd, "--node-weights hop|uniform");
  o.hop_balanced_weights = node_weights == "hop";
  o.weight_clip = float(args.get_double("weight-clip", 1000.0));
  o.detour_temperature = float(args.get_double("detour-temperature", 0.0));
  o.certain_map_share = float(args.get_double("certain-map-share", 0.0));
  const std::string precision = args.get("precision", "fp32");
  if (precision != "fp32" && precision != "bf16") return tp::cli::usage_error(cmd, "--precision fp32|bf16");
  o.matmul_precision = precision == "bf16" ? tp::GemmPrecision::Bf16 : tp::GemmPrecision::F32;
  const std::string gemm = args.get("gemm", "eigen");
  if (gemm != "eigen" && gemm != "dnnl") return tp::cli::usage_error(cmd, "--gemm eigen|dnnl");
  o.matmul_backend = gemm == "dnnl" ? tp::GemmBackend::Dnnl : tp::GemmBackend::Eigen;
  bool bf16_native = false;
  if (o.matmul_precision == tp::GemmPrecision::Bf16) {
    tp::GemmContext probe(tp::GemmBackend::Dnnl);
    bf16_native = probe.bf16_native();
    if (!bf16_native)
      std::fprintf(stderr,
                   "topoplan train-planner: no native bf16 products here (needs oneDNN and AMX or AVX512-BF16): "
                   "bf16 is emulated (same rounding, fp32 products, slower)\n");
  }
  o.threads = args.get_int32("threads", 2);
  o.seed = uint64_t(args.get_int("seed", 1));
  o.checkpoint_every_steps = args.get_int32("checkpoint-every", 200);
  const int max_train = args.get_int32("max-train", -1), max_val = args.get_int32("max-val", -1);
  const double limit_min = args.get_double("time-limit-min", 0.0);
  const int steps = args.get_int32("steps", o.config.steps);
  const int width = args.get_int32("width", 0);
  tp::cli::RankFault fault;
  std::string fault_error;
  if (!tp::cli::rank_fault_from_flags(args, "a step", &fault, &fault_error)) return tp::cli::usage_error(cmd, fault_error);
  const double rank_timeout_min = args.get_double("rank-timeout-min", 0.0);
  if (!args.ok()) return tp::cli::usage_error(cmd, args.error());
  if (o.epochs < 1 || o.batch < 1 || o.threads < 1 || o.threads > 64 || !(o.adam.lr > 0) || steps < 1 || width < 0 ||
      !(o.weight_clip > 0))
    return tp::cli::usage_error(cmd, "--epochs, --batch, --threads (<= 64), --lr, --steps and --weight-clip must be positive");
  if (!(o.detour_temperature >= 0.f) || !std::isfinite(o.detour_temperature))
    return tp::cli::usage_error(cmd, "--detour-temperature must be 0 (the one-hot next hop) or positive");
  if (!(o.certain_map_share >= 0.f && o.certain_map_share <= 1.f))
    return tp::cli::usage_error(cmd, "--certain-map-share must be in [0, 1]");
  if (o.certain_map_share > 0.f && o.mode == tp::train::PlannerInputMode::Adjacency)
    return tp::cli::usage_error(cmd, "--certain-map-share needs --input probs or moddrop (it replaces e by E*)");
  o.config.steps = steps;
  if (width > 0) o.config.M = o.config.H = o.config.R = width;
  if (args.has("carry-off")) o.config.carry_hidden = false;
  if (args.has("pair-inputs")) o.config.pair_inputs = true;
  if (args.has("symbolic-inputs")) {
    if (o.mode == tp::train::PlannerInputMode::Adjacency)
      return tp::cli::usage_error(cmd, "--symbolic-inputs needs --input probs or moddrop (the symbolic planners search on e)");
    o.config.symbolic_inputs = true;
  }
  if (args.has("edge-calibration")) {
    if (o.mode == tp::train::PlannerInputMode::Adjacency)
      return tp::cli::usage_error(cmd, "--edge-calibration needs --input probs or moddrop (it calibrates e)");
    o.config.edge_calibration = true;
  }
  if (!(rank_timeout_min >= 0)) return tp::cli::usage_error(cmd, "--rank-timeout-min must be >= 0");
  if (o.config.aggregation != tp::Aggregation::Gru && o.config.M != o.config.H)
    return tp::cli::usage_error(cmd, "sum/mean aggregation needs M == H");

  // the ranks of the job (one: the single process); a failure on one rank ends them all
  std::unique_ptr<tp::dist::Communicator> world;
  if (const int rc = tp::cli::open_job_world(cmd, rank_timeout_min, &world); rc != 0) return rc;
  const bool rank0 = world->rank() == 0;
  auto failure = [&](const std::string& message) { return tp::cli::job_failure(*world, cmd, message); };
  o.comm = world.get();

  // every graph checked before anything is written: ground truth, at most N nodes, one K
  std::vector<PlanGraph> train, val;
  PlannerGraphRequirements needs;
  needs.max_nodes = o.config.N;
  tp::ErrorDetail load_error;
  if (load_planner_graph_set(gdir + "/train.tpg", max_train, needs, &train, &load_error) != TP_OK)
    return failure(load_error.text);
  if (train.empty()) return failure("no training graphs in " + gdir);
  needs.feature_dim = train[0].graph.feature_dim;
  if (load_planner_graph_set(gdir + "/val.tpg", max_val, needs, &val, &load_error) != TP_OK)
    return failure(load_error.text);
  // synthetic graphs carry no visual features: train the "w/o visual" variant then
  o.config.use_visual = train[0].graph.has_features();
  if (o.config.use_visual) o.config.K = train[0].graph.feature_dim;

  if (tp::data::make_directories(out, &load_error) != TP_OK) return failure(load_error.text);
  o.checkpoint_path = out + "/checkpoint.safetensors";
  const double t0 = tp::cli::now_seconds();
  if (limit_min > 0) o.should_stop = [&]() { return tp::cli::now_seconds() - t0 > limit_min * 60.0; };

  PlannerTrainer trainer(o, &train, &val);
  // --init: start from a planner file (warm start, also across input modes) instead of the seed's init
  const std::string init = args.get("init");
  bool init_has_calibration = false;
  if (!init.empty() && !(args.has("resume") && std::filesystem::exists(o.checkpoint_path))) {
    tp::WeightFile file;
    tp::ErrorDetail d;
    if (tp::WeightFile::open(init.c_str(), &file, &d) != TP_OK) return failure(init + ": " + d.text);
    const tp::Status st = tp::train::warm_start_planner(file, &trainer.params(), &d);
    if (st == TP_ERR_BAD_HYPERPARAMETER) return tp::cli::usage_error(cmd, init + ": " + d.text);
    if (st != TP_OK) return failure(init + ": " + d.text);
    init_has_calibration = file.find("edge_calibration.weight") != nullptr;
  }
  const std::string metrics_path = out + "/metrics.jsonl";
  std::vector<nlohmann::json> rows;
  double prior_wall = 0.0;
  bool resumed = false;
  std::string start_error;
  if (!tp::cli::start_training_job(cmd, *world, out, o.checkpoint_path, args.has("resume"), trainer,
                                   [](const PlannerTrainer& t) { return t.step(); }, &resumed, &start_error))
    return failure(start_error);
  // the edge calibration, fitted once before the first step (a resumed run has it in its weights)
  nlohmann::json calibration_report;
  if (o.config.edge_calibration && !resumed && !init_has_calibration) {
    const double fit_t0 = tp::cli::now_seconds();
    tp::train::EdgeCalibrationFit fit;
    tp::ErrorDetail d;
    if (rank0) std::fprintf(stderr, "topoplan train-planner: fitting the edge calibration on %zu graphs\n", train.size());
    auto on_iteration = [&](int it, double objective) {
      if (rank0) std::fprintf(stderr, "  Newton iteration %d: objective %.6f\n", it, objective);
    };
    if (trainer.fit_edge_calibration(&fit, &d, on_iteration) != TP_OK) return failure(d.text);
    calibration_report = {{"pairs", fit.pairs},
                          {"positive_share", fit.positive_share},
                          {"loss_default", fit.loss_default},
                          {"loss", fit.loss},
                          {"iterations", fit.iterations},
                          {"converged", fit.converged},
                          {"seconds", tp::cli::now_seconds() - fit_t0}};
    if (rank0)
      std::fprintf(stderr, "topoplan train-planner: edge calibration: log loss %.4f -> %.4f over %lld pairs (%d iterations, %.1f s)\n",
                   fit.loss_default, fit.loss, static_cast<long long>(fit.pairs), fit.iterations,
                   calibration_report["seconds"].get<double>());
  }
  if (resumed && rank0) {
    // keep the log lines of completed epochs only
    std::ifstream in(metrics_path);
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      const auto j = nlohmann::json::parse(line, nullptr, false);
      if (!j.is_discarded() && j.value("epoch", 0) <= trainer.epoch()) rows.push_back(j);
    }
    std::ifstream rj(out + "/run.json");
    if (rj) {
      const auto j = nlohmann::json::parse(rj, nullptr, false);
      if (!j.is_discarded()) {
        prior_wall = j.value("wall_s_total", 0.0);
        // the edge calibration fitted at the run's start
        if (j.contains("edge_calibration_fit")) calibration_report = j["edge_calibration_fit"];
      }
    }
    std::fprintf(stderr, "topoplan train-planner: resumed at step %lld (epoch %d)\n", (long long)trainer.step(),
                 trainer.epoch());
  }
  if (rank0) {
    // the log of the completed epochs, replaced atomically (a resume keeps it if it stops here)
    std::string text;
    for (const auto& r : rows) text += r.dump() + "\n";
    tp::ErrorDetail d;
    if (tp::write_file_atomically(metrics_path, text.data(), text.size(), &d) != TP_OK)
      return failure(d.text);
  }

  nlohmann::json run = {{"command", "topoplan train-planner"},
                        {"args", argv},
                        {"config", cfg_name},
                        {"N", o.config.N},
                        {"M", o.config.M},
                        {"H", o.config.H},
                        {"R", o.config.R},
                        {"gru_layers", o.config.gru_layers},
                        {"steps", o.config.steps},
                        {"use_visual", o.config.use_visual},
                        {"input", input_mode_name(o.mode)},
                        {"aggregation", agg},
                        {"pair_inputs", o.config.pair_inputs},
                        {"symbolic_inputs", o.config.symbolic_inputs},
                        {"edge_calibration", o.config.edge_calibration},
                        {"node_weights", node_weights},
                        {"precision", precision},
                        {"gemm", precision == "bf16" ? std::string("dnnl") : gemm},
                        {"bf16_native", bf16_native},
                        {"weight_clip", o.weight_clip},
                        {"detour_temperature", o.detour_temperature},
                        {"certain_map_share", o.certain_map_share},
                        {"seed", o.seed},
                        {"init", init},
                        {"threads", o.threads},
                        {"ranks", world->size()},
                        {"global_workers", trainer.parallel().global_workers()},
                        {"communicator", world->describe()},
                        {"train_graphs", train.size()},
                        {"val_graphs", val.size()},
                        {"parameters", trainer.params().size()}};
  if (!calibration_report.is_null()) run["edge_calibration_fit"] = calibration_report;
  auto write_run = [&](bool finished) {
    if (!rank0) return;
    run["finished"] = finished;
    run["step"] = trainer.step();
    run["epoch"] = trainer.epoch();
    run["best_epoch"] = trainer.best_epoch();
    run["best_val_pacc2"] = trainer.best_score();
    run["wall_s_total"] = prior_wall + (tp::cli::now_seconds() - t0);
    const std::string text = run.dump(1) + "\n";
    tp::ErrorDetail d;
    tp::write_file_atomically(out + "/run.json", text.data(), text.size(), &d);
  };

  const int64_t total = trainer.steps_per_epoch() * o.epochs;
  const int64_t run_first_step = trainer.step();
  tp::cli::Progress progress("train-planner", total, "steps", trainer.step());
  std::string last_suffix;
  bool io_failed = false;
  std::string io_error;
  auto on_epoch = [&](const EpochRecord& r) {
    if (!rank0) return;  // progress, metrics and curves from rank 0 only
    nlohmann::json j = {{"epoch", r.epoch},       {"step", r.step},         {"train_loss", r.train_loss},
                        {"lr", r.lr},             {"best", r.best},         {"wall_s", r.wall_s},
                        {"graphs_per_s", r.graphs_per_s}};
    if (r.val.graphs > 0) {
      j["val_acc"] = r.val.acc.mean;
      j["val_pacc2"] = r.val.pacc[2].mean;
      j["val_hspl"] = r.val.hspl.mean;
      j["val_success"] = r.val.success.mean;
    }
    rows.push_back(j);
    std::ofstream f(metrics_path, std::ios::app);
    f << j.dump() << "\n";
    rewrite_curves(out, rows);
    tp::ErrorDetail d;
    if (trainer.best().export_tpw(out + "/best.tpw", &d) != TP_OK ||
        trainer.params().export_tpw(out + "/last.tpw", &d) != TP_OK) {
      io_failed = true;
      io_error = d.text;
    }
    write_run(false);
    char buf[160];
    std::snprintf(buf, sizeof(buf), "ep %d loss %.4f val acc %.3f pacc2 %.3f hspl %.3f %.0f g/s", r.epoch,
                  r.train_loss, r.val.acc.mean, r.val.pacc[2].mean, r.val.hspl.mean, r.graphs_per_s);
    last_suffix = buf;
  };
  auto on_step = [&](int64_t step, int64_t) {
    if (rank0) progress.update(step, last_suffix);
    tp::cli::inject_rank_fault(fault, *world, step, cmd);
  };
  tp::ErrorDetail d;
  if (trainer.train(on_epoch, on_step, &d) != TP_OK) return failure(d.text);
  if (io_failed) return failure(io_error);
  // every rank's throughput and share of time in communication, to rank 0's report
  nlohmann::json per_rank;
  std::string gather_error;
  if (!tp::cli::gather_rank_report(trainer.parallel(), "graphs", &per_rank, &gather_error)) return failure(gather_error);
  if (!rank0) return 0;
  progress.finish(last_suffix, trainer.step());
  run["per_rank"] = per_rank;
  run["steps_this_run"] = trainer.step() - run_first_step;
  write_run(trainer.finished());
  if (args.has("json")) {
    std::printf("%s\n", run.dump().c_str());
  } else {
    std::printf("%s at step %lld, epoch %d/%d; best val PAcc_2 %.4f at epoch %d; weights %s/best.tpw\n",
                trainer.finished() ? "finished" : "stopped (resume with --resume)", (long long)trainer.step(),
                trainer.epoch(), o.epochs, trainer.best_score(), trainer.best_epoch(), out.c_str());
  }
  return 0;
}

tp::cli::Registration reg{"train-planner", "train the planner GNN on graph sets (resumable)", run_train_planner,
                          tp::cli::Ranks::Many};

}  // namespace
