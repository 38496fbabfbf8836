#include "sim/env.h"

#include <algorithm>
#include <cmath>

#include "sim/floorplan.h"
#include "topoplan/models/observation.h"

namespace tp::sim {

namespace {
constexpr float kPi = 3.14159265358979f;
uint64_t mix(uint64_t a, uint64_t b) {
  uint64_t z = a ^ (b + 0x9E3779B97F4A7C15ull + (a << 6) + (a >> 2));
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
}  // namespace

const char* task_name(Task task) {
  switch (task) {
    case Task::kPointGoal: return "point-goal";
    case Task::kImageGoal: return "image-goal";
    case Task::kExploration: return "exploration";
  }
  return "?";
}

bool parse_task(const std::string& name, Task* task) {
  for (Task t : {Task::kPointGoal, Task::kImageGoal, Task::kExploration})
    if (name == task_name(t)) {
      *task = t;
      return true;
    }
  return false;
}

float spl(bool success, float shortest, float travelled) {
  return success ? shortest / std::max(shortest, travelled) : 0.0f;
}

Status validate(const EnvConfig& c, ErrorDetail* detail) {
  if (c.floorplan.empty()) TP_RETURN_IF_ERROR(validate(c.apartment, detail));
  if (c.max_steps < 1) return fail(detail, TP_ERR_INVALID_ARGUMENT, "env: max_steps %d < 1", c.max_steps);
  if (!(c.success_radius > 0.0f)) return fail(detail, TP_ERR_INVALID_ARGUMENT, "env: success_radius must be > 0");
  if (!(c.goal_min_geodesic >= 0.0f && c.goal_max_geodesic > c.goal_min_geodesic))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "env: need 0 <= goal_min_geodesic < goal_max_geodesic");
  if (c.image_goal_views < 1 || c.image_goal_views > 16)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "env: image_goal_views %d outside 1..16", c.image_goal_views);
  if (!(c.coverage_range > 0.0f)) return fail(detail, TP_ERR_INVALID_ARGUMENT, "env: coverage_range must be > 0");
  if (!(c.coverage_reward > 0.0f && std::isfinite(c.coverage_reward)))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "env: coverage_reward must be finite and > 0");
  if (c.episodes_per_world < 0) return fail(detail, TP_ERR_INVALID_ARGUMENT, "env: episodes_per_world < 0");
  if (!(c.robot.radius > 0.0f && c.robot.forward_step > 0.0f && c.robot.turn_deg > 0.0f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "env: robot radius, forward step and turn must be > 0");
  if (c.goal_encoder != nullptr && c.task != Task::kImageGoal)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "env: a goal encoder is for the image-goal task, not %s", task_name(c.task));
  if (c.goal_encoder != nullptr && c.goal_encoder->model == nullptr)
    return fail(detail, TP_ERR_NULL_ARGUMENT, "env: the goal encoder holds no model");
  return TP_OK;
}

Status Env::load_world(uint64_t world_seed, ErrorDetail* detail) {
  World w;
  if (cfg_.floorplan.empty()) {
    TP_RETURN_IF_ERROR(generate_apartment(cfg_.apartment, world_seed, &w, detail));
  } else {
    TP_RETURN_IF_ERROR(load_floorplan(cfg_.floorplan, cfg_.floorplan_m_per_px, world_seed, &w, detail));
  }
  std::vector<uint8_t> blocked;
  inflate(w.grid, cfg_.robot.radius, &blocked);
  std::vector<int> free_cells;
  for (size_t k = 0; k < blocked.size(); ++k)
    if (!blocked[k]) free_cells.push_back(int(k));
  if (free_cells.empty())
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "env: no cell of the world fits a robot of radius %g m", double(cfg_.robot.radius));
  world_ = std::move(w);
  blocked_ = std::move(blocked);
  free_cells_ = std::move(free_cells);
  solver_.init(world_.grid, blocked_);
  return TP_OK;
}

int observation_channels(const EnvConfig& c) { return c.task == Task::kImageGoal && !c.goal_encoder ? 8 : 4; }
int task_goal_dim(const EnvConfig& c) {
  if (c.task == Task::kPointGoal) return 3;
  if (c.task == Task::kImageGoal && c.goal_encoder) return image_goal_feature_dim(c.goal_encoder->model->config());
  return 0;
}

void Env::pack_policy_observation(float* out) const {
  renderer_.pack_observation(out);
  if (cfg_.task == Task::kImageGoal && !goal_encoder_.ready())
    pack_rgbd_observation(goal_rgb(0), goal_depth(0), width(), height(), out + std::size_t(4) * frame_pixels());
}

