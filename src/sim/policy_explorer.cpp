#include "sim/policy_explorer.h"

#include <algorithm>

namespace tp::sim {

Status check_exploration_policy(const PolicyConfig& c, int image, ErrorDetail* detail) {
  if (c.channels != 4 || c.goal_dim != 0)
    return fail(detail, TP_ERR_UNSUPPORTED,
                "an explorative policy reads the RGB-D view (4 channels) and no goal vector; this one reads %d channels "
                "and a %d-float goal (train one with topoplan train-explore)",
                c.channels, c.goal_dim);
  if (c.image != image)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "the explorative policy reads %d x %d views, the walk renders %d x %d",
                c.image, c.image, image, image);
  return TP_OK;
}

const char* explorer_kind_name(ExplorerKind kind) {
  switch (kind) {
    case ExplorerKind::Frontier: return "frontier";
    case ExplorerKind::Policy: return "policy";
    case ExplorerKind::PolicySampled: return "policy-sampled";
    case ExplorerKind::Random: return "random";
  }
  return "?";
}

Status make_explorer(ExplorerKind kind, NavWorld& world, const Policy* policy, std::unique_ptr<Explorer>* out,
                     ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "make_explorer: null output");
  switch (kind) {
    case ExplorerKind::Frontier: *out = std::make_unique<FrontierExplorer>(world); return TP_OK;
    case ExplorerKind::Random: *out = std::make_unique<RandomExplorer>(); return TP_OK;
    case ExplorerKind::Policy:
    case ExplorerKind::PolicySampled: {
      if (policy == nullptr)
        return fail(detail, TP_ERR_NULL_ARGUMENT, "the %s explorer needs a policy", explorer_kind_name(kind));
      std::unique_ptr<PolicyExplorer> p;
      TP_RETURN_IF_ERROR(PolicyExplorer::create(*policy, kind == ExplorerKind::PolicySampled, &p, detail));
      *out = std::move(p);
      return TP_OK;
    }
  }
  return fail(detail, TP_ERR_INVALID_ARGUMENT, "unknown explorer %d", int(kind));
}

PolicyExplorer::PolicyExplorer(const Policy& policy, bool sample)
    : policy_(&policy), sample_(sample), gemm_(default_gemm_backend()), hidden_(std::size_t(policy.config().hidden), 0.0f) {}

Status PolicyExplorer::create(const Policy& policy, bool sample, std::unique_ptr<PolicyExplorer>* out,
                              ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "policy explorer: null output");
  // (the view size is the caller's renderer's: image())
  TP_RETURN_IF_ERROR(check_exploration_policy(policy.config(), policy.config().image, detail));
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
