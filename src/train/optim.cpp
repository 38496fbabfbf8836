#include "train/optim.h"

#include <algorithm>
#include <cmath>

namespace tp::train {

Adam::Adam(std::size_t size, const AdamConfig& config)
    : config_(config), m_(size, 0.f), v_(size, 0.f), vmax_(config.amsgrad ? size : 0, 0.f) {}

void Adam::step(float* p, const float* grad, float lr) {
  ++t_;
  const float b1 = config_.beta1, b2 = config_.beta2, wd = config_.weight_decay, eps = config_.eps;
  const float bc1 = 1.f - float(std::pow(double(b1), double(t_)));
  const float bc2_sqrt = float(std::sqrt(1.0 - std::pow(double(b2), double(t_))));
  const float step = lr / bc1;
  const std::size_t n = m_.size();
  for (std::size_t i = 0; i < n; ++i) {
    const float g = grad[i] + wd * p[i];
    m_[i] = b1 * m_[i] + (1.f - b1) * g;
    v_[i] = b2 * v_[i] + (1.f - b2) * g * g;
    float vv = v_[i];
    if (config_.amsgrad) {
      vmax_[i] = std::max(vmax_[i], v_[i]);
      vv = vmax_[i];
    }
    p[i] -= step * m_[i] / (std::sqrt(vv) / bc2_sqrt + eps);
  }
}

double clip_grad_norm(float* grad, std::size_t size, double max_norm) {
  double s = 0.0;
  for (std::size_t i = 0; i < size; ++i) s += double(grad[i]) * grad[i];
  const double norm = std::sqrt(s);
  const double coef = max_norm / (norm + 1e-6);
  if (coef < 1.0) {
    const float c = float(coef);
    for (std::size_t i = 0; i < size; ++i) grad[i] *= c;
  }
  return norm;
}

float StepLr::at(int epoch) const {
  if (step_size <= 0) return base;
  return base * float(std::pow(double(gamma), double(epoch / step_size)));
}

}  // namespace tp::train
