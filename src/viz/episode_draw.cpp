#include "viz/episode_draw.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "sim/ground_truth.h"

namespace tp::viz {

namespace {

constexpr float kPi = 3.14159265358979f;
const cv::Scalar kPlanColour{200, 0, 200}, kTrajectoryColour{0, 140, 255}, kPointGoalColour{150, 150, 0};
const cv::Scalar kStartColour{0, 160, 0}, kTargetColour{0, 0, 230}, kEndColour{0, 0, 0};

// the plan's hops; a hop on no true edge (E* of the map's nodes) crossed in red
void draw_plan(cv::Mat& img, const MapView& v, const sim::BuiltMap& m, const std::vector<int>& path) {
  const TopoMap& map = *m.noisy;
  for (std::size_t k = 1; k < path.size(); ++k) {
    const NodePose &a = map.pose(path[k - 1]), &b = map.pose(path[k]);
    cv::line(img, v.to_pixel(a.x, a.y), v.to_pixel(b.x, b.y), kPlanColour, 3, cv::LINE_AA);
  }
  for (std::size_t k = 1; k < path.size(); ++k) {
    if (m.truth != nullptr && m.truth->probability(path[k - 1], path[k]) >= 0.5f) continue;
    const NodePose &a = map.pose(path[k - 1]), &b = map.pose(path[k]);
    draw_untrue_mark(img, (v.to_pixel(a.x, a.y) + v.to_pixel(b.x, b.y)) * 0.5f);
  }
}

// `text` broken at spaces into lines at most `width` pixels wide in `font` at `scale` (a word
// wider than that gets a line of its own).
std::vector<std::string> wrap_text(const std::string& text, int width, double scale) {
  std::vector<std::string> lines;
  std::string line;
  std::size_t at = 0;
  while (at < text.size()) {
    std::size_t end = text.find(' ', at);
    if (end == std::string::npos) end = text.size();
    const std::string word = text.substr(at, end - at);
    const std::string longer = line.empty() ? word : line + " " + word;
    int base = 0;
    if (!line.empty() && cv::getTextSize(longer, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base).width > width) {
      lines.push_back(line);
      line = word;
    } else {
      line = longer;
    }
    at = end + 1;
  }
  if (!line.empty()) lines.push_back(line);
  return lines;
}

// Two texts in a white band above the map (the map keeps its size and scale), each wrapped to
// the picture's width.
cv::Mat caption(const cv::Mat& img, const std::string& line1, const std::string& line2) {
  const std::vector<std::string> a = wrap_text(line1, img.cols - 8, 0.36), b = wrap_text(line2, img.cols - 8, 0.34);
  const int rows = int(a.size() + b.size());
  cv::Mat out;
  cv::copyMakeBorder(img, out, std::max(40, 18 * rows + 4), 0, 0, 0, cv::BORDER_CONSTANT, cv::Scalar(255, 255, 255));
  int y = 15;
  for (const std::string& l : a) {
    cv::putText(out, l, {4, y}, cv::FONT_HERSHEY_SIMPLEX, 0.36, {0, 0, 0}, 1, cv::LINE_AA);
    y += 18;
  }
  for (const std::string& l : b) {
    cv::putText(out, l, {4, y}, cv::FONT_HERSHEY_SIMPLEX, 0.34, {60, 60, 60}, 1, cv::LINE_AA);
    y += 18;
  }
  return out;
}

// what became of the episode, in words: success, or why it failed
std::string outcome_text(const sim::NavEpisodeResult& r, const sim::NavRecording& rec) {
  if (r.success) return "success";
  switch (r.outcome) {
    case NavOutcome::MaxSteps: {
      // barely moved over the last 50 actions: pressed against something
      const std::size_t n = rec.trajectory.size();
      if (n > 50) {
        const sim::Pose2 &a = rec.trajectory[n - 51], &b = rec.trajectory[n - 1];
        if (std::hypot(a.x - b.x, a.y - b.y) < 0.3f) return "FAILED: stuck (moved < 0.3 m in its last 50 steps), step limit";
      }
      return "FAILED: step limit reached";
    }
    case NavOutcome::NoPath: return "FAILED: no path to the target on the map";
    case NavOutcome::Stuck: return "FAILED: the plan loops in place";
    case NavOutcome::Arrived: return "FAILED: stopped outside the success radius";
    default: return std::string("FAILED: ") + nav_outcome_name(r.outcome);
  }
}

// RGB over depth seen from `pose` with the robot's camera, upscaled to about `rows` pixels
cv::Mat first_person_view(sim::Renderer& renderer, const sim::NavWorld& w, const sim::Pose2& pose, int rows) {
  renderer.render(w.world, pose.x, pose.y, pose.yaw);
  const int width = renderer.width(), height = renderer.height();
  const int scale = std::max(1, rows / (2 * height));
  return observation_strip({renderer.rgb()}, {renderer.depth()}, width, height, 5.0f, scale);
}

}  // namespace

cv::Mat draw_nav_episode(const sim::NavWorld& w, const sim::BuiltMap& m, const sim::NavEpisode& ep,
                         const sim::NavEpisodeResult& r, const sim::NavRecording& rec, const std::string& planner,
                         std::vector<cv::Mat>* frames) {
  MapView v;
  v.world = &w.world;
  // at least 520 pixels wide, so the caption fits over narrow apartments
  const float width_m = float(w.world.grid.width) * w.world.grid.resolution;
  v.px_per_m = std::max(40, int(std::ceil(520.0f / std::max(width_m, 1.0f))));
  // the map with the graph: the background of the picture and of every frame
  const TopoMap& map = *m.noisy;
  const int n = map.size();
  std::vector<float> xy, probs(std::size_t(n) * n);
  for (int i = 0; i < n; ++i) {
    xy.push_back(map.pose(i).x);
    xy.push_back(map.pose(i).y);
    for (int j = 0; j < n; ++j) probs[std::size_t(i) * n + j] = i == j ? 0.0f : map.probability(i, j);
  }
  cv::Mat base = draw_topdown(v);
  draw_graph(base, v, xy, probs, 0.05f, {ep.target});
  const NodePose& t = map.pose(ep.target);
  const std::string line1 = planner + ": " + outcome_text(r, rec);
  char line2[200];
  std::snprintf(line2, sizeof line2, "SPL %.2f, %d steps; drove %.1f m, shortest path %.1f m; ended %.1f m (geodesic) from the target",
                double(r.spl), r.steps, double(r.path_length), double(r.geodesic), double(r.final_geodesic));
  using S = LegendItem::Symbol;
  const cv::Mat key = legend_band(base.cols, float(v.px_per_m),
                                  {{S::FaintLine, kGraphEdgeColour, "map edge (opacity = probability)"},
                                   {S::Line, kPlanColour, "first plan"},
                                   {S::Cross, {}, "plan hop on no true edge"},
                                   {S::Line, kTrajectoryColour, "trajectory"},
                                   {S::Dot, kStartColour, "start"},
                                   {S::Ring, kTargetColour, "target"},
                                   {S::Dot, kEndColour, "robot at the end"},
                                   {S::Swatch, kLowObstacleColour, "low obstacle (seen over)"},
                                   {S::Swatch, kTallObstacleColour, "tall obstacle"},
                                   {S::Swatch, kWallColour, "wall"}});
  cv::Mat img = base.clone();
  draw_plan(img, v, m, rec.planned);
  draw_trajectory(img, v, rec.trajectory, kTrajectoryColour);
  draw_robot(img, v, ep.start, w.robot.radius, kStartColour);
  draw_goal(img, v, t.x, t.y, kTargetColour);
  draw_robot(img, v, rec.trajectory.back(), w.robot.radius, kEndColour);
  img = with_legend(caption(img, line1, line2), key);
  if (frames == nullptr) return img;
  // the animation: the trajectory so far, the point-goal and the robot, beside what it sees
  sim::Renderer renderer;
  sim::CameraSpec cam;
  cam.width = w.robot.image_width;
  cam.height = w.robot.image_height;
  cam.hfov_deg = w.robot.hfov_deg;
  cam.height_m = w.robot.camera_height;
  cam.pitch_down = w.robot.camera_pitch_down;
  const bool views = renderer.configure(cam, nullptr) == TP_OK;
  auto with_view = [&](const cv::Mat& f, const sim::Pose2& p) {
    return views ? hconcat_padded({f, first_person_view(renderer, w, p, f.rows / 2)}) : f;
  };
  const std::size_t steps = rec.trajectory.size();
  const std::size_t every = std::max<std::size_t>(3, steps / 100 + 1);
  for (std::size_t k = 0; k < steps; k += every) {
    cv::Mat f = base.clone();
    draw_plan(f, v, m, rec.planned);
    std::vector<sim::Pose2> sofar(rec.trajectory.begin(), rec.trajectory.begin() + std::ptrdiff_t(k + 1));
    draw_trajectory(f, v, sofar, kTrajectoryColour);
    const sim::Pose2& p = rec.trajectory[k];
    if (k < rec.waypoints.size() && rec.waypoints[k] >= 0) {
      const NodePose& wp = map.pose(rec.waypoints[k]);
      cv::line(f, v.to_pixel(p.x, p.y), v.to_pixel(wp.x, wp.y), kPointGoalColour, 2, cv::LINE_AA);
      cv::circle(f, v.to_pixel(wp.x, wp.y), 8, kPointGoalColour, 2, cv::LINE_AA);
    }
    draw_goal(f, v, t.x, t.y, kTargetColour);
    draw_robot(f, v, p, w.robot.radius, kEndColour);
    char text[96];
    std::snprintf(text, sizeof text, "%s: step %zu (teal: the point-goal it drives to)", planner.c_str(), k);
    frames->push_back(with_view(with_legend(caption(f, text, ""), key), p));
  }
  frames->push_back(with_view(img, rec.trajectory.back()));
  // one size for every frame (a video's): captions that wrap to more lines make taller frames,
  // padded here with white below and to the right
  int rows = 0, cols = 0;
  for (const cv::Mat& f : *frames) rows = std::max(rows, f.rows), cols = std::max(cols, f.cols);
  for (cv::Mat& f : *frames)
    if (f.rows != rows || f.cols != cols)
      cv::copyMakeBorder(f, f, 0, rows - f.rows, 0, cols - f.cols, cv::BORDER_CONSTANT, cv::Scalar(255, 255, 255));
  return img;
}

namespace {

// the top-down map with the cells seen (exploration) and the trajectory
cv::Mat sim_background(const MapView& view, const sim::Env& env, const std::vector<sim::Pose2>& path) {
  cv::Mat map = draw_topdown(view);
  if (env.config().task == sim::Task::kExploration) draw_seen(map, view, env.coverage().seen());
  draw_trajectory(map, view, path);
  return map;
}

}  // namespace

cv::Mat draw_sim_episode(const MapView& view, const sim::Env& env, const std::vector<sim::Pose2>& path,
                         const sim::Pose2& start) {
  cv::Mat map = sim_background(view, env, path);
  draw_robot(map, view, start, env.config().robot.radius, {0, 200, 255});
  draw_robot(map, view, env.pose(), env.config().robot.radius);
  // the goal over the final pose: a success shows where it stopped against the goal
  if (env.config().task != sim::Task::kExploration) draw_goal(map, view, env.goal().x, env.goal().y);
  return map;
}

cv::Mat draw_sim_frame(const MapView& view, const sim::Env& env, const std::vector<sim::Pose2>& path) {
  cv::Mat map = sim_background(view, env, path);
  if (env.config().task != sim::Task::kExploration) draw_goal(map, view, env.goal().x, env.goal().y);
  draw_robot(map, view, env.pose(), env.config().robot.radius);
  std::vector<const uint8_t*> rp{env.rgb()};
  std::vector<const float*> dp{env.depth()};
  const int scale = std::max(1, (map.rows / 2) / env.height());
  return hconcat_padded({map, observation_strip(rp, dp, env.width(), env.height(), 5.0f, scale)});
}

cv::Mat draw_sight_graph(const MapView& view, const std::vector<sim::Pose2>& path) {
  const sim::Grid& g = view.world->grid;
  std::vector<float> nodes;
  for (std::size_t k = 0; k < path.size() && nodes.size() < 64; k += 8) {
    nodes.push_back(path[k].x);
    nodes.push_back(path[k].y);
  }
  const std::size_t nn = nodes.size() / 2;
  std::vector<float> prob(nn * nn, 0.0f);
  for (std::size_t p = 0; p < nn; ++p)
    for (std::size_t q = 0; q < nn; ++q) {
      const float d = std::hypot(nodes[2 * p] - nodes[2 * q], nodes[2 * p + 1] - nodes[2 * q + 1]);
      if (p != q && sim::line_of_sight(g, nodes[2 * p], nodes[2 * p + 1], nodes[2 * q], nodes[2 * q + 1]))
        prob[p * nn + q] = std::max(0.15f, 1.0f - d / 5.0f);
    }
  cv::Mat img = draw_topdown(view);
  draw_graph(img, view, nodes, prob, 0.05f, {int(nn) - 1});
  return img;
}

Status draw_heading_views(const sim::World& world, const sim::RobotSpec& robot, int width, int height,
                          const sim::Pose2& pose, int count, cv::Mat* out, ErrorDetail* detail) {
  if (count < 1) return fail(detail, TP_ERR_INVALID_ARGUMENT, "views: count %d < 1", count);
  sim::Renderer r;
  sim::CameraSpec cam;
  cam.width = width;
  cam.height = height;
  cam.hfov_deg = robot.hfov_deg;
  cam.height_m = robot.camera_height;
  cam.pitch_down = robot.camera_pitch_down;
  TP_RETURN_IF_ERROR(r.configure(cam, detail));
  std::vector<std::vector<uint8_t>> rgbs;
  std::vector<std::vector<float>> depths;
  std::vector<const uint8_t*> rp;
  std::vector<const float*> dp;
  for (int k = 0; k < count; ++k) {
    r.render(world, pose.x, pose.y, pose.yaw + float(k) * 2.0f * kPi / float(count));
    rgbs.emplace_back(r.rgb(), r.rgb() + std::size_t(width) * height * 3);
    depths.emplace_back(r.depth(), r.depth() + std::size_t(width) * height);
  }
  for (int k = 0; k < count; ++k) {
    rp.push_back(rgbs[std::size_t(k)].data());
    dp.push_back(depths[std::size_t(k)].data());
  }
  const int scale = std::max(1, 256 / std::max(width, height));
  *out = observation_strip(rp, dp, width, height, 5.0f, scale);
  return TP_OK;
}

}  // namespace tp::viz
