// The policy on the tape (train/policy_tape.h) against the runtime's Policy::step over the same
// parameters: same observations, goals and recurrent state -> the same logits and values
// (episode restarts inside a sequence included), for the embedded config and a tiny one, on
// every GEMM backend; and PPO's chunk gradient against central finite differences.
#include <cmath>
#include <cstdio>
#include <vector>

#include <gtest/gtest.h>

#include "topoplan/core/arena.h"
#include "topoplan/core/rng.h"
#include "train/conv_stack_tape.h"
#include "train/ppo_loss.h"

namespace tp::train {
namespace {

PolicyConfig tiny_policy() {
  PolicyConfig c;
  c.image = 36;
  c.fc = 12;
  c.hidden = 10;
  return c;
}

// A rollout of E envs x T steps with random observations and goals; env 1 restarts at t = 3.
Rollout random_rollout(const PolicyConfig& c, int E, int T, uint64_t seed) {
  Rollout r;
  r.resize(RolloutShape{E, T, c.channels * c.image * c.image, c.goal_dim, c.hidden});
  Rng rng(seed);
  for (int t = 0; t < T; ++t)
    for (int e = 0; e < E; ++e) {
      float* o = r.obs(t, e);
      const int hw = c.image * c.image;
      for (int k = 0; k < 3 * hw; ++k) o[k] = rng.uniform();
      for (int k = 3 * hw; k < 4 * hw; ++k) o[k] = rng.uniform(0.f, 5.f);
      const float a = rng.uniform(-3.14159f, 3.14159f);
      float* g = r.goal(t, e);
      g[0] = rng.uniform(0.2f, 5.f);
      g[1] = std::cos(a);
      g[2] = std::sin(a);
      r.actions[r.index(t, e)] = int(rng.below(4));
      r.advantages[r.index(t, e)] = rng.uniform(-1.f, 1.f);
      r.returns[r.index(t, e)] = rng.uniform(-2.f, 2.f);
    }
  for (float& h : r.hidden0) h = rng.uniform(-0.5f, 0.5f);
  if (E > 1) {
    r.starts[r.index(0, 1)] = 1;
    std::fill(r.hidden0.begin() + c.hidden, r.hidden0.begin() + 2 * c.hidden, 0.f);
    if (T > 3) r.starts[r.index(3, 1)] = 1;
  }
  return r;
}

void check_parity(const PolicyConfig& c, GemmBackend backend, double tolerance) {
  PolicyParams params(c);
  params.init(11);
  const int E = 2, T = 6;
  const Rollout r = random_rollout(c, E, T, 5);
  const Policy policy(c, params.views());
  AlignedBuffer memory = allocate_aligned(policy.workspace_bytes());
  Arena arena(memory.get(), policy.workspace_bytes());
  GemmContext gemm(backend);
  double worst = 0.0;
  for (int e = 0; e < E; ++e) {
    Tape tape;
    const PolicyTapeParams p = bind_policy_params(tape, params, params.values().data(), nullptr);
    PolicySequenceInput in;
    in.obs = r.obs(0, e);
    in.obs_stride = std::size_t(E) * r.shape().obs_floats;
    in.goals = r.goal(0, e);
    in.goal_stride = E * 3;
    in.h0 = r.hidden0.data() + std::size_t(e) * c.hidden;
    in.starts = r.starts.data() + e;
    in.starts_stride = E;
    in.steps = T;
    const PolicySequence seq = policy_sequence(tape, c, p, in);
    std::vector<float> h(in.h0, in.h0 + c.hidden);
    for (int t = 0; t < T; ++t) {
      if (t > 0 && r.starts[r.index(t, e)]) std::fill(h.begin(), h.end(), 0.f);
      PolicyOutput out;
      arena.reset();
      ASSERT_EQ(policy.step(r.obs(t, e), r.goal(t, e), h.data(), arena, gemm, &out, nullptr), TP_OK);
      const float* lt = tape.ref(seq.logits).row(t);
      for (int a = 0; a < kNumActions; ++a) {
        const double err = std::fabs(double(lt[a]) - out.logits[a]) / std::max(1.0, std::fabs(double(out.logits[a])));
        worst = std::max(worst, err);
      }
      const float vt = tape.ref(seq.value).row(t)[0];
      worst = std::max(worst, std::fabs(double(vt) - out.value) / std::max(1.0, std::fabs(double(out.value))));
    }
  }
  std::printf("policy parity fc %d hidden %d on %s: max scaled error %.3g\n", c.fc, c.hidden,
              gemm_backend_name(backend), worst);
  EXPECT_LE(worst, tolerance);
}

TEST(PolicyParity, TapeForwardMatchesTheRuntime) {
  for (GemmBackend b : {GemmBackend::Eigen, GemmBackend::Dnnl}) {
    if (!gemm_backend_available(b)) continue;
    check_parity(tiny_policy(), b, 2e-6);
    check_parity(PolicyConfig::embedded(), b, 2e-6);
  }
}

TEST(PolicyParity, ARestartInsideTheSequenceMatters) {
  // the same chunk without env 1's restart at t = 3 gives other outputs from t = 3 on
  const PolicyConfig c = tiny_policy();
  PolicyParams params(c);
  params.init(3);
  Rollout r = random_rollout(c, 2, 6, 9);
  auto run = [&](const Rollout& ro, std::vector<float>* logits) {
    Tape tape;
    const PolicyTapeParams p = bind_policy_params(tape, params, params.values().data(), nullptr);
    PolicySequenceInput in;
    in.obs = ro.obs(0, 1);
    in.obs_stride = 2 * std::size_t(ro.shape().obs_floats);
    in.goals = ro.goal(0, 1);
    in.goal_stride = 6;
    in.h0 = ro.hidden0.data() + c.hidden;
    in.starts = ro.starts.data() + 1;
    in.starts_stride = 2;
    in.steps = 6;
    const PolicySequence seq = policy_sequence(tape, c, p, in);
    logits->assign(tape.ref(seq.logits).v, tape.ref(seq.logits).v + 6 * kNumActions);
  };
  std::vector<float> with, without;
  run(r, &with);
  r.starts[r.index(3, 1)] = 0;
  run(r, &without);
  // (the GRU's input products differ in row count: equal up to rounding before t = 3)
  for (int k = 0; k < 3 * kNumActions; ++k) EXPECT_NEAR(with[std::size_t(k)], without[std::size_t(k)], 1e-6);
  double diff = 0;
  for (int k = 3 * kNumActions; k < 6 * kNumActions; ++k) diff += std::fabs(with[std::size_t(k)] - without[std::size_t(k)]);
  EXPECT_GT(diff, 1e-4);
}

// The gradient tests' case: the tiny policy (seed 21) and a random rollout of 2 envs x 5 steps.
struct GradientCase {
  static constexpr int E = 2, T = 5;
  PolicyConfig c = tiny_policy();
  PolicyParams params{c};
  Rollout r = random_rollout(c, E, T, 13);
  GradientCase() { params.init(21); }
};

TEST(PpoGradient, MatchesFiniteDifferences) {
  GradientCase g;
  const PolicyConfig& c = g.c;
  PolicyParams& params = g.params;
  constexpr int E = GradientCase::E, T = GradientCase::T;
  Rollout& r = g.r;
  // old log-probabilities near the current ones: every ratio inside the clip range
  {
    Rng rng(4);
    for (int e = 0; e < E; ++e) {
      Tape tape;
      const PolicyTapeParams p = bind_policy_params(tape, params, params.values().data(), nullptr);
      PolicySequenceInput in{r.obs(0, e), std::size_t(E) * r.shape().obs_floats, r.goal(0, e), E * 3,
                             r.hidden0.data() + std::size_t(e) * c.hidden, r.starts.data() + e, E, T};
      const PolicySequence seq = policy_sequence(tape, c, p, in);
      for (int t = 0; t < T; ++t)
        r.logp[r.index(t, e)] = log_prob_of(tape.ref(seq.logits).row(t), kNumActions, r.actions[r.index(t, e)]) +
                                rng.uniform(-0.02f, 0.02f);
    }
  }
  PpoLossConfig lc;
  lc.entropy_coef = 0.05f;  // large enough to be seen in the gradient
  Tape tape;
  PpoChunkScratch scratch;
  auto loss_and_grad = [&](float* grad) {
    double l = 0;
    for (int e = 0; e < E; ++e) {
      const PpoChunkStats s = ppo_chunk_gradient(tape, params, r, e, E * T, lc, &scratch, grad);
      l += s.surrogate + lc.value_coef * s.value - lc.entropy_coef * s.entropy;
    }
    return l;
  };
  FloatVec grad(params.size(), 0.f), scratch_grad(params.size(), 0.f);
  loss_and_grad(grad.data());
  int checked = 0, bad = 0;
  Rng pick(8);
  for (const ParamTensor& t : params.tensors()) {
    for (int k = 0; k < 3; ++k) {
      const std::size_t i = t.offset + pick.below(uint32_t(t.numel()));
      float& w = params.values()[i];
      const float w0 = w, h = 1e-2f * std::max(0.1f, std::fabs(w0));
      w = w0 + h;
      const double lp = loss_and_grad(scratch_grad.data());
      w = w0 - h;
      const double lm = loss_and_grad(scratch_grad.data());
      w = w0;
      const double fd = (lp - lm) / (2.0 * double(h));
      const double err = std::fabs(fd - grad[i]);
      if (err > 2e-3 + 0.05 * std::fabs(fd)) {
        ++bad;
        std::printf("%s[%zu]: analytic %.6g finite difference %.6g\n", t.name.c_str(), i - t.offset, grad[i], fd);
      }
      ++checked;
    }
  }
  EXPECT_EQ(checked, 3 * int(params.tensors().size()));
  // a ReLU kink can fall inside a difference step: at most one such entry
  EXPECT_LE(bad, 1);
}

// The first conv's im2col built once (conv_stack_im2col, what the trainer reuses over the epochs
// of an update) gives the PPO and imitation gradients the same bits as the tape's own, and the
// matrix is the one the tape builds: a wrong row stride or offset changes them.
TEST(PpoGradient, APrebuiltFirstIm2colGivesTheSameBits) {
  GradientCase g;
  const PolicyConfig& c = g.c;
  const PolicyParams& params = g.params;
  constexpr int E = GradientCase::E, T = GradientCase::T;
  Rollout& r = g.r;
  for (std::size_t i = 0; i < r.expert.size(); ++i) r.expert[i] = int(i % kNumActions);
  const std::size_t stride = std::size_t(E) * r.shape().obs_floats;
  std::vector<float> col(conv_stack_im2col_floats(c.channels, c.image, T));
  Tape tape;
  PpoChunkScratch scratch;
  const PpoLossConfig lc;
  for (int e = 0; e < E; ++e) {
    conv_stack_im2col(c.channels, c.image, r.obs(0, e), T, stride, col.data());
    FloatVec own(params.size(), 0.f), prebuilt(params.size(), 0.f);
    ppo_chunk_gradient(tape, params, r, e, E * T, lc, &scratch, own.data());
    ppo_chunk_gradient(tape, params, r, e, E * T, lc, &scratch, prebuilt.data(), col.data());
    EXPECT_EQ(prebuilt, own) << e;
    std::fill(own.begin(), own.end(), 0.f);
    std::fill(prebuilt.begin(), prebuilt.end(), 0.f);
    imitation_chunk_gradient(tape, params, r, e, E * T, 0.5f, &scratch, own.data());
    imitation_chunk_gradient(tape, params, r, e, E * T, 0.5f, &scratch, prebuilt.data(), col.data());
    EXPECT_EQ(prebuilt, own) << e;
    // the other env's matrix is not this env's: the gradient moves
    conv_stack_im2col(c.channels, c.image, r.obs(0, 1 - e), T, stride, col.data());
    std::fill(prebuilt.begin(), prebuilt.end(), 0.f);
    imitation_chunk_gradient(tape, params, r, e, E * T, 0.5f, &scratch, prebuilt.data(), col.data());
    EXPECT_NE(prebuilt, own) << e;
  }
}

}  // namespace
}  // namespace tp::train
