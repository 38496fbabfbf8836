// Goal-task evaluation of a policy as the navigator drives it: the runtime's Policy::step,
// the action of largest logit (PolicyController's rule) or one sampled from the softmax, on
// episodes of the simulator's point-goal task, or of its image-goal task (env.task; the policy
// then reads the view and the goal view, Env::pack_policy_observation, and no goal vector, or with
// env.goal_encoder its view and the encoder's goal vector, Env::pack_goal). Episode i runs in its
// own world: an Env seeded
// with seed + i, its first episode; the seeds a training run used (seed .. seed + envs - 1 and
// the worlds they generate) must be avoided by the caller for a test set.
#pragma once

#include <cstdint>
#include <vector>

#include "sim/env.h"
#include "topoplan/models/policy.h"

namespace tp::train {

enum class EvalAgent : int { PolicyGreedy = 0, PolicySampled = 1, Oracle = 2, Random = 3 };
const char* eval_agent_name(EvalAgent agent);

struct PolicyEvaluation {
  int episodes = 0;
  double success = 0, spl = 0;          // means
  double mean_steps = 0, mean_start_geodesic = 0, mean_final_geodesic = 0;
  std::vector<sim::EpisodeStats> per_episode;
};

// What a policy agent's episodes show an observer (the quantizer's calibration and its
// agreement check): each step's inputs before the policy runs (with a calibration tap handed to
// it), its output and action after. Episodes run one after the other when a hook is given.
class PolicyStepHook {
 public:
  virtual ~PolicyStepHook() = default;
  virtual void episode_start(int /*episode*/) {}
  // returns the tap the policy's step is shown (nullable); a failing status ends the evaluation
  virtual Status before_step(const float* obs, const float* goal, ConvTap** tap, ErrorDetail* detail) = 0;
  virtual void after_step(const PolicyOutput& output, Action action) = 0;
};

// `policy` may be null for the oracle and random agents. Threads split the episodes; the
// result does not depend on their number. `stop_gate_m`: the point-goal controller's STOP gate
// (controller_action, topoplan/models/policy.h; kStopGateMetres is the navigator's), 0 for the
// network's own STOP; the image-goal task has no gate. `hook` (nullable)
// needs a policy agent and one thread.
Status evaluate_point_goal(const Policy* policy, EvalAgent agent, const sim::EnvConfig& env, int episodes, uint64_t seed,
                           int threads, float stop_gate_m, PolicyEvaluation* out, ErrorDetail* detail,
                           PolicyStepHook* hook = nullptr);

}  // namespace tp::train
