// The command line under `mpirun -np 2 --oversubscribe` (docs/scale-out.md), end to end: the
// shards of gen-graphs and gen-data merged by rank 0 are the bytes of one process; train-planner
// on 2 ranks x 1 thread gives the weights of 1 rank x 2 threads bit for bit; a rank killed mid-run
// ends the job with a message, and --resume from rank 0's checkpoint reaches the uninterrupted
// run's weights; --shard under mpirun is refused; train-link on 2 ranks x 1 thread = 1 rank x 2;
// train-policy (DD-PPO) on 2 and 3 ranks = one process, and resumed after a killed rank on 2
// ranks or on one. Skipped, saying why, in a build without MPI.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli_helpers.h"
#include "common/temp_files.h"
#include "topoplan/core/file_io.h"

namespace tp::testing {
namespace {

namespace fs = std::filesystem;

#ifdef TOPOPLAN_MPIEXEC
#define SKIP_WITHOUT_MPI()
#else
#define SKIP_WITHOUT_MPI() GTEST_SKIP() << "built without MPI (TOPOPLAN_WITH_MPI off or no MPI found at configure)"
#endif

constexpr int kTimeout = 120;  // a hung job fails the test instead of the suite's budget

std::string fresh_dir(const std::string& name) { return test::fresh_dir("mpi_cli", name); }

std::vector<uint8_t> bytes_of(const std::string& path) {
  std::vector<uint8_t> b;
  EXPECT_EQ(read_file(path, &b, nullptr), TP_OK) << path;
  return b;
}

// manifest.json names its own directory in the split paths: compared with that name replaced
std::string text_without(const std::string& path, const std::string& dir) {
  const std::vector<uint8_t> b = bytes_of(path);
  std::string s(b.begin(), b.end());
  for (std::size_t at; (at = s.find(dir)) != std::string::npos;) s.replace(at, dir.size(), "DIR");
  return s;
}

TEST(MpiCli, GenGraphsShardsMergeToTheBytesOfOneProcess) {
  SKIP_WITHOUT_MPI();
  const std::string dir = fresh_dir("gen_graphs");
  // 13 / 3 / 4 graphs: odd counts, so the ranks' shares differ
  const std::string args = " --train 13 --val 3 --test 4 --n-min 5 --n-max 9 --seed 4 --json-examples 2";
  const CommandResult one = run_program("topoplan", "gen-graphs --out " + dir + "/one" + args, "", kTimeout);
  ASSERT_EQ(one.exit_code, 0) << one.errors;
  const CommandResult two = run_topoplan_on_ranks(2, "gen-graphs --out " + dir + "/two" + args + " --json", kTimeout);
  ASSERT_EQ(two.exit_code, 0) << two.errors;
  for (const char* f : {"train.tpg", "val.tpg", "test.tpg", "json/train_0.json", "json/val_1.json"})
    EXPECT_EQ(bytes_of(dir + "/one/" + f), bytes_of(dir + "/two/" + f)) << f;
  EXPECT_EQ(text_without(dir + "/one/manifest.json", dir + "/one"), text_without(dir + "/two/manifest.json", dir + "/two"));
  EXPECT_TRUE(fs::exists(dir + "/two/shards/1-of-2/train.tpg"));
  EXPECT_NE(two.output.find("\"ranks\":2"), std::string::npos) << two.output;  // rank 0 alone reports
  // and says what each rank made: graphs i % 2 == r of each split, 7 + 2 + 2 and 6 + 1 + 2
  const nlohmann::json report = nlohmann::json::parse(two.output);
  ASSERT_EQ(report.at("per_rank").size(), 2u) << two.output;
  EXPECT_EQ(report["per_rank"][0].at("graphs").get<int>(), 11);
  EXPECT_EQ(report["per_rank"][1].at("graphs").get<int>(), 9);
  EXPECT_GE(report["per_rank"][1].at("wait_s").get<double>(), 0.0);
}

TEST(MpiCli, GenDataShardsMergeToTheBytesOfOneProcess) {
  SKIP_WITHOUT_MPI();
  const std::string dir = fresh_dir("gen_data");
  const std::string args = " --train 3 --val 1 --test 1 --steps 150 --nodes 8 --image 16 --seed 2 --threads 1 --json";
  const CommandResult one = run_program("topoplan", "gen-data --out " + dir + "/one" + args, "", kTimeout);
  ASSERT_EQ(one.exit_code, 0) << one.errors;
  const CommandResult two = run_topoplan_on_ranks(2, "gen-data --out " + dir + "/two" + args, kTimeout);
  ASSERT_EQ(two.exit_code, 0) << two.errors;
  for (const char* f : {"manifest.json", "train.tpx", "val.tpx", "test.tpx", "stats.json"})
    EXPECT_EQ(bytes_of(dir + "/one/" + f), bytes_of(dir + "/two/" + f)) << f;
  // each rank made its own worlds (w % 2 == r): 3 and 2 of the 5
  EXPECT_NE(two.output.find("\"per_rank\""), std::string::npos) << two.output;
  EXPECT_NE(two.output.find("\"generated\":3"), std::string::npos) << two.output;
  EXPECT_NE(two.output.find("\"generated\":2"), std::string::npos) << two.output;
}

TEST(MpiCli, GenDataRefusesShardUnderMpirun) {
  SKIP_WITHOUT_MPI();
  const std::string dir = fresh_dir("shard_flag");
  const CommandResult r = run_topoplan_on_ranks(2, "gen-data --out " + dir + " --train 1 --val 0 --test 0 --shard 0/2", kTimeout);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.errors.find("--shard i/n and mpirun -np 2 exclude each other"), std::string::npos) << r.errors;
  EXPECT_FALSE(fs::exists(dir + "/manifest.json"));
}

TEST(MpiCli, CommandsThatDoNotDealTheirWorkAreRefusedOnSeveralRanks) {
  SKIP_WITHOUT_MPI();
  const std::string dir = fresh_dir("refused");
  const CommandResult r =
      run_topoplan_on_ranks(2, "init --model planner --config embedded -o " + dir + "/p.tpw", kTimeout);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.errors.find("topoplan init: does not run on several ranks"), std::string::npos) << r.errors;
  EXPECT_NE(r.errors.find("train-planner"), std::string::npos) << r.errors;
  EXPECT_NE(r.errors.find("train-policy"), std::string::npos) << r.errors;
  EXPECT_FALSE(fs::exists(dir + "/p.tpw"));
}

