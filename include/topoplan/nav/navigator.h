// Hierarchical navigation (paper section 3): an outer loop over a TopoMap and an inner loop of a
// local point-goal controller.
//
//   outer: the planner proposes the next node toward the target from the current node, the node
//          nearest to the robot's estimated position; its position becomes a point-goal
//   inner: a LocalController drives toward the point-goal for at most m steps (m = 10 in the
//          paper) or until it answers STOP; then the outer loop re-plans
//
// The Navigator is stepped by its caller (one call per low-level action), so it fits a robot's
// control loop as well as the simulator: it never touches the world, it only reads the estimated
// pose (and, for learned controllers, the observation) and returns the next action.
//
// Planning goes through the one planning path (topoplan/nav/plan.h), as plan_next_waypoint()
// does: one plan (one network pass for the neural planner, one search for a symbolic one)
// answers every node, so it is reused until the map's version or the target changes.
//
// All memory is sized at create(); begin() and step() never allocate. Bad input gets a specific
// status and detail and changes no state.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "topoplan/core/error.h"
#include "topoplan/core/function_ref.h"
#include "topoplan/core/rng.h"
#include "topoplan/map/topo_map.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/policy.h"
#include "topoplan/nav/plan.h"

namespace tp {

// ---- local controllers -------------------------------------------------------------------------

// Drives toward a point-goal given in the world frame. One call = one low-level action.
class LocalController {
 public:
  virtual ~LocalController() = default;
  // Start of an episode (clears recurrent state).
  virtual void reset() = 0;
  // A new point-goal was handed over (the navigator re-planned). Default: nothing.
  virtual void new_goal() {}
  // Seeds a stochastic controller's draws; the Navigator calls it at every begin() with a
  // stream of its own seed, so an episode replays. Default: nothing (deterministic controllers).
  virtual void seed(uint64_t seed) { (void)seed; }
  // One action toward (goal_x, goal_y) from `pose`; `observation` is the controller's input
  // image (nullable for controllers that need none). Must not allocate.
  virtual Status act(const NodePose& pose, float goal_x, float goal_y, const float* observation,
                     Action* action, ErrorDetail* detail) = 0;
};

// The point-goal in the robot frame as the local policy reads it: [distance, cos(bearing),
// sin(bearing)], bearing counter-clockwise from the heading (Habitat's point-goal sensor).
void point_goal_vector(const NodePose& pose, float goal_x, float goal_y, float out[3]);

// Geometric baseline that stands in for the learned local policy until PPO training exists:
// STOP within stop_radius, else turn toward the goal by turn_deg steps while the bearing is
// larger than half a turn, else forward. No memory of obstacles: a blocked straight line stays
// blocked until the navigator re-plans.
struct PursuitOptions {
  float stop_radius = 0.2f;  // m (the paper's point-goal success radius)
  float turn_deg = 10.0f;    // the robot's turn step
};

class PursuitController final : public LocalController {
 public:
  explicit PursuitController(const PursuitOptions& options = PursuitOptions()) : options_(options) {}
  void reset() override {}
  Status act(const NodePose& pose, float goal_x, float goal_y, const float* observation, Action* action,
             ErrorDetail* detail) override;
  const PursuitOptions& options() const { return options_; }

 private:
  PursuitOptions options_;
};

// The learned local policy (tp::Policy with goal_dim = 3): observation (channels x image x image,
// CHW) plus the point-goal vector, recurrent state kept across steps and cleared by reset();
// action = argmax of the actor logits (ties: lowest action index), or with set_sampling(true) a
// draw from their softmax (sampled_action, seeded by seed()): the policy as PPO trained it, with
// the STOP gate on both (set_stop_gate). The recurrent state belongs to one point-goal
// (set_fresh_per_goal below).
class PolicyController final : public LocalController {
 public:
  // `policy` is borrowed and must outlive the controller.
  static Status create(const Policy& policy, GemmBackend backend, std::unique_ptr<PolicyController>* out,
                       ErrorDetail* detail);
  void reset() override;
  void seed(uint64_t seed) override { rng_.reseed(seed); }
  void set_sampling(bool sample) { sample_ = sample; }
  bool sampling() const { return sample_; }
  // With fresh_per_goal (the default), the recurrent state starts from zero whenever the
  // point-goal moves (a new waypoint), as in the point-goal episodes the policy was trained on;
  // off, it runs on across waypoints (only reset() clears it). Behind the graph oracle's
  // waypoints a DAgger-trained policy reached 0.70 of the targets carried and 0.98 fresh, and the
  // update-800 PPO one 0.82 carried and 0.93 fresh (docs/navigation.md, "Table 3").
  void set_fresh_per_goal(bool fresh) { fresh_per_goal_ = fresh; }
  // The STOP gate (controller_action, include/topoplan/models/policy.h): STOP is masked while
  // the goal vector reads more than `metres`; kStopGateMetres by default, 0 = off (the
  // network's own STOP). Negative or non-finite: false, nothing changed.
  bool set_stop_gate(float metres);
  float stop_gate() const { return stop_gate_; }
  bool fresh_per_goal() const { return fresh_per_goal_; }
  Status act(const NodePose& pose, float goal_x, float goal_y, const float* observation, Action* action,
             ErrorDetail* detail) override;
  const float* hidden() const { return hidden_.data(); }
  const PolicyOutput& last_output() const { return last_; }

