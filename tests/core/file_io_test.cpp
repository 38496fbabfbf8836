// Atomic writes and whole-file reads (src/core/file_io.cpp): a write that fails at any point
// leaves no temporary file and the old file as it was.
#include "topoplan/core/file_io.h"

#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "common/temp_files.h"

namespace tp {
namespace {

namespace fs = std::filesystem;

std::string fresh_dir(const std::string& name) { return test::fresh_dir("file_io", name); }
using test::temporaries;

std::string read_text(const std::string& path) {
  std::vector<uint8_t> bytes;
  EXPECT_EQ(read_file(path, &bytes, nullptr), TP_OK) << path;
  return std::string(bytes.begin(), bytes.end());
}

Status write_text(const std::string& path, const std::string& text, ErrorDetail* detail = nullptr) {
  return write_file_atomically(path, text.data(), text.size(), detail);
}

TEST(FileIo, WriteReplacesAndLeavesNoTemporary) {
  const std::string dir = fresh_dir("replace");
  const std::string path = dir + "/a.bin";
  ASSERT_EQ(write_text(path, "old"), TP_OK);
  EXPECT_EQ(read_text(path), "old");
  ASSERT_EQ(write_text(path, "new contents"), TP_OK);
  EXPECT_EQ(read_text(path), "new contents");
  ASSERT_EQ(write_file_atomically(path, nullptr, 0, nullptr), TP_OK);
  EXPECT_EQ(read_text(path), "");
  EXPECT_TRUE(temporaries(dir).empty());
  // a bare name (no directory part): the temporary and the directory sync use the working directory
  const fs::path cwd = fs::current_path();
  fs::current_path(dir);
  EXPECT_EQ(write_text("relative.txt", "r"), TP_OK);
  fs::current_path(cwd);
  EXPECT_EQ(read_text(dir + "/relative.txt"), "r");
}

TEST(FileIo, TargetThatIsADirectoryIsRefused) {
  const std::string dir = fresh_dir("target_dir");
  const std::string target = dir + "/sub";
  fs::create_directories(target + "/inside");
  ErrorDetail d;
  EXPECT_EQ(write_text(target, "x", &d), TP_ERR_IO);
  EXPECT_NE(std::strstr(d.text, "is a directory"), nullptr) << d.text;
  EXPECT_TRUE(fs::is_directory(target + "/inside"));
  EXPECT_TRUE(temporaries(dir).empty());
}

TEST(FileIo, MissingOrUnwritableDirectoryCreatesNothing) {
  const std::string dir = fresh_dir("missing");
  ErrorDetail d;
  EXPECT_EQ(write_text(dir + "/no/such/dir/f.txt", "x", &d), TP_ERR_IO);
  EXPECT_NE(std::strstr(d.text, "no/such/dir/f.txt"), nullptr) << d.text;
  EXPECT_TRUE(fs::is_empty(dir));
  // a directory nobody can create files in, not even root
  EXPECT_EQ(write_text("/proc/self/topoplan_file_io_test", "x", &d), TP_ERR_IO);
}

TEST(FileIo, UnwritableDirectoryKeepsTheOldFile) {
  const std::string dir = fresh_dir("read_only");
  const std::string path = dir + "/f.txt";
  ASSERT_EQ(write_text(path, "old"), TP_OK);
  ASSERT_EQ(::chmod(dir.c_str(), 0555), 0);
  if (::geteuid() != 0) {
    ErrorDetail d;
    EXPECT_EQ(write_text(path, "new", &d), TP_ERR_IO);
  } else {
    // root writes into a read-only directory anyway: the write runs in a child that drops to
    // the unprivileged user "nobody" (65534), as CI runs the suite as root
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      const bool dropped = ::setgid(65534) == 0 && ::setuid(65534) == 0;
      ::_exit(!dropped ? 2 : write_text(path, "new") == TP_ERR_IO ? 0 : 1);
    }
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 0) << "2: could not drop to nobody; 1: the write did not fail with TP_ERR_IO";
  }
  ::chmod(dir.c_str(), 0755);
  EXPECT_EQ(read_text(path), "old");
  EXPECT_TRUE(temporaries(dir).empty());
}

// A write that fails half way (the file-size limit stands in for a full disk).
TEST(FileIo, FailedWriteKeepsTheOldFileAndRemovesTheTemporary) {
  const std::string dir = fresh_dir("write_fails");
  const std::string path = dir + "/f.bin";
  ASSERT_EQ(write_text(path, "old"), TP_OK);
  const std::vector<uint8_t> big(1 << 16, 7);
  ErrorDetail d;
  Status s = TP_OK;
  {
    test::FileSizeLimit limit(4096);
    ASSERT_TRUE(limit.ok());
    s = write_file_atomically(path, big.data(), big.size(), &d);
  }
  EXPECT_EQ(s, TP_ERR_IO);
  EXPECT_NE(std::strstr(d.text, "cannot write"), nullptr) << d.text;
  EXPECT_EQ(read_text(path), "old");
  EXPECT_TRUE(temporaries(dir).empty());
}

