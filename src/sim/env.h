// Episodes and environments. One Env = one world + one robot + one episode at a time; every
// random choice comes from the env's seed, so (seed, actions) replays exactly.
//
// Tasks (the paper's sections 3-4 and its hyper-parameter table):
//  - point-goal: goal sampled with geodesic distance in [goal_min, goal_max] (5 m) from the start;
//    reward = decrease of geodesic distance - 0.01 per step, +10 when STOP is called within
//    success_radius (0.2 m, geodesic); the episode ends on STOP or after max_steps (500);
//  - image-goal: as point-goal, the goal given as RGB-D views rendered at the goal position
//    (image_goal_views views at evenly spaced headings from a random one); with a goal encoder
//    (EnvConfig::goal_encoder) the policy reads the first one through it (sim/image_goal_encoder.h);
//  - exploration: +0.1 for each cell first seen (free, within 3 m, in the field of view,
//    reached by a 2D ray); STOP is a no-op; the episode ends after max_steps.
// A new world is generated every `episodes_per_world` episodes (0: keep the first world).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sim/apartment.h"
#include "sim/ground_truth.h"
#include "sim/image_goal_encoder.h"
#include "sim/renderer.h"
#include "sim/robot.h"
#include "sim/world.h"
#include "topoplan/core/worker_pool.h"

namespace tp::sim {

enum class Task : int { kPointGoal = 0, kImageGoal = 1, kExploration = 2 };
// point-goal, image-goal, exploration (the command lines' --task names)
const char* task_name(Task task);
bool parse_task(const std::string& name, Task* task);

struct EnvConfig {
  Task task = Task::kPointGoal;
  ApartmentParams apartment;
  std::string floorplan;        // a .png or .txt floor plan; empty: generated apartments
  float floorplan_m_per_px = 0.05f;
  RobotSpec robot;
  ActuationNoise noise;
  int max_steps = 500;
  float success_radius = 0.2f;
  float goal_min_geodesic = 1.0f, goal_max_geodesic = 5.0f;
  float slack_reward = -0.01f, success_reward = 10.0f;
  float coverage_reward = 0.1f, coverage_range = 3.0f;
  int image_goal_views = 1;
  // image-goal only (nullable): the policy reads its view (4 channels) and the goal vector of
  // sim/image_goal_encoder.h through this encoder, not the goal view's pixels (8 channels)
  std::shared_ptr<const GoalEncoderFile> goal_encoder;
  int episodes_per_world = 4;   // generating an apartment costs ~5 ms: amortise over episodes
  bool render = true;           // false: ground truth only (no observations)
};

Status validate(const EnvConfig& c, ErrorDetail* detail);

// The channels of Env::pack_policy_observation: 8 for the image-goal task without a goal encoder
// (the view and the goal view, RGB-D each), else 4. The policy's goal input size for the task
// (Env::pack_goal): 3 for the point-goal task, 3K + 1 for the image-goal task with a goal
// encoder of K features, 0 otherwise.
int observation_channels(const EnvConfig& c);
int task_goal_dim(const EnvConfig& c);

struct StepResult {
  float reward = 0.0f;
  bool done = false, success = false, collided = false;
};

// SPL of one episode (success weighted by path length, the paper's metric): l / max(l, p) on
// success, else 0, with l the geodesic shortest path length and p the length driven. The one
// definition, for the environments and the navigation episodes (sim/nav_episode.h).
float spl(bool success, float shortest, float travelled);

struct EpisodeStats {
  int steps = 0;
  bool success = false;
  float spl = 0.0f;
  float start_geodesic = 0.0f, final_geodesic = 0.0f, path_length = 0.0f;
  int cells_seen = 0, collisions = 0;  // cells_seen: the exploration task's, the first view's included
  float total_reward = 0.0f;
};

class Env {
 public:
  // Loads or generates the first world and starts the first episode.
  Status init(const EnvConfig& config, uint64_t seed, ErrorDetail* detail);
  // Starts the next episode (a new world when due).
  Status reset(ErrorDetail* detail = nullptr);
  StepResult step(Action a);
  // Puts the env where episode `episode` stands after `actions` (count of them), by starting
  // that episode and stepping them again: (seed, episode, actions) replays exactly, so a trainer's
  // checkpoint restores its environments mid-episode. TP_ERR_INVALID_ARGUMENT when the actions
  // end the episode before the last one (nothing to restore then).
  Status replay(int64_t episode, const Action* actions, int count, ErrorDetail* detail = nullptr);
  // Moves the robot (scripted agents, tests); false and no change when the pose is not free.
  bool set_pose(const Pose2& p);

