// The topoplan command line: each tools/topoplan/cmd_<name>.cpp registers its subcommands with
// a static Registration, so adding a command touches no shared file.
//
//   static tp::cli::Registration reg{"plan", "plan on a graph file", run_plan};
//
// A command receives its arguments (after the subcommand name) and returns the process exit
// code: 0 success, 1 failure of the work, 2 bad usage.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace tp::cli {

using CommandFn = int (*)(const std::vector<std::string>& args);

// Whether a command runs under `mpirun -np N` (N > 1): Many deals its work to the ranks
// (docs/scale-out.md); One is refused there with a message naming those that do.
enum class Ranks { One, Many };

struct Registration {
  Registration(const char* name, const char* summary, CommandFn fn, Ranks ranks = Ranks::One);
};

// Minimal flag parser shared by all commands: --key value, --key=value, --flag, positionals.
// An option given twice, a missing value, and a number that is malformed or out of range
// (integers are 64-bit, parsed strictly: core/decimal.h) are usage errors: error() holds the
// first, and every command checks ok() before it does anything.
class Args {
 public:
  // `flags` lists the options that take no value (e.g. {"json", "help"}).
  Args(const std::vector<std::string>& args, const std::vector<std::string>& flags);

  bool has(const std::string& key) const;
  std::string get(const std::string& key, const std::string& fallback = "") const;
  // Numeric getters; a malformed number sets error().
  int64_t get_int(const std::string& key, int64_t fallback);
  int get_int32(const std::string& key, int fallback);  // an int option: out of int's range is an error
  double get_double(const std::string& key, double fallback);
  const std::vector<std::string>& positionals() const { return positionals_; }
  // Options given but not in `known` (each reported once); usage errors accumulate here.
  std::vector<std::string> unknown(const std::vector<std::string>& known) const;
  const std::string& error() const { return error_; }
  bool ok() const { return error_.empty(); }

 private:
  void add_option(const std::string& key, const std::string& value);
  void note_error(const std::string& message);

  std::vector<std::pair<std::string, std::string>> options_;
  std::vector<std::string> positionals_;
  std::string error_;
};

// Prints "topoplan <cmd>: <message>" to stderr and returns 2 (usage) or 1 (failure).
int usage_error(const char* command, const std::string& message);
int failure(const char* command, const std::string& message);

// A comma-separated option value: "a,b,,c" -> {a, b, c} (empty items dropped)
std::vector<std::string> split_list(const std::string& s);

// The median of `values` (the mean of the middle two for an even count; 0 for none).
double median_of(std::vector<double> values);

// A terminal progress bar with rate and ETA on stderr (silent when stderr is not a TTY unless
// forced); for long commands (training, data generation).
class Progress {
 public:
  // `first`: where this run starts counting (a resumed run), so rate and ETA are this run's.
  Progress(const std::string& label, int64_t total, const std::string& unit = "it", int64_t first = 0);
  void update(int64_t done, const std::string& suffix = "");
  // The last line: at `done` (the total unless given; a run stopped early passes where it stopped).
  void finish(const std::string& suffix = "", int64_t done = -1);

 private:
  std::string label_, unit_;
  int64_t total_, first_;
  double start_;
  double last_print_ = -1.0;
  bool tty_;
};

double now_seconds();

}  // namespace tp::cli
