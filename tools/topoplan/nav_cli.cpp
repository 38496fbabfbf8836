#include "topoplan/nav_cli.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "sim/floorplan.h"
#include "topoplan/models/policy.h"

namespace tp::cli {

const char* const kNavCliUsage =
    "  worlds:    --seed S (1) --worlds W: world w is seeded S+w: a generated apartment, or with\n"
    "             --floorplan F.png|F.txt[,F2...] [--m-per-px M (0.05)] plan w mod count (W defaults\n"
    "             to the count)\n"
    "  maps:      a frontier walk of --explore-steps K (1200) actions drops a node every metre into a\n"
    "             TopoMap of --nodes N (32) nodes (eq. 7 replacement); E from f_link on each node's\n"
    "             rendered RGB-D view (--link-weights F.tpw, else weights/link_embedded.tpw found as\n"
    "             the planner's are); with --noise-links, or without link weights, from the\n"
    "             structured noise model (--noise SIGMA, 0.08; docs/navigation.md)\n"
    "  episodes:  --episodes E per world: the target is a map node (the place an image goal shows)\n"
    "             >= --min-hops H (2) hops from the start on the ground-truth graph and\n"
    "             >= --min-geodesic G (2) m of driving away (small floor plans may need less);\n"
    "             success = STOP within 0.2 m (geodesic) of the target place within --max-steps S\n"
    "             (500) actions; SPL on the geodesic distance\n"
    "  navigator: re-plan every --replan-steps M (10) actions; --lambda L (16) and --threshold T (0.6)\n"
    "             of the symbolic planners; --paper-replan: always from the nearest node's next hop\n"
    "             (no keep_waypoint); --nearest-any: the current node is the nearest one, even behind\n"
    "             a wall; neural weights: --weights F.tpw, else the shipped planner for the maps' E:\n"
    "             weights/planner_sim_embedded.tpw (trained on simulator maps with f_link's E) or, for\n"
    "             noise-model maps, weights/planner_probs_embedded.tpw (synthetic graphs), found in\n"
    "             the current directory, the source tree, or next to the program (<exe>/../../weights)\n"
    "  local controller: --controller pursuit (geometric) | policy (the learned local policy on\n"
    "             rendered RGB-D, the argmax of its actor) | policy-sampled (the same policy, actions\n"
    "             drawn from its softmax, seeded per episode); weights: --policy F.tpw (implies\n"
    "             --controller policy), else weights/policy_embedded.tpw found as the planner's are;\n"
    "             its recurrent state starts afresh at every new waypoint (the point-goal episodes\n"
    "             it was trained on), or with --carry-policy-state runs on across waypoints; --stop-gate\n"
    "             M (0.18): while the goal vector reads more than M metres to the waypoint, STOP is\n"
    "             masked and the policy's best other action runs, or a draw from the other three\n"
    "             (0: the network's own STOP)\n";

std::string find_shipped_weights(const char* shipped, std::vector<std::string>* tried) {
  tried->push_back(shipped);
#ifdef TOPOPLAN_SOURCE_DIR
  tried->push_back(std::string(TOPOPLAN_SOURCE_DIR) + "/" + shipped);
#endif
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) tried->push_back((exe.parent_path() / "../.." / shipped).string());
  for (const std::string& p : *tried)
    if (std::filesystem::is_regular_file(p, ec)) return p;
  return std::string();
}

namespace {
std::string joined(const std::vector<std::string>& paths) {
  std::string out;
  for (const std::string& p : paths) out += (out.empty() ? "" : ", ") + p;
  return out;
}
}  // namespace

std::vector<std::string> nav_cli_options() {
  return {"seed", "worlds", "floorplan", "m-per-px", "episodes", "weights", "lambda", "threshold", "nodes",
          "explore-steps", "noise", "replan-steps", "controller", "policy", "max-steps", "min-hops", "min-geodesic",
          "link-weights", "stop-gate"};
}
std::vector<std::string> nav_cli_flags() { return {"nearest-any", "paper-replan", "noise-links", "carry-policy-state"}; }