  // Observation of the current pose (valid until the next step/reset).
  const uint8_t* rgb() const { return renderer_.rgb(); }
  const float* depth() const { return renderer_.depth(); }
  int width() const { return renderer_.width(); }
  int height() const { return renderer_.height(); }
  // Goal relative to the robot: distance (m) and bearing (rad, counter-clockwise), Habitat's
  // point-goal sensor.
  void goal_polar(float* rho, float* phi) const;
  // The policy's goal input, task_goal_dim(config()) floats: for the point-goal task
  // {rho, cos phi, sin phi} from goal_polar; for the image-goal task with a goal encoder the
  // features of the goal view and of the current view (ImageGoalEncoder::pack).
  void pack_goal(float* goal) const;
  // What a policy reads at this step, CHW floats (tp::pack_rgbd_observation's layout): the
  // rendered RGB-D (4 channels) and, for the image-goal task without a goal encoder, the first
  // goal view's RGB-D after it (4 more): observation_channels(config()) x height() x width(). The one packing of the
  // trainer's rollouts, the evaluations and the navigation's image-goal row.
  void pack_policy_observation(float* out) const;
  // Image-goal views (image_goal_views of them).
  const uint8_t* goal_rgb(int view) const { return goal_rgb_.data() + size_t(view) * frame_rgb_bytes(); }
  const float* goal_depth(int view) const { return goal_depth_.data() + size_t(view) * frame_pixels(); }

  const World& world() const { return world_; }
  const EnvConfig& config() const { return cfg_; }
  const Pose2& pose() const { return pose_; }
  const Pose2& goal() const { return goal_; }
  const DistanceField& geodesic() const { return field_; }
  const std::vector<uint8_t>& blocked() const { return blocked_; }
  const Coverage& coverage() const { return coverage_; }
  const EpisodeStats& stats() const { return stats_; }
  bool done() const { return done_; }
  int64_t episode() const { return episode_; }
  Renderer& renderer() { return renderer_; }
  float geodesic_to_goal() const { return field_.at(pose_.x, pose_.y); }

 private:
  size_t frame_pixels() const { return size_t(renderer_.width()) * size_t(renderer_.height()); }
  size_t frame_rgb_bytes() const { return frame_pixels() * 3; }
  Status load_world(uint64_t world_seed, ErrorDetail* detail);
  void observe();

  EnvConfig cfg_;
  uint64_t seed_ = 0;
  int64_t episode_ = -1;
  int64_t world_index_ = -1;
  World world_;
  std::vector<uint8_t> blocked_;
  std::vector<int> free_cells_;
  std::vector<int> candidates_;
  DistanceField field_;
  GeodesicSolver solver_;
  Coverage coverage_;
  Renderer renderer_;
  Rng rng_;
  Pose2 pose_, goal_;
  EpisodeStats stats_;
  bool done_ = true;
  std::vector<uint8_t> goal_rgb_;
  std::vector<float> goal_depth_;
  ImageGoalEncoder goal_encoder_;  // ready() with EnvConfig::goal_encoder
  std::vector<float> encoder_obs_;
};

// B environments stepped together on the project's worker pool (the caller's thread works too),
// with auto-reset: an env whose episode ended is reset at once, its StepResult keeps done = true
// and its observation is the new episode's first. Env k is seeded with seed + k.
class BatchEnv {
 public:
  Status init(const EnvConfig& config, int num_envs, int num_threads, uint64_t seed, ErrorDetail* detail);
  void step(const Action* actions, StepResult* results);
  int size() const { return int(envs_.size()); }
  Env& env(int k) { return envs_[size_t(k)]; }
  // Episodes finished since the last call.
  std::vector<EpisodeStats> take_finished();

 private:
  void run_slice(int worker);
  std::vector<Env> envs_;
  WorkerPool pool_;
  int nthreads_ = 1;
  const Action* actions_ = nullptr;
  StepResult* results_ = nullptr;
  std::vector<std::vector<EpisodeStats>> finished_;  // per env
};

}  // namespace tp::sim
