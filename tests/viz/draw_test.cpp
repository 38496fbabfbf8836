#include "viz/draw.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "sim/apartment.h"
#include "sim/renderer.h"

namespace tp::viz {
namespace {

sim::World small_world() {
  sim::World w;
  sim::ApartmentParams p;
  p.min_size = p.max_size = 6.0f;
  EXPECT_EQ(sim::generate_apartment(p, 2, &w, nullptr), TP_OK);
  return w;
}

TEST(Viz, TopDownMapHasWallsAndNorthUp) {
  const sim::World w = small_world();
  MapView v{&w, 20};
  cv::Mat img = draw_topdown(v);
  EXPECT_EQ(img.cols, int(std::lround(w.grid.width * 0.1 * 20)));
  EXPECT_EQ(img.rows, int(std::lround(w.grid.height * 0.1 * 20)));
  // the border is wall (dark); the interior near the middle of room 0 is light unless furnished
  EXPECT_LT(img.at<cv::Vec3b>(0, 0)[0], 50);
  const cv::Point2f top = v.to_pixel(0.0f, float(w.grid.height) * 0.1f);
  EXPECT_NEAR(top.y, 0.0f, 1e-4f);  // the northern edge is row 0
}

TEST(Viz, EdgeOpacityFollowsProbability) {
  const sim::World w = small_world();
  MapView v{&w, 20};
  cv::Mat base(200, 200, CV_8UC3, cv::Scalar(255, 255, 255));
  sim::World dummy = w;
  // two horizontal edges at different heights in a white image
  std::vector<float> xy = {0.5f, 4.0f, 2.5f, 4.0f, 0.5f, 2.0f, 2.5f, 2.0f};
  std::vector<float> prob(16, 0.0f);
  prob[0 * 4 + 1] = 1.0f;   // strong
  prob[2 * 4 + 3] = 0.25f;  // weak
  cv::Mat img = base.clone();
  draw_graph(img, v, xy, prob, 0.05f);
  const cv::Point2f a = v.to_pixel(1.5f, 4.0f), b = v.to_pixel(1.5f, 2.0f);
  const int strong = 255 - img.at<cv::Vec3b>(int(a.y), int(a.x))[1];
  const int weak = 255 - img.at<cv::Vec3b>(int(b.y), int(b.x))[1];
  EXPECT_GT(strong, 2 * weak);
  EXPECT_GT(weak, 10);
}

TEST(Viz, StripsVideosAndGif) {
  const sim::World w = small_world();
  sim::Renderer r;
  ASSERT_EQ(r.configure(sim::CameraSpec{}, nullptr), TP_OK);
  r.render(w, w.rooms[0].x0 + 0.5f * (w.rooms[0].x1 - w.rooms[0].x0), w.rooms[0].y0 + 0.5f * (w.rooms[0].y1 - w.rooms[0].y0), 0.0f);
  std::vector<const uint8_t*> rgb{r.rgb(), r.rgb()};
  std::vector<const float*> depth{r.depth(), r.depth()};
  cv::Mat strip = observation_strip(rgb, depth, 64, 64, 5.0f, 2);
  EXPECT_EQ(strip.rows, 256);
  EXPECT_EQ(strip.cols, 2 * 128 + 2);
  // RGB -> BGR swap
  const cv::Mat bgr = rgb_to_bgr(r.rgb(), 64, 64);
  EXPECT_EQ(bgr.at<cv::Vec3b>(10, 10)[2], r.rgb()[(10 * 64 + 10) * 3]);
  std::vector<cv::Mat> frames(5, strip);
  const std::string gif = std::string(::testing::TempDir()) + "roll.gif";
  ErrorDetail e;
  ASSERT_EQ(write_video(gif, frames, 10.0, &e), TP_OK) << e.text;
  std::ifstream in(gif, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 1000u);
  EXPECT_EQ(bytes.substr(0, 6), "GIF89a");
  EXPECT_EQ(bytes.back(), ';');
  // OpenCV decodes our GIF (first frame)
  cv::Mat back = cv::imread(gif);
  if (!back.empty()) {
    EXPECT_EQ(back.cols, strip.cols);
    EXPECT_EQ(back.rows, strip.rows);
    EXPECT_LT(cv::norm(back, strip, cv::NORM_L1) / double(strip.total() * 3), 40.0);
  }
  const std::string avi = std::string(::testing::TempDir()) + "roll.avi";
  EXPECT_EQ(write_video(avi, frames, 10.0, &e), TP_OK) << e.text;
  EXPECT_EQ(write_video(gif, {}, 10.0, &e), TP_ERR_INVALID_ARGUMENT);
  std::vector<cv::Mat> mixed{strip, cv::Mat(10, 10, CV_8UC3)};
  EXPECT_EQ(write_video(gif, mixed, 10.0, &e), TP_ERR_SIZE_MISMATCH);
  EXPECT_EQ(write_image("/nonexistent/dir/x.png", strip, &e), TP_ERR_IO);
}

}  // namespace
}  // namespace tp::viz
