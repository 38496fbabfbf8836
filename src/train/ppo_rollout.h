// PPO's rollout storage and its returns: T steps of E environments, step-major (index t * E + e),
// as the collector fills it, with generalised advantage estimation (GAE) and the advantage
// normalisation of the paper's recipe.
//
// Conventions: at step t environment e sees obs(t, e) and goal(t, e), acts actions[t*E+e] with
// log-probability logp and value estimate values, gets rewards and done (the episode ended with
// this step: the next observation belongs to a new episode). starts[t*E+e] = 1 when step t is
// the first of an episode (the recurrent state is zero there); hidden0 holds each
// environment's recurrent state entering step 0 (already zero where starts[e] = 1).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "train/autograd.h"

namespace tp::train {

struct RolloutShape {
  int envs = 16, steps = 128;
  int obs_floats = 4 * 64 * 64;  // channels x image x image (CHW)
  int goal_dim = 3;
  int hidden = 256;
};

class Rollout {
 public:
  void resize(const RolloutShape& shape);
  const RolloutShape& shape() const { return shape_; }
  std::size_t index(int t, int e) const { return std::size_t(t) * shape_.envs + e; }
  float* obs(int t, int e) { return obs_.data() + index(t, e) * shape_.obs_floats; }
  const float* obs(int t, int e) const { return obs_.data() + index(t, e) * shape_.obs_floats; }
  float* goal(int t, int e) { return goals_.data() + index(t, e) * shape_.goal_dim; }
  const float* goal(int t, int e) const { return goals_.data() + index(t, e) * shape_.goal_dim; }

  std::vector<int> actions;         // [T*E]
  std::vector<int> expert;          // [T*E]: the geodesic oracle's action (imitation updates)
  FloatVec logp, values, rewards;   // [T*E]
  std::vector<uint8_t> done, starts;  // [T*E]
  FloatVec hidden0;                 // [E x hidden]
  FloatVec last_values;             // [E]: the value of the observation after step T-1
  FloatVec advantages, returns;     // [T*E], from compute_gae

 private:
  RolloutShape shape_;
  FloatVec obs_, goals_;
};

// GAE(gamma, lambda) over a step-major [T x E] rollout: for t = T-1..0,
//   delta = r_t + gamma * V_{t+1} * (1 - done_t) - V_t,  A_t = delta + gamma * lambda * (1 - done_t) * A_{t+1},
// with V_T = last_values; returns_t = A_t + V_t (the value target). In float, this order.
void compute_gae(const float* rewards, const float* values, const uint8_t* done, const float* last_values, int steps,
                 int envs, float gamma, float lambda, float* advantages, float* returns);

// a <- (a - mean) / (std + eps), std the unbiased (n - 1) one as torch.std; sums in double in
// index order. n < 2 only subtracts the mean.
void normalize_advantages(float* a, std::size_t n, float eps = 1e-5f);

}  // namespace tp::train