// tiny planner runs: 24 graphs of 5..9 nodes, batch 4 (6 steps an epoch)
std::string graphs(const std::string& dir) {
  const CommandResult r =
      run_program("topoplan", "gen-graphs --out " + dir + "/g --train 24 --val 4 --test 2 --n-min 5 --n-max 9 --seed 9", "", kTimeout);
  EXPECT_EQ(r.exit_code, 0) << r.errors;
  return dir + "/g";
}
const std::string kTrain = " --config embedded --width 8 --steps 2 --batch 4 --seed 3 --checkpoint-every 1 --json";

TEST(MpiCli, TwoRanksOfOneThreadTrainTheWeightsOfOneRankOfTwoThreads) {
  SKIP_WITHOUT_MPI();
  const std::string dir = fresh_dir("two_by_one");
  const std::string g = graphs(dir);
  const std::string args = "train-planner --graphs " + g + kTrain + " --epochs 1";
  const CommandResult one = run_program("topoplan", args + " --threads 2 --out " + dir + "/one", "", kTimeout);
  ASSERT_EQ(one.exit_code, 0) << one.errors;
  const CommandResult ranks = run_topoplan_on_ranks(2, args + " --threads 1 --out " + dir + "/two", kTimeout);
  ASSERT_EQ(ranks.exit_code, 0) << ranks.errors;
  EXPECT_EQ(bytes_of(dir + "/one/last.tpw"), bytes_of(dir + "/two/last.tpw"));
  EXPECT_EQ(bytes_of(dir + "/one/best.tpw"), bytes_of(dir + "/two/best.tpw"));
  // validation is dealt over the ranks too, and its gathered scores are one process's
  const auto val_of = [&](const std::string& run) {
    const std::vector<uint8_t> b = bytes_of(dir + "/" + run + "/metrics.jsonl");
    const nlohmann::json row = nlohmann::json::parse(std::string(b.begin(), b.end()));
    return std::vector<double>{row.at("val_acc").get<double>(), row.at("val_pacc2").get<double>(),
                               row.at("val_hspl").get<double>(), row.at("train_loss").get<double>()};
  };
  EXPECT_EQ(val_of("one"), val_of("two"));
  // the worker count decides the bits: one thread alone sums in another order
  const CommandResult single = run_program("topoplan", args + " --threads 1 --out " + dir + "/single", "", kTimeout);
  ASSERT_EQ(single.exit_code, 0) << single.errors;
  EXPECT_NE(bytes_of(dir + "/one/last.tpw"), bytes_of(dir + "/single/last.tpw"));
  // rank 0 reports every rank: its share of the graphs and its time in communication
  EXPECT_NE(ranks.output.find("\"per_rank\":[{"), std::string::npos) << ranks.output;
  EXPECT_NE(ranks.output.find("\"rank\":1"), std::string::npos) << ranks.output;
  EXPECT_NE(ranks.output.find("\"comm_fraction\""), std::string::npos) << ranks.output;
  EXPECT_NE(ranks.output.find("\"global_workers\":2"), std::string::npos) << ranks.output;
}

