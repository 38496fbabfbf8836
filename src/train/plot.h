// Line plots written as PNG (training curves, metric sweeps). OpenCV is used here only.
#pragma once

#include <string>
#include <vector>

#include "topoplan/core/error.h"

namespace tp::train {

struct PlotSeries {
  std::string label;
  std::vector<double> x, y;
  std::vector<double> lo, hi;  // optional error band (same size as y)
};

// One panel, auto-scaled axes (y from 0 when every value is >= 0), legend top right.
Status plot_lines(const std::string& path, const std::string& title, const std::string& xlabel,
                  const std::vector<PlotSeries>& series, ErrorDetail* detail, int width = 800, int height = 500);

}  // namespace tp::train
