// The training loop: it learns, it is deterministic for a thread count, and a run stopped
// mid-epoch and resumed from its checkpoint file ends with exactly the weights of an
// uninterrupted run.
#include "train/planner_trainer.h"

#include <cmath>
#include <cstdio>
#include <string>

#include <gtest/gtest.h>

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
