// PNG reading for the simulator (floor plans) with libpng: src/sim does not use OpenCV. Pictures
// are written by src/viz, the one image writer.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "topoplan/core/error.h"

namespace tp::sim {

struct Image8 {
  int width = 0, height = 0, channels = 0;  // 1 gray, 2 gray+alpha, 3 RGB, 4 RGBA
  std::vector<uint8_t> pixels;              // row-major, interleaved
};

// Any PNG (palette, 16-bit and low bit depths are expanded to 8 bits per channel).
// TP_ERR_IO when the file cannot be opened, TP_ERR_PARSE when it is not a valid PNG.
Status read_png(const std::string& path, Image8* out, ErrorDetail* detail);

}  // namespace tp::sim
