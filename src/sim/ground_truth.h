// Ground truth on the occupancy grid: the robot's configuration space (grid inflated by its
// radius), geodesic distance fields, 2D line of sight (f_link's label and E*), and coverage
// (the explorative policy's reward: cells first seen that are free, within range and in view).
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "sim/world.h"

namespace tp::sim {

// blocked[k] = 1 where the robot centre may not be: a cell is blocked when its square comes
// closer than `radius` to the square of any motion-blocking cell. Conservative: any point of
// a free cell is at least `radius` from every obstacle.
void inflate(const Grid& grid, float radius, std::vector<uint8_t>* blocked);

// Distances in metres from every cell centre to the source, moving between centres of
// unblocked cells with 16-connected steps (axis, diagonal, knight moves; no corner cutting),
// so the metric is within ~3 % of Euclidean in open space. Unreachable: +inf.
struct DistanceField {
  int width = 0, height = 0;
  float resolution = 0.1f, origin_x = 0.0f, origin_y = 0.0f;
  std::vector<float> dist;
  static constexpr float kInf = std::numeric_limits<float>::infinity();

  // Geodesic distance from a point: min over the 3x3 cells around it of field + straight
  // distance to the cell centre (continuous within a cell; +inf when all are unreachable).
  float at(float x, float y) const;
  float cell(int i, int j) const {
    return (i < 0 || j < 0 || i >= width || j >= height) ? kInf : dist[size_t(j * width + i)];
  }
};

// Dijkstra from the cell containing (sx, sy).
void geodesic_field(const Grid& grid, const std::vector<uint8_t>& blocked, float sx, float sy,
                    DistanceField* out);

// The same fields, faster when many are computed on one world (one per episode): the allowed
// moves of every cell are found once, the heap is kept between calls.
class GeodesicSolver {
 public:
  void init(const Grid& grid, const std::vector<uint8_t>& blocked);
  void solve(float sx, float sy, DistanceField* out);

 private:
  int width_ = 0, height_ = 0;
  float res_ = 0.1f, ox_ = 0, oy_ = 0;
  std::vector<uint16_t> moves_;  // bit m: move m allowed from this cell
  int delta_[16];
  float cost_[16];
  std::vector<std::pair<float, int>> heap_;
};

// True when the segment between the two points crosses no sight-blocking cell (walls, tall
// obstacles; low obstacles do not block). Symmetric by construction.
bool line_of_sight(const Grid& grid, float x0, float y0, float x1, float y1);
// The same trace, telling a clear line from one over low obstacles (f_link's pair kinds).
enum class SightLine { Clear, OverLow, Blocked };
SightLine sight_line(const Grid& grid, float x0, float y0, float x1, float y1);

// Coverage of the explorative task: which cells have been seen.
class Coverage {
 public:
  void reset(const Grid& grid);
  // Marks the free cells within `range` inside the horizontal field of view `hfov_rad` that a
  // 2D ray from (x, y) reaches before a sight-blocking cell; returns how many were new.
  int observe(const Grid& grid, float x, float y, float yaw, float hfov_rad, float range);
  int seen_count() const { return count_; }
  const std::vector<uint8_t>& seen() const { return seen_; }

 private:
  std::vector<uint8_t> seen_;
  int count_ = 0;
};

}  // namespace tp::sim