 private:
  PolicyController(const Policy& policy, GemmBackend backend);
  const Policy* policy_;
  GemmContext gemm_;
  AlignedBuffer memory_;
  Arena arena_;
  std::vector<float> hidden_;
  std::vector<float> fresh_hidden_;  // the zero state of a moved goal (fresh_per_goal)
  PolicyOutput last_{};
  bool sample_ = false;
  bool fresh_per_goal_ = true;
  float stop_gate_ = kStopGateMetres;
  bool has_goal_ = false;
  float goal_x_ = 0, goal_y_ = 0;  // the last act()'s point-goal
  Rng rng_;
};

// ---- navigator ---------------------------------------------------------------------------------

struct NavigatorOptions {
  // What to plan with (include/topoplan/nav/plan.h): planner kind and parameters, sampling, the
  // fallback where the neural chain loops. plan.use_ground_truth says that the map's E is the
  // ground-truth adjacency (0/1), so a planner that reads ground truth may plan on it.
  PlanOptions plan;
  int replan_steps = 10;       // m: inner steps before the outer loop re-plans
  float success_radius = 0.2f; // STOP when the estimated pose is this close to the target node
  int max_steps = 500;         // low-level steps per episode
  uint64_t seed = 0;           // sampling seed (re-applied by every begin())
  int max_target_views = 4;    // target feature vectors begin_features() can hold
  // A controller STOP within this distance of its waypoint counts as reaching it: at the target
  // that ends the episode, elsewhere the next plan may start from the reached waypoint. A STOP
  // farther away only re-plans from the nearest node (the paper's rule).
  float arrival_radius = 0.5f;
  // An m-step re-plan from the nearest node can undo progress between two nodes: when the
  // nearest node is the waypoint not reached yet, its next hop makes the robot cut the corner
  // at that node; when it is a node passed on the way, its plan may lead back to the node just
  // left (the robot then oscillates). With keep_waypoint, a re-plan whose nearest node is the
  // unreached waypoint, whose new waypoint is the node just left, or whose nearest node has no
  // path (a node the planner cannot leave), keeps the waypoint.
  // Off = the paper's rule (always the nearest node's next hop).
  bool keep_waypoint = false;
};

enum class NavOutcome : int {
  Running = 0,
  Arrived = 1,   // STOP issued at the target node (within success_radius, or the controller's STOP)
  MaxSteps = 2,  // max_steps actions taken
  NoPath = 3,    // the planner has no next node (symbolic: target unreachable on the map)
  Stuck = 4,     // the plan loops in place (next node = current node, not the target)
};
const char* nav_outcome_name(NavOutcome outcome);

struct NavStep {
  Action action = Action::Stop;
  bool done = false;
  NavOutcome outcome = NavOutcome::Running;
  bool replanned = false;  // the outer loop planned during this step
  int current_node = kNoNode;  // node planned from (last plan)
  int next_node = kNoNode;     // waypoint the controller drives to
  int target_node = kNoNode;
  // the last decision's verdict: the planner's own chain from current_node loops, and what
  // chose next_node instead (PlanDecision)
  bool loop = false;
  LoopFallback fallback_used = LoopFallback::None;
  float goal_x = 0, goal_y = 0;  // the point-goal handed to the controller
};

class Navigator {
 public:
  // `map` (and `planner`, `planner_state` for PlannerKind::Neural) are borrowed and must outlive
  // the navigator; the map may change between steps (plans follow its version). planner may be
  // null for symbolic planners. Errors: TP_ERR_INVALID_ARGUMENT (options), TP_ERR_NULL_ARGUMENT,
  // TP_ERR_STATE_MISMATCH (state of another model), TP_ERR_CAPACITY (map capacity above the
  // planner's N), TP_ERR_SIZE_MISMATCH (feature size vs the planner's K).
  static Status create(const TopoMap& map, const NavigatorOptions& options, const PlannerGnn* planner,
                       PlannerState* planner_state, std::unique_ptr<Navigator>* out, ErrorDetail* detail);

