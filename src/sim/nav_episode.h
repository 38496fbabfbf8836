// Navigation episodes on a map built from exploration (sim/explore.h): the paper's Table 3
// protocol in the simulator. The Navigator (topoplan/nav/navigator.h) plans on the map and a
// local controller drives the simulated robot; positions are exact.
//
//   episode   start at a random node of the map (a place, random heading); the target is a node
//             >= min_hops hops away on E* and >= min_geodesic metres of driving away (the place
//             an image goal shows)
//   success   the navigator ends `arrived` (it STOPs at the target) and the final geodesic
//             distance to the target place is <= success_radius (0.2 m), within max_steps
//   SPL       sim::spl() (sim/env.h) with the geodesic start-target distance
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "sim/env.h"
#include "sim/explore.h"
#include "sim/image_goal_encoder.h"
#include "sim/nav_world.h"
#include "sim/renderer.h"
#include "topoplan/nav/navigator.h"

namespace tp::sim {

struct NavEpisode {
  Pose2 start;
  int start_node = 0;
  int target = 0;
  float geodesic = 0;  // start to the target place
  int hops = 0;        // start node to target on E*
};

// Hops from source to target on the map's E (the ground-truth map: E*); -1 when unreachable.
int truth_hops(const TopoMap& truth, int source, int target);

struct EpisodeSampling {
  int count = 10;
  int min_hops = 2;
  float min_geodesic = 2.0f;
  int tries_per_episode = 400;  // draws before giving up (a small world may hold fewer)
};

// Up to sampling.count episodes (fewer when the map has too few distant node pairs; none for
// a map of fewer than 2 nodes). Deterministic in `seed`.
std::vector<NavEpisode> sample_nav_episodes(NavWorld& world, const BuiltMap& map, const EpisodeSampling& sampling,
                                            uint64_t seed);

// A planner to evaluate: how it plans and on which map.
struct NavRun {
  std::string name;
  PlannerKind planner = PlannerKind::CustomCost;
  bool on_truth = false;  // plans on the ground-truth map (the graph oracle)
  bool sample = false;    // neural: sample the next node
  LoopFallback fallback = LoopFallback::None;  // neural: what chooses where its chain loops
  // the paper's random agent: no map, no planner, no controller; random actions
  // (sim::random_action) and an oracle STOP the first time the robot is within the
  // evaluation's success radius (geodesic) of the target place: the most lenient random baseline
  bool random = false;
  // the image-goal RL baseline: no map, no planner; an end-to-end policy (NavAgent::image_goal)
  // reads its view and the target place's view until it STOPs (success: within the radius)
  bool image_goal = false;
};

// The runs `planner` names: "oracle" (Dijkstra on E*, the paper's graph oracle), "threshold",
// "custom-cost", "bellman-ford", "neural" (`sample`: "neural-sampling"), "random" (the random
// agent), "all": oracle, threshold, custom-cost and, with a model, neural-sampling and neural,
// or "table3": the rows of the paper's Table 3 in its order (random, threshold, custom-cost,
// neural-sampling and neural with a model, oracle; the image-goal RL row is not a map planner).
// A model that reads ground-truth adjacency and no probabilities plans on E* (rows
// "neural-gt..."). Errors: TP_ERR_INVALID_ARGUMENT for another name, `sample` with a symbolic
// planner, or "neural" without a model.
Status nav_runs(const std::string& planner, bool sample, const PlannerGnn* model, std::vector<NavRun>* runs,
                ErrorDetail* detail);

struct NavRunOptions {
  // the Navigator's options; planner, sample and seed come from the run and the episode. The
  // demo's defaults: lambda and threshold chosen on validation worlds (docs/navigation.md),
  // keep_waypoint on, STOP 0.15 m from the target node (inside the evaluation's 0.2 m)
  NavigatorOptions navigator = [] {
    NavigatorOptions o;
    o.plan.lambda = 16.0f;
    o.plan.threshold = 0.6f;
    o.keep_waypoint = true;
    o.success_radius = 0.15f;
    return o;
  }();
  float success_radius = 0.2f;  // evaluation, geodesic
  bool node_filter = true;      // localize to the nearest node drivable straight (else any node)
  FILE* trace = nullptr;        // nullable: one line per step (pose, nodes, action)
};

// What drives: the neural planner (nullable for symbolic runs, borrowed) and the local
// controller: the pursuit controller when `controller` is null, else `controller` (borrowed)
// fed with observations `renderer` (borrowed, then required) renders at the robot's pose.
struct ImageGoalAgent;
struct NavAgent {
  const PlannerGnn* planner = nullptr;
  PlannerState* planner_state = nullptr;
  LocalController* controller = nullptr;
  Renderer* renderer = nullptr;
  ImageGoalAgent* image_goal = nullptr;  // the image-goal row's policy (borrowed, nullable)
};

// The image-goal RL baseline of the paper's Table 3: a policy trained on the simulator's
// image-goal task (`topoplan train-policy --task image-goal`: 8 channels, the view then the
// goal's view, and no goal vector; or with --goal-encoder, 4 channels and the encoder's goal
// vector, sim/image_goal_encoder.h), its renderer (the robot's camera at the policy's image size,
// the camera the task's goal views come from) and its workspace. The target place's view is
// rendered at the target node's pose. Action = argmax of the actor logits.
struct ImageGoalAgent {
  std::unique_ptr<Policy> policy;
  Renderer renderer;
  AlignedBuffer memory;
  Arena arena;
  ImageGoalEncoder encoder;  // ready() for a policy that reads the goal through it
  std::vector<float> hidden, obs, goal;
};
// `encoder` (nullable): the link classifier a policy of 4 channels and a 3K + 1 goal reads its
// goal through. Errors: the policy's loading errors, TP_ERR_WRONG_MODEL_KIND, TP_ERR_UNSUPPORTED
// for a policy that is not an image-goal one (channels 8 and goal_dim 0, or channels 4 and
// goal_dim 3K + 1 with an encoder of K features). `out` is only complete on success.
Status load_image_goal_agent(const WeightFile& file, std::shared_ptr<const GoalEncoderFile> encoder, ImageGoalAgent* out,
                             ErrorDetail* detail);

// A learned local controller with the renderer of its observations (RGB-D at the policy's image
// size, the robot's default camera).
struct LearnedController {
  std::unique_ptr<Policy> policy;
  std::unique_ptr<PolicyController> controller;
  Renderer renderer;
  NavAgent agent(const PlannerGnn* planner, PlannerState* planner_state) {
    return NavAgent{planner, planner_state, controller.get(), &renderer};
  }
};
// From a policy weight file (borrowed: it must outlive the controller). Errors: the policy's
// loading errors, TP_ERR_WRONG_MODEL_KIND, TP_ERR_UNSUPPORTED for a policy that does not read
// 4 channels (RGB-D). `out` is only complete on success.
Status load_learned_controller(const WeightFile& file, LearnedController* out, ErrorDetail* detail);

struct NavEpisodeResult {
  int target = 0, hops = 0, steps = 0, replans = 0;
  float geodesic = 0, path_length = 0, final_geodesic = 0, spl = 0;
  bool success = false;
  NavOutcome outcome = NavOutcome::Running;
  int64_t plans = 0;  // plans the navigator computed
  int loop_replans = 0;  // re-plans where the planner's chain from the current node looped
};

// Means over episodes (0 for none): success rate, SPL, steps, plans computed, looping re-plans.
struct NavSummary {
  std::size_t episodes = 0;
  double success_rate = 0, spl = 0, mean_steps = 0, mean_plans = 0, mean_loop_replans = 0;
};
NavSummary summarize(const std::vector<NavEpisodeResult>& results);

// What pictures need of an episode.
struct NavRecording {
  std::vector<Pose2> trajectory;  // the start and the pose after every action driven (not the final STOP)
  std::vector<int> planned;       // the first plan's path
  std::vector<int> waypoints;     // per action driven
};

// The seed of episode `k` of the world of seed `world_seed` (the neural planner's sampling, the
// random agent's draws): every command that runs episodes uses it, so a row replays the same.
inline uint64_t nav_episode_seed(uint64_t world_seed, std::size_t k) { return world_seed * 1000003ULL + k; }

// Runs one episode; `seed` seeds the neural planner's sampling (the random agent's actions). `recording` is nullable.
// Errors: the Navigator's (options, map capacity against the planner, ...) and
// TP_ERR_NULL_ARGUMENT for a controller without a renderer.
Status run_nav_episode(NavWorld& world, const BuiltMap& map, const NavEpisode& episode, const NavRun& run,
                       const NavRunOptions& options, const NavAgent& agent, uint64_t seed, NavEpisodeResult* result,
                       NavRecording* recording, ErrorDetail* detail);

// A hop the navigator handed to its local controller: the robot's pose when the waypoint became
// current, and the waypoint (a node of the map).
struct NavHop {
  Pose2 start;
  int waypoint = 0;
};
// The hops of a recorded episode: one at every change of waypoint, the first action's included.
std::vector<NavHop> recorded_hops(const NavRecording& recording);

struct HopResult {
  bool success = false;
  int steps = 0;  // actions, the STOP included
  float geodesic = 0, final_geodesic = 0, path_length = 0, spl = 0;
};
// The local controller alone on one hop, as a point-goal episode: from hop.start toward the
// waypoint's position until it STOPs or options.navigator.max_steps actions; success = STOP
// within options.success_radius (geodesic) of the waypoint. The pursuit controller when
// agent.controller is null. `seed` seeds a stochastic controller. Errors: the controller's,
// TP_ERR_NULL_ARGUMENT for a controller without a renderer, TP_ERR_OUT_OF_RANGE for a waypoint
// the map does not hold.
Status run_hop_episode(NavWorld& world, const BuiltMap& map, const NavHop& hop, const NavRunOptions& options,
                       const NavAgent& agent, uint64_t seed, HopResult* result, ErrorDetail* detail);

}  // namespace tp::sim
