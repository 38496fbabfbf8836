// Floor plans users bring: an occupancy image (PNG) or a small text format, turned into a
// World with deterministic textures (rooms are found by cutting the free space at doors).
//
// PNG pixel meaning (luminance of gray or RGB; pixels with alpha < 128 count as wall):
//   0..63 wall   64..127 tall obstacle (1.8 m)   128..191 low obstacle (0.6 m)   192..255 free
// The image's top row is north (+y); `m_per_px` is the side of one pixel in metres. Pixels are
// resampled to the 10 cm grid: a cell takes the most blocking class among the pixels it covers
// (wall > tall > low > free). One wall cell is added around the map. Limits: at most 400 m a
// side and at most 67 M pixels (sim/png_io.h, kPngMaxPixels), checked from the PNG header
// before any pixel is decoded (TP_ERR_INVALID_ARGUMENT).
//
// Text format (one character per cell, first map row is north):
//   topoplan-floorplan 1        <- required first line (comments '#...' and blank lines before it)
//   resolution 0.1              <- optional: metres per character (default 0.1)
//   ceiling 2.5                 <- optional: ceiling height (default 2.5)
//   map                         <- the rows follow, until "end" or the end of the file
//   ##########
//   #....o...#                  '#' wall  '.' free  'o' low obstacle  'T' tall obstacle
//   #..T.....#                  ' ' outside (wall); rows may have different lengths
//   ##########
//   end
#pragma once

#include <cstdint>
#include <string>

#include "sim/world.h"
#include "topoplan/core/error.h"

namespace tp::sim {

// By extension: .png or .txt. `m_per_px` is used for PNGs only.
Status load_floorplan(const std::string& path, float m_per_px, uint64_t seed, World* out, ErrorDetail* detail);
Status load_floorplan_png(const std::string& path, float m_per_px, uint64_t seed, World* out, ErrorDetail* detail);
// The same from a PNG's bytes in memory.
Status parse_floorplan_png(const uint8_t* data, std::size_t size, float m_per_px, uint64_t seed, World* out,
                           ErrorDetail* detail);
Status parse_floorplan_text(const std::string& text, uint64_t seed, World* out, ErrorDetail* detail);

// Builds a dressed world from a cell map (row 0 = south), kinds as CellKind. Used by both
// loaders; exposed for tests and tools.
Status world_from_cells(const std::vector<uint8_t>& kinds, int width, int height, float resolution, float ceiling,
                        uint64_t seed, World* out, ErrorDetail* detail);

}  // namespace tp::sim
