#include "topoplan/cli.h"

#include "topoplan.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>

#include "dist/communicator.h"
#include "topoplan/core/decimal.h"

namespace tp::cli {
namespace {

struct Entry {
  const char* summary;
  CommandFn fn;
  Ranks ranks;
};

std::map<std::string, Entry>& registry() {
  static std::map<std::string, Entry> commands;
  return commands;
}

}  // namespace

Registration::Registration(const char* name, const char* summary, CommandFn fn, Ranks ranks) {
  registry()[name] = Entry{summary, fn, ranks};
}

Args::Args(const std::vector<std::string>& args, const std::vector<std::string>& flags) {
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a.size() > 2 && a.compare(0, 2, "--") == 0) {
      std::string key = a.substr(2);
      std::string value;
      const auto eq = key.find('=');
      bool is_flag = false;
      for (const auto& f : flags) is_flag |= (f == key);
      if (eq != std::string::npos) {
        value = key.substr(eq + 1);
        key = key.substr(0, eq);
      } else if (!is_flag) {
        if (i + 1 >= args.size()) {
          note_error("option --" + key + " needs a value");
          continue;
        }
        value = args[++i];
      } else {
        value = "1";
      }
      add_option(key, value);
    } else if (a == "-o" && i + 1 < args.size()) {
      add_option("output", args[++i]);
    } else {
      positionals_.push_back(a);
    }
  }
}

// an option given twice is an error: which of the two was meant is a guess
void Args::add_option(const std::string& key, const std::string& value) {
  if (has(key)) note_error("option --" + key + (key == "output" ? " (-o)" : "") + " is given more than once");
  options_.emplace_back(key, value);
}

void Args::note_error(const std::string& message) {
  if (error_.empty()) error_ = message;  // the first problem is the one reported
}

bool Args::has(const std::string& key) const {
  for (const auto& kv : options_)
    if (kv.first == key) return true;
  return false;
}

std::string Args::get(const std::string& key, const std::string& fallback) const {
  for (auto it = options_.rbegin(); it != options_.rend(); ++it)
    if (it->first == key) return it->second;
  return fallback;
}

int64_t Args::get_int(const std::string& key, int64_t fallback) {
  if (!has(key)) return fallback;
  const std::string v = get(key);
  int64_t x = 0;
  if (!parse_int64(v, &x)) {
    const std::string magnitude = v.empty() || v[0] != '-' ? v : v.substr(1);
    const bool digits = !magnitude.empty() && magnitude.find_first_not_of("0123456789") == std::string::npos;
    note_error("option --" + key + (digits ? " is out of range (a 64-bit integer), got '" : " expects an integer, got '") +
               v + "'");
    return fallback;
  }
  return x;
}

int Args::get_int32(const std::string& key, int fallback) {
  const int64_t x = get_int(key, fallback);
  if (x < INT32_MIN || x > INT32_MAX) {
    note_error("option --" + key + " is out of range (a 32-bit integer), got '" + get(key) + "'");
    return fallback;
  }
  return int(x);
}

double Args::get_double(const std::string& key, double fallback) {
  if (!has(key)) return fallback;
  const std::string v = get(key);
  char* end = nullptr;
  errno = 0;
  const double x = std::strtod(v.c_str(), &end);
  if (v.empty() || end == nullptr || *end != '\0') {
    note_error("option --" + key + " expects a number, got '" + v + "'");
    return fallback;
  }
  if (errno == ERANGE && std::isinf(x)) {
    note_error("option --" + key + " is out of range (a double), got '" + v + "'");
    return fallback;
  }
  return x;
}

std::vector<std::string> Args::unknown(const std::vector<std::string>& known) const {
  std::vector<std::string> out;
  for (const auto& kv : options_) {
    bool found = false;
    for (const auto& k : known) found |= (k == kv.first);
    for (const auto& o : out) found |= (o == kv.first);
    if (!found) out.push_back(kv.first);
  }
  return out;
}

int usage_error(const char* command, const std::string& message) {
  std::fprintf(stderr, "topoplan %s: %s\n(see 'topoplan %s --help')\n", command, message.c_str(), command);
  return 2;
}

