#include "topoplan/models/observation.h"

#include <cstddef>

namespace tp {

void pack_rgbd_observation(const uint8_t* rgb, const float* depth, int width, int height, float* out) {
  const std::size_t hw = std::size_t(width) * std::size_t(height);
  for (std::size_t k = 0; k < hw; ++k) {
    for (std::size_t ch = 0; ch < 3; ++ch) out[ch * hw + k] = float(rgb[3 * k + ch]) * (1.0f / 255.0f);
    out[3 * hw + k] = depth[k];
  }
}

}  // namespace tp
