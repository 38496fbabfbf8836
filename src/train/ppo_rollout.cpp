#include "train/ppo_rollout.h"

#include <cmath>

namespace tp::train {

void Rollout::resize(const RolloutShape& s) {
  shape_ = s;
  const std::size_t n = std::size_t(s.steps) * s.envs;
  obs_.assign(n * s.obs_floats, 0.f);
  goals_.assign(n * s.goal_dim, 0.f);
  actions.assign(n, 0);
  expert.assign(n, 0);
  logp.assign(n, 0.f);
  values.assign(n, 0.f);
  rewards.assign(n, 0.f);
  done.assign(n, 0);
  starts.assign(n, 0);
  hidden0.assign(std::size_t(s.envs) * s.hidden, 0.f);
  last_values.assign(std::size_t(s.envs), 0.f);
  advantages.assign(n, 0.f);
  returns.assign(n, 0.f);
}

void compute_gae(const float* rewards, const float* values, const uint8_t* done, const float* last_values, int steps,
                 int envs, float gamma, float lambda, float* advantages, float* returns) {
  for (int e = 0; e < envs; ++e) {
    float gae = 0.f;
    for (int t = steps - 1; t >= 0; --t) {
      const std::size_t i = std::size_t(t) * envs + e;
      const float next_value = t == steps - 1 ? last_values[e] : values[i + std::size_t(envs)];
      const float nonterminal = done[i] ? 0.f : 1.f;
      const float delta = rewards[i] + gamma * next_value * nonterminal - values[i];
      gae = delta + gamma * lambda * nonterminal * gae;
      advantages[i] = gae;
      returns[i] = gae + values[i];
    }
  }
}

void normalize_advantages(float* a, std::size_t n, float eps) {
  if (n == 0) return;
  double sum = 0.0;
  for (std::size_t i = 0; i < n; ++i) sum += a[i];
  const double mean = sum / double(n);
  if (n < 2) {
    for (std::size_t i = 0; i < n; ++i) a[i] = float(a[i] - mean);
    return;
  }
  double ss = 0.0;
  for (std::size_t i = 0; i < n; ++i) ss += (a[i] - mean) * (a[i] - mean);
  const float inv = float(1.0 / (std::sqrt(ss / double(n - 1)) + eps));
  for (std::size_t i = 0; i < n; ++i) a[i] = float(a[i] - mean) * inv;
}

}  // namespace tp::train