Status Env::init(const EnvConfig& config, uint64_t seed, ErrorDetail* detail) {
  TP_RETURN_IF_ERROR(validate(config, detail));
  CameraSpec cam;
  cam.width = config.robot.image_width;
  cam.height = config.robot.image_height;
  cam.hfov_deg = config.robot.hfov_deg;
  cam.height_m = config.robot.camera_height;
  cam.pitch_down = config.robot.camera_pitch_down;
  TP_RETURN_IF_ERROR(renderer_.configure(cam, detail));
  cfg_ = config;
  seed_ = seed;
  episode_ = -1;
  world_index_ = -1;
  goal_rgb_.assign(size_t(cfg_.image_goal_views) * frame_rgb_bytes(), 0);
  goal_depth_.assign(size_t(cfg_.image_goal_views) * frame_pixels(), 0.0f);
  goal_encoder_ = ImageGoalEncoder();
  encoder_obs_.clear();
  if (cfg_.goal_encoder != nullptr) {
    if (cam.width != cam.height)
      return fail(detail, TP_ERR_UNSUPPORTED, "env: a goal encoder reads square views, not %d x %d", cam.width, cam.height);
    TP_RETURN_IF_ERROR(goal_encoder_.init(cfg_.goal_encoder, cam.width, detail));
    encoder_obs_.assign(size_t(4) * frame_pixels(), 0.0f);
  }
  return reset(detail);
}

Status Env::reset(ErrorDetail* detail) {
  const int64_t ep = episode_ + 1;
  const int64_t widx = cfg_.episodes_per_world > 0 ? ep / cfg_.episodes_per_world : 0;
  if (widx != world_index_) {
    TP_RETURN_IF_ERROR(load_world(mix(seed_, uint64_t(widx)), detail));
    world_index_ = widx;
  }
  episode_ = ep;
  rng_.reseed(mix(seed_ ^ 0x5EED5EED5EEDull, uint64_t(ep)));
  const Grid& g = world_.grid;
  auto cell_pose = [&](int k) {
    Pose2 p;
    p.x = g.center_x(k % g.width);
    p.y = g.center_y(k / g.width);
    p.yaw = rng_.uniform(-kPi, kPi);
    return p;
  };
  stats_ = EpisodeStats{};
  if (cfg_.task == Task::kExploration) {
    pose_ = cell_pose(free_cells_[rng_.below(uint32_t(free_cells_.size()))]);
    goal_ = pose_;
    field_.dist.clear();
    coverage_.reset(g);
    coverage_.observe(g, pose_.x, pose_.y, pose_.yaw, cfg_.robot.hfov_deg * kPi / 180.0f, cfg_.coverage_range);
  } else {
    // goal anywhere free, start among the cells at the right geodesic distance from it
    bool found = false;
    std::vector<int>& cand = candidates_;  // kept between episodes: no allocation per reset
    for (int attempt = 0; attempt < 50 && !found; ++attempt) {
      goal_ = cell_pose(free_cells_[rng_.below(uint32_t(free_cells_.size()))]);
      solver_.solve(goal_.x, goal_.y, &field_);
      cand.clear();
      for (int k : free_cells_) {
        const float d = field_.dist[size_t(k)];
        if (d >= cfg_.goal_min_geodesic && d <= cfg_.goal_max_geodesic) cand.push_back(k);
      }
      found = !cand.empty();
    }
    if (!found)
      return fail(detail, TP_ERR_NO_PATH, "env: no start within [%g, %g] m geodesic of a goal in this world",
                  double(cfg_.goal_min_geodesic), double(cfg_.goal_max_geodesic));
    pose_ = cell_pose(cand[rng_.below(uint32_t(cand.size()))]);
    stats_.start_geodesic = field_.at(pose_.x, pose_.y);
    stats_.final_geodesic = stats_.start_geodesic;
    if (cfg_.task == Task::kImageGoal && cfg_.render) {
      for (int v = 0; v < cfg_.image_goal_views; ++v) {
        const float yaw = goal_.yaw + 2.0f * kPi * float(v) / float(cfg_.image_goal_views);
        renderer_.render(world_, goal_.x, goal_.y, yaw);
        std::copy(renderer_.rgb(), renderer_.rgb() + frame_rgb_bytes(), goal_rgb_.begin() + long(size_t(v) * frame_rgb_bytes()));
        std::copy(renderer_.depth(), renderer_.depth() + frame_pixels(), goal_depth_.begin() + long(size_t(v) * frame_pixels()));
      }
      if (goal_encoder_.ready()) {
        pack_rgbd_observation(goal_rgb(0), goal_depth(0), width(), height(), encoder_obs_.data());
        goal_encoder_.set_goal(encoder_obs_.data());  // a failure leaves zero features
      }
    }
  }
  done_ = false;
  observe();
  return TP_OK;
}

Status Env::replay(int64_t episode, const Action* actions, int count, ErrorDetail* detail) {
  if (episode < 0 || count < 0 || (count > 0 && actions == nullptr))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "env replay: episode %lld, %d actions", (long long)episode, count);
  episode_ = episode - 1;
  TP_RETURN_IF_ERROR(reset(detail));
  for (int k = 0; k < count; ++k) {
    if (step(actions[k]).done && k + 1 < count)
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "env replay: episode %lld ended at action %d of %d", (long long)episode,
                  k + 1, count);
  }
  return TP_OK;
}

