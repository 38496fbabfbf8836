// topoplan train-policy: the local point-goal policy trained with PPO in the simulator
// (src/train/ppo_trainer.h), resumable, with a progress bar, a JSONL metrics log, PNG curves, a
// .tpw export the C API loads, and at the end an evaluation of that file, loaded as the runtime
// loads it, on test worlds no training env used (src/train/policy_eval.h). --bench times a few
// updates and prints frames/s with the shares of simulation, policy forward and PPO update.
// topoplan train-explore: the same trainer on the exploration task (the explorative policy that
// gen-data --explorer learned walks with), evaluated by coverage against the frontier explorer
// and a random walk on test worlds (src/sim/exploration_eval.h).
// Under mpirun -np P: DD-PPO (docs/scale-out.md), each rank stepping its share of the
// environments, the weights those of one process bit for bit; rank 0 writes every file.
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "dist/communicator.h"
#include "topoplan/core/file_io.h"
#include "data/directories.h"
#include "policy_report.h"
#include "run_log.h"
#include "sim/exploration_eval.h"
#include "training_job.h"
#include "train/policy_eval.h"
#include "train/ppo_trainer.h"
#include "viz/plot.h"

namespace {

using namespace tp::train;

double process_cpu_seconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

// train-explore's default reward per cell first seen
constexpr double kExploreCoverageReward = 0.01;

void rewrite_curves(const std::string& dir, const std::vector<nlohmann::json>& rows, bool explore) {
  using tp::viz::PlotSeries;
  PlotSeries success{"success (episodes ended in the update)", {}, {}, {}, {}}, spl{"SPL", {}, {}, {}, {}};
  PlotSeries cells{"10 cm cells first seen per episode (thousands)", {}, {}, {}, {}};
  PlotSeries entropy{"policy entropy", {}, {}, {}, {}}, value{"value loss", {}, {}, {}, {}};
  PlotSeries agree{"agreement with the oracle (imitation updates)", {}, {}, {}, {}};
  for (const auto& r : rows) {
    const double f = r["frames"].get<double>() / 1e6;
    if (r["episodes"].get<int>() > 0 && explore) {
      cells.x.push_back(f);
      cells.y.push_back(r.value("cells_seen", 0.0) / 1000.0);
    } else if (r["episodes"].get<int>() > 0) {
      success.x.push_back(f);
      success.y.push_back(r["success"].get<double>());
      spl.x.push_back(f);
      spl.y.push_back(r["spl"].get<double>());
    }
    if (r.value("imitation", false)) {
      agree.x.push_back(f);
      agree.y.push_back(r["expert_agreement"].get<double>());
    }
    entropy.x.push_back(f);
    entropy.y.push_back(r["entropy"].get<double>());
    value.x.push_back(f);
    value.y.push_back(r["value_loss"].get<double>());
  }
  tp::ErrorDetail d;
  if (!cells.x.empty()) tp::viz::plot_lines(dir + "/coverage.png", "exploration training (PPO)", "frames (millions)", {cells}, &d);
  if (!success.x.empty())
    tp::viz::plot_lines(dir + "/success.png", "point-goal training (PPO)", "frames (millions)", agree.x.empty() ? std::vector<PlotSeries>{success, spl} : std::vector<PlotSeries>{success, spl, agree}, &d);
  tp::viz::plot_lines(dir + "/losses.png", "PPO losses", "frames (millions)", {entropy, value}, &d);
}

// An exploration evaluation as JSON: the means and every world's coverage.
nlohmann::json exploration_json(const tp::sim::ExplorationEvaluation& e) {
  std::vector<double> coverage;
  for (const tp::sim::ExploredWorld& w : e.per_world) coverage.push_back(w.coverage);
  return {{"worlds", e.per_world.size()}, {"coverage", e.coverage},          {"nodes", e.nodes},
          {"truth_edges", e.truth_edges}, {"connected", e.connected},        {"per_world_coverage", coverage}};
}

// train-explore's test: the exported policy (argmax and sampled), the frontier explorer and a
// random walk on the same test worlds and starts, walks as long as the training episodes.
template <typename WriteRun>
int report_exploration(const char* cmd, const std::string& out, const tp::Policy& policy, const PpoOptions& o,
                       int worlds, bool json, nlohmann::json* run, WriteRun write_run) {
  tp::sim::ExplorationEvalOptions eo;
  eo.source.apartment = o.env.apartment;
  eo.data.robot = o.env.robot;
  eo.data.image = o.policy.image;
  eo.data.map.steps = o.env.max_steps;
  eo.worlds = worlds;
  eo.seed = tp::cli::policy_test_seed(o.seed);
  eo.threads = o.threads;
  using tp::sim::ExplorerKind;
  nlohmann::json ev = {{"weights", out + "/policy.tpw"}, {"test_seed", eo.seed}, {"steps", eo.data.map.steps}};
  tp::ErrorDetail d;
  std::string line;
  for (ExplorerKind k : {ExplorerKind::Policy, ExplorerKind::PolicySampled, ExplorerKind::Frontier, ExplorerKind::Random}) {
    tp::sim::ExplorationEvaluation e;
    if (tp::sim::evaluate_explorer(k, &policy, eo, &e, &d) != TP_OK) return tp::cli::failure(cmd, d.text);
    ev[tp::sim::explorer_kind_name(k)] = exploration_json(e);
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s%s coverage %.3f (%.1f nodes, %.0f %% connected)", line.empty() ? "" : "; ",
                  tp::sim::explorer_kind_name(k), e.coverage, e.nodes, 100.0 * e.connected);
    line += buf;
  }
  const std::string text = ev.dump(1) + "\n";
  if (tp::write_file_atomically(out + "/eval.json", text.data(), text.size(), &d) != TP_OK)
    return tp::cli::failure(cmd, d.text);
  (*run)["test"] = ev;
  write_run(true);
  if (json) std::printf("%s\n", run->dump().c_str());
  else std::printf("test worlds (%d, %d steps): %s\n", worlds, eo.data.map.steps, line.c_str());
  return 0;
}

