#include "topoplan/map/edge_calibration.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace tp {
namespace {

constexpr float kClamp = 1e-4f;
constexpr float kCorridorSlack = 0.15f;  // metres: D_ik + D_kj - D_ij below this puts k near the segment
constexpr float kStep = 0.5f;            // metres between the range steps
constexpr int kSteps = 12;
constexpr int kCorridorCap = 5;
constexpr float kLogitLimit = 80.0f;  // |z| beyond this rounds E' to 0 or 1 anyway

float logit(float p) {
  const float q = std::min(std::max(p, kClamp), 1.0f - kClamp);
  return std::log(q / (1.0f - q));
}

}  // namespace

void edge_calibration_features(int n, const float* E, const float* D, int i, int j, float* out) {
  if (i > j) std::swap(i, j);  // phi_ij = phi_ji: one order of every sum
  auto at = [n](const float* m, int r, int c) { return m[std::size_t(r) * n + c]; };
  auto sym = [&](int p, int q) { return 0.5f * (at(E, p, q) + at(E, q, p)); };
  const float a = logit(at(E, i, j)), b = logit(at(E, j, i)), d = at(D, i, j), ab = a + b;
  int corridor = 0;
  float corridor_min = 1.0f, corridor_sum = 0.0f, row_i = 0.0f, row_j = 0.0f;
  for (int k = 0; k < n; ++k) {
    if (k == i || k == j) continue;
    const float sik = sym(i, k), skj = sym(k, j);
    row_i += sik;
    row_j += sym(j, k);
    if (at(D, i, k) + at(D, k, j) - d < kCorridorSlack) {
      const float c = std::min(sik, skj);
      ++corridor;
      corridor_min = std::min(corridor_min, c);
      corridor_sum += c;
    }
  }
  const float others = float(std::max(1, n - 2));
  float* f = out;
  *f++ = 1.0f;
  *f++ = ab;
  *f++ = std::fabs(a - b);
  for (int s = 1; s <= kSteps; ++s) *f++ = d >= kStep * float(s) ? 1.0f : 0.0f;
  *f++ = corridor > 0 ? 1.0f : 0.0f;
  *f++ = corridor > 0 ? logit(corridor_min) : 0.0f;
  *f++ = corridor > 0 ? corridor_sum / float(corridor) : 0.0f;
  *f++ = float(std::min(corridor, kCorridorCap)) / float(kCorridorCap);
  *f++ = row_i / others + row_j / others;
  for (int s = 1; s <= 3; ++s) *f++ = d >= float(s) ? ab : 0.0f;
}

void calibrate_edges(int n, const float* E, const float* D, const float* w, float* out) {
  float phi[kEdgeCalibrationFeatures];
  for (int i = 0; i < n; ++i) {
    out[std::size_t(i) * n + i] = E[std::size_t(i) * n + i];
    for (int j = i + 1; j < n; ++j) {
      edge_calibration_features(n, E, D, i, j, phi);
      float z = 0.0f;
      for (int k = 0; k < kEdgeCalibrationFeatures; ++k) z += w[k] * phi[k];
      // absurd weights can make z infinite or, as inf - inf, not a number: no edge then
      if (!(z >= -kLogitLimit)) z = -kLogitLimit;
      if (z > kLogitLimit) z = kLogitLimit;
      const float p = 1.0f / (1.0f + std::exp(-z));
      out[std::size_t(i) * n + j] = p;
      out[std::size_t(j) * n + i] = p;
    }
  }
}

}  // namespace tp
