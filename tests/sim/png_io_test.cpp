#include "sim/png_io.h"

#include <gtest/gtest.h>

#include "sim/png_test_helpers.h"

#include <cstdio>
#include <fstream>

namespace tp::sim {
namespace {

std::string tmp(const char* name) { return std::string(::testing::TempDir()) + name; }

TEST(Png, RoundTripGrayAndRgb) {
  for (int ch : {1, 3, 4}) {
    std::vector<uint8_t> px(size_t(7 * 5 * ch));
    for (size_t k = 0; k < px.size(); ++k) px[k] = uint8_t(k * 37 + 11);
    const std::string path = tmp("rt.png");
    ASSERT_EQ(testing::write_png(path, px.data(), 7, 5, ch, nullptr), TP_OK);
    Image8 img;
    ASSERT_EQ(read_png(path, &img, nullptr), TP_OK);
    EXPECT_EQ(img.width, 7);
    EXPECT_EQ(img.height, 5);
    EXPECT_EQ(img.channels, ch);
    EXPECT_EQ(img.pixels, px);
  }
}

TEST(Png, BadFilesAreRejected) {
  Image8 img;
  ErrorDetail e;
  EXPECT_EQ(read_png("/nonexistent/x.png", &img, &e), TP_ERR_IO);
  const std::string junk = tmp("junk.png");
  { std::ofstream(junk) << "this is not a png at all"; }
  EXPECT_EQ(read_png(junk, &img, &e), TP_ERR_PARSE);
  // a valid PNG cut in half
  std::vector<uint8_t> px(64 * 64 * 3, 100);
  for (size_t k = 0; k < px.size(); ++k) px[k] = uint8_t(k * 7);
  const std::string full = tmp("full.png"), cut = tmp("cut.png");
  ASSERT_EQ(testing::write_png(full, px.data(), 64, 64, 3, nullptr), TP_OK);
  std::ifstream in(full, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  { std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2); }
  EXPECT_EQ(read_png(cut, &img, &e), TP_ERR_PARSE);
  EXPECT_NE(std::string(e.text).find("png"), std::string::npos);
}

}  // namespace
}  // namespace tp::sim
