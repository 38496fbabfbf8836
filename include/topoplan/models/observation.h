// The observation layout every network of the runtime reads (the C API's layout): 4 x H x W
// floats, channel-major (CHW): R, G, B in [0, 1], then depth in metres.
#pragma once

#include <cstdint>

namespace tp {

constexpr int kObservationChannels = 4;

// Packs an RGB-D frame as cameras and the simulator's renderer give it: `rgb` row-major
// H x W x 3 bytes, `depth` row-major H x W metres. `out` receives 4 * width * height floats:
// out[c][k] = rgb[k][c] / 255 for c < 3 (float(byte) * (1 / 255), one rounding), out[3][k] =
// depth[k]. The one packing: the renderer, the data sets and the trainer all call it.
void pack_rgbd_observation(const uint8_t* rgb, const float* depth, int width, int height, float* out);

}  // namespace tp
