#include "cli_helpers.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

namespace tp::testing {

std::string bin_dir() {
  const char* other = std::getenv("TOPOPLAN_TEST_BIN_DIR");
  return other != nullptr && *other != '\0' ? std::string(other) : std::string(TOPOPLAN_BIN_DIR);
}

namespace {

// runs `<launcher><bin dir>/<program> <args>` through the shell, stderr to a file
CommandResult run_launched(const std::string& launcher, const std::string& program, const std::string& args,
                           const std::string& cwd, int timeout_s) {
  const std::string err_file = temp_path("cli_stderr_" + std::to_string(::getpid()) + ".txt");
  const std::string cmd = (cwd.empty() ? "" : "cd '" + cwd + "' && ") +
                          (timeout_s > 0 ? "timeout " + std::to_string(timeout_s) + " " : std::string()) + launcher +
                          program_path(program) + " " + args + " 2>" + err_file;
  CommandResult r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (p == nullptr) return r;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.output.append(buf, n);
  const int status = ::pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream e(err_file);
  std::stringstream ss;
  ss << e.rdbuf();
  r.errors = ss.str();
  std::remove(err_file.c_str());
  return r;
}

}  // namespace

CommandResult run_program(const std::string& program, const std::string& args, const std::string& cwd, int timeout_s) {
  return run_launched("", program, args, cwd, timeout_s);
}

CommandResult run_topoplan_on_ranks(int ranks, const std::string& args, int timeout_s) {
#ifdef TOPOPLAN_MPIEXEC
  // --oversubscribe: more ranks than cores (CI has 2); root may run it (containers)
  const std::string launcher = "env OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 " +
                               std::string(TOPOPLAN_MPIEXEC) + " -np " + std::to_string(ranks) + " --oversubscribe ";
  return run_launched(launcher, "topoplan", args, "", timeout_s);
#else
  (void)ranks, (void)args, (void)timeout_s;
  CommandResult r;
  r.errors = "built without MPI";
  return r;
#endif
}

// per process: several checkouts' suites may run at once on one machine and share /tmp
std::string temp_path(const std::string& name) {
  return ::testing::TempDir() + "tp" + std::to_string(::getpid()) + "_" + name;
}

std::string source_path(const std::string& relative) { return std::string(TOPOPLAN_SOURCE_DIR) + "/" + relative; }

}  // namespace tp::testing
