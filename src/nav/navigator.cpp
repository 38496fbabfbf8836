// Hierarchical navigator (paper section 3) and its local controllers.
#include "topoplan/nav/navigator.h"

#include <cmath>
#include <cstring>

namespace tp {
namespace {

constexpr float kPi = 3.14159265358979f;
// A controller that STOPs at once on every fresh waypoint this many times in one step means the
// plan keeps the robot in place (a self-loop or a two-node cycle around the robot).
constexpr int kMaxReplansPerStep = 4;
// the stream of the navigator's seed that seeds its local controller (LocalController::seed)
constexpr uint64_t kControllerStream = 0xC0A7ull;

float wrap_angle(float a) {
  a = std::fmod(a + kPi, 2.0f * kPi);
  if (a < 0) a += 2.0f * kPi;
  return a - kPi;
}

bool pose_finite(const NodePose& p) {
  return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.heading);
}

}  // namespace

// ---- controllers -------------------------------------------------------------------------------

void point_goal_vector(const NodePose& pose, float goal_x, float goal_y, float out[3]) {
  const float dx = goal_x - pose.x, dy = goal_y - pose.y;
  const float dist = std::sqrt(dx * dx + dy * dy);
  // bearing of the goal seen from the robot, counter-clockwise from its heading
  const float bearing = dist > 0 ? wrap_angle(std::atan2(dy, dx) - pose.heading) : 0.0f;
  out[0] = dist;
  out[1] = std::cos(bearing);
  out[2] = std::sin(bearing);
}

Status PursuitController::act(const NodePose& pose, float goal_x, float goal_y, const float*, Action* action,
                              ErrorDetail* detail) {
  if (action == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "null action");
  if (!pose_finite(pose) || !std::isfinite(goal_x) || !std::isfinite(goal_y))
    return fail(detail, TP_ERR_NOT_FINITE, "pursuit: pose or goal is not finite");
  float g[3];
  point_goal_vector(pose, goal_x, goal_y, g);
  if (g[0] <= options_.stop_radius) {
    *action = Action::Stop;
    return TP_OK;
  }
  const float bearing = std::atan2(g[2], g[1]);
  // half a turn step (plus rounding slack) is the best alignment turns can reach
  const float tolerance = 0.5f * options_.turn_deg * kPi / 180.0f + 1e-3f;
  if (bearing > tolerance)
    *action = Action::TurnLeft;
  else if (bearing < -tolerance)
    *action = Action::TurnRight;
  else
    *action = Action::Forward;
  return TP_OK;
}

PolicyController::PolicyController(const Policy& policy, GemmBackend backend)
    : policy_(&policy),
      gemm_(backend),
      hidden_(std::size_t(policy.config().hidden), 0.0f),
      fresh_hidden_(std::size_t(policy.config().hidden), 0.0f) {}

Status PolicyController::create(const Policy& policy, GemmBackend backend, std::unique_ptr<PolicyController>* out,
                                ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "null output");
  if (policy.config().goal_dim != 3)
    return fail(detail, TP_ERR_INVALID_ARGUMENT,
                "a point-goal controller needs a policy with goal_dim 3, this one has %d", policy.config().goal_dim);
  std::unique_ptr<PolicyController> c(new PolicyController(policy, backend));
  const std::size_t bytes = policy.workspace_bytes();
  c->memory_ = allocate_aligned(bytes);
  if (!c->memory_) return fail(detail, TP_ERR_OUT_OF_MEMORY, "policy workspace of %zu bytes", bytes);
  c->arena_ = Arena(c->memory_.get(), bytes);
  *out = std::move(c);
  return TP_OK;
}

void PolicyController::reset() {
  std::fill(hidden_.begin(), hidden_.end(), 0.0f);
  last_ = PolicyOutput{};
  has_goal_ = false;
}

