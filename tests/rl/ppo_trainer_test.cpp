// PPO end to end on a tiny policy: a trivial task is learned, the weights depend on the seed
// only (not on the thread count), and a run stopped at a checkpoint and resumed in a new trainer
// ends with exactly the weights of an uninterrupted run. Bad options get clear errors.
#include "train/ppo_trainer.h"

#include "topoplan/core/file_io.h"
#include "train/checkpoint_io.h"
#include "topoplan/models/model_init.h"

#include "topoplan.h"

#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace tp::train {
namespace {

// The trivial task: one empty 3 m room, the goal at most 0.2 m (the success radius) away, so
// STOP at once succeeds and any step is likely to leave the radius; a random policy stops first
// a quarter of the time.
PpoOptions tiny_options(int threads) {
  PpoOptions o;
  o.policy.image = 36;
  o.policy.fc = 16;
  o.policy.hidden = 16;
  o.env.apartment.min_size = 3.f;
  o.env.apartment.max_size = 3.f;
  o.env.apartment.min_rooms = 1;
  o.env.apartment.max_rooms = 1;
  o.env.apartment.clutter = 0.f;
  o.env.apartment.posters_per_room = 0;
  o.env.goal_min_geodesic = 0.05f;
  o.env.goal_max_geodesic = 0.2f;
  o.env.max_steps = 20;
  o.env.episodes_per_world = 0;
  o.envs = 4;
  o.steps = 16;
  o.epochs = 2;
  o.minibatches = 2;
  o.adam.lr = 3e-3f;
  o.loss.entropy_coef = 0.01f;
  o.threads = threads;
  o.seed = 5;
  o.total_updates = 3;
  return o;
}

std::string temp_path(const char* name) { return std::string(::testing::TempDir()) + name; }

// A trainer on `options` (initialised into `t`) refuses checkpoint `ckpt` as another run's, with
// `why` in the reason, and its weights stay as they were.
void expect_resume_refused(const PpoOptions& options, const std::string& ckpt, const char* why, PpoTrainer* t) {
  ErrorDetail d;
  ASSERT_EQ(t->init(options, &d), TP_OK) << d.text;
  const FloatVec before = t->params().values();
  EXPECT_EQ(t->resume(ckpt, &d), TP_ERR_STATE_MISMATCH);
  EXPECT_NE(std::string(d.text).find(why), std::string::npos) << d.text;
  EXPECT_EQ(t->params().values(), before);
}

// Runs `options` stopped after `stop_after` updates with a checkpoint, resumes it to the end, and
// returns the resumed run's weights (to compare with the uninterrupted run's).
FloatVec stopped_and_resumed(const PpoOptions& options, int64_t stop_after, const char* name) {
  const std::string ckpt = temp_path(name);
  PpoOptions first = options;
  first.total_updates = stop_after;
  first.checkpoint_path = ckpt;
  ErrorDetail d;
  {
    PpoTrainer f;
    EXPECT_EQ(f.init(first, &d), TP_OK) << d.text;
    EXPECT_EQ(f.train(nullptr, &d), TP_OK) << d.text;
  }
  PpoTrainer resumed;
  EXPECT_EQ(resumed.init(options, &d), TP_OK) << d.text;
  EXPECT_EQ(resumed.resume(ckpt, &d), TP_OK) << d.text;
  EXPECT_EQ(resumed.train(nullptr, &d), TP_OK) << d.text;
  std::remove(ckpt.c_str());
  return resumed.params().values();
}



TEST(PpoTrainer, SameSeedGivesTheSameBitsWhateverTheThreads) {
  PpoTrainer a, b;
  ErrorDetail d;
  ASSERT_EQ(a.init(tiny_options(1), &d), TP_OK) << d.text;
  ASSERT_EQ(b.init(tiny_options(2), &d), TP_OK) << d.text;
  ASSERT_EQ(a.train(nullptr, &d), TP_OK) << d.text;
  ASSERT_EQ(b.train(nullptr, &d), TP_OK) << d.text;
  EXPECT_EQ(a.updates(), 3);
  EXPECT_EQ(a.frames(), 3 * 4 * 16);
  EXPECT_EQ(a.params().values(), b.params().values());
  // the weights moved, and another seed moves them elsewhere
  PolicyParams init(tiny_options(1).policy);
  init.init(5);
  EXPECT_NE(a.params().values(), init.values());
  PpoOptions o = tiny_options(2);
  o.seed = 6;
  PpoTrainer c;
  ASSERT_EQ(c.init(o, &d), TP_OK) << d.text;
  ASSERT_EQ(c.train(nullptr, &d), TP_OK) << d.text;
  EXPECT_NE(a.params().values(), c.params().values());
}

// The update's products on oneDNN (--matmul dnnl, what tools/train-local-policy.sh trains the
// shipped policy with): the same bits for one and two threads, a stopped and resumed run ends
// with the uninterrupted run's bits, and the weights differ from the Eigen tape's (another
// rounding, so the backend really ran).
TEST(PpoTrainer, OneDnnUpdateIsDeterministicAndResumesExactly) {
  if (!gemm_backend_available(GemmBackend::Dnnl)) GTEST_SKIP() << "this build has no oneDNN";
  PpoOptions o1 = tiny_options(1), o2 = tiny_options(2);
  o1.matmul_backend = o2.matmul_backend = GemmBackend::Dnnl;
  PpoTrainer a, b, eigen;
  ErrorDetail d;
  ASSERT_EQ(a.init(o1, &d), TP_OK) << d.text;
  ASSERT_EQ(b.init(o2, &d), TP_OK) << d.text;
  ASSERT_EQ(eigen.init(tiny_options(2), &d), TP_OK) << d.text;
  ASSERT_EQ(a.train(nullptr, &d), TP_OK) << d.text;
  ASSERT_EQ(b.train(nullptr, &d), TP_OK) << d.text;
  ASSERT_EQ(eigen.train(nullptr, &d), TP_OK) << d.text;
  EXPECT_EQ(a.params().values(), b.params().values());
  EXPECT_NE(a.params().values(), eigen.params().values());
  EXPECT_EQ(stopped_and_resumed(o2, 1, "ppo_dnnl_resume.safetensors"), b.params().values());
}

TEST(PpoTrainer, ResumeEqualsUninterruptedRun) {
  PpoOptions o = tiny_options(2);
  o.total_updates = 4;
  PpoTrainer full;
  ErrorDetail d;
  ASSERT_EQ(full.init(o, &d), TP_OK) << d.text;
  ASSERT_EQ(full.train(nullptr, &d), TP_OK) << d.text;

  const std::string ckpt = temp_path("ppo_resume_test.safetensors");
  PpoOptions first = o;
  first.checkpoint_path = ckpt;
  first.total_updates = 2;  // stops mid-episode for most envs
  {
    PpoTrainer t;
    ASSERT_EQ(t.init(first, &d), TP_OK) << d.text;
    ASSERT_EQ(t.train(nullptr, &d), TP_OK) << d.text;
  }
  PpoTrainer resumed;
  ASSERT_EQ(resumed.init(o, &d), TP_OK) << d.text;
  ASSERT_EQ(resumed.resume(ckpt, &d), TP_OK) << d.text;
  EXPECT_EQ(resumed.updates(), 2);
  ASSERT_EQ(resumed.train(nullptr, &d), TP_OK) << d.text;
  EXPECT_EQ(resumed.updates(), 4);
  EXPECT_EQ(resumed.params().values(), full.params().values());

  // a checkpoint of another run is refused with the reason, and changes nothing
  PpoOptions other = o;
  other.seed = 99;
  PpoTrainer t;
  expect_resume_refused(other, ckpt, "another run", &t);
  EXPECT_NE(t.resume(temp_path("no_such_checkpoint.safetensors"), &d), TP_OK);
  std::remove(ckpt.c_str());
}

// Checkpoints go through the trainers' one path (checkpoint_io.h): a changed byte is refused by
// its checksum, changing nothing, and resume_latest falls back to the previous checkpoint with
// the reason, then ends with the uninterrupted run's weights.
TEST(PpoTrainer, ADamagedCheckpointIsRefusedAndTheRunResumesFromThePreviousOne) {
  PpoOptions o = tiny_options(2);
  o.total_updates = 4;
  PpoTrainer full;
  ErrorDetail d;
  ASSERT_EQ(full.init(o, &d), TP_OK) << d.text;
  ASSERT_EQ(full.train(nullptr, &d), TP_OK) << d.text;

  const std::string ckpt = temp_path("ppo_damaged_test.safetensors");
  PpoOptions first = o;
  first.checkpoint_path = ckpt;
  first.checkpoint_every_updates = 1;
  first.total_updates = 3;  // checkpoints of updates 1, 2, 3 (the same state at the end is not a 4th)
  {
    PpoTrainer t;
    ASSERT_EQ(t.init(first, &d), TP_OK) << d.text;
    ASSERT_EQ(t.train(nullptr, &d), TP_OK) << d.text;
  }
  // one byte of the newest checkpoint's tensor data changed
  std::vector<uint8_t> bytes;
  ASSERT_EQ(read_file(ckpt, &bytes, &d), TP_OK) << d.text;
  bytes[bytes.size() - 7] ^= 0x10;
  ASSERT_EQ(write_file_atomically(ckpt, bytes.data(), bytes.size(), &d), TP_OK) << d.text;
  PpoTrainer t;
  ASSERT_EQ(t.init(o, &d), TP_OK) << d.text;
  const FloatVec before = t.params().values();
  EXPECT_EQ(t.resume(ckpt, &d), TP_ERR_BAD_CHECKSUM);
  EXPECT_EQ(t.params().values(), before);
  EXPECT_EQ(t.updates(), 0);
  std::string used, skipped;
  ASSERT_EQ(t.resume_latest(ckpt, &used, &skipped, &d), TP_OK) << d.text;
  EXPECT_EQ(used, previous_checkpoint_path(ckpt));
  EXPECT_NE(skipped.find("checksum"), std::string::npos) << skipped;
  EXPECT_EQ(t.updates(), 2);
  ASSERT_EQ(t.train(nullptr, &d), TP_OK) << d.text;
  EXPECT_EQ(t.params().values(), full.params().values());
  std::remove(ckpt.c_str());
  std::remove(previous_checkpoint_path(ckpt).c_str());
}

TEST(PpoTrainer, LearnsToStopNearTheGoal) {
  PpoOptions o = tiny_options(2);
  o.total_updates = 16;
  PpoTrainer t;
  ErrorDetail d;
  ASSERT_EQ(t.init(o, &d), TP_OK) << d.text;
  // first rollout (the initial weights) against the last four
  double early = 0, late = 0, early_steps = 0, late_steps = 0;
  int early_n = 0, late_n = 0;
  ASSERT_EQ(t.train([&](const PpoUpdateRecord& r) {
              if (r.update == 1) {
                early += r.success * r.episodes;
                early_steps += r.episode_steps * r.episodes;
                early_n += r.episodes;
              }
              if (r.update > 12) {
                late += r.success * r.episodes;
                late_steps += r.episode_steps * r.episodes;
                late_n += r.episodes;
              }
            }, &d), TP_OK) << d.text;
  ASSERT_GT(early_n, 0);
  ASSERT_GT(late_n, 0);
  early /= early_n;
  late /= late_n;
  early_steps /= early_n;
  late_steps /= late_n;
  std::printf("first rollout: success %.3f, %.1f steps per episode (%d episodes); last 4 updates: %.3f, %.1f (%d)\n",
              early, early_steps, early_n, late, late_steps, late_n);
  EXPECT_GT(late, 0.9);
  EXPECT_GT(late, early);
  // it learned to stop at once: far more episodes end per rollout (episodes still running at
  // a rollout's end are not in the steps per episode, so the count is the fair measure)
  EXPECT_GT(late_n / 4.0, 2.5 * early_n);
}

TEST(PpoTrainer, ImitationUpdatesAreMarkedAndResumeExactly) {
  // behaviour cloning (beta 1) for the first 3 of 4 updates: the records say which updates
  // imitated, the agreement is a fraction, and a run stopped inside the imitation phase resumes
  // to the same bits. (Whether the warm start pays off is measured by train-policy runs, not
  // here: on this tiny setting a few updates do not lower the cross-entropy reliably.)
  PpoOptions a = tiny_options(2);
  a.env.goal_min_geodesic = 0.3f;
  a.env.goal_max_geodesic = 1.0f;
  a.imitation_updates = 3;
  a.imitation_beta = 1.f;
  a.total_updates = 4;
  ErrorDetail d;
  std::vector<int> imitated;
  PpoTrainer full;
  ASSERT_EQ(full.init(a, &d), TP_OK) << d.text;
  ASSERT_EQ(full.train([&](const PpoUpdateRecord& r) {
              imitated.push_back(r.imitation ? 1 : 0);
              if (r.imitation) {
                EXPECT_GT(r.cross_entropy, 0.0);
                EXPECT_GE(r.expert_agreement, 0.0);
                EXPECT_LE(r.expert_agreement, 1.0);
              }
            }, &d), TP_OK) << d.text;
  EXPECT_EQ(imitated, (std::vector<int>{1, 1, 1, 0}));
  // stopped inside the imitation phase (after update 2) and resumed: the same bits
  EXPECT_EQ(stopped_and_resumed(a, 2, "ppo_imitation_resume.safetensors"), full.params().values());
}

// --ppo-lr: the imitation updates keep lr, the PPO ones after them take ppo_lr. With ppo_lr = lr
// the run is the one without it, bit for bit; with another, the weights after the imitation
// phase are the same and the final ones differ.
TEST(PpoTrainer, PpoLearningRateAppliesAfterTheImitationPhaseOnly) {
  PpoOptions base = tiny_options(1);
  base.imitation_updates = 2;
  base.imitation_beta = 1.f;
  base.total_updates = 3;
  ErrorDetail d;
  auto run = [&](float ppo_lr, int64_t updates) {
    PpoOptions o = base;
    o.ppo_lr = ppo_lr;
    o.total_updates = updates;
    PpoTrainer t;
    EXPECT_EQ(t.init(o, &d), TP_OK) << d.text;
    EXPECT_EQ(t.train(nullptr, &d), TP_OK) << d.text;
    return t.params().values();
  };
  const auto plain = run(0.f, 3);
  EXPECT_EQ(run(base.adam.lr, 3), plain);
  EXPECT_EQ(run(base.adam.lr * 0.1f, 2), run(0.f, 2)) << "the imitation phase ignores ppo_lr";
  EXPECT_NE(run(base.adam.lr * 0.1f, 3), plain) << "the PPO update uses it";
  PpoOptions bad = base;
  bad.ppo_lr = -1.f;
  PpoTrainer t;
  EXPECT_EQ(t.init(bad, &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(d.text).find("ppo_lr"), std::string::npos) << d.text;
}

TEST(PpoTrainer, ExportedWeightsRunInTheCApi) {
  PpoOptions o = tiny_options(1);
  o.total_updates = 1;
  PpoTrainer t;
  ErrorDetail d;
  ASSERT_EQ(t.init(o, &d), TP_OK) << d.text;
  ASSERT_EQ(t.train(nullptr, &d), TP_OK) << d.text;
  const std::string path = temp_path("ppo_export.tpw");
  ASSERT_EQ(t.params().export_tpw(path, &d), TP_OK) << d.text;
  tp_model* model = nullptr;
  char detail[256];
  ASSERT_EQ(tp_model_load_file(path.c_str(), &model, detail, sizeof detail), TP_OK) << detail;
  tp_state* state = nullptr;
  ASSERT_EQ(tp_state_create(model, TP_BACKEND_EIGEN, 1, &state), TP_OK);
  // the rollout's first step of env 0, from a zero state: the C API gives the same logits as the
  // trainer's tape forward of it (its first row)
  const Rollout& r = t.rollout();
  ASSERT_EQ(r.starts[0], 1);
  tp_action action;
  float logits[4], value = 0;
  ASSERT_EQ(tp_policy_step(state, r.obs(0, 0), r.goal(0, 0), &action, logits, &value), TP_OK);
  Tape tape;
  const PolicyTapeParams p = bind_policy_params(tape, t.params(), t.params().values().data(), nullptr);
  const PolicySequenceInput in{r.obs(0, 0), std::size_t(r.shape().obs_floats), r.goal(0, 0), 3, r.hidden0.data(),
                               r.starts.data(), 1, 1};
  const PolicySequence seq = policy_sequence(tape, t.params().config(), p, in);
  for (int a = 0; a < 4; ++a) EXPECT_NEAR(logits[a], tape.ref(seq.logits).v[a], 1e-5);
  EXPECT_NEAR(value, tape.ref(seq.value).v[0], 1e-5);
  tp_state_free(state);
  tp_model_free(model);
  std::remove(path.c_str());
}

TEST(PpoTrainer, BadOptionsAreRefused) {
  ErrorDetail d;
  PpoOptions o = tiny_options(1);
  o.minibatches = 3;  // does not divide 4 envs
  PpoTrainer a;
  EXPECT_EQ(a.init(o, &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(d.text).find("minibatches"), std::string::npos) << d.text;
  o = tiny_options(1);
  o.policy.channels = 3;
  PpoTrainer b;
  EXPECT_NE(b.init(o, &d), TP_OK);
  o = tiny_options(1);
  o.adam.lr = 0.f;
  PpoTrainer c;
  EXPECT_EQ(c.init(o, &d), TP_ERR_INVALID_ARGUMENT);
  o = tiny_options(1);
  o.init_weights = "/no/such/file.tpw";
  PpoTrainer e;
  EXPECT_NE(e.init(o, &d), TP_OK);
  o = tiny_options(1);
  o.imitation_beta = 1.5f;
  PpoTrainer f;
  EXPECT_EQ(f.init(o, &d), TP_ERR_INVALID_ARGUMENT);
  // the image-goal task feeds 8 channels and no goal vector: a point-goal policy is refused
  o = tiny_options(1);
  o.env.task = sim::Task::kImageGoal;
  PpoTrainer g;
  EXPECT_EQ(g.init(o, &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(d.text).find("image-goal task feeds 8 channels"), std::string::npos) << d.text;
  // the exploration task reads 4 channels and no goal: a point-goal policy is refused, and
  // imitation (no expert to imitate) too
  o.env.task = sim::Task::kExploration;
  PpoTrainer h;
  EXPECT_EQ(h.init(o, &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(d.text).find("exploration task feeds 4 channels and a 0-float goal"), std::string::npos) << d.text;
  o.policy.goal_dim = 0;
  o.imitation_updates = 1;
  PpoTrainer k;
  EXPECT_EQ(k.init(o, &d), TP_ERR_UNSUPPORTED);
  EXPECT_NE(std::string(d.text).find("no expert"), std::string::npos) << d.text;
}

// The exploration task (train-explore): +coverage_reward per cell first seen, episodes of
// max_steps actions; the update records count the cells, and a stopped run resumes exactly.
TEST(PpoTrainer, ExplorationTaskTrainsCountsCellsAndResumesExactly) {
  PpoOptions o = tiny_options(1);
  o.env.task = sim::Task::kExploration;
  o.policy.channels = sim::observation_channels(o.env);
  o.policy.goal_dim = sim::task_goal_dim(o.env);
  EXPECT_EQ(o.policy.channels, 4);
  EXPECT_EQ(o.policy.goal_dim, 0);
  o.total_updates = 4;
  PpoTrainer full;
  ErrorDetail d;
  ASSERT_EQ(full.init(o, &d), TP_OK) << d.text;
  const FloatVec initial = full.params().values();
  double cells = 0, episodes = 0, reward = 0;
  ASSERT_EQ(full.train(
                [&](const PpoUpdateRecord& r) {
                  EXPECT_EQ(r.success, 0.0);  // no goal, no success
                  cells += r.cells_seen * r.episodes;
                  reward += r.episode_reward * r.episodes;
                  episodes += r.episodes;
                },
                &d),
            TP_OK)
      << d.text;
  EXPECT_NE(full.params().values(), initial);
  // 4 envs x 16 steps x 4 updates, episodes of 20 steps: 12 episodes ended
  EXPECT_EQ(episodes, 12);
  EXPECT_GT(cells, 0);
  // the reward is the cells' only, those of the first view (seen at the reset) excepted
  EXPECT_GT(reward, 0);
  EXPECT_LT(reward, double(o.env.coverage_reward) * cells);
  EXPECT_EQ(stopped_and_resumed(o, 2, "ppo_exploration_resume.safetensors"), full.params().values());
}

// The tiny run on the image-goal task, its goal view as pixels (encoder null) or through
// `encoder`: two imitation updates, then two PPO updates.
PpoOptions tiny_image_goal_options(std::shared_ptr<const sim::GoalEncoderFile> encoder) {
  PpoOptions o = tiny_options(1);
  o.env.task = sim::Task::kImageGoal;
  o.env.goal_encoder = std::move(encoder);
  o.policy.channels = sim::observation_channels(o.env);
  o.policy.goal_dim = sim::task_goal_dim(o.env);
  o.imitation_updates = 2;
  o.total_updates = 4;
  return o;
}

// Trains `o` to its end in `t`, and checks that the weights moved.
void train_to_end(const PpoOptions& o, PpoTrainer* t) {
  ErrorDetail d;
  ASSERT_EQ(t->init(o, &d), TP_OK) << d.text;
  const FloatVec initial = t->params().values();
  ASSERT_EQ(t->train(nullptr, &d), TP_OK) << d.text;
  EXPECT_NE(t->params().values(), initial);
}

// The image-goal task (the paper's end-to-end baseline): the policy reads its view and the goal
// view (Env::pack_policy_observation) and no goal vector; imitation and PPO run on it, and a
// stopped run resumes to the uninterrupted run's bits, as for the point-goal task.
TEST(PpoTrainer, ImageGoalTaskTrainsAndResumesExactly) {
  const PpoOptions o = tiny_image_goal_options(nullptr);
  EXPECT_EQ(o.policy.channels, 8);
  EXPECT_EQ(o.policy.goal_dim, 0);
  PpoTrainer full;
  train_to_end(o, &full);
  // stopped in the PPO phase, one update after imitation
  EXPECT_EQ(stopped_and_resumed(o, 3, "ppo_image_goal_resume.safetensors"), full.params().values());
}

// A random link classifier file over RGB-D views of side `image`, as a goal encoder.
std::shared_ptr<const sim::GoalEncoderFile> random_goal_encoder(const char* name, int image, int K, uint64_t seed) {
  LinkConfig c;
  c.image = image;
  c.K = K;
  c.link_hidden = 4;
  WeightWriter w(ModelKind::LinkClassifier);
  EXPECT_EQ(init_weights(c.spec(), seed, &w, nullptr), TP_OK);
  const std::string path = temp_path(name);
  EXPECT_EQ(w.write(path), TP_OK);
  std::shared_ptr<const sim::GoalEncoderFile> encoder;
  ErrorDetail d;
  EXPECT_EQ(sim::load_goal_encoder(path, &encoder, &d), TP_OK) << d.text;
  return encoder;
}

// The image-goal task through a goal encoder (train-policy --goal-encoder): the policy reads its
// view (4 channels) and the 3K + 1 goal features; imitation and PPO run on it, a stopped run
// resumes to the uninterrupted run's bits, and a checkpoint is refused by a run with another
// encoder or none, with nothing changed.
TEST(PpoTrainer, ImageGoalThroughAnEncoderTrainsAndResumesOnlyWithItsEncoder) {
  const PpoOptions o = tiny_image_goal_options(random_goal_encoder("ppo_goal_encoder.tpw", 36, 6, 1));
  ASSERT_NE(o.env.goal_encoder, nullptr);
  EXPECT_EQ(o.policy.channels, 4);
  EXPECT_EQ(o.policy.goal_dim, 19);
  PpoTrainer full;
  train_to_end(o, &full);
  EXPECT_EQ(stopped_and_resumed(o, 3, "ppo_goal_encoder_resume.safetensors"), full.params().values());

  // the goal features are the policy's input: another encoder gives other inputs, so other weights
  const PpoOptions other = tiny_image_goal_options(random_goal_encoder("ppo_goal_encoder_2.tpw", 36, 6, 2));
  PpoTrainer b;
  train_to_end(other, &b);
  EXPECT_NE(b.params().values(), full.params().values());

  ErrorDetail d;
  const std::string ckpt = temp_path("ppo_goal_encoder_ckpt.safetensors");
  ASSERT_EQ(full.save_checkpoint(ckpt, &d), TP_OK) << d.text;
  PpoOptions more = other;
  more.total_updates = 6;
  PpoTrainer refused;
  expect_resume_refused(more, ckpt, "goal encoder", &refused);
  EXPECT_EQ(refused.updates(), 0);
  // and a run with no encoder (the image-goal task on pixels) cannot take it either
  PpoOptions none = tiny_image_goal_options(nullptr);
  none.total_updates = 6;
  PpoTrainer pixels;
  ASSERT_EQ(pixels.init(none, &d), TP_OK) << d.text;
  EXPECT_NE(pixels.resume(ckpt, &d), TP_OK);
  std::remove(ckpt.c_str());
}

}  // namespace
}  // namespace tp::train