  // Starts an episode toward node `target` (TP_ERR_OUT_OF_RANGE when not a node of the map).
  Status begin(int target, LocalController& controller, ErrorDetail* detail);
  // Starts an episode toward the node most similar to `count` target feature vectors (image-goal;
  // the features are copied; the target is looked up again whenever the map changes).
  Status begin_features(const float* targets, int count, LocalController& controller, ErrorDetail* detail);
  // One low-level step: from the estimated pose (finite, else TP_ERR_NOT_FINITE and no change)
  // and the controller's observation (nullable), the next action. After done, further calls
  // return TP_ERR_INVALID_ARGUMENT until the next begin().
  Status step(const NodePose& estimated_pose, const float* observation, NavStep* out, ErrorDetail* detail);

  // The path the current plan follows from `source` (Planner::path: decisions without sampling,
  // the fallback applied). Plans if needed. TP_ERR_NO_PATH when it breaks or loops before the
  // target.
  Status planned_path(int source, int* path, int max_len, int* length, ErrorDetail* detail);

  // Which nodes count when the outer loop looks for "the node nearest to the estimated
  // position": with a filter, the nearest node it accepts (e.g. one the robot can see or drive to
  // straight from where it is, so a node behind a wall is not taken as the current node); the
  // plain nearest node when it accepts none or no filter is set (the paper's rule). The callable
  // is referenced, not copied: it must outlive the navigator's use of it. Empty = no filter.
  using NodeFilter = FunctionRef<bool(const NodePose& pose, const NodePose& node)>;
  void set_node_filter(NodeFilter filter) { filter_ = filter; }
  // The node the outer loop plans from at `pose` (TP_ERR_EMPTY_MAP, TP_ERR_NOT_FINITE).
  Status localize(const NodePose& pose, int* node, ErrorDetail* detail) const;

  const NavigatorOptions& options() const { return options_; }
  void set_seed(uint64_t seed) { options_.seed = seed; }
  int target() const { return target_; }
  int steps() const { return steps_; }
  bool done() const { return done_; }
  // Plans computed (network passes for the neural planner) since create(): caching shows here.
  int64_t plans_computed() const { return planner_->plans_computed(); }
  // Outer-loop decisions (re-plans) in the current episode.
  int replans() const { return replans_; }
  // The plan's distribution A (neural, n x n, row i = next hop of node i) or null.
  const float* plan_probabilities() const { return planner_->has_plan() ? planner_->probabilities() : nullptr; }

 private:
  Navigator(const TopoMap& map, const NavigatorOptions& options);
  Status check_options(ErrorDetail* detail) const;
  Status resolve_target(ErrorDetail* detail);
  Status ensure_plan(ErrorDetail* detail);
  bool plan_current() const;
  Status start(LocalController& controller);
  Status replan(int from, NavStep* out, ErrorDetail* detail);

  const TopoMap* map_;
  NavigatorOptions options_;
  std::unique_ptr<Planner> planner_;
  LocalController* controller_ = nullptr;
  NodeFilter filter_;
  Rng rng_;
  // target
  int target_ = kNoNode;
  bool target_by_features_ = false;
  int target_count_ = 0;
  uint64_t target_version_ = 0;
  std::vector<float> target_features_;
  // episode
  bool active_ = false;
  bool done_ = false;
  int steps_ = 0;
  int inner_steps_ = 0;
  int replans_ = 0;
  int current_ = kNoNode;
  int waypoint_ = kNoNode;
  PlanDecision decision_;         // the last re-plan's
  uint64_t planned_version_ = 0;  // the map's version at the last re-plan
};

}  // namespace tp
