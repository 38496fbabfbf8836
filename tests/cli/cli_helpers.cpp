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

CommandResult run_program(const std::string& program, const std::string& args, const std::string& cwd, int timeout_s) {
  const std::string err_file = temp_path("cli_stderr_" + std::to_string(::getpid()) + ".txt");
  const std::string cmd = (cwd.empty() ? "" : "cd '" + cwd + "' && ") +
                          (timeout_s > 0 ? "timeout " + std::to_string(timeout_s) + " " : std::string()) +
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

// per process: several checkouts' suites may run at once on one machine and share /tmp
std::string temp_path(const std::string& name) {
  return ::testing::TempDir() + "tp" + std::to_string(::getpid()) + "_" + name;
}

std::string source_path(const std::string& relative) { return std::string(TOPOPLAN_SOURCE_DIR) + "/" + relative; }

}  // namespace tp::testing
