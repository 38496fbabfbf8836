// End to end through the topoplan binary: gen-graphs -> train-planner (stopped, then resumed)
// -> eval-planner --json, plus bad usage.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli/cli_helpers.h"
#include "data/graph.h"
#include "train/synthetic_graphs.h"

namespace {

using tp::testing::CommandResult;
using tp::testing::run_topoplan;

// runs `topoplan <args>`, its stdout (and stderr after it with `with_stderr`) into `out`; the
// exit status
int topoplan(const std::string& args, std::string* out = nullptr, bool with_stderr = false) {
  const CommandResult r = run_topoplan(args);
  if (out) *out = with_stderr ? r.output + r.errors : r.output;
  return r.exit_code;
}

TEST(TrainCli, GenTrainResumeEvaluate) {
  const std::string dir = std::string(::testing::TempDir()) + "/tp_train_cli";
  std::filesystem::remove_all(dir);
  ASSERT_EQ(topoplan("gen-graphs --out " + dir + "/g --train 12 --val 4 --test 4 --n-min 5 --n-max 8 --seed 3"), 0);
  EXPECT_TRUE(std::filesystem::exists(dir + "/g/train.tpg"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/g/manifest.json"));
  const std::string train = "train-planner --graphs " + dir + "/g --out " + dir +
                            "/run --config embedded --width 8 --steps 2 --epochs 2 --batch 4 --threads 2 --json";
  // the first run stops at once (time limit 0.0001 min); the second resumes and finishes
  std::string out;
  ASSERT_EQ(topoplan(train + " --time-limit-min 0.000001", &out), 0);
  auto j = nlohmann::json::parse(out, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << out;
  EXPECT_FALSE(j["finished"].get<bool>());
  ASSERT_EQ(topoplan(train + " --resume", &out), 0);
  j = nlohmann::json::parse(out, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << out;
  EXPECT_TRUE(j["finished"].get<bool>());
  EXPECT_EQ(j["step"].get<int>(), 6);
  EXPECT_TRUE(std::filesystem::exists(dir + "/run/best.tpw"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/run/loss.png"));
  std::ifstream m(dir + "/run/metrics.jsonl");
  int lines = 0;
  std::string line;
  while (std::getline(m, line)) lines += !line.empty();
  EXPECT_EQ(lines, 2);
  ASSERT_EQ(topoplan("eval-planner --graphs " + dir + "/g --weights " + dir + "/run/best.tpw --resamples 50 --json", &out), 0);
  j = nlohmann::json::parse(out, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << out;
  ASSERT_GE(j["methods"].size(), 4u);
  // the oracle scores 1
  for (const auto& mth : j["methods"]) {
    if (mth["method"].get<std::string>().find("oracle") != std::string::npos) {
      EXPECT_DOUBLE_EQ(mth["test"]["acc"]["mean"].get<double>(), 1.0);
    }
  }
  // the report with its pictures: two maps, each shown in report.md with every planner's walk
  ASSERT_EQ(topoplan("eval-planner --graphs " + dir + "/g --weights " + dir + "/run/best.tpw --resamples 20 --pictures 2 "
                     "--thresholds 0.5 --lambdas 1 --out " + dir + "/report", &out), 0);
  EXPECT_TRUE(std::filesystem::exists(dir + "/report/map_0.png"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/report/map_1.png"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/report/map_2.png"));
  std::ifstream md(dir + "/report/report.md");
  const std::string report((std::istreambuf_iterator<char>(md)), {});
  EXPECT_NE(report.find("## Maps"), std::string::npos);
  EXPECT_NE(report.find("](map_1.png)"), std::string::npos);
  EXPECT_NE(report.find("- true path: reached in"), std::string::npos);
  EXPECT_NE(report.find("- neural (GT adjacency input): "), std::string::npos) << report;  // (this run's model)
  EXPECT_EQ(topoplan("eval-planner --graphs " + dir + "/g --pictures -1 --out " + dir + "/report"), 2);
  // warm start from that file; a file of another width is refused before anything is written
  ASSERT_EQ(topoplan("train-planner --graphs " + dir + "/g --out " + dir + "/warm --config embedded --width 8 --steps 2 "
               "--epochs 1 --batch 4 --threads 2 --json --init " + dir + "/run/best.tpw", &out), 0);
  j = nlohmann::json::parse(out, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << out;
  EXPECT_TRUE(j["finished"].get<bool>());
  // also into another input mode: the ground-truth model starts a mod-drop run
  ASSERT_EQ(topoplan("train-planner --graphs " + dir + "/g --out " + dir + "/warm_moddrop --config embedded --width 8 "
               "--steps 2 --input moddrop --epochs 1 --batch 4 --threads 2 --json --init " + dir + "/run/best.tpw", &out), 0);
  EXPECT_TRUE(std::filesystem::exists(dir + "/warm_moddrop/best.tpw"));
  EXPECT_EQ(topoplan("train-planner --graphs " + dir + "/g --out " + dir + "/warm16 --config embedded --width 16 "
               "--steps 2 --epochs 1 --batch 4 --init " + dir + "/run/best.tpw"), 2);
  EXPECT_FALSE(std::filesystem::exists(dir + "/warm16/best.tpw"));
  std::filesystem::remove_all(dir);
}

// Graphs without ground truth have no labels: train-planner refuses them (train or val split)
// with a message naming the graph, exits 1 and creates nothing, as eval-planner refuses them.
TEST(TrainCli, GraphsWithoutGroundTruthAreRefusedAndNothingIsWritten) {
  const std::string dir = std::string(::testing::TempDir()) + "/tp_train_cli_no_gt";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir + "/g");
  tp::train::SynthConfig sc;
  sc.n_min = 5;
  sc.n_max = 8;
  std::vector<tp::data::Graph> with_gt, without_gt;
  for (int k = 0; k < 6; ++k) {
    with_gt.push_back(tp::train::generate_graph(sc, 900 + k));
    without_gt.push_back(with_gt.back());
    without_gt.back().ground_truth_adjacency.clear();
  }
  tp::ErrorDetail d;
  const std::string train = "train-planner --graphs " + dir + "/g --out " + dir +
                            "/run --config embedded --width 8 --steps 2 --epochs 1 --batch 4 --threads 1";
  for (int split = 0; split < 2; ++split) {
    SCOPED_TRACE(split == 0 ? "train split without E*" : "val split without E*");
    ASSERT_EQ(tp::data::write_graphs_binary(dir + "/g/train.tpg", split == 0 ? without_gt : with_gt, &d), TP_OK);
    ASSERT_EQ(tp::data::write_graphs_binary(dir + "/g/val.tpg", without_gt, &d), TP_OK);
    std::string out;
    EXPECT_EQ(topoplan(train, &out, true), 1);
    EXPECT_NE(out.find(std::string(split == 0 ? "train.tpg" : "val.tpg") + ": graph 0 has no ground_truth_adjacency"),
              std::string::npos)
        << out;
    EXPECT_FALSE(std::filesystem::exists(dir + "/run"));
  }
  std::filesystem::remove_all(dir);
}

TEST(TrainCli, BadUsage) {
  EXPECT_EQ(topoplan("gen-graphs"), 2);
  EXPECT_EQ(topoplan("gen-graphs --out /tmp/x --n-max 40"), 2);
  EXPECT_EQ(topoplan("train-planner --graphs /nonexistent --out /tmp/x"), 1);
  EXPECT_EQ(topoplan("train-planner --graphs /tmp --out /tmp/x --input nope"), 2);
  EXPECT_EQ(topoplan("eval-planner --graphs /nonexistent"), 1);
  EXPECT_EQ(topoplan("eval-planner --graphs /tmp --thresholds 2"), 2);
}

}  // namespace
