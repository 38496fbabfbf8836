// Line plots written as PNG: the training curves of `train-planner` (loss.png, val.png) and the
// baseline sweeps of `eval-planner`. Part of src/viz (OpenCV), so the trainer library has no
// picture code; the header itself needs no OpenCV.
#pragma once

#include <string>
#include <vector>

#include "topoplan/core/error.h"

namespace tp::viz {

struct PlotSeries {
  std::string label;
  std::vector<double> x, y;
  std::vector<double> lo, hi;  // optional error band (same size as y)
};

// One panel, auto-scaled axes (y from 0 when every value is >= 0), legend top right (beside the
// title, or in rows under it when it does not fit there; a one-point series is a dot), written
// atomically (write_file_atomically). TP_ERR_INVALID_ARGUMENT when no series has a finite
// point (nothing is written); TP_ERR_IO when encoding or writing fails (`path` untouched).
Status plot_lines(const std::string& path, const std::string& title, const std::string& xlabel,
                  const std::vector<PlotSeries>& series, ErrorDetail* detail, int width = 800, int height = 500);

}  // namespace tp::viz
