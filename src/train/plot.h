// Transitional forwarding header, for tools/topoplan/cmd_eval_planner.cpp only (being rewritten
// on another branch): the plots moved to src/viz/plot.h (tp::viz, part of topoplan_viz) so that
// topoplan_train links no OpenCV. Delete this file once that command includes "viz/plot.h".
#pragma once

#include "viz/plot.h"

namespace tp::train {
using viz::plot_lines;
using viz::PlotSeries;
}  // namespace tp::train