Status PolicyController::act(const NodePose& pose, float goal_x, float goal_y, const float* observation,
                             Action* action, ErrorDetail* detail) {
  if (action == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "null action");
  if (observation == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "the policy controller needs an observation");
  if (!pose_finite(pose) || !std::isfinite(goal_x) || !std::isfinite(goal_y))
    return fail(detail, TP_ERR_NOT_FINITE, "policy controller: pose or goal is not finite");
  // a moved goal starts from a zero state, kept aside until the step succeeds (a failed call
  // changes nothing)
  const bool fresh = fresh_per_goal_ && has_goal_ && (goal_x != goal_x_ || goal_y != goal_y_);
  if (fresh) std::fill(fresh_hidden_.begin(), fresh_hidden_.end(), 0.0f);
  float goal[3];
  point_goal_vector(pose, goal_x, goal_y, goal);
  PolicyOutput o;
  arena_.reset();
  TP_RETURN_IF_ERROR(policy_->step(observation, goal, fresh ? fresh_hidden_.data() : hidden_.data(), arena_, gemm_, &o, detail));
  if (fresh) hidden_.swap(fresh_hidden_);  // no allocation: the two buffers trade places
  last_ = o;
  has_goal_ = true;
  goal_x_ = goal_x;
  goal_y_ = goal_y;
  *action = controller_action(o, goal, stop_gate_, sample_, sample_ ? rng_.uniform_double() : 0.0);
  return TP_OK;
}

bool PolicyController::set_stop_gate(float metres) {
  if (!(metres >= 0.0f) || !std::isfinite(metres)) return false;
  stop_gate_ = metres;
  return true;
}

// ---- names -------------------------------------------------------------------------------------

const char* nav_outcome_name(NavOutcome outcome) {
  switch (outcome) {
    case NavOutcome::Running: return "running";
    case NavOutcome::Arrived: return "arrived";
    case NavOutcome::MaxSteps: return "max-steps";
    case NavOutcome::NoPath: return "no-path";
    case NavOutcome::Stuck: return "stuck";
  }
  return "unknown";
}

// ---- navigator ---------------------------------------------------------------------------------

Navigator::Navigator(const TopoMap& map, const NavigatorOptions& options)
    : map_(&map), options_(options), rng_(options.seed) {}

