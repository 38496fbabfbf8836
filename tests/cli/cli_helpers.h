// Runs build/bin/topoplan (and the examples) for end-to-end tests of the command line.
#pragma once

#include <string>

namespace tp::testing {

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout (stderr goes to `errors`)
  std::string errors;
};

// The directory of the programs under test: build/bin of this build, or $TOPOPLAN_TEST_BIN_DIR
// when set (to run the same tests against another build, e.g. the code before a fix).
std::string bin_dir();
inline std::string program_path(const std::string& program) { return bin_dir() + "/" + program; }

// Runs `<bin dir>/<program> <args>` through the shell; args are passed verbatim. With `cwd`, in
// that directory.
// timeout_s > 0 runs the program under timeout(1): a hang ends with exit code 124
CommandResult run_program(const std::string& program, const std::string& args, const std::string& cwd = "",
                          int timeout_s = 0);
inline CommandResult run_topoplan(const std::string& args, const std::string& cwd = "") {
  return run_program("topoplan", args, cwd);
}
// Runs build/bin/topoplan under `mpiexec -np <ranks> --oversubscribe` (the MPI CLI tests; a build
// with MPI only: TOPOPLAN_MPIEXEC, else exit code -1).
CommandResult run_topoplan_on_ranks(int ranks, const std::string& args, int timeout_s);
std::string temp_path(const std::string& name);
std::string source_path(const std::string& relative);

}  // namespace tp::testing
