// Pictures of the simulator (OpenCV; offline only): top-down maps with the robot, its
// trajectory, the goal and a topological graph (edge opacity = probability, as in the paper's
// figures), observation strips (RGB over colour-mapped depth) and rollout videos.
// Images are BGR cv::Mat; the map has north (+y) up.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "sim/robot.h"
#include "sim/world.h"
#include "topoplan/core/error.h"

namespace tp::viz {

struct MapView {
  const sim::World* world = nullptr;
  int px_per_m = 40;
  cv::Point2f to_pixel(float x, float y) const;
};

// Grid as an image: free cells light and tinted per room, walls black, low obstacles blue-gray,
// tall ones dark red (the colours below, BGR, for legends).
cv::Mat draw_topdown(const MapView& view);
inline const cv::Scalar kWallColour{20, 20, 20}, kLowObstacleColour{190, 150, 120}, kTallObstacleColour{40, 40, 150};
// draw_graph's edge colour (BGR; opacity = probability)
inline const cv::Scalar kGraphEdgeColour{160, 60, 20};
void draw_trajectory(cv::Mat& img, const MapView& view, const std::vector<sim::Pose2>& path,
                     const cv::Scalar& colour = {255, 120, 0});
void draw_robot(cv::Mat& img, const MapView& view, const sim::Pose2& pose, float radius,
                const cv::Scalar& colour = {0, 160, 0});
void draw_goal(cv::Mat& img, const MapView& view, float x, float y, const cv::Scalar& colour = {0, 0, 230});
// Cells marked seen (coverage) tinted green.
void draw_seen(cv::Mat& img, const MapView& view, const std::vector<uint8_t>& seen);

// A line blended into `img` at `opacity` in [0, 1] (so that an edge's opacity can be its
// probability); only the pixels around the line are touched.
void blend_line(cv::Mat& img, cv::Point2f a, cv::Point2f b, const cv::Scalar& colour, int thickness, double opacity);

// A topological graph: nodes (x, y) and an n x n row-major matrix of edge probabilities;
// an edge is drawn with opacity = its probability (edges below `min_prob` are skipped).
// `targets` (optional) marks nodes drawn as targets.
void draw_graph(cv::Mat& img, const MapView& view, const std::vector<float>& node_xy,
                const std::vector<float>& edge_prob, float min_prob = 0.05f,
                const std::vector<int>& targets = {});

// One column per observation: RGB on top, depth (0..max_depth m, turbo-like colours) below,
// each upscaled by `scale` with nearest neighbour.
cv::Mat observation_strip(const std::vector<const uint8_t*>& rgb, const std::vector<const float*>& depth,
                          int width, int height, float max_depth = 5.0f, int scale = 2);
cv::Mat rgb_to_bgr(const uint8_t* rgb, int width, int height);
cv::Mat depth_to_bgr(const float* depth, int width, int height, float max_depth);

// Frames to a video: .avi (Motion-JPEG, OpenCV's built-in writer) or .gif (an own minimal
// encoder, 6x6x6 colour cube + gray ramp). All frames must share one size.
Status write_video(const std::string& path, const std::vector<cv::Mat>& frames, double fps, ErrorDetail* detail);
Status write_image(const std::string& path, const cv::Mat& img, ErrorDetail* detail);

// A key below a picture: a scale bar of 1, 2, 5 or 10 m (the one closest to 100 pixels at
// px_per_m; none for px_per_m <= 0), then the items flowing left to right in rows of `width`
// pixels, each a symbol and its text. Shared by every picture with a legend.
struct LegendItem {
  enum class Symbol { Line, Arrow, FaintLine, Dot, Ring, Swatch, Cross };
  Symbol symbol = Symbol::Line;
  cv::Scalar colour;
  std::string text;
};
cv::Mat legend_band(int width, float px_per_m, const std::vector<LegendItem>& items);
// Stacks `picture` over `band` (the band's width is the picture's).
cv::Mat with_legend(const cv::Mat& picture, const cv::Mat& band);
// A red cross (a plan's hop on no true edge) centred at `at`.
void draw_untrue_mark(cv::Mat& img, cv::Point2f at);
constexpr int kUntrueMarkColour[3] = {0, 0, 255};  // BGR

// Side by side (padded to the tallest).
cv::Mat hconcat_padded(const std::vector<cv::Mat>& parts, int gap = 4);
// A grid of pictures: each scaled to `tile_width` pixels wide (aspect kept), each row side by side
// (hconcat_padded), rows stacked and padded to the widest, on white; empty cells stay white.
cv::Mat tile_grid(const std::vector<std::vector<cv::Mat>>& rows, int tile_width, int gap = 6);

}  // namespace tp::viz
