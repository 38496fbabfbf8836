// PNG line plots (src/viz/plot.cpp): the picture, and writes that fail leave nothing behind.
#include "viz/plot.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "common/temp_files.h"

namespace tp::viz {
namespace {

namespace fs = std::filesystem;

std::string fresh_dir(const std::string& name) { return test::fresh_dir("plot", name); }

bool only_file_is(const std::string& dir, const std::string& name) {
  int count = 0;
  for (const auto& e : fs::directory_iterator(dir)) count += e.path().filename() == name ? 1 : 100;
  return count == 1;
}

std::vector<PlotSeries> two_series() {
  PlotSeries a{"train loss", {1, 2, 3, 4}, {2.0, 1.5, 1.2, 1.1}, {}, {}};
  PlotSeries b{"val Acc", {1, 2, 3, 4}, {0.2, 0.4, 0.5, 0.55}, {0.1, 0.3, 0.4, 0.5}, {0.3, 0.5, 0.6, 0.6}};
  return {a, b};
}

TEST(Plot, WritesAPngOfTheRequestedSizeAndNothingElse) {
  const std::string dir = fresh_dir("ok");
  const std::string path = dir + "/curves.png";
  ErrorDetail d;
  ASSERT_EQ(plot_lines(path, "title", "epoch", two_series(), &d, 640, 400), TP_OK) << d.text;
  const cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 640);
  EXPECT_EQ(img.rows, 400);
  EXPECT_TRUE(only_file_is(dir, "curves.png"));
  // same series, same bytes
  const std::string again = dir + "/again.png";
  ASSERT_EQ(plot_lines(again, "title", "epoch", two_series(), &d, 640, 400), TP_OK);
  std::ifstream x(path, std::ios::binary), y(again, std::ios::binary);
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(x), {}), std::string(std::istreambuf_iterator<char>(y), {}));
}

