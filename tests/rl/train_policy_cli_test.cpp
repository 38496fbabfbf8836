// topoplan train-policy end to end on a tiny run: the files it promises, a resume that
// continues the log, the evaluation on test worlds, and clear usage errors.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli/cli_helpers.h"

namespace {

// the exit status of `topoplan <args>`
int run(const std::string& args) { return tp::testing::run_topoplan(args).exit_code; }

int count_lines(const std::string& path) {
  std::ifstream f(path);
  int n = 0;
  for (std::string line; std::getline(f, line);) n += !line.empty();
  return n;
}

TEST(TrainPolicyCli, TrainsResumesAndEvaluates) {
  const std::string dir = std::string(::testing::TempDir()) + "train_policy_cli";
  std::filesystem::remove_all(dir);
  const std::string common = "train-policy --out " + dir +
                             " --envs 2 --minibatches 1 --steps 8 --epochs 1 --goal-min 0.3 --goal-max 1"
                             " --max-steps 20 --eval-episodes 2 --checkpoint-every 1 --threads 1 --seed 3";
  ASSERT_EQ(run(common + " --updates 1"), 0);
  for (const char* f : {"checkpoint.safetensors", "metrics.jsonl", "policy.tpw", "run.json", "eval.json", "losses.png"})
    EXPECT_TRUE(std::filesystem::exists(dir + "/" + f)) << f;
  EXPECT_EQ(count_lines(dir + "/metrics.jsonl"), 1);
  ASSERT_EQ(run(common + " --updates 2 --resume"), 0);
  EXPECT_EQ(count_lines(dir + "/metrics.jsonl"), 2);
  std::ifstream rj(dir + "/run.json");
  const nlohmann::json run_json = nlohmann::json::parse(rj);
  EXPECT_EQ(run_json["updates"].get<int>(), 2);
  EXPECT_EQ(run_json["frames"].get<int>(), 2 * 2 * 8);
  EXPECT_TRUE(run_json["finished"].get<bool>());
  std::ifstream ej(dir + "/eval.json");
  const nlohmann::json eval = nlohmann::json::parse(ej);
  EXPECT_EQ(eval["policy"]["episodes"].get<int>(), 2);
  EXPECT_EQ(eval["oracle"]["success"].get<double>(), 1.0);  // the oracle reaches 1 m goals
  EXPECT_EQ(eval["policy_sampled"]["episodes"].get<int>(), 2);
  EXPECT_EQ(eval["random"]["episodes"].get<int>(), 2);
  for (const char* agent : {"policy", "policy_sampled", "oracle", "random"}) {
    const nlohmann::json& a = eval[agent];
    const int failed = int(std::lround(a["episodes"].get<int>() * (1.0 - a["success"].get<double>())));
    EXPECT_EQ(a["failures"]["step_limit"].get<int>() + a["failures"]["stopped_outside"].get<int>(), failed) << agent;
  }
  EXPECT_EQ(eval["random"]["failures"]["step_limit"].get<int>(), 2);  // a random walk never stops
  std::filesystem::remove_all(dir);
}

// eval-policy on the run's own policy file, on the run's test worlds (train-policy --seed S tests
// from env seed 1e9 + S * 1e5) and without the STOP gate, gives the numbers train-policy wrote:
// one evaluation, two commands, whatever success radius the training used. Against itself
// every paired difference is zero; an explorer, a missing option and a corrupt file are refused
// with their own messages.
TEST(TrainPolicyCli, EvalPolicyRepeatsTheRunsTestAndPairsTwoFiles) {
  const std::string dir = std::string(::testing::TempDir()) + "eval_policy_cli";
  std::filesystem::remove_all(dir);
  const std::string task = " --goal-min 0.3 --goal-max 1 --max-steps 20";
  ASSERT_EQ(run("train-policy --out " + dir + " --envs 2 --minibatches 1 --steps 8 --epochs 1 --updates 1" + task +
                " --eval-episodes 4 --threads 1 --seed 3 --success-radius 0.15"),
            0);
  std::ifstream ej(dir + "/eval.json"), rj(dir + "/run.json");
  const nlohmann::json eval = nlohmann::json::parse(ej);
  // a training radius of its own; the test scores the task's 0.2 m, as eval-policy does
  EXPECT_FLOAT_EQ(nlohmann::json::parse(rj)["success_radius"].get<float>(), 0.15f);
  EXPECT_FLOAT_EQ(eval["success_radius"].get<float>(), 0.2f);
  const std::string policy = dir + "/policy.tpw";
  const tp::testing::CommandResult r = tp::testing::run_topoplan(
      "eval-policy --weights " + policy + " --against " + policy + task +
      " --episodes 4 --env-seed 1000300000 --stop-gate 0 --threads 2 --resamples 50 --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["task"].get<std::string>(), "point-goal");
  EXPECT_EQ(j["stop_gate"].get<double>(), 0.0);
  for (const auto& [mine, theirs] : std::vector<std::pair<std::string, std::string>>{
           {"policy", "policy"}, {"policy-sampled", "policy_sampled"}, {"oracle", "oracle"}, {"random", "random"}}) {
    const nlohmann::json& a = j["agents"][mine];
    const nlohmann::json& b = eval[theirs];
    EXPECT_EQ(a["episodes"].get<int>(), 4) << mine;
    EXPECT_EQ(a["success"].get<double>(), b["success"].get<double>()) << mine;
    EXPECT_EQ(a["spl"].get<double>(), b["spl"].get<double>()) << mine;
    EXPECT_EQ(a["mean_steps"].get<double>(), b["mean_steps"].get<double>()) << mine;
    EXPECT_LE(a["success_ci"]["lo"].get<double>(), a["success"].get<double>()) << mine;
    EXPECT_GE(a["success_ci"]["hi"].get<double>(), a["success"].get<double>()) << mine;
  }
  EXPECT_EQ(j["agents"]["against"]["spl"].get<double>(), j["agents"]["policy"]["spl"].get<double>());
  for (const char* k : {"policy", "policy-sampled"})
    for (const char* m : {"success", "spl"})
      for (const char* e : {"mean", "lo", "hi"}) EXPECT_EQ(j["differences"][k][m][e].get<double>(), 0.0) << k << m << e;
  // other worlds give other episodes (the seed is honoured)
  const tp::testing::CommandResult other = tp::testing::run_topoplan(
      "eval-policy --weights " + policy + task + " --episodes 4 --env-seed 2000000000 --resamples 0 --json 2>/dev/null");
  ASSERT_EQ(other.exit_code, 0);
  EXPECT_FLOAT_EQ(float(nlohmann::json::parse(other.output)["stop_gate"].get<double>()), 0.18f);  // the navigator's
  EXPECT_NE(nlohmann::json::parse(other.output)["agents"]["oracle"]["mean_steps"].get<double>(),
            j["agents"]["oracle"]["mean_steps"].get<double>());

  EXPECT_EQ(run("eval-policy --episodes 4 2>/dev/null"), 2);                                   // no --weights
  EXPECT_EQ(run("eval-policy --weights " + policy + " --episodes 0 2>/dev/null"), 2);          // no episodes
  EXPECT_EQ(run("eval-policy --weights " + policy + " --goal-min 3 --goal-max 1 2>/dev/null"), 2);  // an empty range
  EXPECT_EQ(run("eval-policy --weights " + policy + " --stop-gate -1 2>/dev/null"), 2);
  const std::string explorer = dir + "/explorer.tpw", corrupt = dir + "/corrupt.tpw";
  ASSERT_EQ(run("train-explore --out " + dir + "/explore --envs 2 --minibatches 1 --steps 8 --epochs 1 --max-steps 8"
                " --updates 1 --no-eval --threads 1 --seed 3 >/dev/null 2>&1"),
            0);
  const tp::testing::CommandResult refused =
      tp::testing::run_topoplan("eval-policy --weights " + dir + "/explore/policy.tpw --episodes 1");
  EXPECT_EQ(refused.exit_code, 1);
  EXPECT_NE(refused.errors.find("explorer"), std::string::npos) << refused.errors;
  {
    std::ifstream in(policy, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    bytes.resize(bytes.size() / 2);
    std::ofstream(corrupt, std::ios::binary) << bytes;
  }
  const tp::testing::CommandResult bad = tp::testing::run_topoplan("eval-policy --weights " + corrupt + " --episodes 1");
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.errors.find(corrupt), std::string::npos) << bad.errors;
  std::filesystem::remove_all(dir);
}

// train-explore: the same run layout, the coverage curve, and eval.json with every explorer on
// the same test worlds (the frontier explorer covers more than a random walk there).
TEST(TrainPolicyCli, TrainExploreWritesCoverageAgainstTheFrontierExplorer) {
  const std::string dir = std::string(::testing::TempDir()) + "train_explore_cli";
  std::filesystem::remove_all(dir);
  ASSERT_EQ(run("train-explore --out " + dir +
                " --envs 2 --minibatches 1 --steps 8 --epochs 1 --max-steps 8 --updates 2 --eval-worlds 3"
                " --checkpoint-every 1 --threads 2 --seed 3"),
            0);
  for (const char* f : {"checkpoint.safetensors", "metrics.jsonl", "policy.tpw", "run.json", "eval.json", "losses.png",
                        "coverage.png"})
    EXPECT_TRUE(std::filesystem::exists(dir + "/" + f)) << f;
  std::ifstream rj(dir + "/run.json");
  const nlohmann::json run_json = nlohmann::json::parse(rj);
  EXPECT_EQ(run_json["task"].get<std::string>(), "exploration");
  EXPECT_EQ(run_json["max_steps"].get<int>(), 8);
  EXPECT_FLOAT_EQ(run_json["coverage_reward"].get<float>(), 0.01f);  // the recipe's, a tenth of the paper's
  std::ifstream mj(dir + "/metrics.jsonl");
  std::string first;
  std::getline(mj, first);
  EXPECT_GT(nlohmann::json::parse(first)["cells_seen"].get<double>(), 0);  // 2 episodes of 8 steps ended
  std::ifstream ej(dir + "/eval.json");
  const nlohmann::json eval = nlohmann::json::parse(ej);
  EXPECT_EQ(eval["steps"].get<int>(), 8);
  for (const char* e : {"policy", "policy-sampled", "frontier", "random"}) {
    EXPECT_EQ(eval[e]["worlds"].get<int>(), 3) << e;
    EXPECT_GT(eval[e]["coverage"].get<double>(), 0) << e;
    EXPECT_LE(eval[e]["coverage"].get<double>(), 1) << e;
  }
  std::filesystem::remove_all(dir);
}

TEST(TrainPolicyCli, BadUsage) {
  EXPECT_NE(run("train-policy --out /tmp/x --task exploration"), 0);  // that is train-explore
  EXPECT_NE(run("train-explore --out /tmp/x --task point-goal"), 0);  // no --task there
  EXPECT_NE(run("train-explore --out /tmp/x --imitation-updates 3"), 0);  // no expert to imitate
  EXPECT_NE(run("train-explore --out /tmp/x --eval-worlds 0"), 0);
  EXPECT_NE(run("train-explore --out /tmp/x --coverage-reward 0"), 0);
  EXPECT_NE(run("train-policy --out /tmp/x --coverage-reward 0.1"), 0);  // a train-explore option
  EXPECT_EQ(run("train-explore --help"), 0);
  EXPECT_NE(run("train-policy"), 0);                                     // no --out
  EXPECT_NE(run("train-policy --out /tmp/x --envs 3 --minibatches 2"), 0);  // does not divide
  EXPECT_NE(run("train-policy --out /tmp/x --config huge"), 0);
  EXPECT_NE(run("train-policy --out /tmp/x --no-such-option 1"), 0);
  EXPECT_EQ(run("train-policy --help"), 0);
}

}  // namespace
