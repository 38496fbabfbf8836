// libFuzzer target: a PNG floor plan (tp::sim::parse_floorplan_png: libpng through the header's
// size limits, then the occupancy classes), as `topoplan sim --floorplan F.png` reads it, at
// 0.5 m per pixel (the same code as any resolution, smaller worlds per input). Seeds:
// examples/floorplans/*.png and the PNGs the repository ships.
#include <cstdint>
#include <cstdlib>

#include "sim/floorplan.h"
#include "sim/png_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  tp::sim::Image8 img;
  tp::ErrorDetail e;
  if (tp::sim::decode_png(data, size, &img, &e) == TP_OK &&
      img.pixels.size() != std::size_t(img.width) * std::size_t(img.height) * std::size_t(img.channels))
    std::abort();
  tp::sim::World w;
  if (tp::sim::parse_floorplan_png(data, size, 0.5f, 1, &w, &e) != TP_OK) return 0;
  if (w.grid.width < 1 || w.grid.height < 1) std::abort();
  return 0;
}
