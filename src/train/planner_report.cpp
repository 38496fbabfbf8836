#include "train/planner_report.h"

#include <cstdio>
#include <sstream>

#include "topoplan/core/file_io.h"

namespace tp::train {

nlohmann::json scores_json(const SetScores& s) {
  nlohmann::json j = {{"graphs", s.graphs}, {"acc", interval_json(s.acc)}, {"hspl", interval_json(s.hspl)},
                      {"success", interval_json(s.success)}, {"acc_near", interval_json(s.acc_near)},
                      {"rivals", interval_json(s.rivals)}};
  for (int k = kPaccMin; k <= kPaccMax; ++k) j["pacc" + std::to_string(k)] = interval_json(s.pacc[k]);
  return j;
}

std::string report_markdown(const std::vector<Method>& methods, const nlohmann::json& sweeps, std::size_t graphs,
                            const std::string& split, int resamples) {
  std::ostringstream md;
  md << "| method | setting | Acc | PAcc_2 | PAcc_3 | PAcc_4 | PAcc_5 | PAcc_6+ | H-SPL | Acc_near |\n";
  md << "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const Method& m : methods) {
    md << "| " << m.name << " | " << (m.param.empty() ? "-" : m.param) << " | " << format_interval(m.test.acc);
    for (int k = kPaccMin; k <= kPaccMax; ++k) {
      char buf[16];
      std::snprintf(buf, sizeof(buf), "%.3f", m.test.pacc[k].mean);
      md << " | " << buf;
    }
    char near[16];
    std::snprintf(near, sizeof(near), "%.3f", m.test.acc_near.mean);
    md << " | " << format_interval(m.test.hspl) << " | " << near << " |\n";
  }
  md << "\n" << graphs << " graphs (" << split << "), 95 % bootstrap intervals over graphs (" << resamples
     << " resamples); PAcc_k columns are means.\n";
  if (!methods.empty()) {
    char buf[320];
    std::snprintf(buf, sizeof(buf),
                  "Acc_near (not a paper metric): the next hop lies on a ground-truth path within %.0f %% of the "
                  "shortest. On %.1f %% of these pairs two or more next hops do, so Acc asks for one of near-equal "
                  "choices there.\n",
                  100.0 * kNearShare, 100.0 * methods.front().test.rivals.mean);
    md << buf;
  }
  if (!sweeps.empty()) {
    md << "\nSweeps (test split; the chosen setting maximises val Acc):\n\n| planner | setting | val Acc | test Acc | "
          "test H-SPL |\n|---|---|---|---|---|\n";
    for (const char* key : {"threshold", "custom_cost"})
      for (const auto& row : sweeps.value(key, nlohmann::json::array())) {
        char buf[160];
        std::snprintf(buf, sizeof(buf), "| %s | %g | %.3f | %.3f | %.3f |\n", key, row["value"].get<double>(),
                      row["val"]["acc"]["mean"].get<double>(), row["test"]["acc"]["mean"].get<double>(),
                      row["test"]["hspl"]["mean"].get<double>());
        md << buf;
      }
  }
  return md.str();
}

Status write_plans_jsonl(const std::string& path, const std::vector<Method>& methods, ErrorDetail* detail) {
  std::string text;
  for (const Method& m : methods)
    for (std::size_t g = 0; g < m.plans.size(); ++g) {
      const GraphPlans& p = m.plans[g];
      for (int t = 0; t < p.n; ++t) {
        nlohmann::json j = {{"method", m.name}, {"setting", m.param}, {"graph", g}, {"target", t}};
        j["next_hop"] = std::vector<int>(p.pred.begin() + t * p.n, p.pred.begin() + (t + 1) * p.n);
        j["loop"] = std::vector<int>(p.loop.begin() + t * p.n, p.loop.begin() + (t + 1) * p.n);
        text += j.dump() + "\n";
      }
    }
  return write_file_atomically(path, text.data(), text.size(), detail);
}

}  // namespace tp::train
