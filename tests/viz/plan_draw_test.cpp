// Pictures of planning on one graph (src/viz/plan_draw.cpp): the walks, their outcomes, and what
// the picture shows where.
#include "viz/plan_draw.h"

#include <gtest/gtest.h>

#include <vector>

namespace tp::viz {
namespace {

TEST(FollowNextHops, ReachesDeadEndsAndLoops) {
  // 0 -> 1 -> 2 (target); 3 -> 4 -> 3 loops; 5 has no next hop
  const int next[6] = {1, 2, 2, 4, 3, -1};
  EXPECT_EQ(follow_next_hops(next, 6, 0, 2), (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(walk_outcome(follow_next_hops(next, 6, 0, 2), 2), "reached in 2 hops");
  EXPECT_EQ(follow_next_hops(next, 6, 3, 2), (std::vector<int>{3, 4, 3}));
  EXPECT_EQ(walk_outcome(follow_next_hops(next, 6, 3, 2), 2), "loops after 2 hops");
  EXPECT_EQ(follow_next_hops(next, 6, 5, 2), (std::vector<int>{5}));
  EXPECT_EQ(walk_outcome(follow_next_hops(next, 6, 5, 2), 2), "dead end after 0 hops");
  EXPECT_EQ(walk_outcome(follow_next_hops(next, 6, 1, 2), 2), "reached in 1 hop");
  // a source outside the graph walks nowhere
  EXPECT_EQ(follow_next_hops(next, 6, 9, 2), (std::vector<int>{9}));
}

// three nodes on a line, 0 - 1 true, 1 - 2 true; the planner's hop 0 -> 2 is on no true edge
TEST(PlanPicture, MarksAHopOnNoTrueEdgeAndDrawsEachPathInItsColour) {
  const float pos[6] = {0, 0, 2, 0, 4, 0};
  const float e[9] = {0, 0.9f, 0.6f, 0.9f, 0, 0.9f, 0.6f, 0.9f, 0};
  const float gt[9] = {0, 1, 0, 1, 0, 1, 0, 1, 0};
  PlanPicture p;
  p.n = 3;
  p.positions = pos;
  p.probabilities = e;
  p.ground_truth = gt;
  p.source = 0;
  p.target = 2;
  p.title = "test";
  const cv::Scalar green{0, 200, 0}, magenta{200, 0, 200};
  p.paths = {{"true", {0, 1, 2}, "reached in 2 hops", green}, {"planner", {0, 2}, "reached in 1 hop", magenta}};
  // the map part: each path's colour and the cross of the hop 0 -> 2
  auto count = [](const cv::Mat& img, cv::Scalar c) {
    int k = 0;
    for (int y = 0; y < img.rows; ++y)
      for (int x = 0; x < img.cols; ++x) {
        const cv::Vec3b v = img.at<cv::Vec3b>(y, x);
        k += v[0] == c[0] && v[1] == c[1] && v[2] == c[2];
      }
    return k;
  };
  float scale = 0;
  const cv::Mat map = draw_plan_map(p, 640, &scale);
  EXPECT_EQ(map.cols, 640);
  EXPECT_NEAR(scale, (640 - 2 * 36) / 4.0f, 1e-3);  // 4 m wide
  EXPECT_GT(count(map, green), 100);
  EXPECT_GT(count(map, magenta), 100);
  const cv::Scalar red{0, 0, 255};
  EXPECT_GT(count(map, red), 10);
  // without the untrue hop there is no cross
  p.paths.pop_back();
  EXPECT_EQ(count(draw_plan_map(p, 640), red), 0);
  // the picture: the map over a key as wide
  const cv::Mat picture = draw_plan_picture(p, 640);
  EXPECT_EQ(picture.cols, 640);
  EXPECT_GT(picture.rows, map.rows + 40);
  EXPECT_GT(count(picture, red), 10);  // the key's cross
}

}  // namespace
}  // namespace tp::viz
