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

// A policy fits the exploration task when it reads 4 channels and no goal vector.
// TP_ERR_UNSUPPORTED otherwise, with what to train instead.
Status check_exploration_policy(const PolicyConfig& config, ErrorDetail* detail);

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

}  // namespace tp::sim
