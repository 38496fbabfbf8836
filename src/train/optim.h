// Optimisation: Adam (PyTorch semantics: L2 weight decay added to the gradient, optional
// AMSGrad, bias correction), global gradient-norm clipping and a step learning-rate schedule.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "train/autograd.h"

namespace tp::train {

struct AdamConfig {
  float lr = 1e-3f;
  float beta1 = 0.9f;
  float beta2 = 0.999f;
  float eps = 1e-8f;
  float weight_decay = 0.f;
  bool amsgrad = false;
};

class Adam {
 public:
  Adam(std::size_t size, const AdamConfig& config);
  // One update of `params` with `grad` (both `size` floats) at learning rate `lr`.
  void step(float* params, const float* grad, float lr);
  const AdamConfig& config() const { return config_; }
  int64_t steps() const { return t_; }
  // State, for checkpoints.
  FloatVec& m() { return m_; }
  FloatVec& v() { return v_; }
  FloatVec& vmax() { return vmax_; }
  void set_steps(int64_t t) { t_ = t; }

 private:
  AdamConfig config_;
  FloatVec m_, v_, vmax_;
  int64_t t_ = 0;
};

// Scales grad so that its L2 norm is at most max_norm (PyTorch clip_grad_norm_, coefficient
// max_norm / (norm + 1e-6)); returns the norm before clipping. Summed in double, fixed order.
double clip_grad_norm(float* grad, std::size_t size, double max_norm);

// lr = base * gamma^(floor(epoch / step_size)) (PyTorch StepLR).
struct StepLr {
  float base = 1e-3f;
  int step_size = 120;
  float gamma = 0.1f;
  float at(int epoch) const;
};

}  // namespace tp::train
