#include "run_log.h"

#include <fstream>

#include "topoplan/core/file_io.h"

namespace tp::cli {

Status RunLog::start(bool resume, int completed_epochs, ErrorDetail* detail) {
  rows_.clear();
  prior_wall_ = 0.0;
  const std::string metrics = dir_ + "/metrics.jsonl";
  if (resume) {
    std::ifstream in(metrics);
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      const auto j = nlohmann::json::parse(line, nullptr, false);
      if (!j.is_discarded() && j.is_object() && j.value("epoch", 0) <= completed_epochs) rows_.push_back(j);
    }
    std::ifstream rj(dir_ + "/run.json");
    if (rj) {
      const auto j = nlohmann::json::parse(rj, nullptr, false);
      if (!j.is_discarded() && j.is_object()) prior_wall_ = j.value("wall_s_total", 0.0);
    }
  }
  std::string text;
  for (const auto& r : rows_) text += r.dump() + "\n";
  return write_file_atomically(metrics, text.data(), text.size(), detail);
}

Status RunLog::append(const nlohmann::json& row, ErrorDetail* detail) {
  rows_.push_back(row);
  std::ofstream f(dir_ + "/metrics.jsonl", std::ios::app);
  f << row.dump() << "\n";
  f.flush();
  if (!f) return fail(detail, TP_ERR_IO, "cannot append to %s/metrics.jsonl", dir_.c_str());
  return TP_OK;
}

Status RunLog::write_run(nlohmann::json run, double wall_s_this_run, bool finished, ErrorDetail* detail) const {
  run["finished"] = finished;
  run["wall_s_total"] = prior_wall_ + wall_s_this_run;
  const std::string text = run.dump(1) + "\n";
  return write_file_atomically(dir_ + "/run.json", text.data(), text.size(), detail);
}

}  // namespace tp::cli
