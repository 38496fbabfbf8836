#include "sim/nav_episode.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include "sim/agents.h"
#include "sim/learned_map.h"
#include "topoplan/map/symbolic_planners.h"

namespace tp::sim {

namespace {
constexpr float kPi = 3.14159265358979f;
}  // namespace

int truth_hops(const TopoMap& truth, int source, int target) {
  const int n = truth.size();
  PlanScratch scratch(truth.capacity());
  std::vector<int> next(static_cast<std::size_t>(n));
  std::vector<float> cost(static_cast<std::size_t>(n));
  const GraphView gv = map_view(truth);
  PlanParams pp;
  pp.planner = PlannerKind::Threshold;
  if (plan_symbolic(gv, target, pp, scratch, next.data(), cost.data(), nullptr) != TP_OK) return -1;
  std::vector<int> path(std::size_t(n) + 1);
  int len = 0;
  if (extract_path(next.data(), n, source, target, path.data(), n + 1, &len, nullptr) != TP_OK) return -1;
  return len - 1;
}

std::vector<NavEpisode> sample_nav_episodes(NavWorld& w, const BuiltMap& m, const EpisodeSampling& s, uint64_t seed) {
  std::vector<NavEpisode> eps;
  const int n = m.noisy->size();
  if (n < 2) return eps;
  Rng rng(seed * 104729ULL + 3ULL);
  DistanceField f;
  for (int tries = 0; tries < s.tries_per_episode * s.count && int(eps.size()) < s.count; ++tries) {
    NavEpisode ep;
    ep.start_node = int(rng.below(uint32_t(n)));
    const NodePose& sp = m.noisy->pose(ep.start_node);
    ep.start = Pose2{sp.x, sp.y, rng.uniform(-kPi, kPi)};
    ep.target = int(rng.below(uint32_t(n)));
    ep.hops = truth_hops(*m.truth, ep.start_node, ep.target);
    if (ep.hops < s.min_hops) continue;
    const NodePose& t = m.noisy->pose(ep.target);
    w.solver.solve(t.x, t.y, &f);
    ep.geodesic = f.at(ep.start.x, ep.start.y);
    if (!std::isfinite(ep.geodesic) || ep.geodesic < s.min_geodesic) continue;
    eps.push_back(ep);
  }
  return eps;
}

Status nav_runs(const std::string& planner, bool sample, const PlannerGnn* model, std::vector<NavRun>* runs,
                ErrorDetail* detail) {
  const bool gt_model = model && model->config().input_adjacency && !model->config().input_probabilities;
  const std::string neural = gt_model ? "neural-gt" : "neural";
  std::vector<NavRun> out;
  if (planner == "table3") {
    if (sample) return fail(detail, TP_ERR_INVALID_ARGUMENT, "sampling needs the neural planner");
    std::vector<NavRun> all;
    TP_RETURN_IF_ERROR(nav_runs("all", false, model, &all, detail));
    TP_RETURN_IF_ERROR(nav_runs("random", false, model, &out, detail));
    out.insert(out.end(), all.begin() + 1, all.end());  // "all" starts with the oracle
    out.push_back(all.front());
    *runs = std::move(out);
    return TP_OK;
  }
  if (planner == "random") {
    NavRun random{"random", PlannerKind::Threshold, false, false};
    random.random = true;
    out.push_back(random);
  } else if (planner == "all" || planner == "oracle") out.push_back({"oracle", PlannerKind::Threshold, true, false});
  if (planner == "all") {
    out.push_back({"threshold", PlannerKind::Threshold, false, false});
    out.push_back({"custom-cost", PlannerKind::CustomCost, false, false});
    if (model) {
      out.push_back({neural + "-sampling", PlannerKind::Neural, gt_model, true});
      out.push_back({neural, PlannerKind::Neural, gt_model, false});
    }
  } else if (planner != "oracle" && planner != "random") {
    NavRun r{planner, PlannerKind::CustomCost, false, sample};
    if (!parse_planner_kind(planner.c_str(), &r.planner))
      return fail(detail, TP_ERR_INVALID_ARGUMENT,
                  "planner '%s': neural, threshold, custom-cost, bellman-ford, oracle, random, all or table3",
                  planner.c_str());
    if (r.planner == PlannerKind::Neural && !model)
      return fail(detail, TP_ERR_INVALID_ARGUMENT, "the neural planner needs a model");
    r.on_truth = r.planner == PlannerKind::Neural && gt_model;
    if (r.on_truth) r.name = neural;
    if (sample) r.name += "-sampling";
    out.push_back(r);
  }
  if (sample && planner != "neural") return fail(detail, TP_ERR_INVALID_ARGUMENT, "sampling needs the neural planner");
  *runs = std::move(out);
  return TP_OK;
}

Status load_image_goal_agent(const WeightFile& file, std::shared_ptr<const GoalEncoderFile> encoder, ImageGoalAgent* out,
                             ErrorDetail* detail) {
  if (file.kind() != ModelKind::Policy)
    return fail(detail, TP_ERR_WRONG_MODEL_KIND, "a %s model, not a policy", model_kind_name(file.kind()));
  std::unique_ptr<Policy> policy;
  TP_RETURN_IF_ERROR(Policy::load(file, &policy, detail));
  const PolicyConfig& c = policy->config();
  const bool pixels = c.channels == 8 && c.goal_dim == 0;
  const bool features = encoder != nullptr && c.channels == 4 && c.goal_dim == image_goal_feature_dim(encoder->model->config());
  if (!pixels && !features)
    return fail(detail, TP_ERR_UNSUPPORTED,
                "an image-goal policy reads 8 channels (view and goal view) and no goal vector, or 4 channels and "
                "the %d-float goal of its goal encoder%s; this one reads %d channels and a %d-float goal (train it "
                "with train-policy --task image-goal)",
                encoder ? image_goal_feature_dim(encoder->model->config()) : 0,
                encoder ? (" " + encoder->path).c_str() : " (none given)", c.channels, c.goal_dim);
  ImageGoalEncoder goal_encoder;
  if (features) TP_RETURN_IF_ERROR(goal_encoder.init(encoder, c.image, detail));
  TP_RETURN_IF_ERROR(out->renderer.configure(node_camera(RobotSpec(), c.image), detail));
  out->encoder = std::move(goal_encoder);
  out->goal.assign(std::size_t(c.goal_dim), 0.0f);
  const std::size_t bytes = policy->workspace_bytes();
  out->memory = allocate_aligned(bytes);
  if (!out->memory) return fail(detail, TP_ERR_OUT_OF_MEMORY, "image-goal policy workspace of %zu bytes", bytes);
  out->arena = Arena(out->memory.get(), bytes);
  out->hidden.assign(std::size_t(c.hidden), 0.0f);
  out->obs.assign(std::size_t(c.channels) * c.image * c.image, 0.0f);
  out->policy = std::move(policy);
  return TP_OK;
}

Status load_learned_controller(const WeightFile& file, LearnedController* out, ErrorDetail* detail) {
  if (file.kind() != ModelKind::Policy)
    return fail(detail, TP_ERR_WRONG_MODEL_KIND, "a %s model, not a policy", model_kind_name(file.kind()));
  TP_RETURN_IF_ERROR(Policy::load(file, &out->policy, detail));
  if (out->policy->config().channels != 4)
    return fail(detail, TP_ERR_UNSUPPORTED, "the simulator renders RGB-D (4 channels), this policy reads %d",
                out->policy->config().channels);
  TP_RETURN_IF_ERROR(PolicyController::create(*out->policy, default_gemm_backend(), &out->controller, detail));
  CameraSpec cam;
  cam.width = cam.height = out->policy->config().image;
  return out->renderer.configure(cam, detail);
}

NavSummary summarize(const std::vector<NavEpisodeResult>& results) {
  NavSummary s;
  s.episodes = results.size();
  for (const NavEpisodeResult& x : results) {
    s.success_rate += x.success;
    s.spl += x.spl;
    s.mean_steps += x.steps;
    s.mean_plans += double(x.plans);
    s.mean_loop_replans += x.loop_replans;
  }
  const double n = std::max<double>(1, double(results.size()));
  s.success_rate /= n;
  s.spl /= n;
  s.mean_steps /= n;
  s.mean_plans /= n;
  s.mean_loop_replans /= n;
  return s;
}

namespace {

// The pursuit controller of the episodes when no learned one drives: STOP 0.15 m from its goal
// (inside the evaluation's 0.2 m), the robot's turn step.
PursuitController episode_pursuit(const NavWorld& w) {
  PursuitOptions po;
  po.stop_radius = 0.15f;
  po.turn_deg = w.robot.turn_deg;
  return PursuitController(po);
}

// The result of a row without a map (random, image-goal): `steps` actions (the STOP included),
// success = a STOP within `radius` (geodesic) of the target place.
NavEpisodeResult mapless_result(const NavEpisode& ep, int steps, float travelled, float final_geodesic, bool stopped,
                                float radius) {
  NavEpisodeResult r;
  r.target = ep.target;
  r.hops = ep.hops;
  r.geodesic = ep.geodesic;
  r.steps = steps;
  r.path_length = travelled;
  r.final_geodesic = final_geodesic;
  r.outcome = stopped ? NavOutcome::Arrived : NavOutcome::MaxSteps;
  r.success = stopped && final_geodesic <= radius;
  r.spl = spl(r.success, ep.geodesic, travelled);
  return r;
}

// The random agent (NavRun::random): random actions until the robot is within the success
// radius of the target place (then an oracle STOP) or the step limit.
void run_random_episode(NavWorld& w, const BuiltMap& m, const NavEpisode& ep, const NavRunOptions& o, uint64_t seed,
                        NavEpisodeResult* r, NavRecording* rec) {
  const NodePose& t = m.noisy->pose(ep.target);
  DistanceField f;
  w.solver.solve(t.x, t.y, &f);
  Rng rng(seed);
  Pose2 p = ep.start;
  if (rec) rec->trajectory.push_back(p);
  float travelled = 0;
  int steps = 0;
  bool reached = f.at(p.x, p.y) <= o.success_radius;
  while (!reached && steps < o.navigator.max_steps) {
    travelled += apply_action(w.world.grid, w.blocked, w.robot, ActuationNoise(), nullptr, random_action(rng), &p).distance;
    ++steps;
    reached = f.at(p.x, p.y) <= o.success_radius;
    if (rec) {
      rec->trajectory.push_back(p);
      rec->waypoints.push_back(ep.target);
    }
  }
  // the STOP counts as an action, as the navigator's
  *r = mapless_result(ep, steps + (reached ? 1 : 0), travelled, f.at(p.x, p.y), reached, o.success_radius);
}

// The image-goal RL baseline (NavRun::image_goal): the policy on its view and the target's view
// until it STOPs or the step limit; success = STOP within the success radius of the target place.
Status run_image_goal_episode(NavWorld& w, const BuiltMap& m, const NavEpisode& ep, const NavRunOptions& o,
                              ImageGoalAgent& agent, NavEpisodeResult* r, NavRecording* rec, ErrorDetail* e) {
  const NodePose& t = m.noisy->pose(ep.target);
  DistanceField f;
  w.solver.solve(t.x, t.y, &f);
  Renderer& rd = agent.renderer;
  const std::size_t view = std::size_t(4) * rd.width() * rd.height();
  const bool features = agent.encoder.ready();
  rd.render(w.world, t.x, t.y, t.heading);  // the target place's view: after the robot's own, or through the encoder
  if (features) {
    rd.pack_observation(agent.obs.data());
    TP_RETURN_IF_ERROR(agent.encoder.set_goal(agent.obs.data(), e));
  } else {
    rd.pack_observation(agent.obs.data() + view);
  }
  std::fill(agent.hidden.begin(), agent.hidden.end(), 0.0f);
  GemmContext gemm(default_gemm_backend());
  Pose2 p = ep.start;
  if (rec) rec->trajectory.push_back(p);
  float travelled = 0;
  int steps = 0;
  bool stopped = false;
  while (steps < o.navigator.max_steps) {
    rd.render(w.world, p.x, p.y, p.yaw);
    rd.pack_observation(agent.obs.data());
    if (features) {
      TP_RETURN_IF_ERROR(agent.encoder.set_view(agent.obs.data(), e));
      agent.encoder.pack(agent.goal.data());
    }
    PolicyOutput out;
    agent.arena.reset();
    TP_RETURN_IF_ERROR(agent.policy->step(agent.obs.data(), features ? agent.goal.data() : nullptr, agent.hidden.data(),
                                          agent.arena, gemm, &out, e));
    const Action a = greedy_action(out);
    ++steps;
    if (a == Action::Stop) {
      stopped = true;
      break;
    }
    travelled += apply_action(w.world.grid, w.blocked, w.robot, ActuationNoise(), nullptr, a, &p).distance;
    if (rec) {
      rec->trajectory.push_back(p);
      rec->waypoints.push_back(ep.target);
    }
  }
  *r = mapless_result(ep, steps, travelled, f.at(p.x, p.y), stopped, o.success_radius);
  return TP_OK;
}

}  // namespace

Status run_nav_episode(NavWorld& w, const BuiltMap& m, const NavEpisode& ep, const NavRun& run,
                       const NavRunOptions& o, const NavAgent& agent, uint64_t seed, NavEpisodeResult* r,
                       NavRecording* rec, ErrorDetail* e) {
  if (run.random) {
    run_random_episode(w, m, ep, o, seed, r, rec);
    return TP_OK;
  }
  if (run.image_goal) {
    if (agent.image_goal == nullptr || !agent.image_goal->policy)
      return fail(e, TP_ERR_NULL_ARGUMENT, "episode: the image-goal row needs an image-goal policy");
    return run_image_goal_episode(w, m, ep, o, *agent.image_goal, r, rec, e);
  }
  if (agent.controller != nullptr && agent.renderer == nullptr)
    return fail(e, TP_ERR_NULL_ARGUMENT, "episode: a learned controller needs a renderer for its observations");
  const TopoMap& map = run.on_truth ? *m.truth : *m.noisy;
  NavigatorOptions no = o.navigator;
  no.plan.planner = run.planner;
  no.plan.sample = run.sample;
  no.plan.use_ground_truth = run.on_truth;  // the ground-truth map's E is E*
  no.plan.fallback = run.fallback;
  no.seed = seed;
  std::unique_ptr<Navigator> nav;
  TP_RETURN_IF_ERROR(Navigator::create(map, no, agent.planner, agent.planner_state, &nav, e));
  PursuitController pursuit = episode_pursuit(w);
  // the current node is the nearest one the robot could drive to straight (not one behind a wall)
  auto drivable = [&](const NodePose& pose, const NodePose& node) { return straight_free(w, pose.x, pose.y, node.x, node.y); };
  if (o.node_filter) nav->set_node_filter(drivable);
  LocalController& local = agent.controller ? *agent.controller : pursuit;
  TP_RETURN_IF_ERROR(nav->begin(ep.target, local, e));
  const int64_t plans0 = nav->plans_computed();
  Pose2 p = ep.start;
  if (rec) {
    int near = 0;
    TP_RETURN_IF_ERROR(nav->localize(NodePose{p.x, p.y, p.yaw}, &near, e));
    std::vector<int> path(std::size_t(map.size()) * 2 + 2);
    int len = 0;
    if (nav->planned_path(near, path.data(), int(path.size()), &len, nullptr) == TP_OK) {
      path.resize(std::size_t(len));
      rec->planned = path;
    }
    rec->trajectory.push_back(p);
  }
  std::vector<float> obs(agent.controller ? std::size_t(4) * agent.renderer->width() * agent.renderer->height() : 0);
  float travelled = 0;
  NavStep s;
  while (true) {
    if (agent.controller) {
      agent.renderer->render(w.world, p.x, p.y, p.yaw);
      agent.renderer->pack_observation(obs.data());
    }
    TP_RETURN_IF_ERROR(nav->step(NodePose{p.x, p.y, p.yaw}, agent.controller ? obs.data() : nullptr, &s, e));
    if (s.done) break;
    if (s.replanned && s.loop) ++r->loop_replans;
    if (o.trace)
      std::fprintf(o.trace, "step %d pose %.2f %.2f %.0f cur %d next %d goal %.2f %.2f act %d%s\n", nav->steps(), p.x,
                   p.y, p.yaw * 180 / kPi, s.current_node, s.next_node, s.goal_x, s.goal_y, int(s.action),
                   s.replanned ? " replanned" : "");
    travelled += apply_action(w.world.grid, w.blocked, w.robot, ActuationNoise(), nullptr, s.action, &p).distance;
    if (rec) {
      rec->trajectory.push_back(p);
      rec->waypoints.push_back(s.next_node);
    }
  }
  // evaluation on the geodesic distance to the target place
  const NodePose& t = m.noisy->pose(ep.target);
  DistanceField f;
  w.solver.solve(t.x, t.y, &f);
  r->target = ep.target;
  r->hops = ep.hops;
  r->geodesic = ep.geodesic;
  r->steps = nav->steps();
  r->replans = nav->replans();
  r->path_length = travelled;
  r->final_geodesic = f.at(p.x, p.y);
  r->outcome = s.outcome;
  r->success = s.outcome == NavOutcome::Arrived && r->final_geodesic <= o.success_radius;
  r->spl = spl(r->success, ep.geodesic, travelled);
  r->plans = nav->plans_computed() - plans0;
  return TP_OK;
}

std::vector<NavHop> recorded_hops(const NavRecording& rec) {
  std::vector<NavHop> hops;
  for (std::size_t k = 0; k < rec.waypoints.size() && k < rec.trajectory.size(); ++k)
    if (rec.waypoints[k] >= 0 && (k == 0 || rec.waypoints[k] != rec.waypoints[k - 1]))
      hops.push_back(NavHop{rec.trajectory[k], rec.waypoints[k]});
  return hops;
}

Status run_hop_episode(NavWorld& w, const BuiltMap& m, const NavHop& hop, const NavRunOptions& o, const NavAgent& agent,
                       uint64_t seed, HopResult* r, ErrorDetail* e) {
  if (agent.controller != nullptr && agent.renderer == nullptr)
    return fail(e, TP_ERR_NULL_ARGUMENT, "hop: a learned controller needs a renderer for its observations");
  if (hop.waypoint < 0 || hop.waypoint >= m.noisy->size())
    return fail(e, TP_ERR_OUT_OF_RANGE, "hop: waypoint %d is not a node of the map (%d nodes)", hop.waypoint,
                m.noisy->size());
  PursuitController pursuit = episode_pursuit(w);
  LocalController& local = agent.controller ? *agent.controller : pursuit;
  local.reset();
  local.seed(seed);
  const NodePose& g = m.noisy->pose(hop.waypoint);
  DistanceField f;
  w.solver.solve(g.x, g.y, &f);
  std::vector<float> obs(agent.controller ? std::size_t(4) * agent.renderer->width() * agent.renderer->height() : 0);
  Pose2 p = hop.start;
  HopResult out;
  out.geodesic = f.at(p.x, p.y);
  bool stopped = false;
  while (out.steps < o.navigator.max_steps) {
    if (agent.controller) {
      agent.renderer->render(w.world, p.x, p.y, p.yaw);
      agent.renderer->pack_observation(obs.data());
    }
    Action a = Action::Stop;
    TP_RETURN_IF_ERROR(local.act(NodePose{p.x, p.y, p.yaw}, g.x, g.y, agent.controller ? obs.data() : nullptr, &a, e));
    ++out.steps;
    if (a == Action::Stop) {
      stopped = true;
      break;
    }
    out.path_length += apply_action(w.world.grid, w.blocked, w.robot, ActuationNoise(), nullptr, a, &p).distance;
  }
  out.final_geodesic = f.at(p.x, p.y);
  out.success = stopped && out.final_geodesic <= o.success_radius;
  out.spl = spl(out.success, out.geodesic, out.path_length);
  *r = out;
  return TP_OK;
}

}  // namespace tp::sim
