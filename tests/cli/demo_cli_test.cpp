// End to end: `topoplan demo` (tools/topoplan/cmd_demo.cpp) on small runs: every planner on the
// same episodes, the shipped weights found from any directory, floor plans, graph files, and
// bad input.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "cli_helpers.h"
#include "data/graph.h"

namespace tp::testing {
namespace {

bool exists(const std::string& path) { return std::filesystem::exists(path); }

std::vector<std::string> planner_names(const nlohmann::json& j) {
  std::vector<std::string> names;
  for (const auto& r : j["planners"]) names.push_back(r["planner"]);
  return names;
}

TEST(Demo, ReportsSuccessAndSplForEveryPlannerOnTheSameEpisodes) {
  const std::string dir = temp_path("topoplan_demo_test");
  // the pursuit controller: the graph oracle's waypoints then always lead to the target
  const auto r = run_topoplan("demo --seed 2 --episodes 4 --planner all --controller pursuit --json --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  ASSERT_GE(j["planners"].size(), 3u);  // oracle, threshold, custom-cost (+ neural when weights exist)
  for (const auto& p : j["planners"]) {
    ASSERT_EQ(p["per_episode"].size(), 4u);
    double succ = 0, spl = 0;
    for (const auto& e : p["per_episode"]) {
      const bool s = e["success"];
      const double v = e["spl"];
      EXPECT_GE(e["hops"].get<int>(), 2);
      EXPECT_LE(e["steps"].get<int>(), 500);
      EXPECT_EQ(e["plans_computed"].get<int>(), 1);  // one plan per episode: the cache works
      if (s) {
        EXPECT_GT(v, 0.0);
        EXPECT_LE(v, 1.0);
        EXPECT_LE(e["final_geodesic"].get<double>(), 0.2);
      } else {
        EXPECT_EQ(v, 0.0);
      }
      succ += s;
      spl += v;
    }
    EXPECT_NEAR(p["success_rate"].get<double>(), succ / 4, 1e-9);
    EXPECT_NEAR(p["spl"].get<double>(), spl / 4, 1e-6);
  }
  // the graph oracle plans on the ground truth: it reaches every target
  EXPECT_EQ(j["planners"][0]["planner"], "oracle");
  EXPECT_EQ(j["planners"][0]["success_rate"].get<double>(), 1.0);
  EXPECT_TRUE(exists(dir + "/episode0_oracle.png"));
  EXPECT_TRUE(exists(dir + "/episode0.gif"));
  // same seed, same numbers
  const auto again = run_topoplan("demo --seed 2 --episodes 4 --planner all --controller pursuit --json --no-gif --out " + dir);
  ASSERT_EQ(again.exit_code, 0) << again.errors;
  EXPECT_EQ(nlohmann::json::parse(again.output)["planners"], j["planners"]);
}

TEST(Demo, FindsTheShippedWeightsFromAnotherDirectory) {
  ASSERT_TRUE(exists(source_path("weights/planner_sim_embedded.tpw")));
  ASSERT_TRUE(exists(source_path("weights/planner_probs_embedded.tpw")));
  const std::string cwd = temp_path("topoplan_demo_elsewhere");
  std::filesystem::create_directories(cwd);
  const auto r = run_topoplan("demo --episodes 1 --explore-steps 600 --planner all --no-gif --json --out pictures", cwd);
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  const auto names = planner_names(j);
  EXPECT_NE(std::find(names.begin(), names.end(), "neural"), names.end()) << r.errors;
  // the shipped local policy drives by default, found from here too
  EXPECT_EQ(j["controller"], "policy");
  EXPECT_NE(j["policy"].get<std::string>().find("policy_embedded.tpw"), std::string::npos);
  EXPECT_EQ(r.errors.find("no policy weights"), std::string::npos) << r.errors;
  EXPECT_NE(std::find(names.begin(), names.end(), "neural-sampling"), names.end());
  EXPECT_EQ(r.errors.find("no planner weights"), std::string::npos) << r.errors;
  EXPECT_TRUE(exists(cwd + "/pictures/episode0_neural.png"));  // --out relative to where it runs
  // maps with f_link's E get the planner trained on such maps; noise-model maps the one trained
  // on the synthetic noise model
  EXPECT_NE(j["weights"].get<std::string>().find("planner_sim_embedded.tpw"), std::string::npos) << j["weights"];
  const auto noise = run_topoplan("demo --episodes 1 --explore-steps 600 --planner neural --noise-links --no-gif --json --out pictures", cwd);
  ASSERT_EQ(noise.exit_code, 0) << noise.errors;
  EXPECT_NE(nlohmann::json::parse(noise.output)["weights"].get<std::string>().find("planner_probs_embedded.tpw"),
            std::string::npos);
}

TEST(Demo, RunsOnTextAndPngFloorPlans) {
  const std::string dir = temp_path("topoplan_demo_plans");
  // the text plan is small: shorter episodes than the apartments' defaults
  auto r = run_topoplan("demo --floorplan " + source_path("examples/floorplans/two_rooms.txt") +
                        " --min-geodesic 1 --episodes 2 --planner oracle --controller pursuit --json --no-gif --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  nlohmann::json j = nlohmann::json::parse(r.output);
  ASSERT_EQ(j["worlds"].size(), 1u);
  EXPECT_NE(j["worlds"][0]["floorplan"].get<std::string>().find("two_rooms.txt"), std::string::npos);
  EXPECT_EQ(j["planners"][0]["per_episode"].size(), 2u);
  EXPECT_EQ(j["planners"][0]["success_rate"].get<double>(), 1.0);
  // two PNG worlds (seeds 5 and 6) of one plan, maps written as graph files
  const std::string graphs = temp_path("topoplan_demo_graphs");
  std::filesystem::remove_all(graphs);
  r = run_topoplan("demo --seed 5 --worlds 2 --floorplan " + source_path("examples/floorplans/small_flat.png") +
                   " --m-per-px 0.05 --episodes 2 --explore-steps 300 --planner custom-cost --json --no-gif --out " + dir +
                   " --graphs " + graphs);
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  j = nlohmann::json::parse(r.output);
  ASSERT_EQ(j["worlds"].size(), 2u);
  EXPECT_EQ(j["worlds"][1]["seed"], 6);
  EXPECT_EQ(j["planners"][0]["per_episode"].size(), 4u);
  for (int seed : {5, 6}) {
    data::Graph g;
    ErrorDetail e;
    ASSERT_EQ(data::read_graph_json(graphs + "/map_" + std::to_string(seed) + ".json", &g, &e), TP_OK) << e.text;
    EXPECT_TRUE(g.has_ground_truth());
    EXPECT_EQ(g.n, j["worlds"][seed - 5]["nodes"].get<int>());
    EXPECT_EQ(g.metadata["seed"].get<int>(), seed);
  }
}

TEST(Demo, BadFloorPlansAreClearErrorsAndWriteNothing) {
  const std::string out = temp_path("topoplan_demo_never");
  std::filesystem::remove_all(out);
  const std::string bad = temp_path("topoplan_demo_bad_plan.txt");
  std::ofstream(bad) << "hello\n";
  for (const std::string& plan : {std::string("/nonexistent/plan.txt"), bad, temp_path("plan.jpg")}) {
    const auto r = run_topoplan("demo --floorplan " + plan + " --out " + out);
    EXPECT_EQ(r.exit_code, 1) << plan;
    EXPECT_NE(r.errors.find(plan), std::string::npos) << r.errors;
    EXPECT_FALSE(exists(out));
  }
  // the second of two plans is bad: nothing runs
  const auto r = run_topoplan("demo --floorplan " + source_path("examples/floorplans/two_rooms.txt") + "," + bad +
                              " --out " + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.output, "");
  EXPECT_FALSE(exists(out));
}

// --fallback adds the neural rows again with the fallback, the other rows unchanged; on these
// seeded episodes the rows with the fallback re-plan into a loop no more often than without it.
TEST(Demo, LoopFallbackRows) {
  const std::string dir = temp_path("topoplan_demo_fallback");
  const auto a = run_topoplan("demo --seed 2 --episodes 4 --planner all --json --no-gif --out " + dir);
  const auto b = run_topoplan("demo --seed 2 --episodes 4 --planner all --json --no-gif --fallback custom-cost --out " + dir);
  ASSERT_EQ(a.exit_code, 0) << a.errors;
  ASSERT_EQ(b.exit_code, 0) << b.errors;
  const nlohmann::json ja = nlohmann::json::parse(a.output), jb = nlohmann::json::parse(b.output);
  std::vector<std::string> expect = planner_names(ja);
  for (const std::string& n : planner_names(ja))
    if (n.rfind("neural", 0) == 0) expect.push_back(n + "+custom-cost");
  ASSERT_EQ(planner_names(jb), expect);
  for (std::size_t r = 0; r < ja["planners"].size(); ++r) EXPECT_EQ(ja["planners"][r], jb["planners"][r]);
  for (const auto& p : jb["planners"]) {
    const std::string n = p["planner"];
    if (n.find('+') == std::string::npos) continue;
    const std::string base = n.substr(0, n.find('+'));
    for (const auto& q : ja["planners"])
      if (q["planner"] == base) {
        EXPECT_LE(p["mean_loop_replans"].get<double>(), q["mean_loop_replans"].get<double>()) << n;
      }
  }
  EXPECT_EQ(run_topoplan("demo --fallback sometimes").exit_code, 2);
}

TEST(Demo, RejectsBadUsage) {
  auto r = run_topoplan("demo --planner dijkstra");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.errors.find("--planner"), std::string::npos);
  EXPECT_EQ(run_topoplan("demo --sample --planner threshold").exit_code, 2);
  EXPECT_EQ(run_topoplan("demo --episodes 0").exit_code, 2);
  EXPECT_EQ(run_topoplan("demo --min-hops 0").exit_code, 2);
  EXPECT_EQ(run_topoplan("demo --floorplan ,").exit_code, 2);
  r = run_topoplan("demo --planner neural --weights /nonexistent.tpw");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("nonexistent"), std::string::npos);
}

}  // namespace
}  // namespace tp::testing
