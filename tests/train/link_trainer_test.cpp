// train-link's trainer on a tiny separable data set (views coloured by a class; two places see
// each other when their classes agree): it learns, it is deterministic, a run stopped and resumed
// from its checkpoint ends bit for bit where the uninterrupted one does, and a bad checkpoint
// changes nothing.
#include "train/link_trainer.h"

#include <cstring>
#include <filesystem>
#include <utility>

#include <gtest/gtest.h>

#include "common/temp_files.h"
#include "topoplan/core/file_io.h"
#include "topoplan/core/rng.h"
#include "train/checkpoint_io.h"

namespace tp::train {
namespace {

LinkConfig small_config() {
  LinkConfig c;
  c.image = 36;
  c.K = 16;
  c.link_hidden = 16;
  return c;
}

data::ExplorationHeader header_for(const LinkConfig& c) {
  data::ExplorationHeader h;
  h.image_width = h.image_height = c.image;
  h.max_nodes = 8;
  return h;
}

// `count` worlds of 6 nodes; node i has class (seeded) 0..2, its view that class's colour and depth
// with noise; E* joins nodes of one class; every pair sampled (Clear or Wall).
std::string write_split(const std::string& path, const LinkConfig& c, int count, uint64_t seed) {
  const data::ExplorationHeader h = header_for(c);
  static const float colour[3][3] = {{0.9f, 0.1f, 0.1f}, {0.1f, 0.8f, 0.2f}, {0.2f, 0.2f, 0.9f}};
  std::vector<data::ExplorationWorld> worlds;
  Rng rng(seed);
  const std::size_t px = std::size_t(c.image) * c.image;
  for (int w = 0; w < count; ++w) {
    data::ExplorationWorld x;
    x.index = uint32_t(w);
    x.n = 6;
    int cls[6];
    for (int i = 0; i < 6; ++i) {
      cls[i] = int(rng.below(3));
      for (int k = 0; k < 3; ++k) x.poses.push_back(rng.uniform(-3.f, 3.f));
    }
    x.los.assign(36, 0);
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) x.los[std::size_t(i) * 6 + j] = i != j && cls[i] == cls[j];
    for (int i = 0; i < 6; ++i)
      for (int j = i + 1; j < 6; ++j)
        x.pairs.push_back({uint16_t(i), uint16_t(j), cls[i] == cls[j] ? data::PairKind::Clear : data::PairKind::Wall});
    x.rgb.resize(6 * px * 3);
    x.depth.resize(6 * px);
    for (int i = 0; i < 6; ++i)
      for (std::size_t k = 0; k < px; ++k) {
        for (int ch = 0; ch < 3; ++ch)
          x.rgb[(i * px + k) * 3 + ch] = uint8_t(255.f * std::min(1.f, std::max(0.f, colour[cls[i]][ch] + rng.uniform(-0.1f, 0.1f))));
        x.depth[i * px + k] = 1.f + float(cls[i]) + rng.uniform(0.f, 0.2f);
      }
    worlds.push_back(std::move(x));
  }
  ErrorDetail d;
  EXPECT_EQ(data::write_exploration_file(path, h, worlds, &d), TP_OK) << d.text;
  return path;
}

struct Fixture {
  LinkConfig config = small_config();
  LinkSplit train, val;
  std::string dir;
  Fixture() {
    dir = test::fresh_dir("link_trainer", "data");
    ErrorDetail d;
    EXPECT_EQ(load_link_split(write_split(dir + "/train.tpx", config, 10, 1), -1, config, &train, &d), TP_OK) << d.text;
    EXPECT_EQ(load_link_split(write_split(dir + "/val.tpx", config, 4, 2), -1, config, &val, &d), TP_OK) << d.text;
  }
  LinkTrainOptions options(int epochs) const {
    LinkTrainOptions o;
    o.config = config;
    o.epochs = epochs;
    o.batch = 16;
    o.threads = 2;
    o.seed = 3;
    o.adam.lr = 3e-3f;
    o.lr.base = 3e-3f;
    return o;
  }
};

TEST(LinkTrainer, LearnsASeparableSet) {
  Fixture f;
  EXPECT_EQ(f.train.pairs.size(), 150u);
  LinkTrainer t(f.options(12), &f.train, &f.val);
  std::vector<LinkEpochRecord> log;
  ErrorDetail d;
  ASSERT_EQ(t.train([&](const LinkEpochRecord& r) { log.push_back(r); }, nullptr, &d), TP_OK) << d.text;
  ASSERT_EQ(log.size(), 12u);
  EXPECT_TRUE(t.finished());
  EXPECT_LT(log.back().train_loss, log.front().train_loss);
  // the best weights as the runtime runs them, on the validation worlds
  const LinkClassifier model(f.config, t.best().views());
  LinkEvaluation e;
  ASSERT_EQ(evaluate_link(model, f.val.header, f.val.worlds, LinkEvalOptions(), &t.pool(), &e, &d), TP_OK) << d.text;
  EXPECT_GE(e.pairs.accuracy, 0.9) << "auc " << e.pairs.auc;
  EXPECT_GE(e.pairs.auc, 0.95);
  EXPECT_DOUBLE_EQ(t.best_score(), log[std::size_t(t.best_epoch() - 1)].val.pairs.auc);
  // data of another image size is refused
  LinkSplit wrong;
  LinkConfig big = f.config;
  big.image = 64;
  EXPECT_EQ(load_link_split(f.dir + "/val.tpx", -1, big, &wrong, &d), TP_ERR_SIZE_MISMATCH);
}

TEST(LinkTrainer, ResumeIsBitExactAndBadCheckpointsChangeNothing) {
  Fixture f;
  const std::string dir = test::fresh_dir("link_trainer", "resume");
  ErrorDetail d;
  LinkTrainOptions o = f.options(2);
  LinkTrainer straight(o, &f.train, &f.val);
  ASSERT_EQ(straight.train(nullptr, nullptr, &d), TP_OK) << d.text;
  // the same run again: the same bits
  LinkTrainer again(o, &f.train, &f.val);
  ASSERT_EQ(again.train(nullptr, nullptr, &d), TP_OK);
  EXPECT_EQ(again.params().values(), straight.params().values());
  // stopped mid-epoch at a checkpoint, resumed by a new trainer
  o.checkpoint_path = dir + "/checkpoint.safetensors";
  o.stop_after_steps = 7;  // 10 steps per epoch
  LinkTrainer first(o, &f.train, &f.val);
  ASSERT_EQ(first.train(nullptr, nullptr, &d), TP_OK);
  EXPECT_EQ(first.step(), 7);
  EXPECT_FALSE(first.finished());
  o.stop_after_steps = -1;
  LinkTrainer second(o, &f.train, &f.val);
  ASSERT_EQ(second.resume(o.checkpoint_path, &d), TP_OK) << d.text;
  ASSERT_EQ(second.train(nullptr, nullptr, &d), TP_OK);
  EXPECT_EQ(second.step(), straight.step());
  EXPECT_EQ(second.params().values(), straight.params().values());
  EXPECT_EQ(second.best().values(), straight.best().values());
  EXPECT_EQ(second.best_epoch(), straight.best_epoch());

  // a truncated checkpoint, another run's, a planner's: refused, the trainer untouched
  std::vector<uint8_t> bytes;
  ASSERT_EQ(read_file(o.checkpoint_path, &bytes, nullptr), TP_OK);
  ASSERT_EQ(write_file_atomically(dir + "/cut.safetensors", bytes.data(), bytes.size() / 2, nullptr), TP_OK);
  LinkTrainer fresh(o, &f.train, &f.val);
  const FloatVec before = fresh.params().values();
  EXPECT_NE(fresh.resume(dir + "/cut.safetensors", &d), TP_OK);
  LinkTrainOptions other = o;
  other.seed = 4;
  LinkTrainer mismatch(other, &f.train, &f.val);
  EXPECT_EQ(mismatch.resume(o.checkpoint_path, &d), TP_ERR_STATE_MISMATCH);
  other = o;
  other.threads = 1;
  LinkTrainer one_thread(other, &f.train, &f.val);
  EXPECT_EQ(one_thread.resume(o.checkpoint_path, &d), TP_ERR_STATE_MISMATCH);
  EXPECT_EQ(fresh.params().values(), before);
  EXPECT_EQ(fresh.step(), 0);
}


// The link trainer reads and writes through the shared checkpoint path (train/checkpoint_io.h):
// a checkpoint whose metadata was edited with a valid checksum (position -5, step 999999) or
// whose data has a flipped byte is refused naming the file, the trainer unchanged; the last two
// are kept and a damaged newest resumes from the previous one.
TEST(LinkTrainer, CheckpointsAreCheckedLikeEveryTrainers) {
  Fixture f;
  const std::string dir = test::fresh_dir("link_trainer", "checked");
  ErrorDetail d;
  LinkTrainOptions o = f.options(2);
  o.validate = false;
  o.checkpoint_path = dir + "/checkpoint.safetensors";
  o.checkpoint_every_steps = 1;
  o.stop_after_steps = 3;
  LinkTrainer first(o, &f.train, &f.val);
  ASSERT_EQ(first.train(nullptr, nullptr, &d), TP_OK) << d.text;
  data::SafeTensorsFile good;
  ASSERT_EQ(read_checkpoint(o.checkpoint_path, &good, nullptr, &d), TP_OK) << d.text;
  ASSERT_EQ(good.metadata.at("train.step"), "3");
  ASSERT_EQ(read_checkpoint(previous_checkpoint_path(o.checkpoint_path), &good, nullptr, &d), TP_OK) << d.text;
  EXPECT_EQ(good.metadata.at("train.step"), "2");
  ASSERT_EQ(read_checkpoint(o.checkpoint_path, &good, nullptr, &d), TP_OK);
  o.stop_after_steps = -1;
  LinkTrainer t(o, &f.train, &f.val);
  const FloatVec before = t.params().values();
  const std::string bad_path = dir + "/bad.safetensors";
  const std::pair<const char*, const char*> edits[] = {
      {"train.position", "-5"}, {"train.position", " 48"}, {"train.epoch", "4294967295"}, {"train.step", "999999"}};
  for (const auto& e : edits) {
    data::SafeTensorsFile bad = good;
    bad.metadata[e.first] = e.second;
    if (std::strcmp(e.first, "train.step") == 0) bad.metadata["train.adam_t"] = e.second;
    std::filesystem::remove(bad_path);
    ASSERT_EQ(write_checkpoint(bad_path, bad, &d), TP_OK);
    d.clear();
    EXPECT_EQ(t.resume(bad_path, &d), TP_ERR_PARSE) << e.first << " = " << e.second;
    EXPECT_NE(std::strstr(d.text, bad_path.c_str()), nullptr) << d.text;
  }
  std::vector<uint8_t> bytes;
  ASSERT_EQ(read_file(o.checkpoint_path, &bytes, nullptr), TP_OK);
  bytes[bytes.size() - 7] ^= 0x08;
  ASSERT_EQ(write_file_atomically(o.checkpoint_path, bytes.data(), bytes.size(), nullptr), TP_OK);
  EXPECT_EQ(t.resume(o.checkpoint_path, &d), TP_ERR_BAD_CHECKSUM);
  EXPECT_NE(std::strstr(d.text, o.checkpoint_path.c_str()), nullptr) << d.text;
  EXPECT_EQ(t.params().values(), before);
  EXPECT_EQ(t.step(), 0);
  std::string used, skipped;
  ASSERT_EQ(t.resume_latest(o.checkpoint_path, &used, &skipped, &d), TP_OK) << d.text;
  EXPECT_EQ(used, previous_checkpoint_path(o.checkpoint_path));
  EXPECT_EQ(t.step(), 2);
}

}  // namespace
}  // namespace tp::train