TEST(MpiCli, AKilledRankEndsTheJobAndTheRunResumesToTheSameWeights) {
  SKIP_WITHOUT_MPI();
  const std::string dir = fresh_dir("kill_rank");
  const std::string g = graphs(dir);
  const std::string args = "train-planner --graphs " + g + kTrain + " --epochs 2";
  const CommandResult whole = run_program("topoplan", args + " --threads 2 --out " + dir + "/whole", "", kTimeout);
  ASSERT_EQ(whole.exit_code, 0) << whole.errors;
  // rank 1 dies after step 4 of 12: the job ends, with mpirun's message and rank 0's
  const CommandResult killed =
      run_topoplan_on_ranks(2, args + " --threads 1 --out " + dir + "/run --kill-rank-at 1:4", kTimeout);
  EXPECT_NE(killed.exit_code, 0);
  EXPECT_NE(killed.errors.find("killing this rank after step 4"), std::string::npos) << killed.errors;
  EXPECT_NE(killed.errors.find("rerun with --resume"), std::string::npos) << killed.errors;
  EXPECT_FALSE(fs::exists(dir + "/run/last.tpw"));  // (the first epoch's end was not reached)
  ASSERT_TRUE(fs::exists(dir + "/run/checkpoint.safetensors"));
  // the same job again, resumed from rank 0's checkpoint: the uninterrupted run's weights
  const CommandResult resumed = run_topoplan_on_ranks(2, args + " --threads 1 --out " + dir + "/run --resume", kTimeout);
  ASSERT_EQ(resumed.exit_code, 0) << resumed.errors;
  // (rank 0 wrote step 4's checkpoint, or mpirun ended it first and step 3's is the last)
  EXPECT_TRUE(resumed.errors.find("resumed at step 4") != std::string::npos ||
              resumed.errors.find("resumed at step 3") != std::string::npos)
      << resumed.errors;
  EXPECT_EQ(bytes_of(dir + "/whole/last.tpw"), bytes_of(dir + "/run/last.tpw"));
}

TEST(MpiCli, AHungRankEndsTheJobAfterTheWaitLimit) {
  SKIP_WITHOUT_MPI();
  const std::string dir = fresh_dir("hang_rank");
  const std::string g = graphs(dir);
  const std::string args = "train-planner --graphs " + g + kTrain + " --epochs 1 --threads 1 --out " + dir + "/run";
  // rank 1 stops (SIGSTOP) after step 3; rank 0 waits 3 s (0.05 min) at step 4, then ends the job
  const CommandResult hung = run_topoplan_on_ranks(2, args + " --hang-rank-at 1:3 --rank-timeout-min 0.05", kTimeout);
  EXPECT_NE(hung.exit_code, 0);
  EXPECT_NE(hung.errors.find("stopping this rank after step 3"), std::string::npos) << hung.errors;
  EXPECT_NE(hung.errors.find("rank 0 of 2: waited"), std::string::npos) << hung.errors;
  EXPECT_NE(hung.errors.find("a rank hangs"), std::string::npos) << hung.errors;
  // and the run goes on from rank 0's last checkpoint
  const CommandResult resumed = run_topoplan_on_ranks(2, args + " --resume", kTimeout);
  EXPECT_EQ(resumed.exit_code, 0) << resumed.errors;
  EXPECT_NE(resumed.errors.find("resumed at step 3"), std::string::npos) << resumed.errors;
}

