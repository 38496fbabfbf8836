#include "checkpoint_resume.h"

#include <cstdio>

#include "topoplan/core/file_io.h"
#include "train/checkpoint_io.h"

namespace tp::cli {

bool start_from_checkpoint(const std::string& command, const std::string& run_dir, const std::string& checkpoint_path,
                           bool resume, const ResumeLatest& resume_latest, bool* resumed, std::string* error,
                           bool writer) {
  const char* cmd = command.c_str();
  *resumed = false;
  // what a killed run left half written (its files are replaced whole, core/file_io.h)
  if (const int stale = writer ? remove_stale_temporaries(run_dir) : 0)
    std::fprintf(stderr, "topoplan %s: removed %d temporary file(s) a killed run left in %s\n", cmd, stale,
                 run_dir.c_str());
  if (!resume) return true;
  if (!train::checkpoint_exists(checkpoint_path)) {
    if (writer)
      std::fprintf(stderr, "topoplan %s: --resume: no checkpoint in %s, starting from the beginning\n", cmd,
                 run_dir.c_str());
    return true;
  }
  ErrorDetail d;
  std::string used, skipped;
  if (resume_latest(checkpoint_path, &used, &skipped, &d) != TP_OK) {
    *error = d.text;
    return false;
  }
  if (!skipped.empty() && writer)
    std::fprintf(stderr, "topoplan %s: %s\ntopoplan %s: resuming from the previous checkpoint %s\n", cmd,
                 skipped.c_str(), cmd, used.c_str());
  *resumed = true;
  return true;
}

}  // namespace tp::cli
