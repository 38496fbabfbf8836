#include "viz/episode_draw.h"

#include <gtest/gtest.h>

#include <algorithm>

namespace tp::viz {
namespace {

TEST(EpisodeDraw, NavigationEpisodePictureAndFrames) {
  sim::NavWorld w;
  ASSERT_EQ(sim::make_nav_world(sim::WorldSource(), 2, sim::RobotSpec(), &w, nullptr), TP_OK);
  sim::FrontierExplorer ex(w);
  sim::MapBuildOptions o;
  o.capacity = 16;
  o.steps = 300;
  sim::BuiltMap m;
  ASSERT_EQ(sim::build_map(w, ex, o, 2, nullptr, &m, nullptr), TP_OK);
  sim::EpisodeSampling s;
  s.count = 1;
  const std::vector<sim::NavEpisode> eps = sim::sample_nav_episodes(w, m, s, 2);
  ASSERT_EQ(eps.size(), 1u);
  std::vector<sim::NavRun> runs;
  ASSERT_EQ(sim::nav_runs("oracle", false, nullptr, &runs, nullptr), TP_OK);
  sim::NavEpisodeResult r;
  sim::NavRecording rec;
  ASSERT_EQ(sim::run_nav_episode(w, m, eps[0], runs[0], sim::NavRunOptions(), sim::NavAgent(), 1, &r, &rec, nullptr), TP_OK);
  std::vector<cv::Mat> frames;
  const cv::Mat img = draw_nav_episode(w, m, eps[0], r, rec, "oracle", &frames);
  EXPECT_GE(img.cols, 520);  // the caption fits
  ASSERT_FALSE(frames.empty());
  const std::size_t steps = rec.trajectory.size(), every = std::max<std::size_t>(3, steps / 100 + 1);
  EXPECT_EQ(frames.size(), (steps + every - 1) / every + 1);  // every 3rd step or sparser, then the picture
  // every frame as large: the map (as the picture) beside the first-person view
  for (const cv::Mat& f : frames) EXPECT_EQ(f.size(), frames.back().size());
  EXPECT_GT(frames.back().cols, img.cols + 64);
  EXPECT_EQ(cv::norm(frames.back()(cv::Rect(0, 0, img.cols, img.rows)), img, cv::NORM_INF), 0.0);
  // without frames, the same picture
  EXPECT_EQ(cv::norm(draw_nav_episode(w, m, eps[0], r, rec, "oracle"), img, cv::NORM_INF), 0.0);
}

TEST(EpisodeDraw, SimulatorEpisodePictures) {
  sim::EnvConfig c;
  sim::Env env;
  ASSERT_EQ(env.init(c, 4, nullptr), TP_OK);
  const MapView view{&env.world(), 40};
  std::vector<sim::Pose2> path{env.pose()};
  for (int k = 0; k < 10; ++k) {
    env.step(Action::Forward);
    path.push_back(env.pose());
  }
  const cv::Mat map = draw_sim_episode(view, env, path, path.front());
  const cv::Mat frame = draw_sim_frame(view, env, path);
  EXPECT_EQ(map.size(), draw_topdown(view).size());
  EXPECT_GT(frame.cols, map.cols);  // the observation beside the map
  EXPECT_EQ(draw_sight_graph(view, path).size(), map.size());
  cv::Mat views;
  ASSERT_EQ(draw_heading_views(env.world(), c.robot, 64, 64, env.pose(), 8, &views, nullptr), TP_OK);
  EXPECT_EQ(views.cols, 8 * 256 + 7 * 2);  // upscaled to 256 pixels, 2 pixels apart
  EXPECT_EQ(views.rows, 2 * 256);          // RGB over depth
  ErrorDetail e;
  EXPECT_EQ(draw_heading_views(env.world(), c.robot, 64, 64, env.pose(), 0, &views, &e), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(draw_heading_views(env.world(), c.robot, 0, 64, env.pose(), 8, &views, &e), TP_ERR_INVALID_ARGUMENT);
}

}  // namespace
}  // namespace tp::viz
