#include "train/ppo_loss.h"

#include <algorithm>
#include <cmath>

namespace tp::train {

PpoChunkLoss ppo_chunk_loss(Tape& tape, const PolicySequence& seq, const PpoChunk& c, int minibatch_rows,
                            const PpoLossConfig& config) {
  const float share = float(c.steps) / float(minibatch_rows);
  PpoChunkLoss out;
  out.logp = tape.gather_cols(tape.log_softmax(seq.logits), c.actions);
  const Var surrogate = tape.scale(tape.ppo_clip(out.logp, c.old_logp, c.advantages, config.clip), share);
  const Var value = tape.scale(tape.value_loss(seq.value, c.returns), share);
  const Var entropy = tape.scale(tape.sum_all(tape.entropy(seq.logits)), 1.f / float(minibatch_rows));
  out.surrogate = tape.scalar(surrogate);
  out.value = tape.scalar(value);
  out.entropy = tape.scalar(entropy);
  out.total = tape.add(tape.add(surrogate, tape.scale(value, config.value_coef)), tape.scale(entropy, -config.entropy_coef));
  return out;
}

namespace {

// Gathers env e's rows (actions from `actions`) and runs the policy over its chunk on `tape`.
PolicySequence chunk_sequence(Tape& tape, const PolicyParams& params, const Rollout& r, int e,
                              const std::vector<int>& actions, PpoChunkScratch* s, float* grad,
                              const float* obs_im2col) {
  const RolloutShape& shape = r.shape();
  const int T = shape.steps, E = shape.envs;
  s->actions.resize(std::size_t(T));
  s->old_logp.resize(std::size_t(T));
  s->advantages.resize(std::size_t(T));
  s->returns.resize(std::size_t(T));
  for (int t = 0; t < T; ++t) {
    const std::size_t i = r.index(t, e);
    s->actions[std::size_t(t)] = actions[i];
    s->old_logp[std::size_t(t)] = r.logp[i];
    s->advantages[std::size_t(t)] = r.advantages[i];
    s->returns[std::size_t(t)] = r.returns[i];
  }
  tape.reset();
  const PolicyTapeParams p = bind_policy_params(tape, params, params.values().data(), grad);
  PolicySequenceInput in;
  in.obs = r.obs(0, e);
  in.obs_stride = std::size_t(E) * shape.obs_floats;
  in.obs_im2col = obs_im2col;
  in.goals = r.goal(0, e);
  in.goal_stride = E * shape.goal_dim;
  in.h0 = r.hidden0.data() + std::size_t(e) * shape.hidden;
  in.starts = r.starts.data() + e;
  in.starts_stride = E;
  in.steps = T;
  return policy_sequence(tape, params.config(), p, in);
}

}  // namespace

PpoChunkStats ppo_chunk_gradient(Tape& tape, const PolicyParams& params, const Rollout& r, int e, int minibatch_rows,
                                 const PpoLossConfig& config, PpoChunkScratch* s, float* grad, const float* obs_im2col) {
  const int T = r.shape().steps;
  const PolicySequence seq = chunk_sequence(tape, params, r, e, r.actions, s, grad, obs_im2col);
  const PpoChunk chunk{s->actions.data(), s->old_logp.data(), s->advantages.data(), s->returns.data(), T};
  const PpoChunkLoss loss = ppo_chunk_loss(tape, seq, chunk, minibatch_rows, config);
  tape.backward(loss.total);
  PpoChunkStats out;
  out.surrogate = loss.surrogate;
  out.value = loss.value;
  out.entropy = loss.entropy;
  const TensorRef lp = tape.ref(loss.logp);
  for (int t = 0; t < T; ++t) {
    const double d = double(s->old_logp[std::size_t(t)]) - lp.row(t)[0];
    out.kl_sum += d;
    out.clipped += std::fabs(std::exp(-d) - 1.0) > config.clip ? 1.0 : 0.0;
  }
  return out;
}

ImitationChunkStats imitation_chunk_gradient(Tape& tape, const PolicyParams& params, const Rollout& r, int e,
                                             int minibatch_rows, float value_coef, PpoChunkScratch* s, float* grad,
                                             const float* obs_im2col) {
  const int T = r.shape().steps;
  const PolicySequence seq = chunk_sequence(tape, params, r, e, r.expert, s, grad, obs_im2col);
  const Var xent = tape.softmax_xent(seq.logits, kNumActions, s->actions.data(), nullptr, float(minibatch_rows));
  const Var value = tape.scale(tape.value_loss(seq.value, s->returns.data()), float(T) / float(minibatch_rows));
  tape.backward(tape.add(xent, tape.scale(value, value_coef)));
  ImitationChunkStats out;
  out.cross_entropy = tape.scalar(xent);
  out.value = tape.scalar(value);
  const TensorRef L = tape.ref(seq.logits);
  for (int t = 0; t < T; ++t) {
    const float* l = L.row(t);
    int best = 0;
    for (int a = 1; a < kNumActions; ++a)
      if (l[a] > l[best]) best = a;
    out.agree += best == s->actions[std::size_t(t)] ? 1.0 : 0.0;
  }
  return out;
}

float log_prob_of(const float* l, int count, int action) {
  float mx = l[0];
  for (int c = 1; c < count; ++c) mx = std::max(mx, l[c]);
  double sum = 0.0;
  for (int c = 0; c < count; ++c) sum += std::exp(double(l[c] - mx));
  const float lse = float(std::log(sum)) + mx;
  return l[action] - lse;
}

}  // namespace tp::train
