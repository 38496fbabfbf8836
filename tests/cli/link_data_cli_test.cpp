// End to end through the topoplan binary: gen-data (the same bytes with 1 or 2 threads, after
// --stop-after and a rerun, from --shard 0/2 + 1/2 merged), train-link stopped and resumed, and
// eval-link on the exported best.tpw, link-graphs and the demo's maps with it; bad usage and bad
// input.
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_helpers.h"

namespace tp::testing {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

void expect_same(const std::string& a, const std::string& b) {
  for (const char* f : {"train.tpx", "val.tpx", "test.tpx", "manifest.json", "stats.json"})
    EXPECT_EQ(slurp(a + "/" + f), slurp(b + "/" + f)) << f;
}

const char* kTiny = " --train 2 --val 1 --test 1 --steps 150 --nodes 8 --seed 4";

TEST(LinkDataCli, GenDataThreadsResumeShards) {
  const std::string root = temp_path("cli_gen_data");
  fs::remove_all(root);
  auto r = run_topoplan("gen-data --out " + root + "/a --threads 1 --json" + kTiny);
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const json j = json::parse(r.output);
  EXPECT_TRUE(j["complete"].get<bool>());
  EXPECT_EQ(j["worlds"], 4);
  EXPECT_EQ(j["splits"]["train"]["worlds"], 2);
  EXPECT_GT(j["splits"]["train"]["pairs"].get<int>(), 0);
  EXPECT_GT(j["bytes_per_world"].get<double>(), 0.0);
  ASSERT_EQ(run_topoplan("gen-data --out " + root + "/b --threads 2" + std::string(kTiny)).exit_code, 0);
  expect_same(root + "/a", root + "/b");
  // stopped after one world, then the same command again
  r = run_topoplan("gen-data --out " + root + "/c --stop-after 1" + std::string(kTiny));
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  EXPECT_NE(r.output.find("stopped"), std::string::npos) << r.output;
  ASSERT_EQ(run_topoplan("gen-data --out " + root + "/c" + std::string(kTiny)).exit_code, 0);
  expect_same(root + "/a", root + "/c");
  // shards and their merge
  ASSERT_EQ(run_topoplan("gen-data --out " + root + "/s0 --shard 0/2" + std::string(kTiny)).exit_code, 0);
  ASSERT_EQ(run_topoplan("gen-data --out " + root + "/s1 --shard 1/2" + std::string(kTiny)).exit_code, 0);
  r = run_topoplan("gen-data --merge --out " + root + "/m " + root + "/s0 " + root + "/s1");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  expect_same(root + "/a", root + "/m");
  // other options on a data set's directory, bad usage, a floor plan that does not exist
  r = run_topoplan("gen-data --out " + root + "/a --train 3 --val 1 --test 1 --steps 150 --nodes 8 --seed 4");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("another data set"), std::string::npos) << r.errors;
  EXPECT_EQ(run_topoplan("gen-data --out " + root + "/x --shard 2/2").exit_code, 2);
  EXPECT_EQ(run_topoplan("gen-data --out " + root + "/x --bogus 1").exit_code, 2);
  EXPECT_EQ(run_topoplan("gen-data --out " + root + "/x --floorplan /nonexistent.png").exit_code, 1);
  EXPECT_FALSE(fs::exists(root + "/x"));
}