TEST(MpiCli, ACheckpointOfTwoRanksResumesOnOneRankOfTwoThreads) {
  SKIP_WITHOUT_MPI();
  const std::string dir = fresh_dir("ranks_to_threads");
  const std::string g = graphs(dir);
  const std::string args = "train-planner --graphs " + g + kTrain + " --epochs 2";
  const CommandResult whole = run_program("topoplan", args + " --threads 2 --out " + dir + "/whole", "", kTimeout);
  ASSERT_EQ(whole.exit_code, 0) << whole.errors;
  // 2 ranks x 1 thread until rank 1 dies after step 8 (in the second epoch), then 1 rank x 2 threads
  const CommandResult first =
      run_topoplan_on_ranks(2, args + " --threads 1 --out " + dir + "/run --kill-rank-at 1:8", kTimeout);
  ASSERT_NE(first.exit_code, 0);
  const CommandResult rest = run_program("topoplan", args + " --threads 2 --out " + dir + "/run --resume", "", kTimeout);
  ASSERT_EQ(rest.exit_code, 0) << rest.errors;
  EXPECT_EQ(bytes_of(dir + "/whole/last.tpw"), bytes_of(dir + "/run/last.tpw"));
  // another worker count is refused: it would sum in another order
  const CommandResult other = run_program("topoplan", args + " --threads 1 --out " + dir + "/run --resume", "", kTimeout);
  EXPECT_NE(other.exit_code, 0);
  EXPECT_NE(other.errors.find("thread"), std::string::npos) << other.errors;
}

TEST(MpiCli, TrainLinkOnTwoRanksOfOneThreadMatchesOneRankOfTwoThreads) {
  SKIP_WITHOUT_MPI();
  const std::string dir = fresh_dir("train_link");
  const CommandResult data = run_program(
      "topoplan", "gen-data --out " + dir + "/d --train 3 --val 1 --test 1 --steps 150 --nodes 8 --seed 2 --threads 2",
      "", kTimeout);
  ASSERT_EQ(data.exit_code, 0) << data.errors;
  const std::string args = "train-link --data " + dir + "/d --epochs 1 --batch 16 --seed 4 --no-test --json";
  const CommandResult one = run_program("topoplan", args + " --threads 2 --out " + dir + "/one", "", kTimeout);
  ASSERT_EQ(one.exit_code, 0) << one.errors;
  const CommandResult ranks = run_topoplan_on_ranks(2, args + " --threads 1 --out " + dir + "/two", kTimeout);
  ASSERT_EQ(ranks.exit_code, 0) << ranks.errors;
  EXPECT_EQ(bytes_of(dir + "/one/last.tpw"), bytes_of(dir + "/two/last.tpw"));
  EXPECT_NE(ranks.output.find("\"pairs_per_s\""), std::string::npos) << ranks.output;
  const CommandResult single = run_program("topoplan", args + " --threads 1 --out " + dir + "/single", "", kTimeout);
  ASSERT_EQ(single.exit_code, 0) << single.errors;
  EXPECT_NE(bytes_of(dir + "/one/last.tpw"), bytes_of(dir + "/single/last.tpw"));
}

// DD-PPO: tiny runs of 4 environments x 8 steps, 2 epochs of 2 minibatches (2 chunks each)
const std::string kPolicy =
    "train-policy --envs 4 --steps 8 --epochs 2 --minibatches 2 --checkpoint-every 1 --no-eval --json";

nlohmann::json metrics_without_timings(const std::string& path) {
  const std::vector<uint8_t> b = bytes_of(path);
  std::string text(b.begin(), b.end());
  nlohmann::json rows = nlohmann::json::array();
  for (std::size_t at = 0, end; (end = text.find('\n', at)) != std::string::npos; at = end + 1) {
    nlohmann::json row = nlohmann::json::parse(text.substr(at, end - at));
    for (const char* k : {"sim_s", "forward_s", "update_s", "wall_s", "frames_per_s"}) row.erase(k);
    rows.push_back(row);
  }
  return rows;
}

