// topoplan eval-policy: a goal-task policy file (.tpw, loaded as the runtime loads it) on
// point-goal or image-goal episodes of generated apartments (the task the file's inputs name):
// the greedy policy (what the navigator and tp_policy_step users run), the policy sampling from
// its softmax, the geodesic oracle and a random walk, on the same episodes, with 95 % bootstrap
// intervals. --against B.tpw also runs B on the same episodes and reports the paired
// differences, the comparison for choosing between two training runs on worlds neither saw.
// The policy rows run the navigator's STOP gate unless --stop-gate 0.
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "policy_report.h"
#include "train/bootstrap.h"
#include "train/policy_eval.h"

namespace {

using tp::train::EvalAgent;
using tp::train::PolicyEvaluation;

constexpr const char* kCmd = "eval-policy";

struct LoadedPolicy {
  tp::WeightFile file;  // the mapping the model reads
  std::unique_ptr<tp::Policy> policy;
};

bool load_policy(const std::string& path, LoadedPolicy* out, std::string* error) {
  tp::ErrorDetail d;
  if (tp::WeightFile::open(path.c_str(), &out->file, &d) != TP_OK || tp::Policy::load(out->file, &out->policy, &d) != TP_OK) {
    *error = path + ": " + d.text;
    return false;
  }
  return true;
}

// The goal task whose observation and goal the policy reads, an image goal through `encoder`
// (nullable) too; false for an explorer.
bool task_of(const tp::PolicyConfig& c, const std::shared_ptr<const tp::sim::GoalEncoderFile>& encoder,
             tp::sim::Task* task) {
  for (tp::sim::Task t : {tp::sim::Task::kPointGoal, tp::sim::Task::kImageGoal}) {
    tp::sim::EnvConfig e;
    e.task = t;
    if (t == tp::sim::Task::kImageGoal) e.goal_encoder = encoder;
    if (tp::sim::observation_channels(e) == c.channels && tp::sim::task_goal_dim(e) == c.goal_dim) {
      *task = t;
      return true;
    }
  }
  return false;
}

using tp::train::interval_json;

// Per-episode success and SPL differences a − b (the same episodes, in order).
void paired_differences(const PolicyEvaluation& a, const PolicyEvaluation& b, int resamples, uint64_t seed,
                        tp::train::Interval* success, tp::train::Interval* spl) {
  std::vector<double> ds, dl;
  for (std::size_t i = 0; i < a.per_episode.size(); ++i) {
    ds.push_back(double(a.per_episode[i].success) - double(b.per_episode[i].success));
    dl.push_back(double(a.per_episode[i].spl) - double(b.per_episode[i].spl));
  }
  *success = tp::train::bootstrap_mean(ds, resamples, seed);
  *spl = tp::train::bootstrap_mean(dl, resamples, seed + 1);
}

int run_eval_policy(const std::vector<std::string>& argv) {
  tp::cli::Args args(argv, {"json", "help"});
  const std::vector<std::string> known = {"weights",  "against",  "episodes", "env-seed",  "goal-min", "goal-max",
                                          "max-steps", "stop-gate", "threads", "resamples", "goal-encoder", "json", "help"};
  const uint64_t default_seed = tp::cli::policy_test_seed(1);
  if (args.has("help")) {
    std::printf(
        "usage: topoplan eval-policy --weights POLICY.tpw [--against OTHER.tpw] [--episodes 200]\n"
        "         [--env-seed %llu] [--goal-min 1] [--goal-max 5] [--max-steps 500] [--stop-gate %.2f]\n"
        "         [--threads 2] [--resamples 1000] [--goal-encoder LINK.tpw] [--json]\n"
        "Drives a point-goal or image-goal policy (the task its inputs name) on --episodes episodes,\n"
        "episode i in the world of env seed --env-seed + i (the default: the test worlds of\n"
        "train-policy --seed 1; train-policy --seed S tests from 1e9 + S * 1e5; its training envs use\n"
        "seeds S .. S + envs - 1). Success is a STOP within 0.2 m of the goal. Agents on the same\n"
        "episodes: the greedy policy (argmax, what the navigator runs), the policy sampling from its\n"
        "softmax, the geodesic oracle and a random walk; success and SPL with 95 %% percentile\n"
        "bootstrap intervals. --against OTHER.tpw runs OTHER on the same episodes and reports the paired\n"
        "differences POLICY - OTHER. --stop-gate M: the navigator's STOP gate (while the goal vector\n"
        "reads more than M metres, STOP is masked: the best other action runs, or a draw from the\n"
        "other three; the default is PolicyController's and tp_policy_step's; point-goal only), 0 for\n"
        "the network's own STOP (what train-policy's test measures). --goal-encoder LINK.tpw: the encoder\n"
        "an image-goal policy trained with train-policy --goal-encoder reads its goals through.\n",
        (unsigned long long)default_seed, double(tp::kStopGateMetres));
    return 0;
  }
  const auto unknown = args.unknown(known);
  if (!unknown.empty()) return tp::cli::usage_error(kCmd, "unknown option --" + unknown[0]);
  const std::string weights = args.get("weights"), against = args.get("against");
  const int episodes = args.get_int32("episodes", 200), threads = args.get_int32("threads", 2);
  const int resamples = args.get_int32("resamples", 1000);
  const int64_t seed = args.get_int("env-seed", int64_t(default_seed));
  tp::sim::EnvConfig env;
  env.goal_min_geodesic = float(args.get_double("goal-min", env.goal_min_geodesic));
  env.goal_max_geodesic = float(args.get_double("goal-max", env.goal_max_geodesic));
  env.max_steps = args.get_int32("max-steps", env.max_steps);
  const double stop_gate = args.get_double("stop-gate", double(tp::kStopGateMetres));
  if (!args.ok()) return tp::cli::usage_error(kCmd, args.error());
  if (weights.empty()) return tp::cli::usage_error(kCmd, "--weights POLICY.tpw is required");
  if (episodes < 1 || threads < 1 || threads > 64 || resamples < 0 || seed < 0 || !(stop_gate >= 0 && std::isfinite(stop_gate)))
    return tp::cli::usage_error(kCmd, "--episodes >= 1, --threads 1..64, --resamples >= 0, --env-seed >= 0, --stop-gate >= 0");

  std::string error;
  tp::ErrorDetail d;
  std::shared_ptr<const tp::sim::GoalEncoderFile> encoder;
  if (args.has("goal-encoder") && tp::sim::load_goal_encoder(args.get("goal-encoder"), &encoder, &d) != TP_OK)
    return tp::cli::failure(kCmd, std::string("--goal-encoder: ") + d.text);
  LoadedPolicy main, other;
  if (!load_policy(weights, &main, &error)) return tp::cli::failure(kCmd, error);
  if (!against.empty() && !load_policy(against, &other, &error)) return tp::cli::failure(kCmd, error);
  if (!task_of(main.policy->config(), encoder, &env.task))
    return tp::cli::failure(kCmd, weights + ": reads " + std::to_string(main.policy->config().channels) + " channels and a " +
                                      std::to_string(main.policy->config().goal_dim) +
                                      "-float goal, no goal task's inputs (an explorer? topoplan train-explore evaluates "
                                      "those; an image-goal policy trained with --goal-encoder needs the same --goal-encoder)");
  if (other.policy) {
    tp::sim::Task t;
    if (!task_of(other.policy->config(), encoder, &t) || t != env.task)
      return tp::cli::failure(kCmd, against + ": not a " + std::string(tp::sim::task_name(env.task)) + " policy like " + weights);
  }
  if (encoder && env.task != tp::sim::Task::kImageGoal)
    return tp::cli::usage_error(kCmd, "--goal-encoder is for an image-goal policy; " + weights + " is a " +
                                          tp::sim::task_name(env.task) + " one");
  if (env.task == tp::sim::Task::kImageGoal) env.goal_encoder = encoder;
  if (tp::sim::validate(env, &d) != TP_OK) return tp::cli::usage_error(kCmd, d.text);

  struct Row {
    std::string name;
    const tp::Policy* policy;
    EvalAgent agent;
    PolicyEvaluation eval;
    tp::cli::PolicyIntervals ci;
  };
  std::vector<Row> rows = {{"policy", main.policy.get(), EvalAgent::PolicyGreedy, {}, {}},
                           {"policy-sampled", main.policy.get(), EvalAgent::PolicySampled, {}, {}}};
  if (other.policy) {
    rows.push_back({"against", other.policy.get(), EvalAgent::PolicyGreedy, {}, {}});
    rows.push_back({"against-sampled", other.policy.get(), EvalAgent::PolicySampled, {}, {}});
  }
  rows.push_back({"oracle", nullptr, EvalAgent::Oracle, {}, {}});
  rows.push_back({"random", nullptr, EvalAgent::Random, {}, {}});
  tp::cli::Progress progress(kCmd, int64_t(rows.size()), "agents");
  for (std::size_t r = 0; r < rows.size(); ++r) {
    if (tp::train::evaluate_point_goal(rows[r].policy, rows[r].agent, env, episodes, uint64_t(seed), threads,
                                       float(stop_gate), &rows[r].eval, &d) != TP_OK)
      return tp::cli::failure(kCmd, d.text);
    progress.update(int64_t(r + 1), rows[r].name);
  }
  progress.finish();

  nlohmann::json j = {{"command", "topoplan eval-policy"}, {"weights", weights},
                      {"task", tp::sim::task_name(env.task)}, {"episodes", episodes},
                      {"env_seed", seed}, {"goal_min", env.goal_min_geodesic},
                      {"goal_max", env.goal_max_geodesic}, {"max_steps", env.max_steps}, {"stop_gate", stop_gate},
                      {"resamples", resamples}, {"goal_encoder", env.goal_encoder ? env.goal_encoder->path : ""}};
  if (other.policy) j["against"] = against;
  for (std::size_t r = 0; r < rows.size(); ++r) {
    rows[r].ci = tp::cli::policy_intervals(rows[r].eval, resamples, 11 + 2 * r);
    nlohmann::json row = tp::cli::policy_evaluation_json(rows[r].eval, env.max_steps);
    row["success_ci"] = interval_json(rows[r].ci.success);
    row["spl_ci"] = interval_json(rows[r].ci.spl);
    j["agents"][rows[r].name] = row;
  }
  tp::cli::PolicyIntervals differences[2];  // greedy, sampled: POLICY - OTHER
  if (other.policy) {
    for (std::size_t k = 0; k < 2; ++k) {
      paired_differences(rows[k].eval, rows[k + 2].eval, resamples, 101 + 2 * k, &differences[k].success,
                         &differences[k].spl);
      j["differences"][rows[k].name] = {{"success", interval_json(differences[k].success)},
                                        {"spl", interval_json(differences[k].spl)}};
    }
  }
  if (args.has("json")) {
    std::printf("%s\n", j.dump().c_str());
    return 0;
  }
  char gate[32] = "off";
  if (stop_gate > 0 && env.task == tp::sim::Task::kPointGoal) std::snprintf(gate, sizeof gate, "%.3g m", stop_gate);
  std::printf("%s: %d %s episodes (env seeds %lld..%lld), goals %.1f-%.1f m geodesic, %d-step limit, STOP gate %s\n",
              weights.c_str(), episodes, tp::sim::task_name(env.task), (long long)seed, (long long)(seed + episodes - 1),
              env.goal_min_geodesic, env.goal_max_geodesic, env.max_steps,
              gate);
  if (other.policy) std::printf("against: %s on the same episodes\n", against.c_str());
  std::printf("| agent | success [95 %% CI] | SPL [95 %% CI] | steps | collisions | failures: step limit / STOP outside |\n"
              "|---|---|---|---|---|---|\n");
  for (const Row& r : rows) {
    const nlohmann::json& a = j["agents"][r.name];
    std::printf("| %s | %s | %s | %.1f | %.1f | %d / %d |\n", r.name.c_str(), tp::train::format_interval(r.ci.success).c_str(),
                tp::train::format_interval(r.ci.spl).c_str(), a["mean_steps"].get<double>(),
                a["mean_collisions"].get<double>(), a["failures"]["step_limit"].get<int>(),
                a["failures"]["stopped_outside"].get<int>());
  }
  if (other.policy) {
    for (std::size_t k = 0; k < 2; ++k)
      std::printf("%s minus %s, paired: success %s, SPL %s\n", rows[k].name.c_str(), rows[k + 2].name.c_str(),
                  tp::train::format_interval(differences[k].success, true).c_str(), tp::train::format_interval(differences[k].spl, true).c_str());
  }
  return 0;
}

tp::cli::Registration reg{"eval-policy", "a goal-task policy file on test episodes: success and SPL with CIs, paired against another",
                          run_eval_policy};

}  // namespace
