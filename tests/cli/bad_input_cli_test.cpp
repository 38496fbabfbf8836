// End to end: what a probe of the command line found (issue 15), each refused with a clear
// message that names the input, promptly, with nothing changed: output paths that are not
// regular files, a URDF joint that is its own parent, a PNG that declares a huge image, graph
// positions whose distances overflow, integers past 64 bits and repeated flags.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cli_helpers.h"
#include "common/temp_files.h"
#include "topoplan/core/tpw.h"

namespace tp::testing {
namespace {

namespace fs = std::filesystem;

std::string fresh_dir(const std::string& name) { return test::fresh_dir("bad_input_cli", name); }

void write_text(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

// topoplan under timeout(1), its stderr in the result: a hang fails the test (exit 124) instead
// of stalling the suite
CommandResult run_bounded(const std::string& args, double* seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  CommandResult r = run_program("topoplan", args, "", 60);
  *seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

// topoplan <args> in a child with its output discarded; its exit code and peak resident memory
// (KiB, from wait4)
int run_measured(const std::vector<std::string>& args, long* max_rss_kib) {
  std::vector<std::string> words = {program_path("topoplan")};
  words.insert(words.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& w : words) argv.push_back(w.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    std::freopen("/dev/null", "w", stdout);
    std::freopen("/dev/null", "w", stderr);
    ::execv(words[0].c_str(), argv.data());
    ::_exit(127);
  }
  int status = 0;
  rusage usage{};
  ::wait4(pid, &status, 0, &usage);
  *max_rss_kib = usage.ru_maxrss;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// -o naming a FIFO, a character device or a dangling link is refused and the node stays; -o
// naming a link to a file replaces that file and keeps the link (core/file_io.h).
TEST(BadInputCli, InitRefusesOutputsThatAreNotRegularFilesAndFollowsLinks) {
  const std::string dir = fresh_dir("outputs");
  const std::string init = "init --model planner --config embedded --seed 1 -o ";
  const std::string fifo = dir + "/pipe";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  CommandResult r = run_topoplan(init + fifo);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.errors.find("a FIFO"), std::string::npos) << r.errors;
  EXPECT_TRUE(fs::is_fifo(fifo));
  if (::geteuid() == 0) {  // CI runs as root: a device node of our own (the unfixed init replaced it)
    const std::string dev = dir + "/full";
    ASSERT_EQ(::mknod(dev.c_str(), S_IFCHR | 0666, makedev(1, 7)), 0);
    r = run_topoplan(init + dev);
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.errors.find("a character device"), std::string::npos) << r.errors;
    EXPECT_TRUE(fs::is_character_file(dev));
  }
  fs::create_symlink("missing.tpw", dir + "/dangling");
  r = run_topoplan(init + dir + "/dangling");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("symbolic link"), std::string::npos) << r.errors;
  EXPECT_FALSE(fs::exists(dir + "/missing.tpw"));

  // a link to a file: the file is replaced, the link stays
  write_text(dir + "/weights.tpw", "old");
  fs::create_symlink("weights.tpw", dir + "/current.tpw");
  r = run_topoplan(init + dir + "/current.tpw");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  EXPECT_TRUE(fs::is_symlink(dir + "/current.tpw"));
  WeightFile f;
  EXPECT_EQ(WeightFile::open((dir + "/weights.tpw").c_str(), &f, nullptr), TP_OK);
  EXPECT_TRUE(test::temporaries(dir).empty());
}

// A joint whose parent is its own child made `sim --robot` loop forever.
TEST(BadInputCli, SimRefusesARobotWhoseJointIsItsOwnParent) {
  const std::string dir = fresh_dir("urdf");
  std::ifstream in(source_path("examples/robots/habitat_agent.urdf"));
  std::string urdf((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t parent = urdf.find("<parent link=\"");
  ASSERT_NE(parent, std::string::npos);
  const std::size_t child = urdf.find("<child link=\"", parent);
  ASSERT_NE(child, std::string::npos);
  const std::size_t name_at = child + 13, name_end = urdf.find('"', name_at);
  const std::string child_name = urdf.substr(name_at, name_end - name_at);
  urdf.replace(parent, urdf.find("/>", parent) + 2 - parent, "<parent link=\"" + child_name + "\"/>");
  write_text(dir + "/loop.urdf", urdf);
  double seconds = 0;
  const CommandResult r = run_bounded("sim --episodes 1 --robot " + dir + "/loop.urdf", &seconds);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.errors.find("its own parent"), std::string::npos) << r.errors;
  EXPECT_LT(seconds, 30.0);
}

// A PNG of a few hundred bytes declaring 16384 x 16384 RGBA16 is refused from its header.
TEST(BadInputCli, SimRefusesAFloorPlanThatDeclaresAHugeImage) {
  const std::string dir = fresh_dir("png");
  // signature, IHDR (16384 x 16384, 16-bit RGBA), 8 bytes of IDAT and IEND, with their CRCs
  const unsigned char png[] = {
      0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0x00, 0x00, 0x00, 0x0d, 0x49, 0x48, 0x44, 0x52,
      0x00, 0x00, 0x40, 0x00, 0x00, 0x00, 0x40, 0x00, 0x10, 0x06, 0x00, 0x00, 0x00, 0xf9, 0x58, 0xcc,
      0xc7, 0x00, 0x00, 0x00, 0x08, 0x49, 0x44, 0x41, 0x54, 0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00,
      0x01, 0x48, 0x06, 0x89, 0xd2, 0x00, 0x00, 0x00, 0x00, 0x49, 0x45, 0x4e, 0x44, 0xae, 0x42, 0x60,
      0x82};
  std::ofstream(dir + "/huge.png", std::ios::binary).write(reinterpret_cast<const char*>(png), sizeof png);
  const CommandResult r = run_program("topoplan", "sim --episodes 1 --floorplan " + dir + "/huge.png", "", 60);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.errors.find("16384x16384"), std::string::npos) << r.errors;
  EXPECT_NE(r.errors.find("huge.png"), std::string::npos) << r.errors;
  // refused before decoding: the decoder's 1.1 GB never allocated (memory, not wall time, which
  // a loaded machine stretches; the command's own start takes ~75 MiB)
  long rss_kib = 0;
  EXPECT_EQ(run_measured({"sim", "--episodes", "1", "--floorplan", dir + "/huge.png"}, &rss_kib), 1);
  EXPECT_LT(rss_kib, 256 * 1024);
}

// A 50 MB graph of 5,000 nodes took 529 MB and 3 s before "5000 nodes (max 4096)": the whole
// document was parsed first. Array lengths are checked while streaming now, so the peak memory
// stays near the file's own bytes.
TEST(BadInputCli, PlanRefusesAGraphOverTheNodeLimitWhileParsing) {
  const std::string path = fresh_dir("big") + "/big.json";
  {
    const int n = 5000;
    std::string row = "[";
    for (int j = 0; j < n; ++j) row += j ? ",0" : "0";
    row += "]";
    std::ofstream out(path, std::ios::binary);
    out << "{\"positions\": [";
    for (int i = 0; i < n; ++i) out << (i ? ",[0,0]" : "[0,0]");
    out << "], \"edge_probabilities\": [";
    for (int i = 0; i < n; ++i) out << (i ? "," : "") << row;
    out << "]}";
  }
  ASSERT_GE(fs::file_size(path), 50000000u);  // 50 MB
  // against the same command on a small graph (the libraries' own pages): less than twice the
  // file's 48 MiB more (the unfixed reader took 480 MiB more)
  long small_kib = 0, rss_kib = 0;
  EXPECT_EQ(run_measured({"plan", "--graph", source_path("examples/graphs/apartment.json"), "--target", "1"}, &small_kib), 0);
  EXPECT_EQ(run_measured({"plan", "--graph", path, "--target", "1"}, &rss_kib), 1);
  EXPECT_LT(rss_kib - small_kib, 96L << 10) << "peak resident memory " << rss_kib / 1024 << " MiB against "
                                            << small_kib / 1024 << " MiB for a small graph";
  const CommandResult r = run_topoplan("plan --graph " + path + " --target 1");
  EXPECT_NE(r.errors.find("positions has more than 4096"), std::string::npos) << r.errors;
  EXPECT_NE(r.errors.find("big.json"), std::string::npos) << r.errors;
  fs::remove(path);
}

// Positions whose distances overflow a float used to fail as "D[0][1] is not finite".
TEST(BadInputCli, PlanNamesTheFileAndFieldOfPositionsThatOverflow) {
  const std::string dir = fresh_dir("far");
  write_text(dir + "/far.json",
             "{\"positions\": [[3e38, 0], [-3e38, 0]], \"edge_probabilities\": [[0, 1], [1, 0]]}");
  const CommandResult r = run_topoplan("plan --graph " + dir + "/far.json --target 1");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.errors.find("far.json"), std::string::npos) << r.errors;
  EXPECT_NE(r.errors.find("positions[1] and positions[0]"), std::string::npos) << r.errors;
}

// 99999999999999999999 used to be read as 9223372036854775807; an int option past 32 bits was
// truncated; a repeated flag was accepted silently (the last one won).
TEST(BadInputCli, IntegersOutOfRangeAndRepeatedFlagsAreUsageErrors) {
  const std::string graph = source_path("examples/graphs/apartment.json");
  CommandResult r = run_topoplan("plan --graph " + graph + " --target 99999999999999999999");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.errors.find("--target is out of range"), std::string::npos) << r.errors;
  EXPECT_NE(r.errors.find("99999999999999999999"), std::string::npos) << r.errors;
  r = run_topoplan("plan --graph " + graph + " --target 1 --target 2");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.errors.find("--target is given more than once"), std::string::npos) << r.errors;
  r = run_topoplan("plan --json --graph " + graph + " --target 1 --json");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.errors.find("--json is given more than once"), std::string::npos) << r.errors;
  r = run_topoplan("init --model planner -o a.tpw -o b.tpw");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.errors.find("given more than once"), std::string::npos) << r.errors;
  r = run_topoplan("gen-graphs --out " + fresh_dir("gen") + "/g --train 4294967297");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.errors.find("--train is out of range (a 32-bit integer)"), std::string::npos) << r.errors;
  r = run_topoplan("plan --graph " + graph + " --target 1 --threshold 1e999");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.errors.find("--threshold is out of range"), std::string::npos) << r.errors;
  // the valid spellings still work
  r = run_topoplan("plan --graph " + graph + " --target=1 --source 0");
  EXPECT_EQ(r.exit_code, 0) << r.errors;
}

}  // namespace
}  // namespace tp::testing
