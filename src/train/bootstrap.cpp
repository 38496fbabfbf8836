#include "train/bootstrap.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "topoplan/core/rng.h"

namespace tp::train {

nlohmann::json interval_json(const Interval& i) { return {{"mean", i.mean}, {"lo", i.lo}, {"hi", i.hi}}; }

std::string format_interval(const Interval& i, bool signed_values) {
  char buf[96];
  std::snprintf(buf, sizeof buf, signed_values ? "%+.3f [%+.3f, %+.3f]" : "%.3f [%.3f, %.3f]", i.mean, i.lo, i.hi);
  return buf;
}

Interval bootstrap_mean(const std::vector<double>& x, int resamples, uint64_t seed) {
  Interval r;
  if (x.empty()) return r;
  double m = 0.0;
  for (double v : x) m += v;
  r.mean = m / double(x.size());
  if (resamples <= 0 || x.size() < 2) {
    r.lo = r.hi = r.mean;
    return r;
  }
  Rng rng(seed);
  std::vector<double> means(static_cast<std::size_t>(resamples));
  for (int b = 0; b < resamples; ++b) {
    double s = 0.0;
    for (std::size_t k = 0; k < x.size(); ++k) s += x[rng.below(uint32_t(x.size()))];
    means[std::size_t(b)] = s / double(x.size());
  }
  std::sort(means.begin(), means.end());
  r.lo = means[std::size_t(0.025 * (resamples - 1))];
  r.hi = means[std::size_t(std::ceil(0.975 * (resamples - 1)))];
  return r;
}

}  // namespace tp::train
