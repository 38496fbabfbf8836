// Pictures of episodes: a navigation episode on a map built from exploration (`topoplan demo`)
// and a simulator episode (`topoplan sim`). BGR cv::Mat, north up, as viz/draw.h.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "sim/env.h"
#include "sim/nav_episode.h"
#include "viz/draw.h"

namespace tp::viz {

// A navigation episode: the top-down map, the map's graph (edge opacity = E, target red), the
// first plan (magenta; a hop on no true edge of the map's nodes crossed in red), the trajectory
// (orange), start (green) and final pose (black), under a caption naming the planner and the
// outcome in words (success, or why it failed: step limit, stuck, no path, loop, stopped short),
// SPL, steps and lengths, over a key (legend_band: scale bar, every colour). At least 520 pixels
// wide. With `frames` (nullable) also the animation: every max(3, steps / 100 + 1)-th step with
// the trajectory so far and the current point-goal (teal), each beside the robot's first-person
// RGB-D view, ending on the picture itself beside the last view.
cv::Mat draw_nav_episode(const sim::NavWorld& world, const sim::BuiltMap& map, const sim::NavEpisode& episode,
                         const sim::NavEpisodeResult& result, const sim::NavRecording& recording,
                         const std::string& planner, std::vector<cv::Mat>* frames = nullptr);

// A simulator episode on the top-down map: cells seen (exploration), the trajectory, the start
// (orange) and the robot at its pose (green), the goal (goal tasks) drawn last.
cv::Mat draw_sim_episode(const MapView& view, const sim::Env& env, const std::vector<sim::Pose2>& path,
                         const sim::Pose2& start);
// A video frame: the same map with the goal under the robot and no start, beside the current
// observation (RGB over depth).
cv::Mat draw_sim_frame(const MapView& view, const sim::Env& env, const std::vector<sim::Pose2>& path);
// A topological graph along a path: a node every 8th pose (at most 32), edges where the 2D ray
// tracer sees line of sight (E*), opacity falling with length (1 - d / 5 m, at least 0.15);
// the last node marked as the target.
cv::Mat draw_sight_graph(const MapView& view, const std::vector<sim::Pose2>& path);
// `count` views from `pose` at evenly spaced headings (from its own), rendered with the robot's
// camera at width x height: RGB over depth, upscaled to about 256 pixels.
Status draw_heading_views(const sim::World& world, const sim::RobotSpec& robot, int width, int height,
                          const sim::Pose2& pose, int count, cv::Mat* out, ErrorDetail* detail);

}  // namespace tp::viz
