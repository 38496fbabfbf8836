// Directory creation of the offline side (src/data/directories.cpp).
#include "data/directories.h"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "common/temp_files.h"

namespace tp::data {
namespace {

namespace fs = std::filesystem;

std::string fresh_dir(const std::string& name) { return test::fresh_dir("dirs", name); }

TEST(Directories, CreatesEveryMissingParentAndAcceptsAnExistingDirectory) {
  const std::string root = fresh_dir("nested");
  ErrorDetail d;
  ASSERT_EQ(make_directories(root + "/a/b/c", &d), TP_OK) << d.text;
  EXPECT_TRUE(fs::is_directory(root + "/a/b/c"));
  EXPECT_EQ(make_directories(root + "/a/b/c", &d), TP_OK);
  EXPECT_EQ(make_directories(root + "/a/b/c/", &d), TP_OK);
  EXPECT_EQ(make_directories(root, &d), TP_OK);
}

TEST(Directories, RefusesAFileInTheWayWithAClearMessage) {
  const std::string root = fresh_dir("file");
  std::ofstream(root + "/f") << "x";
  ErrorDetail d;
  EXPECT_EQ(make_directories(root + "/f", &d), TP_ERR_IO);
  EXPECT_NE(std::strstr(d.text, "a file of that name exists"), nullptr) << d.text;
  EXPECT_EQ(make_directories(root + "/f/sub", &d), TP_ERR_IO);
  EXPECT_NE(std::strstr(d.text, "cannot create directory"), nullptr) << d.text;
  EXPECT_NE(std::strstr(d.text, "f/sub"), nullptr) << d.text;
  EXPECT_EQ(make_directories("", &d), TP_ERR_INVALID_ARGUMENT);
  // a place where nobody may create directories, not even root
  EXPECT_EQ(make_directories("/proc/self/topoplan_dirs_test", &d), TP_ERR_IO);
}

}  // namespace
}  // namespace tp::data
