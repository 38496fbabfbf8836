// libFuzzer target: a text floor plan (tp::sim::parse_floorplan_text), as `topoplan sim
// --floorplan F.txt` reads it; what parses is a world the simulator can use. Seeds:
// examples/floorplans/*.txt.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "sim/floorplan.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  tp::sim::World w;
  tp::ErrorDetail e;
  if (tp::sim::parse_floorplan_text(text, 1, &w, &e) != TP_OK) return 0;
  if (w.grid.width < 1 || w.grid.height < 1) std::abort();
  return 0;
}
