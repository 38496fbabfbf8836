// The parts of a training command that see the ranks of an MPI job (train/data_parallel.h): a
// failure that ends every rank, and what every rank did, for rank 0's report (run.json, --json):
// per rank the items (graphs, pairs) its workers ran, its throughput, and where its step time
// went: waiting for the slowest rank, and the ordered sum of the gradients.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "checkpoint_resume.h"
#include "cli.h"
#include "train/data_parallel.h"

namespace tp::cli {

// The ranks of a training job (one: the single process), each collective waiting at most
// rank_timeout_min minutes (0: no limit): 0, or the exit status of cli::failure naming what failed.
int open_job_world(const char* command, double rank_timeout_min, std::unique_ptr<dist::Communicator>* world);

// cli::failure on the single process; on several ranks the message, then the end of the job
// (a rank that returned would leave the others waiting in their next collective).
int job_failure(dist::Communicator& world, const char* command, const std::string& message);

// --kill-rank-at R:S and --hang-rank-at R:S (tests): rank R kills itself (SIGKILL) or stops
// (SIGSTOP) after step S, as a lost or a hung machine would.
struct RankFault {
  int rank = -1;
  int64_t step = -1;
  bool hang = false;
};
// From the flags: false with *error (a usage error) when one is not R:S; `step_name` names S
// ("a step", "an update").
bool rank_fault_from_flags(const Args& args, const char* step_name, RankFault* out, std::string* error);
void inject_rank_fault(const RankFault& fault, const dist::Communicator& world, int64_t step, const char* command);

// A collective after a resume: true when every rank stands at rank 0's step (they read the same
// checkpoint in run_dir); else false with *error naming the rank that does not.
bool ranks_agree_on_step(dist::Communicator& world, int64_t step, const std::string& run_dir, std::string* error);

// The start of a training job on its ranks, the same for every trainer: start_from_checkpoint
// (checkpoint_resume.h) through trainer.resume_latest, rank 0 alone speaking, then every rank
// checked to stand at rank 0's step_of(trainer). A collective. False with *error (the caller
// ends the job with it).
template <typename Trainer, typename StepOf>
bool start_training_job(const char* command, dist::Communicator& world, const std::string& run_dir,
                        const std::string& checkpoint_path, bool resume, Trainer& trainer, StepOf step_of,
                        bool* resumed, std::string* error) {
  const ResumeLatest resume_latest = [&trainer](const std::string& path, std::string* used, std::string* skipped,
                                                ErrorDetail* detail) {
    return trainer.resume_latest(path, used, skipped, detail);
  };
  if (!start_from_checkpoint(command, run_dir, checkpoint_path, resume, resume_latest, resumed, error,
                             world.rank() == 0))
    return false;
  return ranks_agree_on_step(world, int64_t(step_of(trainer)), run_dir, error);
}

// A collective: every rank calls it. *out (on rank 0; an array, one object per rank) gets
// {rank, steps, items, step_s, items_per_s, wait_s, reduce_s, reduce_ms_per_step, comm_fraction};
// `unit` names the items ("graphs": "graphs" and "graphs_per_s"). False with *error when the
// gather failed.
bool gather_rank_report(const train::DataParallel& parallel, const std::string& unit, nlohmann::json* out,
                        std::string* error);

}  // namespace tp::cli