TEST(FileIo, StreamingFileCommitsAbandonsAndRewritesItsHeader) {
  const std::string dir = fresh_dir("stream");
  const std::string path = dir + "/s.bin";
  ErrorDetail d;
  {
    AtomicFile f;
    ASSERT_EQ(f.open(path, &d), TP_OK) << d.text;
    EXPECT_EQ(f.open(path, &d), TP_ERR_INVALID_ARGUMENT);  // already open
    ASSERT_EQ(f.write("....body", 8, &d), TP_OK);
    ASSERT_EQ(f.write_at(0, "HEAD", 4, &d), TP_OK);
    EXPECT_EQ(f.write_at(6, "xyz", 3, &d), TP_ERR_INVALID_ARGUMENT);  // past the end
    EXPECT_EQ(f.size(), 8u);
    EXPECT_FALSE(fs::exists(path));  // nothing visible before commit
    ASSERT_EQ(f.commit(&d), TP_OK) << d.text;
    EXPECT_FALSE(f.is_open());
    EXPECT_EQ(f.commit(&d), TP_ERR_INVALID_ARGUMENT);
  }
  EXPECT_EQ(read_text(path), "HEADbody");
  // abandoned explicitly or by the destructor: the old file stays, no temporary
  {
    AtomicFile f;
    ASSERT_EQ(f.open(path, &d), TP_OK);
    ASSERT_EQ(f.write("other", 5, &d), TP_OK);
    f.abandon();
    EXPECT_EQ(f.write("x", 1, &d), TP_ERR_INVALID_ARGUMENT);
    AtomicFile g;
    ASSERT_EQ(g.open(path, &d), TP_OK);
    ASSERT_EQ(g.write("other", 5, &d), TP_OK);
  }
  EXPECT_EQ(read_text(path), "HEADbody");
  EXPECT_TRUE(temporaries(dir).empty());
  EXPECT_EQ(AtomicFile().open("", &d), TP_ERR_INVALID_ARGUMENT);
}

TEST(FileIo, FailedRenameKeepsTheTargetAndRemovesTheTemporary) {
  const std::string dir = fresh_dir("rename_fails");
  const std::string path = dir + "/t";
  AtomicFile f;
  ErrorDetail d;
  ASSERT_EQ(f.open(path, &d), TP_OK);
  ASSERT_EQ(f.write("data", 4, &d), TP_OK);
  // the target becomes a non-empty directory before the commit: rename(2) must fail
  fs::create_directories(path + "/child");
  EXPECT_EQ(f.commit(&d), TP_ERR_IO);
  EXPECT_NE(std::strstr(d.text, "cannot rename"), nullptr) << d.text;
  EXPECT_TRUE(fs::is_directory(path + "/child"));
  EXPECT_TRUE(temporaries(dir).empty());
}

TEST(FileIo, ConcurrentWritersOfOneTargetUseDistinctTemporaries) {
  const std::string dir = fresh_dir("distinct");
  const std::string path = dir + "/same";
  AtomicFile a, b;
  ErrorDetail d;
  ASSERT_EQ(a.open(path, &d), TP_OK);
  ASSERT_EQ(b.open(path, &d), TP_OK);
  EXPECT_NE(a.temp_path(), b.temp_path());
  EXPECT_EQ(fs::path(a.temp_path()).parent_path(), fs::path(path).parent_path());
  ASSERT_EQ(a.write("a", 1, &d), TP_OK);
  ASSERT_EQ(b.write("b", 1, &d), TP_OK);
  ASSERT_EQ(a.commit(&d), TP_OK);
  ASSERT_EQ(b.commit(&d), TP_OK);
  EXPECT_EQ(read_text(path), "b");
  EXPECT_TRUE(temporaries(dir).empty());
}

TEST(FileIo, ReadFailuresLeaveTheOutputUntouched) {
  const std::string dir = fresh_dir("read");
  std::vector<uint8_t> out = {1, 2, 3};
  ErrorDetail d;
  EXPECT_EQ(read_file(dir + "/absent", &out, &d), TP_ERR_IO);
  EXPECT_NE(std::strstr(d.text, "absent"), nullptr) << d.text;
  EXPECT_EQ(read_file(dir, &out, &d), TP_ERR_IO);
  EXPECT_EQ(out, (std::vector<uint8_t>{1, 2, 3}));
  EXPECT_EQ(read_file(dir + "/absent", nullptr, &d), TP_ERR_NULL_ARGUMENT);
}

