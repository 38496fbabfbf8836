// PPO's loss on one truncated-BPTT chunk (one environment's steps) of a minibatch, built on the
// tape over the policy's sequence forward (train/policy_tape.h):
//   L = -mean min(ratio A, clip(ratio, 1 - e, 1 + e) A) + value_coef * 0.5 mean (V - R)^2
//       - entropy_coef * mean H(pi),   ratio = exp(log pi(a) - log pi_old(a)),
// the means over the minibatch's rows: each chunk's terms are scaled by steps / minibatch rows,
// so the chunks' losses (and gradients) sum to the minibatch's.
#pragma once

#include <vector>

#include "train/policy_tape.h"
#include "train/ppo_rollout.h"

namespace tp::train {

struct PpoLossConfig {
  float clip = 0.1f;            // the paper's clip
  float value_coef = 0.5f;      // habitat-baselines' value_loss_coef
  float entropy_coef = 0.001f;  // the paper's entropy coefficient
};

// A chunk's rows, contiguous (the caller gathers them from the step-major rollout); the arrays
// must stay valid until the tape's backward.
struct PpoChunk {
  const int* actions = nullptr;
  const float* old_logp = nullptr;
  const float* advantages = nullptr;
  const float* returns = nullptr;
  int steps = 0;
};

struct PpoChunkLoss {
  Var total;                      // 1 x 1, the chunk's share of the minibatch loss
  Var logp;                       // [steps x 1] log pi(a_t) under the current parameters
  double surrogate = 0, value = 0, entropy = 0;  // the chunk's shares of the three minibatch means
};

PpoChunkLoss ppo_chunk_loss(Tape& tape, const PolicySequence& seq, const PpoChunk& chunk, int minibatch_rows,
                            const PpoLossConfig& config);

// One trajectory of a minibatch, end to end: gathers env `env`'s rows of the rollout (its
// advantages and returns already computed), runs the policy over them on `tape` (reset here)
// from rollout.hidden0, builds the chunk's loss and back-propagates it, adding the gradient to
// `grad` (params.size() floats). `scratch` holds the gathered rows (reused between calls).
// `obs_im2col` (nullable): the first conv's im2col of env's observations (conv_stack_im2col over
// its rollout rows), which the tape then reads instead of building it: the same bits, and the
// epochs of one update build it once.
struct PpoChunkScratch {
  std::vector<int> actions;
  FloatVec old_logp, advantages, returns;
};
struct PpoChunkStats {
  double surrogate = 0, value = 0, entropy = 0;  // the chunk's shares of the minibatch means
  double kl_sum = 0;       // sum over rows of old_logp - logp (approximate KL)
  double clipped = 0;      // rows with |ratio - 1| > clip
};
PpoChunkStats ppo_chunk_gradient(Tape& tape, const PolicyParams& params, const Rollout& rollout, int env,
                                 int minibatch_rows, const PpoLossConfig& config, PpoChunkScratch* scratch, float* grad,
                                 const float* obs_im2col = nullptr);

// The imitation warm start's version (behaviour cloning / DAgger on the geodesic oracle): the
// cross-entropy of the policy's logits with rollout.expert plus value_coef times the value loss
// on the returns (so PPO starts with a trained critic), same scaling and conventions.
struct ImitationChunkStats {
  double cross_entropy = 0, value = 0;  // the chunk's shares of the minibatch means
  double agree = 0;                     // rows whose largest logit is the expert's action
};
ImitationChunkStats imitation_chunk_gradient(Tape& tape, const PolicyParams& params, const Rollout& rollout, int env,
                                             int minibatch_rows, float value_coef, PpoChunkScratch* scratch,
                                             float* grad, const float* obs_im2col = nullptr);

// log softmax(logits)[action] as the tape's log_softmax computes it (max shift, double sum):
// the collector's old log-probabilities.
float log_prob_of(const float* logits, int count, int action);

}  // namespace tp::train
