// topoplan train-link: the encoder CNN and the f_link head trained on the pairs of a gen-data set
// (src/train/link_trainer.h), resumable, with a progress bar, a JSONL metrics log, PNG curves,
// .tpw exports of the best (val AUC) and last weights, and the evaluation of best.tpw, loaded as
// the runtime loads it, on the test worlds (src/train/link_eval.h).
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "data/directories.h"
#include "dist/communicator.h"
#include "link_report.h"
#include "run_log.h"
#include "training_job.h"
#include "sim/exploration_dataset.h"
#include "train/link_trainer.h"
#include "viz/plot.h"

namespace {

using namespace tp::train;

// loss.png and val.png from the log rows (a plot that cannot be written does not stop the run)
void rewrite_curves(const std::string& dir, const std::vector<nlohmann::json>& rows) {
  using tp::viz::PlotSeries;
  PlotSeries loss{"train loss (BCE)", {}, {}, {}, {}}, vloss{"val loss", {}, {}, {}, {}};
  PlotSeries auc{"val AUC", {}, {}, {}, {}}, acc{"val accuracy", {}, {}, {}, {}}, ece{"val ECE", {}, {}, {}, {}},
      ret{"val retrieval top-1", {}, {}, {}, {}};
  for (const auto& r : rows) {
    const double e = r["epoch"].get<double>();
    loss.x.push_back(e);
    loss.y.push_back(r["train_loss"].get<double>());
    if (!r.contains("val_auc")) continue;
    for (PlotSeries* s : {&vloss, &auc, &acc, &ece, &ret}) s->x.push_back(e);
    vloss.y.push_back(r["val_loss"].get<double>());
    auc.y.push_back(r["val_auc"].get<double>());
    acc.y.push_back(r["val_accuracy"].get<double>());
    ece.y.push_back(r["val_ece"].get<double>());
    ret.y.push_back(r["val_retrieval"].get<double>());
  }
  tp::ErrorDetail d;
  tp::viz::plot_lines(dir + "/loss.png", "f_link training loss", "epoch", vloss.x.empty() ? std::vector<PlotSeries>{loss}
                                                                                           : std::vector<PlotSeries>{loss, vloss}, &d);
  if (!auc.x.empty()) tp::viz::plot_lines(dir + "/val.png", "validation", "epoch", {auc, acc, ece, ret}, &d);
}

int run_train_link(const std::vector<std::string>& argv) {
  const char* cmd = "train-link";
  tp::cli::Args args(argv, {"json", "help", "resume", "no-mirror", "no-test"});
  const std::vector<std::string> known = {"data",    "out",       "config",    "epochs",  "batch",    "lr",
                                          "wd",      "clip",      "lr-step",   "lr-gamma", "threads", "seed",
                                          "max-train", "max-val", "max-test",  "checkpoint-every", "time-limit-min",
                                          "resume",  "no-mirror", "no-test",   "json",    "help",  "rank-timeout-min"};
  if (args.has("help")) {
    std::printf(
        "usage: topoplan train-link --data DIR --out RUNDIR [--config embedded|paper] [--epochs 20]\n"
        "         [--batch 64] [--lr 1e-3] [--wd 0] [--clip 5] [--lr-step E --lr-gamma 0.1] [--no-mirror]\n"
        "         [--threads 2] [--seed 1] [--max-train W] [--max-val W] [--max-test W]\n"
        "         [--checkpoint-every S] [--time-limit-min M] [--resume] [--no-test] [--json]\n"
        "Reads DIR/{train,val,test}.tpx (topoplan gen-data). Writes RUNDIR/checkpoint.safetensors,\n"
        "metrics.jsonl, loss.png, val.png, best.tpw (model selection on val ROC AUC), last.tpw, run.json\n"
        "and RUNDIR/test/{eval.json,reliability.png,roc.png} (best.tpw on the test worlds).\n"
        "--time-limit-min stops cleanly at a checkpoint; --resume continues it exactly.\n"
        "Under mpirun -np P (docs/scale-out.md): data parallel, --threads per rank; P ranks x T threads\n"
        "give the weights of one process with P*T threads, bit for bit; rank 0 writes every file;\n"
        "--rank-timeout-min M: a rank waiting M minutes for the others ends the job (a hung rank).\n");
    return 0;
  }
  const auto unknown = args.unknown(known);
  if (!unknown.empty()) return tp::cli::usage_error(cmd, "unknown option --" + unknown[0]);
  const std::string dir = args.get("data"), out = args.get("out");
  if (dir.empty() || out.empty()) return tp::cli::usage_error(cmd, "--data DIR and --out RUNDIR are required");
  LinkTrainOptions o;
  const std::string cfg_name = args.get("config", "embedded");
  if (!tp::LinkConfig::named(cfg_name.c_str(), &o.config)) return tp::cli::usage_error(cmd, "--config embedded|paper");
  o.epochs = int(args.get_int("epochs", o.epochs));
  o.batch = int(args.get_int("batch", o.batch));
  o.adam.lr = float(args.get_double("lr", o.adam.lr));
  o.lr.base = o.adam.lr;
  o.adam.weight_decay = float(args.get_double("wd", 0.0));
  o.clip = float(args.get_double("clip", o.clip));
  o.lr.step_size = int(args.get_int("lr-step", o.lr.step_size));
  o.lr.gamma = float(args.get_double("lr-gamma", args.has("lr-step") ? 0.1 : 1.0));
  o.mirror = !args.has("no-mirror");
  o.threads = int(args.get_int("threads", 2));
  o.seed = uint64_t(args.get_int("seed", 1));
  o.checkpoint_every_steps = int(args.get_int("checkpoint-every", 500));
  const int max_train = int(args.get_int("max-train", -1)), max_val = int(args.get_int("max-val", -1)),
            max_test = int(args.get_int("max-test", -1));
  const double limit_min = args.get_double("time-limit-min", 0.0);
  const double rank_timeout_min = args.get_double("rank-timeout-min", 0.0);
  if (!args.ok()) return tp::cli::usage_error(cmd, args.error());
  if (o.epochs < 1 || o.batch < 1 || o.threads < 1 || o.threads > 64 || !(o.adam.lr > 0) || !(o.clip > 0) ||
      o.lr.step_size < 1)
    return tp::cli::usage_error(cmd, "--epochs, --batch, --threads (<= 64), --lr, --clip and --lr-step must be positive");
  if (!(rank_timeout_min >= 0)) return tp::cli::usage_error(cmd, "--rank-timeout-min must be >= 0");

  // the ranks of the job (one: the single process); a failure on one rank ends them all
  std::unique_ptr<tp::dist::Communicator> world;
  if (const int rc = tp::cli::open_job_world(cmd, rank_timeout_min, &world); rc != 0) return rc;
  const bool rank0 = world->rank() == 0;
  auto failure = [&](const std::string& message) { return tp::cli::job_failure(*world, cmd, message); };
  o.comm = world.get();
  tp::ErrorDetail d;

  // the data, every file checked before anything is written
  LinkSplit train, val;
  if (load_link_split(tp::sim::split_path(dir, 0), max_train, o.config, &train, &d) != TP_OK ||
      load_link_split(tp::sim::split_path(dir, 1), max_val, o.config, &val, &d) != TP_OK)
    return failure(d.text);
  if (train.pairs.empty()) return failure("no training pairs in " + dir);
  if (tp::data::make_directories(out, &d) != TP_OK) return failure(d.text);
  o.checkpoint_path = out + "/checkpoint.safetensors";
  const double t0 = tp::cli::now_seconds();
  if (limit_min > 0) o.should_stop = [&]() { return tp::cli::now_seconds() - t0 > limit_min * 60.0; };

  LinkTrainer trainer(o, &train, &val);
  bool resume = false;
  std::string start_error;
  if (!tp::cli::start_training_job(cmd, *world, out, o.checkpoint_path, args.has("resume"), trainer,
                                   [](const LinkTrainer& t) { return t.step(); }, &resume, &start_error))
    return failure(start_error);
  if (resume && rank0) {
    std::fprintf(stderr, "topoplan train-link: resumed at step %lld (epoch %d)\n", (long long)trainer.step(),
                 trainer.epoch());
  }
  tp::cli::RunLog log(out);
  if (rank0 && log.start(resume, trainer.epoch(), &d) != TP_OK) return failure(d.text);
  nlohmann::json run = {{"command", "topoplan train-link"}, {"args", argv},          {"data", dir},
                        {"config", cfg_name},               {"K", o.config.K},       {"link_hidden", o.config.link_hidden},
                        {"image", o.config.image},          {"epochs", o.epochs},    {"batch", o.batch},
                        {"lr", o.adam.lr},                  {"clip", o.clip},        {"mirror", o.mirror},
                        {"seed", o.seed},                   {"threads", o.threads},
                        {"ranks", world->size()},           {"global_workers", trainer.parallel().global_workers()},
                        {"communicator", world->describe()},  {"train_worlds", train.worlds.size()},
                        {"train_pairs", train.pairs.size()}, {"val_worlds", val.worlds.size()},
                        {"parameters", trainer.params().size()}};
  auto write_run = [&](bool finished) {
    if (!rank0) return;
    run["step"] = trainer.step();
    run["epoch"] = trainer.epoch();
    run["best_epoch"] = trainer.best_epoch();
    run["best_val_auc"] = trainer.best_score();
    tp::ErrorDetail ignored;
    log.write_run(run, tp::cli::now_seconds() - t0, finished, &ignored);
  };

  tp::cli::Progress progress("train-link", trainer.steps_per_epoch() * o.epochs, "steps", trainer.step());
  std::string suffix, io_error;
  auto on_epoch = [&](const LinkEpochRecord& r) {
    if (!rank0) return;  // progress, metrics and curves from rank 0 only
    nlohmann::json j = {{"epoch", r.epoch}, {"step", r.step},   {"train_loss", r.train_loss},
                        {"lr", r.lr},       {"best", r.best},   {"wall_s", r.wall_s},
                        {"pairs_per_s", r.pairs_per_s}};
    if (r.val.worlds > 0) {
      j["val_loss"] = r.val.pairs.loss;
      j["val_accuracy"] = r.val.pairs.accuracy;
      j["val_auc"] = r.val.pairs.auc;
      j["val_ece"] = r.val.pairs.calibration.ece;
      j["val_retrieval"] = r.val.retrieval_top1;
    }
    tp::ErrorDetail e;
    if (log.append(j, &e) != TP_OK || trainer.best().export_tpw(out + "/best.tpw", &e) != TP_OK ||
        trainer.params().export_tpw(out + "/last.tpw", &e) != TP_OK)
      io_error = e.text;
    rewrite_curves(out, log.rows());
    write_run(false);
    char buf[160];
    std::snprintf(buf, sizeof buf, "ep %d loss %.4f val auc %.3f acc %.3f ece %.3f ret %.3f %.0f pairs/s", r.epoch,
                  r.train_loss, r.val.pairs.auc, r.val.pairs.accuracy, r.val.pairs.calibration.ece,
                  r.val.retrieval_top1, r.pairs_per_s);
    suffix = buf;
  };
  auto on_step = [&](int64_t step, int64_t) {
    if (rank0) progress.update(step, suffix);
  };
  if (trainer.train(on_epoch, on_step, &d) != TP_OK) return failure(d.text);
  if (!io_error.empty()) return failure(io_error);
  // every rank's throughput and share of time in communication, to rank 0's report
  nlohmann::json per_rank;
  std::string gather_error;
  if (!tp::cli::gather_rank_report(trainer.parallel(), "pairs", &per_rank, &gather_error)) return failure(gather_error);
  if (!rank0) return 0;  // (the test evaluation below is rank 0's)
  run["per_rank"] = per_rank;
  progress.finish(suffix, trainer.step());
  write_run(trainer.finished());

  // the best weights, loaded as the runtime loads them, on the test worlds
  if (trainer.finished() && !args.has("no-test")) {
    LinkEvaluation test;
    const std::string path = tp::sim::split_path(dir, 2);
    if (tp::cli::evaluate_link_file(out + "/best.tpw", path, max_test, o.threads, &test, &d) != TP_OK ||
        tp::cli::write_link_report(out + "/test", test, {{"weights", out + "/best.tpw"}, {"data", path}}, &d) != TP_OK)
      return failure(d.text);
    run["test"] = test.to_json(false);
    write_run(true);
    if (!args.has("json")) tp::cli::print_link_evaluation("test (best.tpw)", test);
  }
  if (args.has("json")) {
    run["finished"] = trainer.finished();
    run["epoch"] = trainer.epoch();
    run["step"] = trainer.step();
    run["best_epoch"] = trainer.best_epoch();
    run["best_val_auc"] = trainer.best_score();
    std::printf("%s\n", run.dump().c_str());
  } else {
    std::printf("%s at step %lld, epoch %d/%d; best val AUC %.4f at epoch %d; weights %s/best.tpw\n",
                trainer.finished() ? "finished" : "stopped (resume with --resume)", (long long)trainer.step(),
                trainer.epoch(), o.epochs, trainer.best_score(), trainer.best_epoch(), out.c_str());
  }
  return 0;
}

tp::cli::Registration reg{"train-link", "train the encoder and f_link on gen-data pairs (resumable)", run_train_link,
                          tp::cli::Ranks::Many};

}  // namespace
