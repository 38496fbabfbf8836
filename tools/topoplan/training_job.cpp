#include "training_job.h"

#include "cli.h"

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <vector>

namespace tp::cli {

int open_job_world(const char* command, double rank_timeout_min, std::unique_ptr<dist::Communicator>* world) {
  ErrorDetail d;
  if (dist::open_world(world, &d) != TP_OK) return failure(command, d.text);
  (*world)->set_wait_limit(rank_timeout_min * 60.0);
  return 0;
}

int job_failure(dist::Communicator& world, const char* command, const std::string& message) {
  if (world.size() > 1)
    world.abort_job(1, std::string("topoplan ") + command + ": rank " + std::to_string(world.rank()) + ": " + message);
  return failure(command, message);
}

namespace {

bool parse_rank_fault(const std::string& text, bool hang, RankFault* out) {
  const auto colon = text.find(':');
  if (colon == std::string::npos) return false;
  char* end = nullptr;
  const long rank = std::strtol(text.c_str(), &end, 10);
  if (end != text.c_str() + colon || rank < 0 || rank > 1000000) return false;
  const long long step = std::strtoll(text.c_str() + colon + 1, &end, 10);
  if (*end != '\0' || step < 1) return false;
  *out = RankFault{int(rank), int64_t(step), hang};
  return true;
}

}  // namespace

bool rank_fault_from_flags(const Args& args, const char* step_name, RankFault* out, std::string* error) {
  for (const bool hang : {false, true}) {
    const std::string flag = hang ? "hang-rank-at" : "kill-rank-at";
    if (args.has(flag) && !parse_rank_fault(args.get(flag), hang, out)) {
      *error = "--" + flag + " R:S needs a rank R >= 0 and " + step_name + " S >= 1";
      return false;
    }
  }
  return true;
}

void inject_rank_fault(const RankFault& fault, const dist::Communicator& world, int64_t step, const char* command) {
  if (world.rank() != fault.rank || step != fault.step) return;
  std::fprintf(stderr, "topoplan %s: rank %d: --%s-rank-at: %s this rank after step %lld\n", command, fault.rank,
               fault.hang ? "hang" : "kill", fault.hang ? "stopping" : "killing", (long long)step);
  std::fflush(stderr);
  std::raise(fault.hang ? SIGSTOP : SIGKILL);
}

bool ranks_agree_on_step(dist::Communicator& world, int64_t step, const std::string& run_dir, std::string* error) {
  const double mine = double(step);
  std::vector<double> steps(std::size_t(world.size()));
  ErrorDetail d;
  if (world.all_gather(&mine, 1, steps.data(), &d) != TP_OK) {
    *error = d.text;
    return false;
  }
  for (std::size_t r = 1; r < steps.size(); ++r)
    if (steps[r] != steps[0]) {
      *error = "rank " + std::to_string(r) + " resumed at step " + std::to_string(int64_t(steps[r])) +
               ", rank 0 at step " + std::to_string(int64_t(steps[0])) + ": do all ranks see one " + run_dir + "?";
      return false;
    }
  return true;
}

bool gather_rank_report(const train::DataParallel& parallel, const std::string& unit, nlohmann::json* out,
                        std::string* error) {
  const train::RankTiming& t = parallel.timing();
  constexpr int kFields = 5;
  const double mine[kFields] = {double(t.steps), double(t.items), t.step_s, t.wait_s, t.reduce_s};
  std::vector<double> all(kFields * std::size_t(parallel.ranks()));
  ErrorDetail d;
  if (parallel.comm().all_gather(mine, kFields, all.data(), &d) != TP_OK) {
    *error = d.text;
    return false;
  }
  *out = nlohmann::json::array();
  for (int r = 0; r < parallel.ranks(); ++r) {
    const double* v = all.data() + kFields * r;
    const double steps = v[0], items = v[1], step_s = v[2], wait_s = v[3], reduce_s = v[4];
    out->push_back({{"rank", r},
                    {"steps", int64_t(steps)},
                    {unit, int64_t(items)},
                    {"step_s", step_s},
                    {unit + "_per_s", step_s > 0 ? items / step_s : 0.0},
                    {"wait_s", wait_s},
                    {"reduce_s", reduce_s},
                    {"reduce_ms_per_step", steps > 0 ? 1e3 * reduce_s / steps : 0.0},
                    {"comm_fraction", step_s > 0 ? (wait_s + reduce_s) / step_s : 0.0}});
  }
  return true;
}

}  // namespace tp::cli
