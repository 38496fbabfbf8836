// Internal to the quantizers (planner_quantize.h, conv_quantize.h): a calibrated range, and the
// one rule that turns a float matrix into symmetric per-row integer weights and their scales.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace tp::train {

struct ActRange {
  double lo = 0.0, hi = 0.0;  // over every value seen (0 before any)
  void see(double v) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
};

// Symmetric rows of `levels` steps each side (127: int8, 32767: int16): columns
// [col, col + width) of the row-major float matrix `w` (`cols` columns), scale[o] = max |w| /
// levels of the row, at least `floor_scale`; q = floor(w / scale + 1/2), clamped to +-levels.
template <typename T>
void quantize_rows(const float* w, int64_t rows, int64_t cols, int64_t col, int64_t width, float levels,
                   float floor_scale, std::vector<T>* q, std::vector<float>* scale) {
  q->resize(std::size_t(rows * width));
  scale->resize(std::size_t(rows));
  for (int64_t o = 0; o < rows; ++o) {
    const float* row = w + o * cols + col;
    float m = 0.0f;
    for (int64_t k = 0; k < width; ++k) m = std::max(m, std::fabs(row[k]));
    const float s = std::max(m / levels, floor_scale);
    (*scale)[std::size_t(o)] = s;
    for (int64_t k = 0; k < width; ++k) {
      const double v = std::floor(double(row[k]) / double(s) + 0.5);
      (*q)[std::size_t(o * width + k)] = T(v > levels ? levels : v < -levels ? -levels : v);
    }
  }
}

}  // namespace tp::train