// A target that exists but is not a regular file is refused before anything is created: a
// rename would replace the node itself (as root, /dev/full became a regular file).
TEST(FileIo, TargetThatIsNotARegularFileIsRefused) {
  const std::string dir = fresh_dir("not_regular");
  const std::string fifo = dir + "/pipe";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  ErrorDetail d;
  EXPECT_EQ(write_text(fifo, "x", &d), TP_ERR_IO);
  EXPECT_NE(std::strstr(d.text, "a FIFO"), nullptr) << d.text;
  EXPECT_TRUE(fs::is_fifo(fifo));
  AtomicFile f;
  EXPECT_EQ(f.open(fifo, &d), TP_ERR_IO);
  EXPECT_FALSE(f.is_open());
  EXPECT_TRUE(temporaries(dir).empty());
  // a character device (as root, which CI is, a node like /dev/null's in the scratch directory:
  // the unfixed writer would replace it, never a real device)
  if (::geteuid() == 0) {
    const std::string dev = dir + "/null";
    ASSERT_EQ(::mknod(dev.c_str(), S_IFCHR | 0666, makedev(1, 3)), 0);
    EXPECT_EQ(write_text(dev, "x", &d), TP_ERR_IO);
    EXPECT_NE(std::strstr(d.text, "a character device"), nullptr) << d.text;
    EXPECT_TRUE(fs::is_character_file(dev));
    EXPECT_TRUE(temporaries(dir).empty());
  }
}

// A symbolic link is followed: the file at the end of its chain is replaced in its own
// directory and the links stay links; a dangling link, or one to a directory or a FIFO, is refused.
TEST(FileIo, SymbolicLinksAreFollowedToARegularFile) {
  const std::string dir = fresh_dir("links");
  fs::create_directories(dir + "/real");
  const std::string file = dir + "/real/data.bin";
  ASSERT_EQ(write_text(file, "old"), TP_OK);
  fs::create_symlink("real/data.bin", dir + "/link1");
  fs::create_symlink("link1", dir + "/link2");
  ErrorDetail d;
  ASSERT_EQ(write_text(dir + "/link2", "new", &d), TP_OK) << d.text;
  EXPECT_EQ(read_text(file), "new");
  EXPECT_TRUE(fs::is_symlink(dir + "/link1"));
  EXPECT_TRUE(fs::is_symlink(dir + "/link2"));
  EXPECT_EQ(fs::read_symlink(dir + "/link2"), "link1");
  EXPECT_TRUE(temporaries(dir).empty());
  EXPECT_TRUE(temporaries(dir + "/real").empty());
  AtomicFile f;
  ASSERT_EQ(f.open(dir + "/link1", &d), TP_OK);
  EXPECT_EQ(f.target_path(), fs::canonical(file).string());
  f.abandon();

  fs::create_symlink("real/missing.bin", dir + "/dangling");
  EXPECT_EQ(write_text(dir + "/dangling", "x", &d), TP_ERR_IO);
  EXPECT_NE(std::strstr(d.text, "symbolic link"), nullptr) << d.text;
  EXPECT_FALSE(fs::exists(dir + "/real/missing.bin"));
  fs::create_symlink("real", dir + "/to_dir");
  EXPECT_EQ(write_text(dir + "/to_dir", "x", &d), TP_ERR_IO);
  EXPECT_NE(std::strstr(d.text, "is a directory"), nullptr) << d.text;
  ASSERT_EQ(::mkfifo((dir + "/real/pipe").c_str(), 0600), 0);
  fs::create_symlink("real/pipe", dir + "/to_fifo");
  EXPECT_EQ(write_text(dir + "/to_fifo", "x", &d), TP_ERR_IO);
  EXPECT_TRUE(fs::is_fifo(dir + "/real/pipe"));
  EXPECT_TRUE(fs::is_symlink(dir + "/dangling") && fs::is_symlink(dir + "/to_dir") && fs::is_symlink(dir + "/to_fifo"));
  EXPECT_TRUE(temporaries(dir).empty());
  EXPECT_TRUE(temporaries(dir + "/real").empty());
}

// The temporaries of a writer that was killed are removed; a live writer's and other names stay.
TEST(FileIo, StaleTemporariesOfDeadWritersAreRemoved) {
  const std::string dir = fresh_dir("stale");
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) ::_exit(0);
  ASSERT_EQ(::waitpid(child, nullptr, 0), child);  // a pid that no longer runs
  const std::string dead = dir + "/checkpoint.safetensors.tmp." + std::to_string(child) + ".3";
  const std::string mine = dir + "/checkpoint.safetensors.tmp." + std::to_string(::getpid()) + ".0";
  const std::string other = dir + "/notes.tmp.txt";
  for (const std::string& p : {dead, mine, other}) ASSERT_EQ(write_text(p, "x"), TP_OK);
  EXPECT_EQ(remove_stale_temporaries(dir), 1);
  EXPECT_FALSE(fs::exists(dead));
  EXPECT_TRUE(fs::exists(mine));
  EXPECT_TRUE(fs::exists(other));
  EXPECT_EQ(remove_stale_temporaries(dir + "/missing"), 0);
}

}  // namespace
}  // namespace tp
