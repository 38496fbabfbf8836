// The training loop: it learns, it is deterministic for a thread count, and a run stopped
// mid-epoch and resumed from its checkpoint file ends with exactly the weights of an
// uninterrupted run.
#include "train/planner_trainer.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <initializer_list>
#include <string>

#include <gtest/gtest.h>

#include "common/temp_files.h"
#include "topoplan/core/file_io.h"
#include "train/planner_eval.h"
#include "train_test_helpers.h"

namespace tp::train {
namespace {

PlannerTrainOptions tiny_options(int threads) {
  PlannerTrainOptions o;
  o.config = testing::tiny_config();
  o.mode = PlannerInputMode::ModDrop;
  o.epochs = 3;
  o.batch = 4;
  o.threads = threads;
  o.seed = 42;
  o.lr.step_size = 2;
  o.adam.amsgrad = true;
  return o;
}

std::string temp_path(const char* name) { return std::string(::testing::TempDir()) + name; }

// A run of `o` stopped after 4 steps at a checkpoint: runs whose `field` is each of `others`
// refuse it (TP_ERR_STATE_MISMATCH, naming `what`) with nothing changed, and a run of `o` resumes
// it to the weights `uninterrupted` of a run that was never stopped.
void expect_resume_only_at_the_same(const PlannerTrainOptions& o, const std::vector<PlanGraph>& train,
                                    float PlannerTrainOptions::*field, std::initializer_list<float> others,
                                    const char* what, const FloatVec& uninterrupted, const char* name) {
  const std::string ckpt = temp_path(name);
  PlannerTrainOptions part = o;
  part.checkpoint_path = ckpt;
  part.stop_after_steps = 4;
  {
    PlannerTrainer first(part, &train, nullptr);
    ASSERT_EQ(first.train(nullptr, nullptr, nullptr), TP_OK);
  }
  ErrorDetail d;
  for (float other : others) {
    PlannerTrainOptions q = o;
    q.*field = other;
    PlannerTrainer t(q, &train, nullptr);
    const auto before = t.params().values();
    EXPECT_EQ(t.resume(ckpt, &d), TP_ERR_STATE_MISMATCH) << other;
    EXPECT_NE(std::string(d.text).find(what), std::string::npos) << d.text;
    EXPECT_EQ(t.params().values(), before);
  }
  PlannerTrainer second(o, &train, nullptr);
  ASSERT_EQ(second.resume(ckpt, &d), TP_OK) << d.text;
  ASSERT_EQ(second.train(nullptr, nullptr, nullptr), TP_OK);
  EXPECT_EQ(second.params().values(), uninterrupted);
  std::remove(ckpt.c_str());
}

TEST(PlannerTrainer, SameSeedAndThreadsGiveTheSameBits) {
  const auto train = testing::tiny_graphs(10, 1);
  const auto val = testing::tiny_graphs(3, 2);
  PlannerTrainer a(tiny_options(2), &train, &val), b(tiny_options(2), &train, &val);
  ASSERT_EQ(a.train(nullptr, nullptr, nullptr), TP_OK);
  ASSERT_EQ(b.train(nullptr, nullptr, nullptr), TP_OK);
  EXPECT_EQ(a.params().values(), b.params().values());
  EXPECT_EQ(a.step(), 3 * 3);  // 10 graphs, batch 4 -> 3 steps per epoch
  // another seed gives other weights
  PlannerTrainOptions o = tiny_options(2);
  o.seed = 43;
  PlannerTrainer c(o, &train, &val);
  ASSERT_EQ(c.train(nullptr, nullptr, nullptr), TP_OK);
  EXPECT_NE(a.params().values(), c.params().values());
}

TEST(PlannerTrainer, ResumeMidEpochEqualsUninterruptedRun) {
  const auto train = testing::tiny_graphs(10, 3);
  const auto val = testing::tiny_graphs(3, 4);
  PlannerTrainer full(tiny_options(2), &train, &val);
  ASSERT_EQ(full.train(nullptr, nullptr, nullptr), TP_OK);

  // stop after 4 steps (inside epoch 2), from the checkpoint file only, in a new trainer
  const std::string ckpt = temp_path("resume_test.safetensors");
  PlannerTrainOptions o = tiny_options(2);
  o.checkpoint_path = ckpt;
  o.stop_after_steps = 4;
  {
    PlannerTrainer first(o, &train, &val);
    ASSERT_EQ(first.train(nullptr, nullptr, nullptr), TP_OK);
    EXPECT_EQ(first.step(), 4);
    EXPECT_FALSE(first.finished());
  }
  o.stop_after_steps = -1;
  PlannerTrainer second(o, &train, &val);
  ErrorDetail d;
  ASSERT_EQ(second.resume(ckpt, &d), TP_OK) << d.text;
  EXPECT_EQ(second.step(), 4);
  EXPECT_EQ(second.epoch(), 1);
  ASSERT_EQ(second.train(nullptr, nullptr, nullptr), TP_OK);
  EXPECT_TRUE(second.finished());
  EXPECT_EQ(second.params().values(), full.params().values());
  EXPECT_EQ(second.best().values(), full.best().values());
  EXPECT_EQ(second.best_epoch(), full.best_epoch());
  std::remove(ckpt.c_str());
}

TEST(PlannerTrainer, ResumeRejectsBadCheckpoints) {
  const auto train = testing::tiny_graphs(6, 5);
  PlannerTrainOptions o = tiny_options(1);
  PlannerTrainer t(o, &train, nullptr);
  ErrorDetail d;
  EXPECT_EQ(t.resume(temp_path("does_not_exist.safetensors"), &d), TP_ERR_IO);
  // a checkpoint of another seed is refused and changes nothing
  const std::string ckpt = temp_path("other_seed.safetensors");
  PlannerTrainOptions other = o;
  other.seed = 7;
  other.checkpoint_path = ckpt;
  other.stop_after_steps = 1;
  PlannerTrainer w(other, &train, nullptr);
  ASSERT_EQ(w.train(nullptr, nullptr, nullptr), TP_OK);
  const auto before = t.params().values();
  EXPECT_EQ(t.resume(ckpt, &d), TP_ERR_STATE_MISMATCH);
  EXPECT_EQ(t.params().values(), before);
  EXPECT_EQ(t.step(), 0);
  std::remove(ckpt.c_str());
}

// A checkpoint written by one trainer, for the tests that damage it: tiny_options(threads), 10
// graphs, batch 4 (3 steps an epoch), stopped after `steps` steps with a checkpoint at each.
struct CheckpointRun {
  std::vector<PlanGraph> train = testing::tiny_graphs(10, 11);
  std::string dir, path;
  explicit CheckpointRun(const std::string& name, int threads, int steps) {
    dir = test::fresh_dir("trainer", name);
    path = dir + "/checkpoint.safetensors";
    PlannerTrainOptions o = tiny_options(threads);
    o.validate = false;
    o.checkpoint_path = path;
    o.checkpoint_every_steps = 1;
    o.stop_after_steps = steps;
    PlannerTrainer t(o, &train, nullptr);
    EXPECT_EQ(t.train(nullptr, nullptr, nullptr), TP_OK);
  }
  PlannerTrainOptions options(int threads) const {
    PlannerTrainOptions o = tiny_options(threads);
    o.validate = false;
    return o;
  }
};

// Every metadata field is parsed strictly and checked against the others and this run before
// anything changes (each file below carries a valid checksum, so the metadata checks are what
// refuse it): "-5" and 4294967295 used to crash train_step, step 999999 was accepted.
TEST(PlannerTrainer, ResumeChecksEveryMetadataFieldBeforeChangingAnything) {
  CheckpointRun run("metadata", 1, 5);  // epoch 1, position 8, step 5
  data::SafeTensorsFile good;
  ErrorDetail d;
  ASSERT_EQ(read_checkpoint(run.path, &good, nullptr, &d), TP_OK) << d.text;
  ASSERT_EQ(good.metadata.at("train.step"), "5");
  ASSERT_EQ(good.metadata.at("train.position"), "8");
  struct Case { const char* key; const char* value; Status status; const char* says; };
  const Case cases[] = {
      {"train.position", "-5", TP_ERR_PARSE, "train.position"},
      {"train.position", "3", TP_ERR_PARSE, "batch boundary"},
      {"train.position", "12", TP_ERR_PARSE, "batch boundary"},
      {"train.epoch", "4294967295", TP_ERR_PARSE, "train.epoch"},
      {"train.epoch", "2", TP_ERR_PARSE, "disagree"},
      {"train.step", "999999", TP_ERR_PARSE, "disagree"},
      {"train.step", "5abc", TP_ERR_PARSE, "train.step"},
      {"train.step", "", TP_ERR_PARSE, "train.step"},
      {"train.step", "99999999999999999999", TP_ERR_PARSE, "train.step"},
      {"train.adam_t", "4", TP_ERR_PARSE, "disagree"},
      {"train.epoch_steps", "0", TP_ERR_PARSE, "disagree"},
      {"train.best_epoch", "7", TP_ERR_PARSE, "best epoch"},
      {"train.epoch_loss_bits", "9218868437227405312", TP_ERR_PARSE, "out of range"},  // +inf
      {"train.rng_state", "1,2,3,4", TP_ERR_PARSE, "rng_state"},
      {"train.threads", "2", TP_ERR_STATE_MISMATCH, "--threads 2"},
      {"train.batch", "8", TP_ERR_STATE_MISMATCH, "batch 8"},
      {"train.graphs", "11", TP_ERR_STATE_MISMATCH, "data set"},
      {"topoplan.kind", "policy", TP_ERR_WRONG_MODEL_KIND, "policy"},
      {"train.step", nullptr, TP_ERR_PARSE, "missing"},
  };
  PlannerTrainer t(run.options(1), &run.train, nullptr);
  const auto before = t.params().values();
  for (const Case& c : cases) {
    data::SafeTensorsFile bad = good;
    if (c.value) bad.metadata[c.key] = c.value;
    else bad.metadata.erase(c.key);
    const std::string path = run.dir + "/bad.safetensors";
    std::remove(path.c_str());
    ASSERT_EQ(write_checkpoint(path, bad, &d), TP_OK) << d.text;
    d.clear();
    EXPECT_EQ(t.resume(path, &d), c.status) << c.key << " = " << (c.value ? c.value : "(missing)");
    EXPECT_NE(std::strstr(d.text, c.says), nullptr) << c.key << ": " << d.text;
    EXPECT_NE(std::strstr(d.text, path.c_str()), nullptr) << d.text;
    EXPECT_EQ(t.step(), 0);
    EXPECT_EQ(t.epoch(), 0);
    EXPECT_EQ(t.params().values(), before);
  }
  // the file itself resumes
  ASSERT_EQ(t.resume(run.path, &d), TP_OK) << d.text;
  EXPECT_EQ(t.step(), 5);
}

// A 2-thread checkpoint resumed with 1 thread used to be accepted (and ended with other
// weights than the uninterrupted run): the thread count decides the bits.
TEST(PlannerTrainer, ResumeWithAnotherThreadCountIsRefused) {
  CheckpointRun run("threads", 2, 2);
  PlannerTrainer one(run.options(1), &run.train, nullptr);
  ErrorDetail d;
  EXPECT_EQ(one.resume(run.path, &d), TP_ERR_STATE_MISMATCH);
  EXPECT_NE(std::strstr(d.text, "2 threads"), nullptr) << d.text;
  EXPECT_EQ(one.step(), 0);
  PlannerTrainer two(run.options(2), &run.train, nullptr);
  EXPECT_EQ(two.resume(run.path, &d), TP_OK) << d.text;
}

// Damaged files: a flipped byte anywhere (tensor data, metadata) fails the checksum, a truncated
// file is refused naming the file; neither changes the trainer.
TEST(PlannerTrainer, DamagedCheckpointsAreRefusedNamingTheFile) {
  CheckpointRun run("damaged", 1, 2);
  std::vector<uint8_t> bytes;
  ASSERT_EQ(read_file(run.path, &bytes, nullptr), TP_OK);
  PlannerTrainer t(run.options(1), &run.train, nullptr);
  const auto before = t.params().values();
  const std::string path = run.dir + "/damaged.safetensors";
  ErrorDetail d;
  // a byte in the last tensor's data, one in the header's metadata
  const std::size_t header = 8 + std::size_t(bytes[0]) + (std::size_t(bytes[1]) << 8);
  for (const std::size_t at : {bytes.size() - 3, header - 20}) {
    std::vector<uint8_t> flipped = bytes;
    flipped[at] ^= 0x10;
    ASSERT_EQ(write_file_atomically(path, flipped.data(), flipped.size(), nullptr), TP_OK);
    const Status s = t.resume(path, &d);
    EXPECT_TRUE(s == TP_ERR_BAD_CHECKSUM || s == TP_ERR_PARSE) << at << ": " << d.text;
    EXPECT_NE(std::strstr(d.text, path.c_str()), nullptr) << d.text;
  }
  std::vector<uint8_t> flipped = bytes;
  flipped[bytes.size() - 3] ^= 0x10;
  ASSERT_EQ(write_file_atomically(path, flipped.data(), flipped.size(), nullptr), TP_OK);
  EXPECT_EQ(t.resume(path, &d), TP_ERR_BAD_CHECKSUM);
  EXPECT_NE(std::strstr(d.text, "damaged"), nullptr) << d.text;
  for (const std::size_t keep : {std::size_t(4), std::size_t(100), bytes.size() / 2, bytes.size() - 1}) {
    ASSERT_EQ(write_file_atomically(path, bytes.data(), keep, nullptr), TP_OK);
    d.clear();
    EXPECT_NE(t.resume(path, &d), TP_OK) << keep;
    EXPECT_NE(std::strstr(d.text, path.c_str()), nullptr) << keep << ": " << d.text;
  }
  EXPECT_EQ(t.step(), 0);
  EXPECT_EQ(t.params().values(), before);
}

// A run keeps its last two checkpoints; when the newest is damaged the previous one resumes and
// the run still ends with the uninterrupted run's weights, and the damaged newest never
// replaces the good previous one.
TEST(PlannerTrainer, DamagedNewestCheckpointFallsBackToThePrevious) {
  CheckpointRun run("previous", 1, 4);
  const std::string prev = previous_checkpoint_path(run.path);
  EXPECT_EQ(prev, run.dir + "/checkpoint.prev.safetensors");
  data::SafeTensorsFile f;
  ErrorDetail d;
  ASSERT_EQ(read_checkpoint(prev, &f, nullptr, &d), TP_OK) << d.text;
  EXPECT_EQ(f.metadata.at("train.step"), "3");
  ASSERT_EQ(read_checkpoint(run.path, &f, nullptr, &d), TP_OK) << d.text;
  EXPECT_EQ(f.metadata.at("train.step"), "4");
  PlannerTrainer full(run.options(1), &run.train, nullptr);
  ASSERT_EQ(full.train(nullptr, nullptr, nullptr), TP_OK);

  // damage the newest: the previous resumes, and says why
  std::vector<uint8_t> bytes;
  ASSERT_EQ(read_file(run.path, &bytes, nullptr), TP_OK);
  bytes[bytes.size() - 5] ^= 1;
  ASSERT_EQ(write_file_atomically(run.path, bytes.data(), bytes.size(), nullptr), TP_OK);
  PlannerTrainOptions o = run.options(1);
  o.checkpoint_path = run.path;
  o.checkpoint_every_steps = 1;
  o.stop_after_steps = 1;
  {
    PlannerTrainer t(o, &run.train, nullptr);
    std::string used, skipped;
    ASSERT_EQ(t.resume_latest(run.path, &used, &skipped, &d), TP_OK) << d.text;
    EXPECT_EQ(used, prev);
    EXPECT_NE(skipped.find("damaged"), std::string::npos) << skipped;
    EXPECT_EQ(t.step(), 3);
    ASSERT_EQ(t.train(nullptr, nullptr, nullptr), TP_OK);  // one step: writes step 4 over the damaged file
  }
  ASSERT_EQ(read_checkpoint(prev, &f, nullptr, &d), TP_OK) << d.text;
  EXPECT_EQ(f.metadata.at("train.step"), "3");  // the damaged file did not become the previous
  o.stop_after_steps = -1;
  PlannerTrainer t(o, &run.train, nullptr);
  std::string used, skipped;
  ASSERT_EQ(t.resume_latest(run.path, &used, &skipped, &d), TP_OK) << d.text;
  EXPECT_EQ(used, run.path);
  EXPECT_TRUE(skipped.empty()) << skipped;
  ASSERT_EQ(t.train(nullptr, nullptr, nullptr), TP_OK);
  EXPECT_EQ(t.params().values(), full.params().values());

  // the newest missing (a kill between the rename and the write): the previous resumes
  std::filesystem::remove(run.path);
  PlannerTrainer u(o, &run.train, nullptr);
  ASSERT_EQ(u.resume_latest(run.path, &used, &skipped, &d), TP_OK) << d.text;
  EXPECT_EQ(used, prev);
  // neither usable: the newest's error, nothing changed
  std::filesystem::remove(prev);
  PlannerTrainer v(o, &run.train, nullptr);
  EXPECT_EQ(v.resume_latest(run.path, &used, &skipped, &d), TP_ERR_IO);
  EXPECT_NE(std::strstr(d.text, run.path.c_str()), nullptr) << d.text;
  EXPECT_EQ(v.step(), 0);
}

// GT adjacency on tiny graphs, 25 epochs of 8 steps: enough for the loss to fall clearly.
PlannerTrainOptions learning_options() {
  PlannerTrainOptions o;
  o.config = testing::tiny_config();
  o.config.M = o.config.H = o.config.R = 16;
  o.config.steps = 3;
  o.mode = PlannerInputMode::Adjacency;
  o.epochs = 25;
  o.batch = 8;
  o.threads = 2;
  o.validate = false;
  o.lr.base = 5e-3f;
  return o;
}

// mean training loss of epochs 21..25
double tail_loss(const std::vector<double>& losses) {
  double tail = 0;
  for (int k = 20; k < 25; ++k) tail += losses[std::size_t(k)] / 5;
  return tail;
}

TEST(PlannerTrainer, LearnsShortestPathsOnTinyGraphs) {
  // GT adjacency, 200 steps: the mean loss of the last 5 epochs falls below 80 % of the first's
  const auto train = testing::tiny_graphs(64, 6, 5, 8);
  const PlannerTrainOptions o = learning_options();
  std::vector<double> losses;
  PlannerTrainer t(o, &train, nullptr);
  ASSERT_EQ(t.train([&](const EpochRecord& r) { losses.push_back(r.train_loss); }, nullptr, nullptr), TP_OK);
  ASSERT_EQ(losses.size(), 25u);
  EXPECT_LT(tail_loss(losses), 0.8 * losses.front()) << losses.front() << " -> " << tail_loss(losses);
}

// Mixed precision (bf16 products, fp32 master weights): it learns like fp32, repeats bit for bit,
// and its checkpoints are refused by an fp32 run (and the other way round) without changing it.
TEST(PlannerTrainer, Bf16TrainingLearnsLikeFp32AndRepeats) {
  const auto train = testing::tiny_graphs(64, 6, 5, 8);
  const PlannerTrainOptions o = learning_options();
  auto run = [&](GemmPrecision p, std::vector<double>* losses, FloatVec* weights) {
    PlannerTrainOptions q = o;
    q.matmul_precision = p;
    PlannerTrainer t(q, &train, nullptr);
    ASSERT_EQ(t.train([&](const EpochRecord& r) { losses->push_back(r.train_loss); }, nullptr, nullptr), TP_OK);
    *weights = t.params().values();
  };
  std::vector<double> l32, l16, l16b;
  FloatVec w32, w16, w16b;
  run(GemmPrecision::F32, &l32, &w32);
  run(GemmPrecision::Bf16, &l16, &w16);
  run(GemmPrecision::Bf16, &l16b, &w16b);
  ASSERT_EQ(l16.size(), 25u);
  EXPECT_LT(tail_loss(l16), 0.8 * l16.front());
  EXPECT_NEAR(tail_loss(l16), tail_loss(l32), 0.15 * tail_loss(l32))
      << "bf16 " << tail_loss(l16) << " fp32 " << tail_loss(l32);
  EXPECT_NE(w16, w32);
  EXPECT_EQ(w16, w16b);

  const std::string ckpt = temp_path("bf16_ckpt.safetensors");
  PlannerTrainOptions q = o;
  q.matmul_precision = GemmPrecision::Bf16;
  q.epochs = 1;
  q.checkpoint_path = ckpt;
  {
    PlannerTrainer t(q, &train, nullptr);
    ASSERT_EQ(t.train(nullptr, nullptr, nullptr), TP_OK);
  }
  PlannerTrainer f32(o, &train, nullptr);
  const auto before = f32.params().values();
  ErrorDetail d;
  EXPECT_EQ(f32.resume(ckpt, &d), TP_ERR_STATE_MISMATCH) << d.text;
  EXPECT_NE(std::string(d.text).find("bf16"), std::string::npos) << d.text;
  EXPECT_EQ(f32.params().values(), before);
  PlannerTrainer bf(q, &train, nullptr);
  EXPECT_EQ(bf.resume(ckpt, &d), TP_OK) << d.text;
  std::remove(ckpt.c_str());
}

// Soft detour targets (--detour-temperature): other weights than the one-hot loss, the same bits
// again, an exact resume, and a checkpoint that a run with another temperature refuses.
TEST(PlannerTrainer, DetourTargetsTrainRepeatAndResumeOnlyAtTheirTemperature) {
  const auto train = testing::tiny_graphs(10, 3);
  PlannerTrainOptions o = tiny_options(2);
  o.validate = false;
  o.detour_temperature = 0.25f;
  PlannerTrainer hard(tiny_options(2), &train, nullptr), soft(o, &train, nullptr), again(o, &train, nullptr);
  ASSERT_EQ(hard.train(nullptr, nullptr, nullptr), TP_OK);
  ASSERT_EQ(soft.train(nullptr, nullptr, nullptr), TP_OK);
  ASSERT_EQ(again.train(nullptr, nullptr, nullptr), TP_OK);
  EXPECT_NE(soft.params().values(), hard.params().values());
  EXPECT_EQ(soft.params().values(), again.params().values());
  expect_resume_only_at_the_same(o, train, &PlannerTrainOptions::detour_temperature, {0.f, 0.5f}, "detour temperature",
                                 soft.params().values(), "detour_ckpt.safetensors");
}

// --certain-map-share: a share of 1 trains exactly as a run on the same graphs with E replaced by
// E* (so the share routes E* into the e input and nothing else changes), a share between trains
// otherwise than either, and a checkpoint resumes only at its own share.
TEST(PlannerTrainer, CertainMapShareFeedsTheGroundTruthAsEAndResumesOnlyAtItsShare) {
  const auto train = testing::tiny_graphs(10, 3);
  auto certain = train;
  make_maps_certain(&certain);
  ASSERT_NE(certain[0].graph.edge_probabilities, train[0].graph.edge_probabilities);  // E is not E* here
  PlannerTrainOptions base = tiny_options(2);
  base.mode = PlannerInputMode::Probabilities;
  base.validate = false;
  PlannerTrainOptions all = base, half = base;
  all.certain_map_share = 1.f;
  half.certain_map_share = 0.5f;
  PlannerTrainer on_e(base, &train, nullptr), on_certain(base, &certain, nullptr), shared_all(all, &train, nullptr),
      shared_half(half, &train, nullptr);
  for (PlannerTrainer* t : {&on_e, &on_certain, &shared_all, &shared_half})
    ASSERT_EQ(t->train(nullptr, nullptr, nullptr), TP_OK);
  EXPECT_EQ(shared_all.params().values(), on_certain.params().values());
  EXPECT_NE(shared_all.params().values(), on_e.params().values());
  EXPECT_NE(shared_half.params().values(), on_e.params().values());
  EXPECT_NE(shared_half.params().values(), on_certain.params().values());
  expect_resume_only_at_the_same(half, train, &PlannerTrainOptions::certain_map_share, {0.f, 1.f}, "certain-map share",
                                 shared_half.params().values(), "certain_ckpt.safetensors");
  // a certain-map example keeps the one-hot target whatever the detour temperature: with a share
  // of 1 the temperature changes nothing, with a share of 0.5 it does
  PlannerTrainOptions all_detour = all, half_detour = half;
  all_detour.detour_temperature = half_detour.detour_temperature = 0.25f;
  PlannerTrainer detour_all(all_detour, &train, nullptr), detour_half(half_detour, &train, nullptr);
  ASSERT_EQ(detour_all.train(nullptr, nullptr, nullptr), TP_OK);
  ASSERT_EQ(detour_half.train(nullptr, nullptr, nullptr), TP_OK);
  EXPECT_EQ(detour_all.params().values(), shared_all.params().values());
  EXPECT_NE(detour_half.params().values(), shared_half.params().values());
}

// edge_calibration: the fit sets the tensor in the weights and the best model; training steps,
// with weight decay, leave it as it is while the other weights move; a resumed run keeps it; a
// model without the variant has nothing to fit
TEST(PlannerTrainer, EdgeCalibrationIsFittedOnceAndFrozen) {
  const auto train = testing::tiny_graphs(12, 4);
  PlannerTrainOptions o = tiny_options(2);
  o.mode = PlannerInputMode::Probabilities;
  o.config.symbolic_inputs = true;
  o.config.edge_calibration = true;
  o.validate = false;
  o.adam.weight_decay = 0.1f;
  PlannerTrainer t(o, &train, nullptr);
  const ParamTensor* cal = t.params().find("edge_calibration.weight");
  ASSERT_NE(cal, nullptr);
  std::vector<float> fitted(kEdgeCalibrationFeatures);
  EdgeCalibrationFit report;
  ErrorDetail d;
  ASSERT_EQ(fit_edge_calibration(train, fitted.data(), &report, &d), TP_OK) << d.text;
  ASSERT_EQ(t.fit_edge_calibration(&report, &d), TP_OK) << d.text;
  auto slice = [&](const PlannerParams& p) {
    const float* v = p.values().data() + cal->offset;
    return std::vector<float>(v, v + kEdgeCalibrationFeatures);
  };
  EXPECT_EQ(slice(t.params()), fitted);
  EXPECT_EQ(slice(t.best()), fitted);
  const FloatVec start = t.params().values();
  const std::string ckpt = temp_path("calibration_ckpt.safetensors");
  PlannerTrainOptions part = o;
  part.checkpoint_path = ckpt;
  part.stop_after_steps = 3;
  PlannerTrainer stopped(part, &train, nullptr);
  stopped.params().values() = start;
  ASSERT_EQ(stopped.train(nullptr, nullptr, nullptr), TP_OK);
  ASSERT_EQ(t.train(nullptr, nullptr, nullptr), TP_OK);
  EXPECT_NE(t.params().values(), start);
  EXPECT_EQ(slice(t.params()), fitted);
  EXPECT_EQ(slice(t.best()), fitted);
  PlannerTrainer resumed(o, &train, nullptr);
  ASSERT_EQ(resumed.resume(ckpt, &d), TP_OK) << d.text;
  EXPECT_EQ(slice(resumed.params()), fitted);
  ASSERT_EQ(resumed.train(nullptr, nullptr, nullptr), TP_OK);
  EXPECT_EQ(resumed.params().values(), t.params().values());
  std::remove(ckpt.c_str());

  PlannerTrainer plain(tiny_options(1), &train, nullptr);
  EXPECT_EQ(plain.fit_edge_calibration(&report, &d), TP_ERR_INVALID_ARGUMENT);
}

TEST(PlannerTrainer, PaperConfigSmokeRun) {
  // the paper-size planner (M = H = R = 256, 2 layers, k = 6) takes optimisation steps too
  const auto train = testing::tiny_graphs(2, 8, 6, 6);
  PlannerTrainOptions o;
  o.config = PlannerConfig::paper();
  o.config.use_visual = false;
  o.mode = PlannerInputMode::ModDrop;
  o.epochs = 1;
  o.batch = 2;
  o.threads = 2;
  o.validate = false;
  PlannerTrainer t(o, &train, nullptr);
  const auto before = t.params().values();
  const double loss = t.train_step(0, 0, 2);
  EXPECT_TRUE(std::isfinite(loss));
  EXPECT_GT(loss, 0.0);
  EXPECT_NE(t.params().values(), before);
  EXPECT_EQ(t.step(), 1);
}

}  // namespace
}  // namespace tp::train
