#include "sim/edge_noise.h"

#include <algorithm>
#include <cmath>

namespace tp::sim {

float noisy_edge_probability(bool in_ground_truth, float d, float c, float r, float sigma, Rng& rng) {
  float p;
  if (in_ground_truth) {
    const float base = 0.92f - 0.30f * d / r;
    p = std::fma(sigma, rng.normal(), std::fma(-0.45f, std::exp(-c / 0.35f), base));
  } else if (d < r) {
    p = std::fma(sigma, rng.normal(), std::fma(0.55f, std::exp(-c / 0.35f), 0.06f));
  } else {
    p = 0.02f + std::fabs(0.25f * sigma * rng.normal());
  }
  return std::min(0.99f, std::max(0.01f, p));
}

}  // namespace tp::sim
