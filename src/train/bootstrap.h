// Percentile bootstrap confidence intervals of a mean: one rule for every evaluation that reports
// an interval (the planner metrics over graphs, navigation success and SPL over episodes, and
// paired differences between two methods on the same episodes).
#pragma once

#include <cstdint>
#include <vector>

namespace tp::train {

struct Interval {
  double mean = 0.0, lo = 0.0, hi = 0.0;
};

// The mean of `x` and its 95 % percentile bootstrap interval: `resamples` resamples of x.size()
// draws with replacement (tp::Rng seeded by `seed`: the same inputs give the same bits). Empty x:
// all zero; one value or resamples <= 0: lo = hi = mean.
Interval bootstrap_mean(const std::vector<double>& x, int resamples, uint64_t seed);

}  // namespace tp::train
