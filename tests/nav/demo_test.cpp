// End to end: `topoplan demo` (tools/topoplan/cmd_demo.cpp) on a small run, when the command-line
// binary has been built next to this test (skipped otherwise: test_nav does not depend on it).
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

namespace {

bool exists(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0;
}

// Runs a command, returns its exit status and stdout.
int run(const std::string& cmd, std::string* out) {
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return -1;
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out->append(buf, n);
  const int status = pclose(p);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

const std::string kBin = std::string(TOPOPLAN_BIN_DIR) + "/topoplan";

TEST(Demo, ReportsSuccessAndSplForEveryPlannerOnTheSameEpisodes) {
  if (!exists(kBin)) GTEST_SKIP() << "no " << kBin;
  const std::string dir = ::testing::TempDir() + "topoplan_demo_test";
  std::string out;
  ASSERT_EQ(run(kBin + " demo --seed 2 --episodes 4 --planner all --json --out " + dir + " 2>/dev/null", &out), 0);
  const nlohmann::json j = nlohmann::json::parse(out);
  ASSERT_GE(j["planners"].size(), 3u);  // oracle, threshold, custom-cost (+ neural when weights exist)
  for (const auto& r : j["planners"]) {
    ASSERT_EQ(r["per_episode"].size(), 4u);
    double succ = 0, spl = 0;
    for (const auto& e : r["per_episode"]) {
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
    EXPECT_NEAR(r["success_rate"].get<double>(), succ / 4, 1e-9);
    EXPECT_NEAR(r["spl"].get<double>(), spl / 4, 1e-6);
  }
  // the graph oracle plans on the ground truth: it reaches every target
  EXPECT_EQ(j["planners"][0]["planner"], "oracle");
  EXPECT_EQ(j["planners"][0]["success_rate"].get<double>(), 1.0);
  EXPECT_TRUE(exists(dir + "/episode0_oracle.png"));
  EXPECT_TRUE(exists(dir + "/episode0.gif"));
  // same seed, same numbers
  std::string again;
  ASSERT_EQ(run(kBin + " demo --seed 2 --episodes 4 --planner all --json --no-gif --out " + dir + " 2>/dev/null", &again), 0);
  EXPECT_EQ(nlohmann::json::parse(again)["planners"], j["planners"]);
}

TEST(Demo, RejectsBadUsage) {
  if (!exists(kBin)) GTEST_SKIP() << "no " << kBin;
  std::string out;
  EXPECT_EQ(run(kBin + " demo --planner dijkstra 2>&1", &out), 2);
  EXPECT_NE(out.find("--planner"), std::string::npos);
  out.clear();
  EXPECT_EQ(run(kBin + " demo --sample --planner threshold 2>&1", &out), 2);
  out.clear();
  EXPECT_EQ(run(kBin + " demo --episodes 0 2>&1", &out), 2);
  out.clear();
  EXPECT_EQ(run(kBin + " demo --planner neural --weights /nonexistent.tpw 2>&1", &out), 1);
  EXPECT_NE(out.find("nonexistent"), std::string::npos);
}

}  // namespace
