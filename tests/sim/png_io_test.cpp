#include "sim/png_io.h"

#include <gtest/gtest.h>

#include "sim/png_test_helpers.h"

#include <cstdio>
#include <cstring>
#include <fstream>

#include "common/alloc_counter.h"
#include "sim/floorplan.h"
#include "topoplan/core/crc32.h"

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

// A PNG that declares `width` x `height` pixels of 16-bit RGBA and holds almost no data: the
// signature, IHDR, a few bytes of IDAT and IEND, each chunk with its CRC.
std::vector<uint8_t> png_declaring(uint32_t width, uint32_t height) {
  std::vector<uint8_t> out = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  auto be32 = [&](uint32_t v) {
    for (int s = 24; s >= 0; s -= 8) out.push_back(uint8_t(v >> s));
  };
  auto chunk = [&](const char* type, const std::vector<uint8_t>& data) {
    be32(uint32_t(data.size()));
    const std::size_t start = out.size();
    out.insert(out.end(), type, type + 4);
    out.insert(out.end(), data.begin(), data.end());
    be32(crc32(out.data() + start, out.size() - start));
  };
  std::vector<uint8_t> ihdr;
  for (uint32_t v : {width, height})
    for (int s = 24; s >= 0; s -= 8) ihdr.push_back(uint8_t(v >> s));
  ihdr.insert(ihdr.end(), {16, 6, 0, 0, 0});  // 16 bits, RGBA, deflate, no filter, no interlace
  chunk("IHDR", ihdr);
  chunk("IDAT", {0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01});
  chunk("IEND", {});
  return out;
}

// Declared sizes are checked from the header, before decoding: a tiny file declaring 16384 x
// 16384 RGBA16 used to make `sim --floorplan` take 1.1 GB and 6.8 s before failing.
TEST(Png, DeclaredSizesAreCheckedBeforeDecoding) {
  const std::vector<uint8_t> huge = png_declaring(16384, 16384);
  const std::string path = tmp("declares_huge.png");
  { std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(huge.data()), std::streamsize(huge.size())); }
  const long bytes_before = tp::test::allocated_bytes();
  Image8 img;
  img.width = 3;
  ErrorDetail e;
  EXPECT_EQ(read_png(path, &img, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(e.text, "16384x16384"), nullptr) << e.text;
  EXPECT_EQ(decode_png(huge.data(), huge.size(), &img, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(e.text, "more than this reader takes"), nullptr) << e.text;
  PngLimits small;
  small.max_width = 100;
  EXPECT_EQ(decode_png(png_declaring(101, 1).data(), huge.size(), &img, &e, small), TP_ERR_INVALID_ARGUMENT);
  // the floor-plan loader: 16384 px at 5 cm is 819 m, past its 400 m
  World w;
  EXPECT_EQ(load_floorplan_png(path, 0.05f, 1, &w, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(e.text, "more than this reader takes"), nullptr) << e.text;
  EXPECT_EQ(img.width, 3);  // untouched
  if (tp::test::allocation_counting_available()) {
    EXPECT_LT(tp::test::allocated_bytes() - bytes_before, 4L << 20);  // not the 1 GB of pixels
  }
  // a declared size within the limits still reads (and here fails only for its missing data)
  const std::vector<uint8_t> tiny = png_declaring(4, 4);
  EXPECT_EQ(decode_png(tiny.data(), tiny.size(), &img, &e), TP_ERR_PARSE);
}

}  // namespace
}  // namespace tp::sim
