// The learned explorative policy as the map builder's Explorer (sim/explore.h): the policy that
// `topoplan train-explore` trains on the simulator's exploration task (sim/env.h: +0.1 per 10 cm
// cell first seen within 3 m in view), reading the robot's RGB-D view (4 channels, no goal
// vector) and keeping its GRU state over the whole walk (zero at begin()).
//
// Action: the largest logit, or with `sample` one drawn from the softmax with the map's random
// stream (the one begin() hands over), so a seed still gives one walk bit for bit. STOP does not
// move the robot (the exploration task's rule).
#pragma once

#include <memory>
#include <vector>

#include "sim/explore.h"
#include "topoplan/core/arena.h"
#include "topoplan/models/policy.h"
#include "topoplan/nn/gemm.h"

namespace tp::sim {

// A policy fits the exploration task when it reads 4 channels and no goal vector
// (TP_ERR_UNSUPPORTED otherwise, with what to train instead), and explores a walk rendered at
// `image` x `image` when that is its input size (TP_ERR_INVALID_ARGUMENT otherwise).
Status check_exploration_policy(const PolicyConfig& config, int image, ErrorDetail* detail);

class PolicyExplorer final : public Explorer {
 public:
  // `policy` is borrowed and must outlive the explorer. Errors: check_exploration_policy,
  // TP_ERR_OUT_OF_MEMORY. The caller's renderer must render policy.config().image square views
  // (image()).
  static Status create(const Policy& policy, bool sample, std::unique_ptr<PolicyExplorer>* out, ErrorDetail* detail);

  void begin(const Pose2& start, Rng* rng) override;
  bool needs_observation() const override { return true; }
  Status act(const Pose2& pose, const float* observation, Action* action, ErrorDetail* detail) override;
  int image() const { return policy_->config().image; }

 private:
  PolicyExplorer(const Policy& policy, bool sample);
  const Policy* policy_;
  bool sample_;
  Rng* rng_ = nullptr;
  GemmContext gemm_;
  AlignedBuffer memory_;
  Arena arena_;
  std::vector<float> hidden_;
};

// The explorers a walk can take: the frontier explorer (ground truth), the policy (argmax or
// sampled) and the random walk.
enum class ExplorerKind : int { Frontier = 0, Policy = 1, PolicySampled = 2, Random = 3 };
const char* explorer_kind_name(ExplorerKind kind);  // frontier, policy, policy-sampled, random
inline bool explorer_needs_policy(ExplorerKind kind) {
  return kind == ExplorerKind::Policy || kind == ExplorerKind::PolicySampled;
}

// The one way to make an explorer of `kind` for `world` (borrowed by the frontier explorer);
// `policy` (borrowed) for the policy kinds. Errors: TP_ERR_INVALID_ARGUMENT for an unknown
// kind, TP_ERR_NULL_ARGUMENT for a policy kind without a policy, PolicyExplorer::create's.
Status make_explorer(ExplorerKind kind, NavWorld& world, const Policy* policy, std::unique_ptr<Explorer>* out,
                     ErrorDetail* detail);

}  // namespace tp::sim
