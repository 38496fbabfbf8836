// Training under faults, end to end through the topoplan binary: a train-planner run killed with
// SIGKILL at random moments (in a step, in a checkpoint write, in an epoch's validation) and
// resumed each time ends with the uninterrupted run's weights bit for bit; a damaged newest
// checkpoint is refused with a message and the previous one resumes; the temporaries a kill
// leaves are removed; --resume without a checkpoint says that it starts from the beginning;
// metadata out of range (with a valid checksum) is refused naming the field, not trusted; a
// truncated checkpoint is refused naming the file.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_helpers.h"
#include "common/temp_files.h"
#include "topoplan/core/file_io.h"
#include "topoplan/core/rng.h"
#include "train/checkpoint_io.h"

namespace tp::testing {
namespace {

namespace fs = std::filesystem;

std::string fresh_dir(const std::string& name) { return test::fresh_dir("train_faults_cli", name); }

std::vector<uint8_t> bytes_of(const std::string& path) {
  std::vector<uint8_t> b;
  EXPECT_EQ(read_file(path, &b, nullptr), TP_OK) << path;
  return b;
}

// tiny: 24 graphs of 5..8 nodes, batch 4 (6 steps an epoch), 4 epochs, a checkpoint every step
const std::string kTrainArgs =
    " --config embedded --width 8 --steps 2 --epochs 4 --batch 4 --threads 2 --checkpoint-every 1 --json";

std::string graphs(const std::string& dir) {
  const CommandResult r =
      run_topoplan("gen-graphs --out " + dir + "/g --train 24 --val 4 --test 2 --n-min 5 --n-max 8 --seed 9");
  EXPECT_EQ(r.exit_code, 0) << r.errors;
  return dir + "/g";
}

// Starts `topoplan train-planner ... --resume` and kills it with SIGKILL after `delay_ms`; true
// when the kill landed (the run was still going), false when it had finished by then.
bool run_and_kill(const std::string& g, const std::string& out, int delay_ms) {
  const std::string bin = program_path("topoplan");
  std::vector<std::string> args = {bin, "train-planner", "--graphs", g, "--out", out, "--resume"};
  std::istringstream words(kTrainArgs);
  for (std::string w; words >> w;) args.push_back(w);
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    // quiet child: its output is not the test's
    std::freopen("/dev/null", "w", stdout);
    std::freopen("/dev/null", "w", stderr);
    ::execv(bin.c_str(), argv.data());
    ::_exit(127);
  }
  EXPECT_GT(pid, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
  const bool killed = ::kill(pid, SIGKILL) == 0;
  int status = 0;
  ::waitpid(pid, &status, 0);
  if (WIFEXITED(status)) {
    EXPECT_EQ(WEXITSTATUS(status), 0) << "an interrupted run's resume failed";
    return false;
  }
  return killed && WIFSIGNALED(status);
}

TEST(TrainFaultsCli, KilledAtRandomMomentsAndResumedEndsWithTheUninterruptedWeights) {
  const std::string dir = fresh_dir("kill");
  const std::string g = graphs(dir);
  const auto t0 = std::chrono::steady_clock::now();
  CommandResult r = run_topoplan("train-planner --graphs " + g + " --out " + dir + "/full" + kTrainArgs);
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const double full_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();

  // kills spread over the run's length (start-up included), seeded: the same moments each run
  Rng rng(2024);
  int kills = 0;
  for (int attempt = 0; attempt < 40 && kills < 6; ++attempt) {
    const int delay = 10 + int(rng.below(uint32_t(std::max(40.0, full_ms / 2))));
    kills += run_and_kill(g, dir + "/killed", delay) ? 1 : 0;
  }
  EXPECT_GE(kills, 3) << "the run finished before most kills (full run " << full_ms << " ms)";
  r = run_topoplan("train-planner --graphs " + g + " --out " + dir + "/killed --resume" + kTrainArgs);
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  EXPECT_NE(r.output.find("\"finished\":true"), std::string::npos) << r.output;
  for (const char* f : {"best.tpw", "last.tpw"})
    EXPECT_EQ(bytes_of(dir + "/killed/" + f), bytes_of(dir + "/full/" + f)) << f << " differs after " << kills << " kills";
  EXPECT_TRUE(test::temporaries(dir + "/killed").empty());
}

TEST(TrainFaultsCli, DamagedNewestCheckpointResumesFromThePreviousWithAMessage) {
  const std::string dir = fresh_dir("damaged");
  const std::string g = graphs(dir);
  CommandResult r = run_topoplan("train-planner --graphs " + g + " --out " + dir + "/full" + kTrainArgs);
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  // a whole run from --resume without a checkpoint: its last two checkpoints stay on disk
  const std::string run = "train-planner --graphs " + g + " --out " + dir + "/run" + kTrainArgs;
  r = run_topoplan(run + " --resume");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  EXPECT_NE(r.errors.find("no checkpoint in " + dir + "/run, starting from the beginning"), std::string::npos)
      << r.errors;
  const std::string ckpt = dir + "/run/checkpoint.safetensors", prev = dir + "/run/checkpoint.prev.safetensors";
  ASSERT_TRUE(fs::exists(ckpt));
  ASSERT_TRUE(fs::exists(prev));
  // damage the newest (one flipped byte in its tensor data), and leave a killed writer's temporary
  std::vector<uint8_t> b = bytes_of(ckpt);
  b[b.size() - 7] ^= 0x40;
  ASSERT_EQ(write_file_atomically(ckpt, b.data(), b.size(), nullptr), TP_OK);
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  ::waitpid(child, nullptr, 0);
  const std::string stale = ckpt + ".tmp." + std::to_string(child) + ".0";
  ASSERT_EQ(write_file_atomically(stale, "x", 1, nullptr), TP_OK);
  r = run_topoplan(run + " --resume");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  EXPECT_NE(r.errors.find(ckpt + " is damaged"), std::string::npos) << r.errors;
  EXPECT_NE(r.errors.find("resuming from the previous checkpoint " + prev), std::string::npos) << r.errors;
  EXPECT_NE(r.errors.find("removed 1 temporary file"), std::string::npos) << r.errors;
  EXPECT_FALSE(fs::exists(stale));
  for (const char* f : {"best.tpw", "last.tpw"})
    EXPECT_EQ(bytes_of(dir + "/run/" + f), bytes_of(dir + "/full/" + f)) << f;
  // another thread count is refused, naming it
  r = run_topoplan("train-planner --graphs " + g + " --out " + dir + "/run --resume --config embedded --width 8 "
                   "--steps 2 --epochs 4 --batch 4 --threads 1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("--threads 2"), std::string::npos) << r.errors;
}

// The probe of issue 15: train.position = "-5" or train.epoch = "4294967295" made
// `train-planner --resume` crash (SIGSEGV), train.step = 999999 was accepted. Each checkpoint
// below carries a valid checksum, so the metadata checks are what must refuse it: exit 1, a
// message naming the field and the file, the file unchanged, no weights written.
TEST(TrainFaultsCli, CheckpointMetadataOutOfRangeIsRefusedNamingTheField) {
  const std::string dir = fresh_dir("metadata");
  const std::string g = graphs(dir);
  const std::string args = " --graphs " + g + kTrainArgs;
  CommandResult r = run_topoplan("train-planner --out " + dir + "/good" + args + " --time-limit-min 0.000001");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  data::SafeTensorsFile good;
  ErrorDetail d;
  ASSERT_EQ(train::read_checkpoint(dir + "/good/checkpoint.safetensors", &good, nullptr, &d), TP_OK) << d.text;
  struct Case { const char* key; const char* value; const char* says; };
  for (const Case& c : {Case{"train.position", "-5", "train.position"}, Case{"train.epoch", "4294967295", "train.epoch"},
                        Case{"train.step", "999999", "disagree"}}) {
    SCOPED_TRACE(std::string(c.key) + " = " + c.value);
    const std::string out = dir + "/" + std::string(c.key).substr(6);
    fs::create_directories(out);
    data::SafeTensorsFile bad = good;
    bad.metadata[c.key] = c.value;
    const std::string ckpt = out + "/checkpoint.safetensors";
    ASSERT_EQ(train::write_checkpoint(ckpt, bad, &d), TP_OK) << d.text;
    const std::vector<uint8_t> before = bytes_of(ckpt);
    r = run_topoplan("train-planner --out " + out + args + " --resume");
    EXPECT_EQ(r.exit_code, 1) << r.output << r.errors;
    EXPECT_NE(r.errors.find(c.says), std::string::npos) << r.errors;
    EXPECT_NE(r.errors.find(ckpt), std::string::npos) << r.errors;
    EXPECT_EQ(bytes_of(ckpt), before);
    EXPECT_FALSE(fs::exists(out + "/last.tpw"));
  }
  // a truncated checkpoint (and no previous one) is refused naming the file
  const std::string out = dir + "/truncated", ckpt = out + "/checkpoint.safetensors";
  fs::create_directories(out);
  const std::vector<uint8_t> whole = bytes_of(dir + "/good/checkpoint.safetensors");
  ASSERT_EQ(write_file_atomically(ckpt, whole.data(), whole.size() / 2, nullptr), TP_OK);
  r = run_topoplan("train-planner --out " + out + args + " --resume");
  EXPECT_EQ(r.exit_code, 1) << r.output << r.errors;
  EXPECT_NE(r.errors.find(ckpt), std::string::npos) << r.errors;
  EXPECT_FALSE(fs::exists(out + "/last.tpw"));
}

}  // namespace
}  // namespace tp::testing
