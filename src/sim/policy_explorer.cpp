#include "sim/policy_explorer.h"

#include <algorithm>

namespace tp::sim {

Status check_exploration_policy(const PolicyConfig& c, ErrorDetail* detail) {
  if (c.channels != 4 || c.goal_dim != 0)
    return fail(detail, TP_ERR_UNSUPPORTED,
                "an explorative policy reads the RGB-D view (4 channels) and no goal vector; this one reads %d channels "
                "and a %d-float goal (train one with topoplan train-explore)",
                c.channels, c.goal_dim);
  return TP_OK;
}

PolicyExplorer::PolicyExplorer(const Policy& policy, bool sample)
    : policy_(&policy), sample_(sample), gemm_(default_gemm_backend()), hidden_(std::size_t(policy.config().hidden), 0.0f) {}

Status PolicyExplorer::create(const Policy& policy, bool sample, std::unique_ptr<PolicyExplorer>* out,
                              ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "policy explorer: null output");
  TP_RETURN_IF_ERROR(check_exploration_policy(policy.config(), detail));
  std::unique_ptr<PolicyExplorer> e(new PolicyExplorer(policy, sample));
  const std::size_t bytes = policy.workspace_bytes();
  e->memory_ = allocate_aligned(bytes);
  if (!e->memory_) return fail(detail, TP_ERR_OUT_OF_MEMORY, "explorative policy workspace of %zu bytes", bytes);
  e->arena_ = Arena(e->memory_.get(), bytes);
  *out = std::move(e);
  return TP_OK;
}

void PolicyExplorer::begin(const Pose2&, Rng* rng) {
  rng_ = rng;
  std::fill(hidden_.begin(), hidden_.end(), 0.0f);
}

Status PolicyExplorer::act(const Pose2&, const float* observation, Action* action, ErrorDetail* detail) {
  if (action == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "policy explorer: null action");
  if (observation == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "policy explorer: no observation");
  if (rng_ == nullptr) return fail(detail, TP_ERR_INVALID_ARGUMENT, "policy explorer: act() before begin()");
  PolicyOutput o;
  arena_.reset();
  TP_RETURN_IF_ERROR(policy_->step(observation, nullptr, hidden_.data(), arena_, gemm_, &o, detail));
  *action = sample_ ? sampled_action(o, rng_->uniform_double()) : greedy_action(o);
  return TP_OK;
}

}  // namespace tp::sim