int failure(const char* command, const std::string& message) {
  std::fprintf(stderr, "topoplan %s: %s\n", command, message.c_str());
  return 1;
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  for (std::size_t at = 0, comma; at <= s.size(); at = comma + 1)
    if ((comma = std::min(s.find(',', at), s.size())) > at) out.push_back(s.substr(at, comma - at));
  return out;
}

double median_of(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size();
  return m % 2 ? v[m / 2] : 0.5 * (v[m / 2 - 1] + v[m / 2]);
}

double now_seconds() {
  using clock = std::chrono::steady_clock;
  return std::chrono::duration<double>(clock::now().time_since_epoch()).count();
}

Progress::Progress(const std::string& label, int64_t total, const std::string& unit, int64_t first)
    : label_(label), unit_(unit), total_(total), first_(first), start_(now_seconds()), tty_(isatty(2) != 0) {}

void Progress::update(int64_t done, const std::string& suffix) {
  const double t = now_seconds();
  // a TTY gets a redrawn bar 10 times a second; a log gets a line every 10 seconds
  const double period = tty_ ? 0.1 : 10.0;
  if (last_print_ >= 0 && t - last_print_ < period && done < total_) return;
  last_print_ = t;
  const double elapsed = t - start_;
  const double rate = elapsed > 0 ? double(done - first_) / elapsed : 0.0;
  const double eta = (rate > 0 && total_ > 0) ? double(total_ - done) / rate : 0.0;
  const int width = 30;
  const double frac = total_ > 0 ? double(done) / double(total_) : 0.0;
  const int filled = int(frac * width + 0.5);
  std::string bar(std::size_t(filled > width ? width : filled), '#');
  bar.resize(width, '.');
  std::fprintf(stderr, "%s%s [%s] %lld/%lld %.1f %s/s ETA %.0fs %s%s", tty_ ? "\r" : "",
               label_.c_str(), bar.c_str(), (long long)done, (long long)total_, rate, unit_.c_str(),
               eta, suffix.c_str(), tty_ ? "\x1b[K" : "\n");
  std::fflush(stderr);
}

void Progress::finish(const std::string& suffix, int64_t done) {
  last_print_ = -1;
  update(done >= 0 ? done : total_, suffix);
  if (tty_) std::fprintf(stderr, "\n");
}

}  // namespace tp::cli

using tp::cli::registry;

int main(int argc, char** argv) {
  auto& commands = registry();
  auto print_help = [&]() {
    std::printf("topoplan %s: planning with uncertain topological maps\n\nusage: topoplan <command> [options]\n\ncommands:\n",
                tp_version_string());
    for (const auto& kv : commands) std::printf("  %-16s %s\n", kv.first.c_str(), kv.second.summary);
    std::printf("\n'topoplan <command> --help' describes a command.\n");
  };
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h" ||
      std::string(argv[1]) == "help") {
    print_help();
    return argc < 2 ? 2 : 0;
  }
  if (std::string(argv[1]) == "--version") {
    std::printf("topoplan %s\n", tp_version_string());
    return 0;
  }
  const auto it = commands.find(argv[1]);
  if (it == commands.end()) {
    std::fprintf(stderr, "topoplan: unknown command '%s'\n\n", argv[1]);
    print_help();
    return 2;
  }
  // under mpirun -np N > 1 only the commands that deal their work to the ranks run: any other
  // would run N times over, every rank writing the same files
  int ranks = 0;
  if (it->second.ranks == tp::cli::Ranks::One && tp::dist::launched_by_mpi(&ranks) && ranks > 1) {
    std::string which;
    for (const auto& kv : commands)
      if (kv.second.ranks == tp::cli::Ranks::Many) which += (which.empty() ? "" : ", ") + kv.first;
    std::fprintf(stderr, "topoplan %s: does not run on several ranks (started by mpirun with %d); these do: %s\n",
                 argv[1], ranks, which.c_str());
    return 2;
  }
  std::vector<std::string> args(argv + 2, argv + argc);
  return it->second.fn(args);
}
