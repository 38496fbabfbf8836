// A training run's log in its directory: metrics.jsonl (one JSON object per completed epoch) and
// run.json (the run's description and totals). On a resume the log keeps the epochs the checkpoint
// has completed and drops any written after it, so the log and the checkpoint agree.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "topoplan/core/error.h"

namespace tp::cli {

class RunLog {
 public:
  explicit RunLog(const std::string& dir) : dir_(dir) {}
  // Keeps the rows of epochs <= completed_epochs of an earlier run and the wall time it spent
  // (run.json's wall_s_total), then rewrites metrics.jsonl atomically. Without `resume` it starts
  // an empty log.
  Status start(bool resume, int completed_epochs, ErrorDetail* detail);
  // Appends one epoch's row.
  Status append(const nlohmann::json& row, ErrorDetail* detail);
  // Writes run.json: `run` with wall_s_total (earlier runs' time included) and `finished`.
  Status write_run(nlohmann::json run, double wall_s_this_run, bool finished, ErrorDetail* detail) const;
  const std::vector<nlohmann::json>& rows() const { return rows_; }
  double prior_wall_s() const { return prior_wall_; }

 private:
  std::string dir_;
  std::vector<nlohmann::json> rows_;
  double prior_wall_ = 0.0;
};

}  // namespace tp::cli
