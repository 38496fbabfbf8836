// Percentile bootstrap confidence intervals of a mean: one rule for every evaluation that reports
// an interval (the planner metrics over graphs, navigation success and SPL over episodes, and
// paired differences between two methods on the same episodes).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace tp::train {

struct Interval {
  double mean = 0.0, lo = 0.0, hi = 0.0;
};

// The mean of `x` and its 95 % percentile bootstrap interval: `resamples` resamples of x.size()
// draws with replacement (tp::Rng seeded by `seed`: the same inputs give the same bits). Empty x:
// all zero; one value or resamples <= 0: lo = hi = mean.
Interval bootstrap_mean(const std::vector<double>& x, int resamples, uint64_t seed);

// How every report writes an interval: {"mean", "lo", "hi"} in JSON, "0.123 [0.100, 0.150]" as
// text (`signed_values`: "+0.012 [-0.003, +0.027]", for differences).
nlohmann::json interval_json(const Interval& i);
std::string format_interval(const Interval& i, bool signed_values = false);

}  // namespace tp::train
