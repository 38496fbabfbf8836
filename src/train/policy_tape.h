// The recurrent policy (include/topoplan/models/policy.h: conv stack, GRU, actor and critic) on
// the autodiff tape, over the trainer's flat parameter buffer: the spec's tensors
// (PolicyConfig::spec()) under the runtime's names and layouts, so PolicyParams::views() gives
// tp::PolicyWeights over the very memory the optimizer updates and Policy::step() runs what is
// trained (tests/rl/policy_parity_test.cpp checks both forwards agree).
//
// A sequence is one environment's consecutive steps (PPO's truncated BPTT chunk): the GRU runs
// over them from the chunk's stored state, restarting from zero where an episode starts.
#pragma once

#include <cstdint>

#include "topoplan/models/policy.h"
#include "train/model_params.h"

namespace tp::train {

class PolicyParams : public ModelParams {
 public:
  explicit PolicyParams(const PolicyConfig& config);
  const PolicyConfig& config() const { return config_; }
  // Runtime views over values() (or another buffer of the same layout).
  PolicyWeights views(const float* base = nullptr) const;
  // A valid policy file with exactly this model's hyper-parameters and tensors.
  Status load_tpw(const WeightFile& file, ErrorDetail* detail);

 private:
  PolicyConfig config_;
};

// The parameters as tape leaves (one binding per tape pass; grad may be null).
struct PolicyTapeParams {
  Var conv_w[3], conv_b[3], fc, fc_b, w_ih, w_hh, b_ih, b_hh, actor, actor_b, critic, critic_b;
};
PolicyTapeParams bind_policy_params(Tape& tape, const PolicyParams& params, const float* values, float* grad);

struct PolicySequenceInput {
  const float* obs = nullptr;  // step t's observation at obs + t * obs_stride (CHW floats)
  std::size_t obs_stride = 0;
  const float* goals = nullptr;  // step t's goal at goals + t * goal_stride (null iff goal_dim == 0)
  int goal_stride = 0;
  const float* h0 = nullptr;        // [hidden]: the state entering step 0
  const uint8_t* starts = nullptr;  // starts[t * starts_stride] = 1: zero state before step t (t > 0)
  int starts_stride = 1;
  int steps = 0;
  const float* obs_im2col = nullptr;  // nullable: the first conv's im2col of obs (conv_stack_im2col)
};

struct PolicySequence {
  Var logits;  // [steps x kNumActions]
  Var value;   // [steps x 1]
};

PolicySequence policy_sequence(Tape& tape, const PolicyConfig& config, const PolicyTapeParams& p,
                               const PolicySequenceInput& in);

}  // namespace tp::train
