// PNG fixtures for the simulator's tests: the library reads PNGs, the tests write them.
#pragma once

#include <cstdint>
#include <string>

#include "topoplan/core/error.h"

namespace tp::sim::testing {

// channels 1, 3 or 4; TP_ERR_INVALID_ARGUMENT, TP_ERR_IO.
Status write_png(const std::string& path, const uint8_t* pixels, int width, int height, int channels,
                 ErrorDetail* detail);

}  // namespace tp::sim::testing
