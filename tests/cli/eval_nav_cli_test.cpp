// End to end: `topoplan eval-nav` (tools/topoplan/cmd_eval_nav.cpp): the Table 3 rows in the
// paper's order on the same episodes, intervals and paired differences that agree with the
// per-episode results, one table per re-planning period, pictures, the same bits for the same
// seed, and bad usage.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "cli_helpers.h"

namespace tp::testing {
namespace {

const nlohmann::json* row(const nlohmann::json& table, const std::string& name) {
  for (const auto& r : table["rows"])
    if (r["planner"] == name) return &r;
  return nullptr;
}

TEST(EvalNav, Table3RowsIntervalsAndTheReplanSweep) {
  const std::string dir = temp_path("topoplan_eval_nav_test");
  std::filesystem::remove_all(dir);
  const std::string cmd = "eval-nav --seed 3 --worlds 1 --episodes 4 --explore-steps 600 --replan-steps 5,10 "
                          "--resamples 200 --panels 2 --json --out " + dir;
  const auto r = run_topoplan(cmd);
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["controller"], "policy");  // the shipped local policy drives by default
  EXPECT_NE(j["policy"].get<std::string>().find("policy_embedded.tpw"), std::string::npos);
  ASSERT_EQ(j["tables"].size(), 2u);
  EXPECT_EQ(j["tables"][0]["replan_steps"], 5);
  EXPECT_EQ(j["tables"][1]["replan_steps"], 10);
  std::vector<std::string> order = {"random", "threshold", "custom-cost", "neural-sampling", "neural", "oracle"};
  const bool image_goal_shipped = std::filesystem::exists(source_path("weights/policy_imagegoal_embedded.tpw"));
  if (image_goal_shipped) order.insert(order.begin() + 1, "image-goal-rl");
  for (const auto& t : j["tables"]) {
    ASSERT_EQ(t["rows"].size(), order.size());
    for (std::size_t k = 0; k < order.size(); ++k) {
      const auto& rw = t["rows"][k];
      EXPECT_EQ(rw["planner"], order[k]);
      ASSERT_EQ(rw["per_episode"].size(), 4u);
      double succ = 0, spl = 0;
      for (std::size_t e = 0; e < 4; ++e) {
        const auto& ep = rw["per_episode"][e];
        // every row drives the same episodes
        EXPECT_EQ(ep["target"], t["rows"][0]["per_episode"][e]["target"]);
        EXPECT_EQ(ep["geodesic"], t["rows"][0]["per_episode"][e]["geodesic"]);
        succ += ep["success"].get<bool>();
        spl += ep["spl"].get<double>();
      }
      for (const char* m : {"success", "spl"}) {
        const auto& iv = rw[m];
        EXPECT_NEAR(iv["mean"].get<double>(), (m[0] == 's' && m[1] == 'u' ? succ : spl) / 4, 1e-6) << m;
        EXPECT_LE(iv["lo"].get<double>(), iv["mean"].get<double>());
        EXPECT_GE(iv["hi"].get<double>(), iv["mean"].get<double>());
      }
      EXPECT_TRUE(rw["paper"].is_object());  // every row has the paper's value beside it
    }
    // the paired differences are the differences of the means
    ASSERT_EQ(t["comparisons"].size(), 4u);  // 2 neural rows x 2 symbolic rows
    for (const auto& c : t["comparisons"]) {
      const nlohmann::json *a = row(t, c["planner"]), *b = row(t, c["versus"]);
      ASSERT_TRUE(a && b);
      EXPECT_NEAR(c["success_diff"]["mean"].get<double>(),
                  (*a)["success"]["mean"].get<double>() - (*b)["success"]["mean"].get<double>(), 1e-9);
      EXPECT_EQ(c["success_intervals_separated"].get<bool>(),
                (*a)["success"]["lo"].get<double>() > (*b)["success"]["hi"].get<double>());
    }
  }
  // the local policy alone on the hops the oracle row handed it
  ASSERT_TRUE(j["hops"].is_object());
  EXPECT_EQ(j["hops"]["source"], "oracle");
  EXPECT_GE(j["hops"]["hops"].get<int>(), 4);  // >= one per episode (>= 2 hops each, fewer on arrival)
  EXPECT_LE(j["hops"]["success"]["lo"].get<double>(), j["hops"]["success"]["mean"].get<double>());
  EXPECT_GE(j["hops"]["success"]["hi"].get<double>(), j["hops"]["success"]["mean"].get<double>());
  EXPECT_LE(j["hops"]["success"]["hi"].get<double>(), 1.0);
  // the random agent does not re-plan: the same walks for every m
  EXPECT_EQ((*row(j["tables"][0], "random"))["per_episode"], (*row(j["tables"][1], "random"))["per_episode"]);
  // no image-goal policy is shipped yet: its row is reported missing, not left out
  if (!image_goal_shipped) {
    ASSERT_EQ(j["missing_rows"].size(), 1u);
    EXPECT_EQ(j["missing_rows"][0]["row"], "image-goal-rl");
  }
  EXPECT_TRUE(std::filesystem::exists(dir + "/panels.png"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/episode.gif"));
  // the same seed, the same bits (the sampling rows included)
  const auto again = run_topoplan(cmd + " --no-gif");
  ASSERT_EQ(again.exit_code, 0) << again.errors;
  EXPECT_EQ(nlohmann::json::parse(again.output)["tables"], j["tables"]);
}

// With the pursuit controller the graph oracle reaches every target (as in the demo); the
// sampled policy is another controller: the same episodes, its own results, replayed.
TEST(EvalNav, ControllersAndPlannerSubsets) {
  const std::string dir = temp_path("topoplan_eval_nav_ctl");
  auto r = run_topoplan("eval-nav --seed 2 --worlds 1 --episodes 4 --planner oracle --controller pursuit --json "
                        "--no-gif --panels 0 --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  nlohmann::json j = nlohmann::json::parse(r.output);
  ASSERT_EQ(j["tables"][0]["rows"].size(), 1u);
  EXPECT_EQ(j["tables"][0]["rows"][0]["success"]["mean"].get<double>(), 1.0);
  EXPECT_TRUE(j["missing_rows"].empty());
  EXPECT_FALSE(std::filesystem::exists(dir + "/panels.png"));
  const std::string sampled = "eval-nav --seed 2 --worlds 1 --episodes 4 --planner oracle --controller policy-sampled "
                              "--json --no-gif --panels 0 --out " + dir;
  r = run_topoplan(sampled);
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["controller"], "policy-sampled");
  const auto again = run_topoplan(sampled);
  EXPECT_EQ(nlohmann::json::parse(again.output)["tables"], j["tables"]);
}

// The image-goal RL row: a policy trained on the image-goal task (here a one-update run) drives
// end to end after the random row; a point-goal policy in its place is a clear error.
// A one-update image-goal policy run (`train-policy --task image-goal EXTRA`): its directory.
std::string tiny_image_goal_run(const std::string& name, const std::string& extra) {
  const std::string run = temp_path(name);
  std::filesystem::remove_all(run);
  const auto t = run_topoplan("train-policy --task image-goal " + extra + " --out " + run +
                              " --updates 1 --envs 2 --minibatches 1 --steps 8 --no-eval");
  EXPECT_EQ(t.exit_code, 0) << t.errors;
  return run;
}

// eval-nav's Table 3 on 2 episodes of one world, with `run`'s policy as the image-goal row.
std::string image_goal_table(const std::string& run, const std::string& replan_steps, int max_steps) {
  return "eval-nav --seed 2 --worlds 1 --episodes 2 --explore-steps 600 --replan-steps " + replan_steps +
         " --max-steps " + std::to_string(max_steps) + " --panels 0 --no-gif --json --out " + run + "_eval" +
         " --image-goal-policy " + run + "/policy.tpw";
}

TEST(EvalNav, ImageGoalRow) {
  const std::string run = tiny_image_goal_run("topoplan_eval_nav_image_goal_run", "");
  const auto r = run_topoplan(image_goal_table(run, "5,10", 60));
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_TRUE(j["missing_rows"].empty());
  for (const auto& table : j["tables"]) {
    ASSERT_GE(table["rows"].size(), 2u);
    EXPECT_EQ(table["rows"][1]["planner"], "image-goal-rl");
    for (const auto& ep : table["rows"][1]["per_episode"]) {
      EXPECT_LE(ep["steps"].get<int>(), 60);
      EXPECT_EQ(ep["success"].get<bool>(), ep["outcome"] == "arrived" && ep["final_geodesic"].get<double>() <= 0.2);
    }
  }
  // no re-planning: the same episodes for every m
  EXPECT_EQ(j["tables"][0]["rows"][1]["per_episode"], j["tables"][1]["rows"][1]["per_episode"]);
  const auto bad = run_topoplan("eval-nav --worlds 1 --episodes 1 --image-goal-policy " + source_path("weights/policy_embedded.tpw"));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.errors.find("image-goal policy reads 8 channels"), std::string::npos) << bad.errors;
}

// The image-goal row of a policy that reads its goal through f_link's encoder (train-policy
// --goal-encoder): eval-nav gives it the maps' f_link file unless --goal-encoder names one, and
// eval-policy needs the same file; run.json records which.
TEST(EvalNav, ImageGoalRowThroughTheGoalEncoder) {
  const std::string link = source_path("weights/link_embedded.tpw");
  const std::string run = tiny_image_goal_run("topoplan_eval_nav_goal_encoder_run", "--goal-encoder " + link);
  const nlohmann::json meta = nlohmann::json::parse(std::ifstream(run + "/run.json"));
  EXPECT_EQ(meta["goal_encoder"], link);
  EXPECT_EQ(meta["channels"], 4);
  EXPECT_EQ(meta["goal_dim"], 3 * 64 + 1);
  EXPECT_EQ(meta["goal_encoder_crc32"].get<std::string>().size(), 8u);
  const std::string cmd = image_goal_table(run, "5", 40);
  const auto r = run_topoplan(cmd);
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_TRUE(j["missing_rows"].empty());
  EXPECT_EQ(j["tables"][0]["rows"][1]["planner"], "image-goal-rl");
  for (const auto& ep : j["tables"][0]["rows"][1]["per_episode"]) EXPECT_LE(ep["steps"].get<int>(), 40);
  // the same file named: the same episodes
  const auto named = run_topoplan(cmd + " --goal-encoder " + link);
  ASSERT_EQ(named.exit_code, 0) << named.errors;
  EXPECT_EQ(nlohmann::json::parse(named.output)["tables"][0]["rows"][1], j["tables"][0]["rows"][1]);
  // not a link classifier: a clear error naming the file
  const auto bad = run_topoplan(cmd + " --goal-encoder " + source_path("weights/policy_embedded.tpw"));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.errors.find("policy_embedded.tpw"), std::string::npos) << bad.errors;
  // eval-policy: without the encoder the file names no task; with it, image-goal episodes
  const std::string eval = "eval-policy --weights " + run + "/policy.tpw --episodes 2 --max-steps 20 --resamples 10 --json";
  const auto blind = run_topoplan(eval);
  EXPECT_EQ(blind.exit_code, 1);
  EXPECT_NE(blind.errors.find("--goal-encoder"), std::string::npos) << blind.errors;
  const auto seen = run_topoplan(eval + " --goal-encoder " + link);
  ASSERT_EQ(seen.exit_code, 0) << seen.errors;
  const nlohmann::json e = nlohmann::json::parse(seen.output);
  EXPECT_EQ(e["task"], "image-goal");
  EXPECT_EQ(e["goal_encoder"], link);
  EXPECT_EQ(e["agents"]["policy"]["episodes"], 2);
  // --goal-encoder belongs to the image-goal task
  EXPECT_EQ(run_topoplan("train-policy --goal-encoder " + link + " --out " + run + "_pg --updates 1").exit_code, 2);
  EXPECT_EQ(run_topoplan("eval-policy --weights " + source_path("weights/policy_embedded.tpw") + " --episodes 1 --goal-encoder " + link).exit_code, 2);
}

TEST(EvalNav, RejectsBadUsage) {
  for (const char* bad : {"--replan-steps 0", "--replan-steps 5,x", "--replan-steps ,", "--panels -1",
                                 "--resamples -2", "--controller teleport", "--controller pursuit --policy x.tpw", "--controller pursuit --carry-policy-state",
                                 "--planner dijkstra", "--worlds 0", "--bogus 1", "--planner oracle --image-goal-policy x.tpw",
                                 "--controller pursuit --stop-gate 0.1", "--stop-gate -0.1", "--stop-gate abc",
                                 "--planner oracle --goal-encoder x.tpw"}) {
    const auto r = run_topoplan(std::string("eval-nav ") + bad + " --out " + temp_path("topoplan_eval_nav_never"));
    EXPECT_EQ(r.exit_code, 2) << bad << ": " << r.errors;
    EXPECT_EQ(r.output, "") << bad;
  }
  const auto r = run_topoplan("eval-nav --policy /nonexistent/policy.tpw");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("/nonexistent/policy.tpw"), std::string::npos) << r.errors;
  // demo's --replan-steps takes one value
  EXPECT_EQ(run_topoplan("demo --replan-steps 5,10").exit_code, 2);
}

}  // namespace
}  // namespace tp::testing