// --explorer learned finds the shipped explorative policy, walks with it (the same bytes for 1
// and 2 threads) and names it in the manifest; its options are refused where they do not apply.
TEST(LinkDataCli, GenDataWithTheShippedLearnedExplorer) {
  const std::string root = temp_path("cli_gen_data_learned");
  fs::remove_all(root);
  auto r = run_topoplan("gen-data --out " + root + "/a --threads 1 --explorer learned" + std::string(kTiny));
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  ASSERT_EQ(run_topoplan("gen-data --out " + root + "/b --threads 2 --explorer learned" + std::string(kTiny)).exit_code, 0);
  expect_same(root + "/a", root + "/b");
  const json m = json::parse(slurp(root + "/a/manifest.json"));
  EXPECT_EQ(m["explorer"], "learned");
  EXPECT_TRUE(m.contains("explorer_weights_crc32"));
  ASSERT_EQ(run_topoplan("gen-data --out " + root + "/f --threads 1" + std::string(kTiny)).exit_code, 0);
  EXPECT_NE(slurp(root + "/a/train.tpx"), slurp(root + "/f/train.tpx"));  // another walk
  // the same directory with the frontier explorer is another data set
  EXPECT_NE(run_topoplan("gen-data --out " + root + "/a --threads 1" + std::string(kTiny)).exit_code, 0);
  EXPECT_NE(run_topoplan("gen-data --out " + root + "/x --explorer teleport" + std::string(kTiny)).exit_code, 0);
  EXPECT_NE(run_topoplan("gen-data --out " + root + "/x --explorer-weights weights/explore_embedded.tpw" +
                         std::string(kTiny)).exit_code, 0);  // without --explorer learned
  // a point-goal policy is not an explorer
  r = run_topoplan("gen-data --out " + root + "/x --explorer learned --explorer-weights " + source_path("weights/policy_embedded.tpw") +
                   std::string(kTiny));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.errors.find("train-explore"), std::string::npos) << r.errors;
  EXPECT_FALSE(fs::exists(root + "/x/manifest.json"));
  fs::remove_all(root);
}

TEST(LinkDataCli, TrainResumeEvaluate) {
  const std::string root = temp_path("cli_train_link");
  fs::remove_all(root);
  ASSERT_EQ(run_topoplan("gen-data --out " + root + "/d" + std::string(kTiny)).exit_code, 0);
  const std::string train = "train-link --data " + root + "/d --out " + root + "/run --epochs 2 --batch 16 --json";
  auto r = run_topoplan(train + " --time-limit-min 0.000001");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  EXPECT_FALSE(json::parse(r.output)["finished"].get<bool>());
  r = run_topoplan(train + " --resume");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const json j = json::parse(r.output);
  EXPECT_TRUE(j["finished"].get<bool>());
  EXPECT_EQ(j["epoch"], 2);
  EXPECT_TRUE(j["test"].contains("pairs"));
  for (const char* f : {"best.tpw", "last.tpw", "loss.png", "val.png", "metrics.jsonl", "run.json", "test/eval.json",
                        "test/reliability.png", "test/roc.png"})
    EXPECT_TRUE(fs::exists(root + "/run/" + f)) << f;
  r = run_topoplan("eval-link --weights " + root + "/run/best.tpw --data " + root + "/d --split val --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const json e = json::parse(r.output);
  EXPECT_GT(e["pairs"]["count"].get<int>(), 0);
  EXPECT_GT(e["retrieval"]["queries"].get<int>(), 0);
  // graphs with learned E for the planner, and the demo's maps through the same f_link
  r = run_topoplan("link-graphs --data " + root + "/d --weights " + root + "/run/best.tpw --out " + root + "/g --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const json g = json::parse(r.output);
  EXPECT_EQ(g["train"]["graphs"], 2);
  EXPECT_EQ(g["test"]["graphs"], 1);
  for (const char* f : {"train.tpg", "val.tpg", "test.tpg", "link_graphs.json"}) EXPECT_TRUE(fs::exists(root + "/g/" + f)) << f;
  r = run_topoplan("demo --worlds 1 --episodes 1 --explore-steps 150 --nodes 8 --min-hops 1 --min-geodesic 0 "
                   "--planner custom-cost --no-gif --out " + root + "/demo --link-weights " + root + "/run/best.tpw --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  EXPECT_EQ(json::parse(r.output)["edges"], "f_link");
  // a planner file is not a link classifier; a damaged data set is refused
  ASSERT_EQ(run_topoplan("init --model planner --config embedded -o " + root + "/planner.tpw").exit_code, 0);
  EXPECT_EQ(run_topoplan("eval-link --weights " + root + "/planner.tpw --data " + root + "/d").exit_code, 1);
  std::string bytes = slurp(root + "/d/test.tpx");
  bytes[bytes.size() / 2] ^= 0x5a;
  std::ofstream(root + "/d/test.tpx", std::ios::binary) << bytes;
  r = run_topoplan("eval-link --weights " + root + "/run/best.tpw --data " + root + "/d");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("CRC"), std::string::npos) << r.errors;
}

}  // namespace
}  // namespace tp::testing