sim::NavWorldSetup NavCli::world_setup(int w) const {
  sim::NavWorldSetup s = setup;
  if (!floorplans.empty()) s.source.floorplan = floorplans[std::size_t(w) % floorplans.size()];
  return s;
}

int parse_nav_cli(Args& a, const char* cmd, const NavCliDefaults& d, bool load_planner, NavCli* out) {
  NavCli& c = *out;
  sim::MapBuildOptions& mo = c.setup.map;
  sim::EpisodeSampling& es = c.setup.episodes;
  NavigatorOptions& nav = c.run.navigator;
  c.seed = uint64_t(a.get_int("seed", 1));
  c.floorplans = split_list(a.get("floorplan"));
  c.setup.source.m_per_px = float(a.get_double("m-per-px", c.setup.source.m_per_px));
  c.worlds = a.get_int32("worlds", c.floorplans.empty() ? d.worlds : int(c.floorplans.size()));
  es.count = a.get_int32("episodes", d.episodes);
  es.min_hops = a.get_int32("min-hops", es.min_hops);
  es.min_geodesic = float(a.get_double("min-geodesic", es.min_geodesic));
  mo.capacity = a.get_int32("nodes", mo.capacity);
  mo.steps = a.get_int32("explore-steps", mo.steps);
  mo.noise = float(a.get_double("noise", mo.noise));
  nav.plan.lambda = float(a.get_double("lambda", nav.plan.lambda));
  nav.plan.threshold = float(a.get_double("threshold", nav.plan.threshold));
  nav.max_steps = a.get_int32("max-steps", nav.max_steps);
  nav.keep_waypoint = !a.has("paper-replan");
  c.run.node_filter = !a.has("nearest-any");
  if (std::getenv("TOPOPLAN_DEMO_TRACE")) c.run.trace = stderr;
  c.replan_steps.clear();
  for (const std::string& m : split_list(a.get("replan-steps", std::to_string(nav.replan_steps)))) {
    char* end = nullptr;
    const long v = std::strtol(m.c_str(), &end, 10);
    if (end == m.c_str() || *end != '\0' || v < 1 || v > 100000)
      return usage_error(cmd, "--replan-steps: '" + m + "' is not a whole number >= 1");
    c.replan_steps.push_back(int(v));
  }
  if (!a.ok()) return usage_error(cmd, a.error());
  if (c.replan_steps.empty()) return usage_error(cmd, "--replan-steps needs a value");
  if (!d.replan_list && c.replan_steps.size() > 1) return usage_error(cmd, "--replan-steps takes one value here");
  nav.replan_steps = c.replan_steps[0];
  if (c.worlds < 1 || c.worlds > 10000) return usage_error(cmd, "--worlds must be in 1..10000");
  if (es.count < 1 || es.count > 10000) return usage_error(cmd, "--episodes must be in 1..10000");
  if (es.min_hops < 1 || !(es.min_geodesic >= 0)) return usage_error(cmd, "--min-hops must be >= 1, --min-geodesic >= 0");
  if (mo.capacity < 2 || mo.capacity > 256) return usage_error(cmd, "--nodes must be in 2..256");
  if (mo.steps < 10) return usage_error(cmd, "--explore-steps must be >= 10");
  if (!(mo.noise >= 0 && mo.noise <= 1)) return usage_error(cmd, "--noise must be in [0, 1]");
  if (!(nav.plan.lambda >= 0 && std::isfinite(nav.plan.lambda))) return usage_error(cmd, "--lambda must be >= 0");
  if (!(nav.plan.threshold >= 0 && nav.plan.threshold <= 1)) return usage_error(cmd, "--threshold must be in [0, 1]");
  if (nav.max_steps < 1) return usage_error(cmd, "--max-steps must be >= 1");
  if (!(c.setup.source.m_per_px > 0 && std::isfinite(c.setup.source.m_per_px)))
    return usage_error(cmd, "--m-per-px must be > 0");
  if (a.has("floorplan") && c.floorplans.empty()) return usage_error(cmd, "--floorplan needs a file");

  // the local controller
  ErrorDetail e;
  c.controller = a.get("controller", a.has("policy") ? "policy" : d.controller);
  if (c.controller != "pursuit" && c.controller != "policy" && c.controller != "policy-sampled")
    return usage_error(cmd, "--controller must be pursuit, policy or policy-sampled");
  std::vector<std::string> policy_tried;
  if (c.controller != "pursuit")
    c.policy_weights = a.has("policy") ? a.get("policy") : find_shipped_weights(kShippedPolicyWeights, &policy_tried);
  if (c.controller != "pursuit" && c.policy_weights.empty() && !a.has("controller")) {
    // the default controller without its weights: the geometric one, said once
    std::fprintf(stderr, "topoplan %s: no policy weights at %s: the pursuit controller drives (pass --policy F.tpw)\n",
                 cmd, joined(policy_tried).c_str());
    c.controller = "pursuit";
  }
  if (c.controller != "pursuit") {
    if (c.policy_weights.empty())
      return usage_error(cmd, "--controller " + c.controller + " needs --policy F.tpw (no policy weights at " +
                                  joined(policy_tried) + ")");
    if (WeightFile::open(c.policy_weights.c_str(), &c.policy_file, &e) != TP_OK ||
        sim::load_learned_controller(c.policy_file, &c.learned, &e) != TP_OK)
      return failure(cmd, c.policy_weights + ": " + e.text);
    c.learned.controller->set_sampling(c.controller == "policy-sampled");
    c.learned.controller->set_fresh_per_goal(!a.has("carry-policy-state"));
    const double stop_gate = a.get_double("stop-gate", double(kStopGateMetres));
    if (!a.ok()) return usage_error(cmd, a.error());
    if (!c.learned.controller->set_stop_gate(float(stop_gate))) return usage_error(cmd, "--stop-gate M needs M >= 0 metres");
  } else if (a.has("policy") || a.has("carry-policy-state") || a.has("stop-gate")) {
    return usage_error(cmd, "--policy, --carry-policy-state and --stop-gate are for --controller policy, not pursuit");
  }

  // the link classifier (encoder + f_link): E of the maps, when weights exist
  if (a.has("noise-links") && a.has("link-weights")) return usage_error(cmd, "--noise-links and --link-weights exclude each other");
  std::vector<std::string> link_tried;
  c.link_weights = a.has("noise-links")    ? std::string()
                   : a.has("link-weights") ? a.get("link-weights")
                                           : find_shipped_weights(kShippedLinkWeights, &link_tried);
  if (!c.link_weights.empty()) {
    if (WeightFile::open(c.link_weights.c_str(), &c.link_file, &e) != TP_OK ||
        LinkClassifier::load(c.link_file, &c.link, &e) != TP_OK)
      return failure(cmd, c.link_weights + ": " + e.text);
    c.setup.link = c.link.get();
  } else if (!a.has("noise-links")) {
    std::fprintf(stderr, "topoplan %s: no link weights at %s: map edges from the noise model (--noise)\n", cmd,
                 joined(link_tried).c_str());
  }

  // the neural planner, when asked for and weights exist
  std::vector<std::string> tried;
  // the shipped planner trained on the kind of E these maps hold
  const char* shipped_planner = c.setup.link != nullptr ? kShippedSimPlannerWeights : kShippedPlannerWeights;
  c.planner_weights = a.has("weights") ? a.get("weights") : find_shipped_weights(shipped_planner, &tried);
  if (c.planner_weights.empty()) c.planner_missing = joined(tried);
  if (load_planner && !c.planner_weights.empty()) {
    const std::string& w = c.planner_weights;
    if (WeightFile::open(w.c_str(), &c.planner_file, &e) != TP_OK) return failure(cmd, w + ": " + e.text);
    if (c.planner_file.kind() != ModelKind::Planner)
      return failure(cmd, w + " holds a " + model_kind_name(c.planner_file.kind()) + " model, not a planner");
    if (PlannerGnn::load(c.planner_file, &c.planner, &e) != TP_OK) return failure(cmd, w + ": " + e.text);
    if (c.planner->config().use_visual)
      return failure(cmd, w + ": this planner needs visual features; these maps have none (use a planner trained "
                              "without visual features)");
    if (mo.capacity > c.planner->config().N) {
      if (a.has("nodes"))
        return usage_error(cmd, "--nodes " + std::to_string(mo.capacity) + " exceeds the planner's N = " +
                                    std::to_string(c.planner->config().N));
      mo.capacity = c.planner->config().N;
    }
    if (PlannerState::create(*c.planner, ExecOptions{}, &c.planner_state, &e) != TP_OK) return failure(cmd, e.text);
  }

  // every floor plan loads before anything is written
  for (const std::string& f : c.floorplans) {
    sim::World w;
    if (sim::load_floorplan(f, c.setup.source.m_per_px, c.seed, &w, &e) != TP_OK) return failure(cmd, f + ": " + e.text);
  }
  return -1;
}