// train-policy (point-goal or image-goal) and train-explore (the exploration task): one trainer,
// one run layout; what differs is the task, its defaults and its evaluation.
int run_policy_training(const std::vector<std::string>& argv, bool explore) {
  const char* cmd = explore ? "train-explore" : "train-policy";
  tp::cli::Args args(argv, {"json", "help", "resume", "bench", "no-eval", "bf16"});
  std::vector<std::string> known = {
      "out",    "config", "updates",  "frames",  "envs",     "steps",      "epochs",      "minibatches",
      "lr",     "clip",   "entropy",  "gamma",   "lambda",   "max-grad-norm",
      "max-steps", "threads", "matmul", "bf16", "seed", "init",    "checkpoint-every", "time-limit-min",
      "resume", "bench",  "no-eval",  "json",    "help", "kill-rank-at", "hang-rank-at", "rank-timeout-min"};
  for (const char* k : explore ? std::vector<const char*>{"eval-worlds", "coverage-reward"}
                               : std::vector<const char*>{"task", "goal-min", "goal-max", "imitation-updates",
                                                          "imitation-beta", "ppo-lr", "eval-episodes", "success-radius",
                                                          "goal-encoder"})
    known.push_back(k);
  const int default_explore_steps = tp::sim::MapBuildOptions().steps;
  if (args.has("help") && explore) {
    std::printf(
        "usage: topoplan train-explore --out RUNDIR [--config embedded|paper] [--updates U | --frames F]\n"
        "         [--max-steps %d] [--coverage-reward 0.01] [--envs 16] [--steps 128] [--epochs 4] [--minibatches 2] [--lr 2.5e-4]\n"
        "         [--clip 0.1] [--entropy 0.001] [--gamma 0.99] [--lambda 0.95] [--max-grad-norm 0.5]\n"
        "         [--threads 2] [--seed 1] [--init W.tpw] [--matmul eigen|dnnl] [--bf16]\n"
        "         [--checkpoint-every 10] [--time-limit-min M] [--eval-worlds 50] [--no-eval] [--resume] [--json]\n"
        "       topoplan train-explore --bench [--updates 3] [...]\n"
        "The explorative policy (the paper's section 3): PPO on the simulator's exploration task in generated\n"
        "apartments, --coverage-reward for each 10 cm cell first seen (free, within 3 m, in the 90 degree\n"
        "view, reached by a 2D ray), episodes of --max-steps actions (default: the walk gen-data makes,\n"
        "%d). The paper's reward is 0.1 per cell; the default 0.01 trains better here, and with advantage\n"
        "normalisation it only lowers the value loss's weight in the shared trunk's gradient (docs/ppo.md). The policy\n"
        "reads its RGB-D view only (4 channels, no goal vector). f_link is not an auxiliary loss here: it\n"
        "trains on its own (train-link) on gen-data's pairs (docs/ppo.md).\n"
        "Writes what train-policy writes (checkpoint, metrics.jsonl, coverage.png, losses.png, policy.tpw,\n"
        "run.json) and eval.json: coverage of the region after --max-steps actions, nodes, E* edges and\n"
        "connected maps, for the policy (argmax and sampled), the frontier explorer and a random walk, on\n"
        "the same --eval-worlds test worlds and starts (seeds from 1e9: no training env uses them).\n"
        "gen-data --explorer learned --explorer-weights RUNDIR/policy.tpw builds its maps with it.\n"
        "--time-limit-min stops cleanly at a checkpoint; --resume continues it exactly; under mpirun as\n"
        "train-policy (docs/scale-out.md).\n",
        default_explore_steps, default_explore_steps);
    return 0;
  }
  if (args.has("help")) {
    std::printf(
        "usage: topoplan train-policy --out RUNDIR [--config embedded|paper] [--task point-goal|image-goal]\n"
        "         [--updates U | --frames F]\n"
        "         [--envs 16] [--steps 128] [--epochs 4] [--minibatches 2] [--lr 2.5e-4] [--clip 0.1]\n"
        "         [--entropy 0.001] [--gamma 0.99] [--lambda 0.95] [--max-grad-norm 0.5]\n"
        "         [--goal-min 1] [--goal-max 5] [--max-steps 500] [--success-radius 0.2] [--threads 2]\n"
        "         [--seed 1] [--init W.tpw]\n"
        "         [--matmul eigen|dnnl] [--bf16] [--imitation-updates N [--imitation-beta 0.5] [--ppo-lr LR]]\n"
        "         [--goal-encoder LINK.tpw] [--checkpoint-every 10] [--time-limit-min M] [--eval-episodes 200]\n"
        "         [--no-eval] [--resume] [--json]\n"
        "       topoplan train-policy --bench [--updates 3] [--config embedded] [--threads 2] [...]\n"
        "Point-goal PPO in generated apartments (the paper's recipe by default). --task image-goal: the\n"
        "end-to-end image-goal baseline of the paper's Table 3: the policy reads its view and the goal's\n"
        "view (8 channels, no goal vector), the same rewards and evaluation; its oracle turns to the goal\n"
        "view's heading before it STOPs. --goal-encoder LINK.tpw (image-goal only, beyond the paper): the\n"
        "policy reads its view (4 channels) and, as its goal vector, that link classifier's frozen encoder\n"
        "features of the goal view and of its view, their element-wise distance and their cosine (3K + 1\n"
        "floats; eval-policy and eval-nav take the same file).\n"
        "Writes RUNDIR/checkpoint.safetensors, metrics.jsonl (one row per update), success.png, losses.png,\n"
        "policy.tpw (the last weights, what tp_policy_step loads), run.json and eval.json (policy.tpw\n"
        "on --eval-episodes test worlds, env seeds from 1e9: no training env uses them).\n"
        "--success-radius R: a STOP within R m earns the +10 in training (a smaller R teaches a margin);\n"
        "the test always scores the task's 0.2 m.\n"
        "--imitation-updates: the first N updates imitate the geodesic oracle (DAgger: each step runs the\n"
        "oracle's action with probability --imitation-beta, else the policy's; 1 = behaviour cloning),\n"
        "cross-entropy + value loss; PPO after them, at --ppo-lr when given (else --lr).\n"
        "--time-limit-min stops cleanly at a checkpoint; --resume continues it exactly.\n"
        "--bench writes nothing: it times --updates updates after a warm-up one and prints frames/s\n"
        "with the shares of simulation, policy forward (rollout) and PPO update.\n"
        "Under mpirun -np P (docs/scale-out.md): DD-PPO, rank r stepping environments [r*E/P, (r+1)*E/P)\n"
        "with --threads each, one synchronous update; the weights are one process's, bit for bit, for\n"
        "any ranks and threads; rank 0 writes every file; --rank-timeout-min M: a rank waiting M minutes\n"
        "for the others ends the job; --kill-rank-at R:S, --hang-rank-at R:S (tests): rank R kills itself\n"
        "or stops after update S.\n");
    return 0;
  }
  const auto unknown = args.unknown(known);
  if (!unknown.empty()) return tp::cli::usage_error(cmd, "unknown option --" + unknown[0]);
  const bool bench = args.has("bench");
  const std::string out = args.get("out");
  if (!bench && out.empty()) return tp::cli::usage_error(cmd, "--out RUNDIR is required (or --bench)");
  PpoOptions o;
  const std::string cfg_name = args.get("config", "embedded");
  if (!tp::PolicyConfig::named(cfg_name.c_str(), &o.policy)) return tp::cli::usage_error(cmd, "--config embedded|paper");
  const std::string task = explore ? "exploration" : args.get("task", "point-goal");
  if (!tp::sim::parse_task(task, &o.env.task) || (!explore && o.env.task == tp::sim::Task::kExploration))
    return tp::cli::usage_error(cmd, "--task point-goal|image-goal (the exploration task: topoplan train-explore)");
  if (explore) {
    o.env.max_steps = default_explore_steps;
    // the recipe's reward per cell: a tenth of the paper's 0.1 (the task's own), whose returns
    // let the value loss swamp the shared trunk's clipped gradient (docs/ppo.md)
    o.env.coverage_reward = float(args.get_double("coverage-reward", kExploreCoverageReward));
  }
  tp::ErrorDetail d;
  const std::string goal_encoder = explore ? std::string() : args.get("goal-encoder");
  if (!goal_encoder.empty()) {
    if (o.env.task != tp::sim::Task::kImageGoal) return tp::cli::usage_error(cmd, "--goal-encoder is for --task image-goal");
    if (tp::sim::load_goal_encoder(goal_encoder, &o.env.goal_encoder, &d) != TP_OK)
      return tp::cli::failure(cmd, std::string("--goal-encoder: ") + d.text);
  }
  o.policy.channels = tp::sim::observation_channels(o.env);
  o.policy.goal_dim = tp::sim::task_goal_dim(o.env);
  o.envs = int(args.get_int("envs", o.envs));
  o.steps = int(args.get_int("steps", o.steps));
  o.epochs = int(args.get_int("epochs", o.epochs));
  o.minibatches = int(args.get_int("minibatches", o.minibatches));
  o.adam.lr = float(args.get_double("lr", o.adam.lr));
  o.loss.clip = float(args.get_double("clip", o.loss.clip));
  o.loss.entropy_coef = float(args.get_double("entropy", o.loss.entropy_coef));
  o.gamma = float(args.get_double("gamma", o.gamma));
  o.lambda = float(args.get_double("lambda", o.lambda));
  o.max_grad_norm = float(args.get_double("max-grad-norm", o.max_grad_norm));
  o.env.goal_min_geodesic = float(args.get_double("goal-min", o.env.goal_min_geodesic));
  o.env.goal_max_geodesic = float(args.get_double("goal-max", o.env.goal_max_geodesic));
  if (!explore) o.env.success_radius = float(args.get_double("success-radius", o.env.success_radius));
  o.env.max_steps = int(args.get_int("max-steps", o.env.max_steps));
  o.threads = int(args.get_int("threads", 2));
  const std::string matmul = args.get("matmul", "eigen");
  if (matmul == "dnnl") o.matmul_backend = tp::GemmBackend::Dnnl;
  else if (matmul != "eigen") return tp::cli::usage_error(cmd, "--matmul eigen|dnnl");
  if (args.has("bf16")) o.matmul_precision = tp::GemmPrecision::Bf16;
  o.seed = uint64_t(args.get_int("seed", 1));
  o.init_weights = args.get("init");
  o.imitation_updates = args.get_int("imitation-updates", 0);
  o.imitation_beta = float(args.get_double("imitation-beta", o.imitation_beta));
  o.ppo_lr = float(args.get_double("ppo-lr", o.ppo_lr));
  o.checkpoint_every_updates = int(args.get_int("checkpoint-every", 10));
  const int64_t frames_per_update = int64_t(o.envs) * o.steps;
  if (args.has("frames") && args.has("updates")) return tp::cli::usage_error(cmd, "--updates or --frames, not both");
  if (args.has("frames"))
    o.total_updates = (args.get_int("frames", 0) + frames_per_update - 1) / std::max<int64_t>(1, frames_per_update);
  else
    o.total_updates = args.get_int("updates", bench ? 3 : 500);
  const double limit_min = args.get_double("time-limit-min", 0.0);
  const int eval_episodes = int(explore ? args.get_int("eval-worlds", 50) : args.get_int("eval-episodes", 200));
  tp::cli::RankFault fault;
  std::string fault_error;
  if (!tp::cli::rank_fault_from_flags(args, "an update", &fault, &fault_error)) return tp::cli::usage_error(cmd, fault_error);
  const double rank_timeout_min = args.get_double("rank-timeout-min", 0.0);
  if (!args.ok()) return tp::cli::usage_error(cmd, args.error());
  if (!(rank_timeout_min >= 0)) return tp::cli::usage_error(cmd, "--rank-timeout-min must be >= 0");
  if (o.total_updates < 1 || eval_episodes < 1)
    return tp::cli::usage_error(cmd, explore ? "--updates, --frames and --eval-worlds must be positive"
                                             : "--updates, --frames and --eval-episodes must be positive");
  if (validate(o, &d) != TP_OK) return tp::cli::usage_error(cmd, d.text);

  int launched_ranks = 0;
  if (bench && tp::dist::launched_by_mpi(&launched_ranks) && launched_ranks > 1)
    return tp::cli::usage_error(cmd, "--bench times one process: run it without mpirun (a training run's --json has per_rank)");
  if (bench) {
    PpoTrainer t;
    PpoOptions b = o;
    b.total_updates = o.total_updates + 1;
    if (t.init(b, &d) != TP_OK) return tp::cli::failure(cmd, d.text);
    PpoUpdateRecord warm, r, sum;
    if (t.update_once(&warm, &d) != TP_OK) return tp::cli::failure(cmd, d.text);
    std::vector<double> fps;
    const double cpu0 = process_cpu_seconds();
    for (int64_t u = 0; u < o.total_updates; ++u) {
      if (t.update_once(&r, &d) != TP_OK) return tp::cli::failure(cmd, d.text);
      fps.push_back(r.frames_per_s);
      sum.sim_s += r.sim_s;
      sum.forward_s += r.forward_s;
      sum.update_s += r.update_s;
      sum.wall_s += r.wall_s;
    }
    const double cpu_s = process_cpu_seconds() - cpu0;
    const double frames = double(frames_per_update) * double(o.total_updates);
    std::sort(fps.begin(), fps.end());
    nlohmann::json j = {{"command", "topoplan train-policy --bench"},
                        {"config", cfg_name},
                        {"threads", o.threads},
                        {"matmul", matmul},
                        {"bf16", args.has("bf16")},
                        {"envs", o.envs},
                        {"steps", o.steps},
                        {"epochs", o.epochs},
                        {"minibatches", o.minibatches},
                        {"updates_timed", o.total_updates},
                        {"frames_per_s", frames / sum.wall_s},
                        {"frames_per_s_median_update", fps[fps.size() / 2]},
                        {"share_simulation", sum.sim_s / sum.wall_s},
                        {"share_forward", sum.forward_s / sum.wall_s},
                        {"share_update", sum.update_s / sum.wall_s},
                        {"rollout_frames_per_s", frames / (sum.sim_s + sum.forward_s)},
                        {"wall_s", sum.wall_s},
                        {"cpu_s", cpu_s},
                        {"frames_per_cpu_s", frames / cpu_s}};
    if (args.has("json")) {
      std::printf("%s\n", j.dump().c_str());
    } else {
      std::printf(
          "PPO %s policy, %d envs x %d steps, %d epochs x %d minibatches, %d threads, update on %s%s: %.0f frames/s end to end "
          "(median update %.0f)\n  simulation %.1f %%, policy forward %.1f %%, PPO update %.1f %% of %.2f s; "
          "rollout alone %.0f frames/s\n  process CPU %.2f s: %.0f frames per CPU-second (%.2f cores busy on average)\n",
          cfg_name.c_str(), o.envs, o.steps, o.epochs, o.minibatches, o.threads, matmul.c_str(),
          args.has("bf16") ? " bf16" : "", frames / sum.wall_s,
          fps[fps.size() / 2], 100 * sum.sim_s / sum.wall_s, 100 * sum.forward_s / sum.wall_s,
          100 * sum.update_s / sum.wall_s, sum.wall_s, frames / (sum.sim_s + sum.forward_s), cpu_s, frames / cpu_s,
          cpu_s / sum.wall_s);
    }
    return 0;
  }

  // the ranks of the job (one: the single process); a failure on one rank ends them all
  std::unique_ptr<tp::dist::Communicator> world;
  if (const int rc = tp::cli::open_job_world(cmd, rank_timeout_min, &world); rc != 0) return rc;
  const bool rank0 = world->rank() == 0;
  auto failure = [&](const std::string& message) { return tp::cli::job_failure(*world, cmd, message); };
  o.comm = world.get();

  if (tp::data::make_directories(out, &d) != TP_OK) return failure(d.text);
  o.checkpoint_path = out + "/checkpoint.safetensors";
  const double t0 = tp::cli::now_seconds();
  if (limit_min > 0) o.should_stop = [&]() { return tp::cli::now_seconds() - t0 > limit_min * 60.0; };
  PpoTrainer trainer;
  if (trainer.init(o, &d) != TP_OK) return failure(d.text);
  bool resume = false;
  std::string start_error;
  if (!tp::cli::start_training_job(cmd, *world, out, o.checkpoint_path, args.has("resume"), trainer,
                                   [](const PpoTrainer& t) { return t.updates(); }, &resume, &start_error))
    return failure(start_error);
  if (resume && rank0)
    std::fprintf(stderr, "topoplan train-policy: resumed at update %lld (%lld frames)\n", (long long)trainer.updates(),
                 (long long)trainer.frames());
  tp::cli::RunLog log(out);
  if (rank0 && log.start(resume, int(trainer.updates()), &d) != TP_OK) return failure(d.text);
  nlohmann::json run = {{"command", "topoplan train-policy"}, {"args", argv},
                        {"config", cfg_name},                 {"task", task},
                        {"channels", o.policy.channels},      {"fc", o.policy.fc},
                        {"hidden", o.policy.hidden},          {"image", o.policy.image},
                        {"envs", o.envs},                     {"steps", o.steps},
                        {"epochs", o.epochs},                 {"minibatches", o.minibatches},
                        {"lr", o.adam.lr},                    {"adam_eps", o.adam.eps},
                        {"clip", o.loss.clip},                {"entropy_coef", o.loss.entropy_coef},
                        {"value_coef", o.loss.value_coef},    {"gamma", o.gamma},
                        {"lambda", o.lambda},                 {"max_grad_norm", o.max_grad_norm},
                        {"goal_min", o.env.goal_min_geodesic}, {"goal_max", o.env.goal_max_geodesic},
                        {"max_steps", o.env.max_steps},       {"success_radius", o.env.success_radius}, {"seed", o.seed},
                        {"coverage_reward", o.env.coverage_reward},
                        {"threads", o.threads},               {"init", o.init_weights},
                        {"matmul", matmul},                   {"bf16", args.has("bf16")},
                        {"imitation_updates", o.imitation_updates}, {"imitation_beta", o.imitation_beta},
                        {"ppo_lr", o.ppo_lr > 0 ? o.ppo_lr : o.adam.lr},
                        {"goal_encoder", goal_encoder},       {"goal_dim", o.policy.goal_dim},
                        {"total_updates", o.total_updates},   {"parameters", trainer.params().size()},
                        {"ranks", world->size()},             {"communicator", world->describe()}};
  if (o.env.goal_encoder) {
    char crc[16];
    std::snprintf(crc, sizeof crc, "%08x", unsigned(o.env.goal_encoder->crc32()));
    run["goal_encoder_crc32"] = crc;
  }
  auto write_run = [&](bool finished) {
    run["updates"] = trainer.updates();
    run["frames"] = trainer.frames();
    tp::ErrorDetail ignored;
    log.write_run(run, tp::cli::now_seconds() - t0, finished, &ignored);
  };
  tp::cli::Progress progress(cmd, o.total_updates * frames_per_update, "frames", trainer.frames());
  std::string suffix, io_error;
  auto on_update = [&](const PpoUpdateRecord& r) {
    tp::cli::inject_rank_fault(fault, *world, r.update, cmd);
    if (!rank0) return;  // progress, metrics, curves and exports from rank 0 only
    const nlohmann::json j = {{"epoch", r.update},          {"update", r.update},
                              {"frames", r.frames},         {"episodes", r.episodes},
                              {"success", r.success},       {"spl", r.spl},
                              {"episode_reward", r.episode_reward}, {"episode_steps", r.episode_steps},
                              {"cells_seen", r.cells_seen},
                              {"mean_reward", r.mean_reward}, {"surrogate", r.surrogate},
                              {"value_loss", r.value_loss}, {"entropy", r.entropy},
                              {"approx_kl", r.approx_kl},   {"clip_fraction", r.clip_fraction},
                              {"grad_norm", r.grad_norm},   {"imitation", r.imitation},
                              {"cross_entropy", r.cross_entropy}, {"expert_agreement", r.expert_agreement},
                              {"sim_s", r.sim_s},
                              {"forward_s", r.forward_s},   {"update_s", r.update_s},
                              {"wall_s", r.wall_s},         {"frames_per_s", r.frames_per_s}};
    tp::ErrorDetail e;
    if (log.append(j, &e) != TP_OK) io_error = e.text;
    const bool checkpoint = o.checkpoint_every_updates > 0 && r.update % o.checkpoint_every_updates == 0;
    if (checkpoint || trainer.finished()) {
      if (trainer.params().export_tpw(out + "/policy.tpw", &e) != TP_OK) io_error = e.text;
      rewrite_curves(out, log.rows(), explore);
      write_run(false);
    }
    char buf[160];
    if (explore)
      std::snprintf(buf, sizeof buf, "upd %lld cells %.0f (%d ep) H %.2f %.0f fr/s", (long long)r.update, r.cells_seen,
                    r.episodes, r.entropy, r.frames_per_s);
    else if (r.imitation)
      std::snprintf(buf, sizeof buf, "upd %lld (imitation) success %.2f spl %.2f (%d ep) agree %.2f %.0f fr/s",
                    (long long)r.update, r.success, r.spl, r.episodes, r.expert_agreement, r.frames_per_s);
    else
      std::snprintf(buf, sizeof buf, "upd %lld success %.2f spl %.2f (%d ep) H %.2f %.0f fr/s", (long long)r.update,
                    r.success, r.spl, r.episodes, r.entropy, r.frames_per_s);
    suffix = buf;
    progress.update(r.frames, suffix);
  };
  if (trainer.train(on_update, &d) != TP_OK) return failure(d.text);
  if (!io_error.empty()) return failure(io_error);
  // every rank's throughput and share of time in communication, to rank 0's report
  nlohmann::json per_rank;
  std::string gather_error;
  if (!tp::cli::gather_rank_report(trainer.parallel(), "frames", &per_rank, &gather_error)) return failure(gather_error);
  if (!rank0) return 0;  // (the export and the test evaluation below are rank 0's)
  run["per_rank"] = per_rank;
  if (trainer.params().export_tpw(out + "/policy.tpw", &d) != TP_OK) return tp::cli::failure(cmd, d.text);
  rewrite_curves(out, log.rows(), explore);
  progress.finish(suffix, trainer.frames());
  write_run(trainer.finished());

  // the exported file, loaded as the runtime loads it, on test worlds
  if (trainer.finished() && !args.has("no-eval")) {
    tp::WeightFile file;
    std::unique_ptr<tp::Policy> policy;
    if (tp::WeightFile::open((out + "/policy.tpw").c_str(), &file, &d) != TP_OK ||
        tp::Policy::load(file, &policy, &d) != TP_OK)
      return tp::cli::failure(cmd, d.text);
    if (explore) return report_exploration(cmd, out, *policy, o, eval_episodes, args.has("json"), &run, write_run);
    // the same episodes for every agent: the greedy policy, the policy sampling from its softmax
    // (what the rollouts run), the geodesic oracle and a random walk; the network's own STOP, with
    // no gate (eval-policy applies the navigator's STOP gate)
    PolicyEvaluation greedy, sampled, oracle, random;
    const uint64_t test_seed = tp::cli::policy_test_seed(o.seed);
    tp::sim::EnvConfig test_env = o.env;  // the task's own success radius, whatever training used
    test_env.success_radius = tp::sim::EnvConfig().success_radius;
    if (evaluate_point_goal(policy.get(), EvalAgent::PolicyGreedy, test_env, eval_episodes, test_seed, o.threads, 0.0f, &greedy,
                            &d) != TP_OK ||
        evaluate_point_goal(policy.get(), EvalAgent::PolicySampled, test_env, eval_episodes, test_seed, o.threads, 0.0f,
                            &sampled, &d) != TP_OK ||
        evaluate_point_goal(nullptr, EvalAgent::Oracle, test_env, eval_episodes, test_seed, o.threads, 0.0f, &oracle, &d) != TP_OK ||
        evaluate_point_goal(nullptr, EvalAgent::Random, test_env, eval_episodes, test_seed, o.threads, 0.0f, &random, &d) != TP_OK)
      return tp::cli::failure(cmd, d.text);
    nlohmann::json ev = {{"weights", out + "/policy.tpw"}, {"test_seed", test_seed},
                         {"success_radius", test_env.success_radius},
                         {"policy", tp::cli::policy_evaluation_json(greedy, o.env.max_steps)},
                         {"policy_sampled", tp::cli::policy_evaluation_json(sampled, o.env.max_steps)},
                         {"oracle", tp::cli::policy_evaluation_json(oracle, o.env.max_steps)},
                         {"random", tp::cli::policy_evaluation_json(random, o.env.max_steps)}};
    const std::string text = ev.dump(1) + "\n";
    if (tp::write_file_atomically(out + "/eval.json", text.data(), text.size(), &d) != TP_OK)
      return tp::cli::failure(cmd, d.text);
    run["test"] = ev;
    write_run(true);
    if (!args.has("json"))
      std::printf("test worlds (%d episodes): policy success %.3f SPL %.3f; sampling %.3f / %.3f; oracle %.3f / %.3f; "
                  "random %.3f / %.3f\n",
                  eval_episodes, greedy.success, greedy.spl, sampled.success, sampled.spl, oracle.success, oracle.spl,
                  random.success, random.spl);
  }
  if (args.has("json")) {
    std::printf("%s\n", run.dump().c_str());
  } else {
    std::printf("%s at update %lld/%lld (%lld frames); weights %s/policy.tpw\n",
                trainer.finished() ? "finished" : "stopped (resume with --resume)", (long long)trainer.updates(),
                (long long)o.total_updates, (long long)trainer.frames(), out.c_str());
  }
  return 0;
}

int run_train_policy(const std::vector<std::string>& argv) { return run_policy_training(argv, false); }
int run_train_explore(const std::vector<std::string>& argv) { return run_policy_training(argv, true); }

tp::cli::Registration reg{"train-policy", "train the point-goal policy with PPO in the simulator (resumable)",
                          run_train_policy, tp::cli::Ranks::Many};
tp::cli::Registration reg_explore{"train-explore",
                                  "train the explorative policy with PPO in the simulator, coverage against the frontier "
                                  "explorer (resumable)",
                                  run_train_explore, tp::cli::Ranks::Many};

}  // namespace