Status Navigator::check_options(ErrorDetail* detail) const {
  const NavigatorOptions& o = options_;
  TP_RETURN_IF_ERROR(o.plan.validate(detail));
  if (o.replan_steps < 1) return fail(detail, TP_ERR_INVALID_ARGUMENT, "replan_steps (m) must be >= 1");
  if (!(std::isfinite(o.success_radius) && o.success_radius >= 0.0f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "success_radius must be finite and >= 0");
  if (o.max_steps < 1) return fail(detail, TP_ERR_INVALID_ARGUMENT, "max_steps must be >= 1");
  if (o.max_target_views < 1) return fail(detail, TP_ERR_INVALID_ARGUMENT, "max_target_views must be >= 1");
  if (!(std::isfinite(o.arrival_radius) && o.arrival_radius >= 0.0f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "arrival_radius must be finite and >= 0");
  return TP_OK;
}

Status Navigator::create(const TopoMap& map, const NavigatorOptions& options, const PlannerGnn* planner,
                         PlannerState* planner_state, std::unique_ptr<Navigator>* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "null output");
  std::unique_ptr<Navigator> nav(new Navigator(map, options));
  TP_RETURN_IF_ERROR(nav->check_options(detail));
  const bool neural = options.plan.planner == PlannerKind::Neural;
  if (neural) {
    if (planner == nullptr || planner_state == nullptr)
      return fail(detail, TP_ERR_NULL_ARGUMENT, "the neural planner needs a model and a planner state");
    const PlannerConfig& c = planner->config();
    if (c.use_visual && map.feature_dim() != c.K)
      return fail(detail, TP_ERR_SIZE_MISMATCH, "the planner needs %d-float features, the map stores %d", c.K,
                  map.feature_dim());
    if (map.capacity() > c.N)
      return fail(detail, TP_ERR_CAPACITY, "the map holds up to %d nodes, the planner takes at most %d",
                  map.capacity(), c.N);
  }
  TP_RETURN_IF_ERROR(Planner::create(map.capacity(), neural ? planner : nullptr, neural ? planner_state : nullptr,
                                     &nav->planner_, detail));
  nav->target_features_.assign(std::size_t(options.max_target_views) * std::size_t(map.feature_dim()), 0.0f);
  *out = std::move(nav);
  return TP_OK;
}

Status Navigator::start(LocalController& controller) {
  controller_ = &controller;
  controller.reset();
  controller.seed(Rng(options_.seed).split(kControllerStream).next_u64());
  rng_.reseed(options_.seed);
  active_ = true;
  done_ = false;
  steps_ = 0;
  inner_steps_ = 0;
  replans_ = 0;
  current_ = kNoNode;
  waypoint_ = kNoNode;
  decision_ = PlanDecision();
  return TP_OK;
}

Status Navigator::begin(int target, LocalController& controller, ErrorDetail* detail) {
  if (map_->size() == 0) return fail(detail, TP_ERR_EMPTY_MAP, "the map has no node to navigate to");
  if (target < 0 || target >= map_->size())
    return fail(detail, TP_ERR_OUT_OF_RANGE, "target node %d is not a node of the map (size %d)", target, map_->size());
  target_ = target;
  target_by_features_ = false;
  return start(controller);
}

Status Navigator::begin_features(const float* targets, int count, LocalController& controller, ErrorDetail* detail) {
  if (targets == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "null target features");
  if (count < 1) return fail(detail, TP_ERR_INVALID_ARGUMENT, "target count %d < 1", count);
  if (count > options_.max_target_views)
    return fail(detail, TP_ERR_CAPACITY, "%d target views, the navigator holds at most %d (max_target_views)", count,
                options_.max_target_views);
  int node = kNoNode;
  TP_RETURN_IF_ERROR(map_->find_target(targets, count, &node, nullptr, detail));
  std::memcpy(target_features_.data(), targets, sizeof(float) * std::size_t(count) * map_->feature_dim());
  target_count_ = count;
  target_by_features_ = true;
  target_version_ = map_->version();
  target_ = node;
  return start(controller);
}

Status Navigator::resolve_target(ErrorDetail* detail) {
  if (target_by_features_ && target_version_ != map_->version()) {
    int node = kNoNode;
    TP_RETURN_IF_ERROR(map_->find_target(target_features_.data(), target_count_, &node, nullptr, detail));
    target_ = node;
    target_version_ = map_->version();
  }
  if (target_ < 0 || target_ >= map_->size())
    return fail(detail, TP_ERR_OUT_OF_RANGE, "target node %d is no longer a node of the map (size %d)", target_,
                map_->size());
  return TP_OK;
}

Status Navigator::ensure_plan(ErrorDetail* detail) {
  PlanKey key;
  key.version = map_->version();
  key.cacheable = true;  // the navigator plans on one map for its whole life
  return planner_->plan(map_view(*map_, options_.plan.use_ground_truth), key, target_, options_.plan, detail);
}

bool Navigator::plan_current() const {
  return planner_->has_plan() && planner_->target() == target_ && planner_->size() == map_->size();
}

Status Navigator::replan(int from, NavStep* out, ErrorDetail* detail) {
  TP_RETURN_IF_ERROR(ensure_plan(detail));
  current_ = from;
  planned_version_ = map_->version();
  decision_ = planner_->decision(from, &rng_);
  waypoint_ = decision_.next;
  inner_steps_ = 0;
  ++replans_;
  out->replanned = true;
  if (controller_ != nullptr) controller_->new_goal();
  return TP_OK;
}

Status Navigator::step(const NodePose& pose, const float* observation, NavStep* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "null step output");
  if (!active_) return fail(detail, TP_ERR_INVALID_ARGUMENT, "no episode: call begin() first");
  if (done_) return fail(detail, TP_ERR_INVALID_ARGUMENT, "the episode has ended: call begin() again");
  if (!pose_finite(pose)) return fail(detail, TP_ERR_NOT_FINITE, "the estimated pose is not finite");
  if (map_->size() == 0) return fail(detail, TP_ERR_EMPTY_MAP, "the map is empty");
  TP_RETURN_IF_ERROR(resolve_target(detail));

  NavStep s;
  s.target_node = target_;
  auto finish = [&](NavOutcome outcome) {
    s.action = Action::Stop;
    s.done = true;
    s.outcome = outcome;
    s.current_node = current_;
    s.next_node = waypoint_;
    s.loop = decision_.loop;
    s.fallback_used = decision_.fallback_used;
    done_ = true;
    if (outcome == NavOutcome::Arrived) ++steps_;  // the STOP is an action
    *out = s;
    return TP_OK;
  };
  if (steps_ >= options_.max_steps) return finish(NavOutcome::MaxSteps);

  // arrival judged on the estimated pose
  const NodePose& t = map_->pose(target_);
  const float dtx = pose.x - t.x, dty = pose.y - t.y;
  if (std::sqrt(dtx * dtx + dty * dty) <= options_.success_radius) return finish(NavOutcome::Arrived);

  // outer loop: plan from the nearest node when there is no waypoint yet, after m inner steps,
  // or when the map changed under the waypoint (its slot may hold another place now)
  int nearest = kNoNode;
  TP_RETURN_IF_ERROR(localize(pose, &nearest, detail));
  const bool stale = !plan_current() || planned_version_ != map_->version() || waypoint_ < 0 ||
                     waypoint_ >= map_->size();
  if (stale) {
    TP_RETURN_IF_ERROR(replan(nearest, &s, detail));
  } else if (inner_steps_ >= options_.replan_steps) {
    const int was_current = current_, was_waypoint = waypoint_;
    TP_RETURN_IF_ERROR(replan(nearest, &s, detail));
    // keep going toward an unreached waypoint, or when the new plan sends the robot back
    if (options_.keep_waypoint && was_waypoint != kNoNode && was_waypoint != was_current &&
        (nearest == was_waypoint || waypoint_ == kNoNode || (nearest != was_current && waypoint_ == was_current))) {
      current_ = was_current;
      waypoint_ = was_waypoint;
    }
  }

  for (int attempt = 0;; ++attempt) {
    if (waypoint_ == kNoNode) return finish(NavOutcome::NoPath);
    const NodePose& w = map_->pose(waypoint_);
    s.goal_x = w.x;
    s.goal_y = w.y;
    Action a = Action::Stop;
    TP_RETURN_IF_ERROR(controller_->act(pose, w.x, w.y, observation, &a, detail));
    if (a != Action::Stop) {
      s.action = a;
      break;
    }
    // the controller says it reached the waypoint: at the target that ends the episode
    const float wdx = pose.x - w.x, wdy = pose.y - w.y;
    const bool at_waypoint = std::sqrt(wdx * wdx + wdy * wdy) <= options_.arrival_radius;
    if (waypoint_ == target_ && at_waypoint) return finish(NavOutcome::Arrived);
    if (attempt + 1 >= kMaxReplansPerStep) return finish(NavOutcome::Stuck);
    // re-plan from the nearest node; if that hands back the waypoint just reached (the two
    // nodes are closer than the controller's stop radius) or has no path, plan from the
    // reached waypoint
    const int reached = waypoint_;
    TP_RETURN_IF_ERROR(replan(nearest, &s, detail));
    if (at_waypoint && (waypoint_ == reached || waypoint_ == kNoNode) && nearest != reached)
      TP_RETURN_IF_ERROR(replan(reached, &s, detail));
  }
  ++inner_steps_;
  ++steps_;
  s.current_node = current_;
  s.next_node = waypoint_;
  s.loop = decision_.loop;
  s.fallback_used = decision_.fallback_used;
  *out = s;
  return TP_OK;
}

