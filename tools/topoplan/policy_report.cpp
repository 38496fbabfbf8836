#include "policy_report.h"

#include <algorithm>

namespace tp::cli {

PolicyIntervals policy_intervals(const train::PolicyEvaluation& e, int resamples, uint64_t seed) {
  std::vector<double> success, spl;
  for (const sim::EpisodeStats& x : e.per_episode) {
    success.push_back(x.success ? 1.0 : 0.0);
    spl.push_back(x.spl);
  }
  return {train::bootstrap_mean(success, resamples, seed), train::bootstrap_mean(spl, resamples, seed + 1)};
}

nlohmann::json policy_evaluation_json(const train::PolicyEvaluation& e, int max_steps) {
  int step_limit = 0, stopped_outside = 0;
  double fail_start = 0, fail_final = 0, collisions = 0;
  for (const sim::EpisodeStats& x : e.per_episode) {
    collisions += x.collisions;
    if (x.success) continue;
    (x.steps >= max_steps ? step_limit : stopped_outside) += 1;
    fail_start += x.start_geodesic;
    fail_final += x.final_geodesic;
  }
  const int failures = step_limit + stopped_outside;
  const double n = double(std::max<std::size_t>(e.per_episode.size(), 1));
  return {{"episodes", e.episodes},       {"success", e.success},
          {"spl", e.spl},                 {"mean_steps", e.mean_steps},
          {"mean_start_geodesic", e.mean_start_geodesic}, {"mean_final_geodesic", e.mean_final_geodesic},
          {"mean_collisions", collisions / n},
          {"failures", {{"step_limit", step_limit}, {"stopped_outside", stopped_outside},
                        {"mean_start_geodesic", failures ? fail_start / failures : 0.0},
                        {"mean_final_geodesic", failures ? fail_final / failures : 0.0}}}};
}

}  // namespace tp::cli
