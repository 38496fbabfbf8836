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

// The tick values of an axis over [lo, hi] (lo < hi, both finite): every multiple of one step
// of 1, 2 or 5 times a power of ten that lies in the range, the step the smallest of those that
// gives at most 6 ticks; `integers` (an axis of epochs, updates, counts) keeps the step >= 1.
// *step (nullable) receives that step (0 when the range is empty or not finite).
std::vector<double> axis_ticks(double lo, double hi, bool integers, double* step = nullptr);
// A tick's label: the value with as many decimals as `step` needs (0.25 with step 0.05: "0.25").
std::string tick_label(double value, double step);

// One panel, auto-scaled axes (y from 0 when every value is >= 0), ticks at round values
// (axis_ticks; whole numbers on an x axis whose values all are), legend top right (beside the
// title, or in rows under it when it does not fit there; a one-point series is a dot), written
// atomically (write_file_atomically). TP_ERR_INVALID_ARGUMENT when no series has a finite
// point (nothing is written); TP_ERR_IO when encoding or writing fails (`path` untouched).
Status plot_lines(const std::string& path, const std::string& title, const std::string& xlabel,
                  const std::vector<PlotSeries>& series, ErrorDetail* detail, int width = 800, int height = 500);

}  // namespace tp::viz
