// PNG reading for the simulator (floor plans) with libpng: src/sim does not use OpenCV. Pictures
// are written by src/viz, the one image writer.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "topoplan/core/error.h"

namespace tp::sim {

struct Image8 {
  int width = 0, height = 0, channels = 0;  // 1 gray, 2 gray+alpha, 3 RGB, 4 RGBA
  std::vector<uint8_t> pixels;              // row-major, interleaved
};

// The largest image a reader decodes. The sizes the PNG header declares are checked against
// these before any pixel is decoded or allocated: a 2 MB file may declare 16384 x 16384 pixels
// of 16-bit RGBA (1 GB decoded), and is refused in microseconds instead.
constexpr uint32_t kPngMaxSide = 16384;
constexpr uint64_t kPngMaxPixels = uint64_t(1) << 26;  // 67 M pixels: 8192 x 8192, 256 MB as RGBA
struct PngLimits {
  uint32_t max_width = kPngMaxSide, max_height = kPngMaxSide;
  uint64_t max_pixels = kPngMaxPixels;
};

// Any PNG (palette, 16-bit and low bit depths are expanded to 8 bits per channel).
// TP_ERR_IO when the file cannot be opened, TP_ERR_PARSE when it is not a valid PNG,
// TP_ERR_INVALID_ARGUMENT (naming the declared size and the limit) when its header declares an
// image larger than `limits`. `out` is only written on success.
Status read_png(const std::string& path, Image8* out, ErrorDetail* detail, const PngLimits& limits = PngLimits());
// The same from bytes in memory (`source` names them in messages).
Status decode_png(const uint8_t* data, std::size_t size, Image8* out, ErrorDetail* detail,
                  const PngLimits& limits = PngLimits(), const char* source = "<png>");

}  // namespace tp::sim
