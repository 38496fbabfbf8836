// PPO's loss and gradients against the PyTorch reference (tools/golden/make_golden.py,
// case ppo_tiny): a 2-env x 4-step rollout of a tiny recurrent policy with an episode boundary
// inside a trajectory; GAE, normalised advantages, the clipped surrogate, value loss and entropy
// of the minibatch of both trajectories, and the gradient of every parameter, through the
// trainer's own functions (compute_gae, normalize_advantages, ppo_chunk_gradient).
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "models/golden_helpers.h"
#include "train/ppo_loss.h"

namespace tp::train {
namespace {

TEST(PpoGolden, LossAndGradientsMatchPyTorch) {
  golden::GoldenFile gold;
  std::string err;
  ASSERT_TRUE(gold.load(golden::data_path("ppo_tiny.tpgv"), &err)) << err;
  golden::GoldenWeights gw;
  ErrorDetail d;
  ASSERT_EQ(golden::open_golden_weights(golden::data_path("ppo_tiny.tpw"), &gw, &d), TP_OK) << d.text;
  PolicyConfig c;
  ASSERT_EQ(PolicyConfig::from_file(gw.file, &c, &d), TP_OK) << d.text;
  PolicyParams params(c);
  ASSERT_EQ(params.load_tpw(gw.file, &d), TP_OK) << d.text;

  const std::vector<double> hp = gold.f64("hparams");
  ASSERT_EQ(hp.size(), 5u);
  const float gamma = float(hp[0]), lambda = float(hp[1]);
  PpoLossConfig lc;
  lc.clip = float(hp[2]);
  lc.value_coef = float(hp[3]);
  lc.entropy_coef = float(hp[4]);

  const int E = 2, T = 4;
  const int obs_floats = c.channels * c.image * c.image;
  Rollout r;
  r.resize(RolloutShape{E, T, obs_floats, c.goal_dim, c.hidden});
  const std::vector<float> obs = gold.f32("obs"), goal = gold.f32("goal"), h0 = gold.f32("h0");
  const std::vector<float> rewards = gold.f32("rewards"), values = gold.f32("values"), last = gold.f32("last_values"),
                           old_logp = gold.f32("old_logp");
  const std::vector<int32_t> starts = gold.i32("starts"), done = gold.i32("done"), actions = gold.i32("actions");
  ASSERT_EQ(obs.size(), std::size_t(T) * E * obs_floats);
  for (int t = 0; t < T; ++t)
    for (int e = 0; e < E; ++e) {
      const std::size_t i = r.index(t, e);
      std::copy(obs.begin() + long(i * obs_floats), obs.begin() + long((i + 1) * obs_floats), r.obs(t, e));
      std::copy(goal.begin() + long(i * 3), goal.begin() + long(i * 3 + 3), r.goal(t, e));
      r.starts[i] = uint8_t(starts[i]);
      r.done[i] = uint8_t(done[i]);
      r.actions[i] = actions[i];
      r.rewards[i] = rewards[i];
      r.values[i] = values[i];
      r.logp[i] = old_logp[i];
    }
  std::copy(h0.begin(), h0.end(), r.hidden0.begin());
  std::copy(last.begin(), last.end(), r.last_values.begin());

  compute_gae(r.rewards.data(), r.values.data(), r.done.data(), r.last_values.data(), T, E, gamma, lambda,
              r.advantages.data(), r.returns.data());
  const std::vector<float> want_adv = gold.f32("advantages"), want_ret = gold.f32("returns"),
                           want_norm = gold.f32("advantages_norm");
  EXPECT_LE(golden::max_scaled_error(r.advantages.data(), want_adv.data(), T * E), 1e-5);
  EXPECT_LE(golden::max_scaled_error(r.returns.data(), want_ret.data(), T * E), 1e-5);
  normalize_advantages(r.advantages.data(), r.advantages.size());
  EXPECT_LE(golden::max_scaled_error(r.advantages.data(), want_norm.data(), T * E), 1e-5);

  FloatVec grad(params.size(), 0.f);
  Tape tape;
  PpoChunkScratch scratch;
  double surrogate = 0, value = 0, entropy = 0, clipped = 0;
  for (int e = 0; e < E; ++e) {
    const PpoChunkStats s = ppo_chunk_gradient(tape, params, r, e, T * E, lc, &scratch, grad.data());
    surrogate += s.surrogate;
    value += s.value;
    entropy += s.entropy;
    clipped += s.clipped;
  }
  EXPECT_NEAR(surrogate, gold.f64("surrogate")[0], 1e-5);
  EXPECT_NEAR(value, gold.f64("value_loss")[0], 1e-4 * std::max(1.0, std::fabs(gold.f64("value_loss")[0])));
  EXPECT_NEAR(entropy, gold.f64("entropy")[0], 1e-5);
  const double loss = surrogate + lc.value_coef * value - lc.entropy_coef * entropy;
  EXPECT_NEAR(loss, gold.f64("loss")[0], 1e-4 * std::max(1.0, std::fabs(gold.f64("loss")[0])));
  EXPECT_GT(clipped, 0.0);  // the case exercises the clip
  EXPECT_LT(clipped, double(T * E));

  int checked = 0;
  for (const ParamTensor& t : params.tensors()) {
    const golden::GradientCheck gc = golden::check_gradient(gold, t.name, grad.data() + t.offset, int64_t(t.numel()));
    ASSERT_TRUE(gc.found) << t.name;
    EXPECT_GT(gc.ref_norm, 0.0) << t.name;
    EXPECT_LE(gc.rms_relative(), 2e-3) << t.name << " max_abs " << gc.max_abs;
    EXPECT_LE(gc.norm_rel, 1e-3) << t.name;
    ++checked;
  }
  EXPECT_EQ(checked, int(params.tensors().size()));

  // a gradient that is off in one entry fails the same check
  FloatVec bad = grad;
  const ParamTensor* actor = params.find("actor.bias");
  ASSERT_NE(actor, nullptr);
  bad[actor->offset + 1] += 0.05f;
  EXPECT_GT(golden::check_gradient(gold, "actor.bias", bad.data() + actor->offset, 4).rms_relative(), 2e-3);
}

}  // namespace
}  // namespace tp::train
