// The start of a training command in its run directory, the same for every trainer: removes the
// temporaries that killed runs left there, and with --resume continues from the newest usable
// checkpoint (train/checkpoint_io.h: the newest, else the previous one, saying why), or says that
// there is none and that the run starts from the beginning.
#pragma once

#include <functional>
#include <string>

#include "topoplan/core/error.h"

namespace tp::cli {

// A trainer's resume_latest(path, used, skipped, detail).
using ResumeLatest = std::function<Status(const std::string& path, std::string* used, std::string* skipped,
                                          ErrorDetail* detail)>;

// Messages go to stderr, prefixed "topoplan <command>: ". *resumed tells whether a checkpoint
// was loaded. False with *error when a checkpoint exists and none can be used (the trainer is
// then unchanged). `writer` false (the ranks of an MPI job but rank 0): resumes the same way,
// neither removes nor says anything.
bool start_from_checkpoint(const std::string& command, const std::string& run_dir, const std::string& checkpoint_path,
                           bool resume, const ResumeLatest& resume_latest, bool* resumed, std::string* error,
                           bool writer = true);

}  // namespace tp::cli