// A legend too wide for the title's row goes in rows under it: the title's row right of the
// title stays white, and the first entry's colour shows under the title.
TEST(Plot, AWideLegendWrapsUnderTheTitleInsteadOfCoveringIt) {
  const std::string dir = fresh_dir("legend");
  std::vector<PlotSeries> many;
  for (int k = 0; k < 8; ++k)
    many.push_back({"a rather long series label " + std::to_string(k), {0, 1}, {0.1 * k, 0.1 * k + 0.05}, {}, {}});
  many.push_back({"one point", {0.5}, {0.3}, {0.25}, {0.35}});
  ErrorDetail d;
  ASSERT_EQ(plot_lines(dir + "/wide.png", "t", "x", many, &d, 640, 400), TP_OK) << d.text;
  const cv::Mat img = cv::imread(dir + "/wide.png", cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  auto coloured = [&](int row, int from, int to) {
    int n = 0;
    for (int x = from; x < to; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(row, x);
      n += !(p[0] == p[1] && p[1] == p[2]);  // not white, grey or black
    }
    return n;
  };
  EXPECT_EQ(coloured(21, 120, 640), 0);  // nothing beside the title
  EXPECT_GT(coloured(45, 70, 94), 10);   // the first entry's line sample under it
  // a legend that fits stays on the title's row
  ASSERT_EQ(plot_lines(dir + "/narrow.png", "t", "x", two_series(), &d, 640, 400), TP_OK) << d.text;
  const cv::Mat narrow = cv::imread(dir + "/narrow.png", cv::IMREAD_COLOR);
  int beside = 0;
  for (int x = 120; x < 640; ++x) {
    const cv::Vec3b p = narrow.at<cv::Vec3b>(21, x);
    beside += !(p[0] == p[1] && p[1] == p[2]);
  }
  EXPECT_GT(beside, 10);
}

// Ticks are round: multiples of one step of 1, 2 or 5 times a power of ten, inside the range,
// at most 6 of them and at least 2 here; whole numbers on an integer axis (epochs 1..3 give 1, 2,
// 3, not 1.4 and 1.8); labels with the decimals the step needs.
TEST(Plot, AxisTicksAreRoundValuesInsideTheRange) {
  struct Case {
    double lo, hi;
    bool integers;
    std::vector<double> expect;
  };
  const Case cases[] = {
      {0.0, 0.344, false, {0.0, 0.1, 0.2, 0.3}},
      {1.0, 3.0, true, {1.0, 2.0, 3.0}},
      {1.0, 3.0, false, {1.0, 1.5, 2.0, 2.5, 3.0}},
      {0.0, 1878.0, true, {0.0, 500.0, 1000.0, 1500.0}},
      {-0.37, 0.52, false, {-0.2, 0.0, 0.2, 0.4}},
      {0.9521, 0.9637, false, {0.954, 0.956, 0.958, 0.96, 0.962}},
  };
  for (const Case& c : cases) {
    const std::vector<double> t = axis_ticks(c.lo, c.hi, c.integers);
    ASSERT_EQ(t.size(), c.expect.size()) << c.lo << " " << c.hi;
    for (std::size_t k = 0; k < t.size(); ++k) EXPECT_NEAR(t[k], c.expect[k], 1e-12) << c.lo << " " << c.hi << " " << k;
  }
  // a sweep of ranges: the rules hold everywhere
  for (double lo = -3.7; lo < 5; lo += 0.61)
    for (double span : {1e-3, 0.07, 0.5, 1.0, 3.3, 47.0, 12345.0}) {
      const std::vector<double> t = axis_ticks(lo, lo + span, false);
      ASSERT_GE(t.size(), 2u) << lo << " " << span;
      ASSERT_LE(t.size(), 6u) << lo << " " << span;
      const double step = t[1] - t[0];
      const double mant = step / std::pow(10.0, std::floor(std::log10(step) + 1e-9));
      EXPECT_TRUE(std::fabs(mant - 1) < 1e-6 || std::fabs(mant - 2) < 1e-6 || std::fabs(mant - 5) < 1e-6) << step;
      for (double v : t) {
        EXPECT_GE(v, lo - 1e-9 * span);
        EXPECT_LE(v, lo + span + 1e-9 * span);
        EXPECT_NEAR(v / step, std::round(v / step), 1e-6);
      }
    }
  EXPECT_TRUE(axis_ticks(1.0, 1.0, false).empty());
  EXPECT_TRUE(axis_ticks(0.0, NAN, false).empty());
  EXPECT_EQ(tick_label(0.30000000000000004, 0.1), "0.3");
  EXPECT_EQ(tick_label(0.25, 0.05), "0.25");
  EXPECT_EQ(tick_label(1500.0, 500.0), "1500");
  EXPECT_EQ(tick_label(-1e-17, 0.1), "0.0");
  EXPECT_EQ(tick_label(0.956, 0.002), "0.956");
}

TEST(Plot, NoDataIsRefusedAndWritesNothing) {
  const std::string dir = fresh_dir("empty");
  ErrorDetail d;
  EXPECT_EQ(plot_lines(dir + "/e.png", "t", "x", {}, &d), TP_ERR_INVALID_ARGUMENT);
  PlotSeries nan{"nan", {1}, {std::nan("")}, {}, {}};
  EXPECT_EQ(plot_lines(dir + "/e.png", "t", "x", {nan}, &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(Plot, FailedWriteKeepsTheOldPictureAndLeavesNoTemporary) {
  const std::string dir = fresh_dir("fails");
  // the target is a directory
  fs::create_directories(dir + "/sub.png/inside");
  ErrorDetail d;
  EXPECT_EQ(plot_lines(dir + "/sub.png", "t", "x", two_series(), &d), TP_ERR_IO);
  EXPECT_TRUE(fs::is_directory(dir + "/sub.png/inside"));
  EXPECT_TRUE(only_file_is(dir, "sub.png"));
  // the directory is missing
  EXPECT_EQ(plot_lines(dir + "/missing/p.png", "t", "x", two_series(), &d), TP_ERR_IO);
  EXPECT_NE(std::strstr(d.text, "missing/p.png"), nullptr) << d.text;
  EXPECT_TRUE(only_file_is(dir, "sub.png"));
}

}  // namespace
}  // namespace tp::viz