TEST(MpiCli, TrainPolicyOnTwoAndThreeRanksIsOneProcessBitForBit) {
  SKIP_WITHOUT_MPI();
  const std::string dir = fresh_dir("ppo_ranks");
  const std::string args = kPolicy + " --updates 3 --seed 3";
  const CommandResult one = run_program("topoplan", args + " --threads 2 --out " + dir + "/one", "", kTimeout);
  ASSERT_EQ(one.exit_code, 0) << one.errors;
  // 2 ranks of 2 environments each; 3 ranks of 1, 1 and 2 (an uneven split)
  const CommandResult two = run_topoplan_on_ranks(2, args + " --threads 1 --out " + dir + "/two", kTimeout);
  ASSERT_EQ(two.exit_code, 0) << two.errors;
  const CommandResult three = run_topoplan_on_ranks(3, args + " --threads 1 --out " + dir + "/three", kTimeout);
  ASSERT_EQ(three.exit_code, 0) << three.errors;
  for (const char* run : {"two", "three"}) {
    SCOPED_TRACE(run);
    EXPECT_EQ(bytes_of(dir + "/one/policy.tpw"), bytes_of(dir + "/" + run + "/policy.tpw"));
    // the checkpoint holds every environment's state, gathered by rank 0: the same bytes
    EXPECT_EQ(bytes_of(dir + "/one/checkpoint.safetensors"), bytes_of(dir + "/" + run + "/checkpoint.safetensors"));
    // the losses, episodes and rewards of every update, gathered over the ranks
    EXPECT_EQ(metrics_without_timings(dir + "/one/metrics.jsonl"), metrics_without_timings(dir + "/" + run + "/metrics.jsonl"));
  }
  // the work was split: rank 0 reports each rank's frames (2 envs x 8 steps x 3 updates on 2 ranks)
  const nlohmann::json report = nlohmann::json::parse(two.output);
  ASSERT_EQ(report.at("per_rank").size(), 2u) << two.output;
  EXPECT_EQ(report["per_rank"][0].at("frames").get<int>(), 48);
  EXPECT_EQ(report["per_rank"][1].at("frames").get<int>(), 48);
  EXPECT_EQ(nlohmann::json::parse(three.output)["per_rank"][2].at("frames").get<int>(), 48);
  EXPECT_EQ(report.at("ranks").get<int>(), 2);
  // (the comparison can fail: another seed gives other weights)
  const CommandResult other = run_program("topoplan", kPolicy + " --updates 3 --seed 4 --threads 2 --out " + dir + "/other", "", kTimeout);
  ASSERT_EQ(other.exit_code, 0) << other.errors;
  EXPECT_NE(bytes_of(dir + "/one/policy.tpw"), bytes_of(dir + "/other/policy.tpw"));
}

TEST(MpiCli, TrainPolicyWithAKilledRankResumesOnTwoRanksOrOne) {
  SKIP_WITHOUT_MPI();
  const std::string dir = fresh_dir("ppo_kill");
  const std::string args = kPolicy + " --updates 5 --seed 3";
  const CommandResult whole = run_program("topoplan", args + " --threads 1 --out " + dir + "/whole", "", kTimeout);
  ASSERT_EQ(whole.exit_code, 0) << whole.errors;
  // rank 1 dies after update 2: rank 0 waits for its environments' state in the checkpoint of
  // update 2 and is ended by mpirun, so update 1's checkpoint is the last
  const CommandResult killed =
      run_topoplan_on_ranks(2, args + " --threads 1 --out " + dir + "/run --kill-rank-at 1:2", kTimeout);
  EXPECT_NE(killed.exit_code, 0);
  EXPECT_NE(killed.errors.find("rerun with --resume"), std::string::npos) << killed.errors;
  std::error_code ec;
  fs::copy(dir + "/run", dir + "/run1", fs::copy_options::recursive, ec);
  ASSERT_FALSE(ec) << ec.message();
  const CommandResult resumed = run_topoplan_on_ranks(2, args + " --threads 1 --out " + dir + "/run --resume", kTimeout);
  ASSERT_EQ(resumed.exit_code, 0) << resumed.errors;
  EXPECT_NE(resumed.errors.find("resumed at update 1"), std::string::npos) << resumed.errors;
  EXPECT_EQ(bytes_of(dir + "/whole/policy.tpw"), bytes_of(dir + "/run/policy.tpw"));
  // the same checkpoint finished by one process of 2 threads
  const CommandResult alone = run_program("topoplan", args + " --threads 2 --out " + dir + "/run1 --resume", "", kTimeout);
  ASSERT_EQ(alone.exit_code, 0) << alone.errors;
  EXPECT_EQ(bytes_of(dir + "/whole/policy.tpw"), bytes_of(dir + "/run1/policy.tpw"));
}

}  // namespace
}  // namespace tp::testing