Status Navigator::localize(const NodePose& pose, int* node, ErrorDetail* detail) const {
  if (node == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "null node");
  if (!filter_) return map_->nearest_node(pose.x, pose.y, node, detail);
  if (!pose_finite(pose)) return fail(detail, TP_ERR_NOT_FINITE, "the pose is not finite");
  int best = kNoNode;
  float best_d = 0;
  for (int i = 0; i < map_->size(); ++i) {
    const NodePose& q = map_->pose(i);
    const float d = (q.x - pose.x) * (q.x - pose.x) + (q.y - pose.y) * (q.y - pose.y);
    if ((best == kNoNode || d < best_d) && filter_(pose, q)) {
      best = i;
      best_d = d;
    }
  }
  if (best == kNoNode) return map_->nearest_node(pose.x, pose.y, node, detail);
  *node = best;
  return TP_OK;
}

Status Navigator::planned_path(int source, int* path, int max_len, int* length, ErrorDetail* detail) {
  if (path == nullptr || length == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "null path or length");
  if (!active_) return fail(detail, TP_ERR_INVALID_ARGUMENT, "no episode: call begin() first");
  const int n = map_->size();
  if (source < 0 || source >= n) return fail(detail, TP_ERR_OUT_OF_RANGE, "source node %d (size %d)", source, n);
  TP_RETURN_IF_ERROR(resolve_target(detail));
  TP_RETURN_IF_ERROR(ensure_plan(detail));
  *length = 0;
  int len = 0;
  ChainEnd end = ChainEnd::Loop;
  TP_RETURN_IF_ERROR(planner_->path(source, path, max_len, &len, &end, nullptr, nullptr, detail));
  if (end == ChainEnd::Loop)
    return fail(detail, TP_ERR_NO_PATH, "the plan's next hops from %d loop before reaching %d", source, target_);
  if (end == ChainEnd::NoPath) return fail(detail, TP_ERR_NO_PATH, "no path from %d to %d", source, target_);
  *length = len;
  return TP_OK;
}

}  // namespace tp