void Env::observe() {
  if (!cfg_.render) return;
  renderer_.render(world_, pose_.x, pose_.y, pose_.yaw);
  if (goal_encoder_.ready()) {
    renderer_.pack_observation(encoder_obs_.data());
    goal_encoder_.set_view(encoder_obs_.data());  // a failure leaves zero features
  }
}

bool Env::set_pose(const Pose2& p) {
  if (!pose_free(world_.grid, blocked_, p.x, p.y) || !std::isfinite(p.yaw)) return false;
  pose_ = p;
  observe();
  return true;
}

void Env::goal_polar(float* rho, float* phi) const {
  const float dx = goal_.x - pose_.x, dy = goal_.y - pose_.y;
  *rho = std::sqrt(dx * dx + dy * dy);
  float a = std::atan2(dy, dx) - pose_.yaw;
  while (a > kPi) a -= 2.0f * kPi;
  while (a <= -kPi) a += 2.0f * kPi;
  *phi = a;
}

void Env::pack_goal(float* goal) const {
  if (goal_encoder_.ready()) {
    goal_encoder_.pack(goal);
    return;
  }
  float rho = 0, phi = 0;
  goal_polar(&rho, &phi);
  goal[0] = rho;
  goal[1] = std::cos(phi);
  goal[2] = std::sin(phi);
}

StepResult Env::step(Action a) {
  StepResult r;
  if (done_) {
    r.done = true;
    return r;
  }
  const Grid& g = world_.grid;
  const bool goal_task = cfg_.task != Task::kExploration;
  const float before = goal_task ? field_.at(pose_.x, pose_.y) : 0.0f;
  const MoveResult m = apply_action(g, blocked_, cfg_.robot, cfg_.noise, &rng_, a, &pose_);
  r.collided = m.collided;
  stats_.collisions += m.collided ? 1 : 0;
  stats_.path_length += m.distance;
  ++stats_.steps;
  if (goal_task) {
    const float after = field_.at(pose_.x, pose_.y);
    stats_.final_geodesic = after;
    if (std::isfinite(before) && std::isfinite(after)) r.reward += before - after;
    r.reward += cfg_.slack_reward;
    if (a == Action::Stop) {
      r.done = true;
      r.success = after <= cfg_.success_radius;
      if (r.success) r.reward += cfg_.success_reward;
    }
  } else {
    const int added = coverage_.observe(g, pose_.x, pose_.y, pose_.yaw, cfg_.robot.hfov_deg * kPi / 180.0f, cfg_.coverage_range);
    r.reward += cfg_.coverage_reward * float(added);
  }
  if (stats_.steps >= cfg_.max_steps) r.done = true;
  stats_.total_reward += r.reward;
  stats_.cells_seen = goal_task ? 0 : coverage_.seen_count();
  if (r.done) {
    stats_.success = r.success;
    stats_.spl = spl(r.success, stats_.start_geodesic, stats_.path_length);
    done_ = true;
  }
  observe();
  return r;
}

// ---- batched environments -------------------------------------------------------------------

Status BatchEnv::init(const EnvConfig& config, int num_envs, int num_threads, uint64_t seed, ErrorDetail* detail) {
  if (num_envs < 1 || num_envs > 4096) return fail(detail, TP_ERR_INVALID_ARGUMENT, "batch: num_envs %d outside 1..4096", num_envs);
  if (num_threads < 1 || num_threads > 256) return fail(detail, TP_ERR_INVALID_ARGUMENT, "batch: num_threads %d outside 1..256", num_threads);
  if (!envs_.empty()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "batch: already initialised");
  std::vector<Env> envs(static_cast<size_t>(num_envs));
  for (int k = 0; k < num_envs; ++k) TP_RETURN_IF_ERROR(envs[size_t(k)].init(config, seed + uint64_t(k), detail));
  envs_ = std::move(envs);
  finished_.assign(size_t(num_envs), {});
  for (auto& f : finished_) f.reserve(64);
  nthreads_ = std::min(num_threads, num_envs);
  if (!pool_.start(nthreads_)) {
    envs_.clear();
    return fail(detail, TP_ERR_OUT_OF_MEMORY, "batch: could not start %d worker threads", nthreads_ - 1);
  }
  return TP_OK;
}

void BatchEnv::run_slice(int worker) {
  const int n = int(envs_.size());
  const int lo = n * worker / nthreads_, hi = n * (worker + 1) / nthreads_;
  for (int k = lo; k < hi; ++k) {
    Env& e = envs_[size_t(k)];
    results_[k] = e.step(actions_[k]);
    if (results_[k].done) {
      finished_[size_t(k)].push_back(e.stats());
      e.reset();
    }
  }
}

void BatchEnv::step(const Action* actions, StepResult* results) {
  actions_ = actions;
  results_ = results;
  pool_.run([](void* self, int worker) { static_cast<BatchEnv*>(self)->run_slice(worker); }, this);
}

std::vector<EpisodeStats> BatchEnv::take_finished() {
  std::vector<EpisodeStats> out;
  for (auto& f : finished_) {
    out.insert(out.end(), f.begin(), f.end());
    f.clear();
  }
  return out;
}

}  // namespace tp::sim