nlohmann::json nav_episode_json(int world, int episode, const sim::NavEpisodeResult& x) {
  return {{"world", world}, {"episode", episode}, {"target", x.target}, {"hops", x.hops},
          {"geodesic", x.geodesic}, {"success", x.success}, {"spl", x.spl}, {"steps", x.steps},
          {"path_length", x.path_length}, {"final_geodesic", x.final_geodesic},
          {"outcome", nav_outcome_name(x.outcome)}, {"replans", x.replans}, {"loop_replans", x.loop_replans},
          {"plans_computed", x.plans}};
}

nlohmann::json describe_nav_world(const char* cmd, int w, uint64_t seed, const sim::NavWorldSetup& setup,
                                  const sim::PreparedNavWorld& prepared, const data::Graph& graph, bool quiet) {
  const sim::BuiltMap& m = prepared.map;
  const std::string& plan = setup.source.floorplan;
  int true_edges = 0, noisy_edges = 0;
  for (int i = 0; i < graph.n; ++i)
    for (int j = i + 1; j < graph.n; ++j) {
      true_edges += graph.adjacency(i, j) > 0.5f;
      noisy_edges += graph.probability(i, j) > 0.5f;
    }
  nlohmann::json j = {{"seed", seed}, {"nodes", graph.n}, {"node_candidates", m.candidates}, {"coverage", m.coverage},
                      {"true_edges", true_edges}, {"edges_above_half", noisy_edges}, {"episodes", prepared.episodes.size()}};
  if (!plan.empty()) j["floorplan"] = plan;
  if (!quiet)
    std::printf("world %d (seed %llu%s%s): %d nodes kept of %d dropped, %d true edges, %d with E > 0.5, coverage %.0f%%, "
                "%zu episodes\n", w, (unsigned long long)seed, plan.empty() ? "" : ", ", plan.c_str(), graph.n,
                m.candidates, true_edges, noisy_edges, 100.0 * double(m.coverage), prepared.episodes.size());
  const sim::EpisodeSampling& es = setup.episodes;
  if (int(prepared.episodes.size()) < es.count)
    std::fprintf(stderr, "topoplan %s: world %d: %zu of %d episodes (no more start-target pairs >= %d hops and >= %g m "
                 "apart; see --min-hops, --min-geodesic)\n", cmd, w, prepared.episodes.size(), es.count, es.min_hops,
                 double(es.min_geodesic));
  return j;
}

void print_nav_setup(const NavCli& c, bool on_truth) {
  if (c.planner)
    std::printf("neural planner: %s (N = %d, input %s)\n", c.planner_weights.c_str(), c.planner->config().N,
                on_truth ? "ground-truth adjacency: plans on the ground-truth map" : "edge probabilities");
  if (c.link) std::printf("map edges: f_link on rendered node views (%s, K = %d)\n", c.link_weights.c_str(), c.link->config().K);
  else std::printf("map edges: structured noise model (sigma %.2f)\n", double(c.setup.map.noise));
  if (c.learned.policy)
    std::printf("local controller: learned policy %s (%s)\n", c.policy_weights.c_str(),
                c.learned.controller->sampling() ? "actions sampled from its softmax" : "argmax of the actor");
  else std::printf("local controller: pursuit (geometric stand-in for the learned local policy)\n");
}

}  // namespace tp::cli
