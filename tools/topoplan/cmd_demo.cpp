// topoplan demo: the hierarchical navigation of the paper (section 3, Table 3) end to end in the
// simulator: per world (a generated apartment or a floor plan) a map built from an exploration
// walk (sim/explore.h), navigation episodes to places stored as map nodes run with the Navigator
// and a local controller (sim/nav_episode.h), success and SPL per planner, pictures and a GIF of
// the first episode (viz/episode_draw.h). docs/navigation.md describes the protocol.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "data/directories.h"
#include "data/graph.h"
#include "sim/explore.h"
#include "sim/floorplan.h"
#include "sim/learned_map.h"
#include "sim/nav_episode.h"
#include "topoplan/cli.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/policy.h"
#include "viz/episode_draw.h"

namespace tp::cli {
namespace {

constexpr const char* kShippedWeights = "weights/planner_probs_embedded.tpw";
constexpr const char* kShippedLinkWeights = "weights/link_embedded.tpw";

constexpr const char* kUsage =
    "usage: topoplan demo [--seed S] [--worlds W] [--floorplan F.png|F.txt[,F2...] [--m-per-px M]]\n"
    "                     [--episodes E] [--planner P] [--weights F.tpw] [--sample] [--fallback F] [--lambda L] [--threshold T]\n"
    "                     [--nodes N] [--explore-steps K] [--noise SIGMA] [--replan-steps M] [--max-steps S]\n"
    "                     [--controller pursuit|policy] [--policy F.tpw] [--paper-replan] [--nearest-any]\n"
    "                     [--min-hops H] [--min-geodesic G] [--out DIR] [--no-gif] [--graphs DIR] [--json]\n"
    "                     [--link-weights F.tpw | --noise-links]\n"
    "  W worlds, world w seeded S+w: generated apartments, or the floor plans given (world w is plan\n"
    "  w mod count; W defaults to the count). Each is explored by a frontier walk of K (1200) steps\n"
    "  that drops a node every metre into a TopoMap of N nodes (eq. 7 replacement); each node's RGB-D\n"
    "  view is rendered at its pose, the encoder gives its features and f_link the edges E (link\n"
    "  weights: --link-weights, else " "weights/link_embedded.tpw found as the planner's are; without them,\n"
    "  or with --noise-links, E comes from the structured noise model of docs/navigation.md with\n"
    "  --noise SIGMA); then E episodes: the target is a\n"
    "  map node (the place an image goal shows) >= H (2) hops from the start on the ground-truth graph\n"
    "  and >= G (2) m of driving away (small floor plans may need less);\n"
    "  the Navigator re-plans every M steps (default 10) and the pursuit controller (the stand-in\n"
    "  for the learned local policy) drives; success = STOP within 0.2 m (geodesic) of the target\n"
    "  place within S (500) steps; SPL on geodesic distance.\n"
    "  --planner  neural | threshold | custom-cost | bellman-ford | oracle (Dijkstra on the\n"
    "             ground-truth graph: the paper's graph oracle) | all (every one, same episodes;\n"
    "             neural deterministic and sampling when weights exist). Default: neural when\n"
    "             weights exist, else custom-cost. Weights: --weights, else " "weights/planner_probs_embedded.tpw\n"
    "             in the current directory, the source tree, or next to the program (<exe>/../../weights)\n"
    "  --sample   neural: sample the next node from A (seeded) instead of its argmax\n"
    "  --fallback F  the neural rows (with --planner all: added rows) where F chooses when the\n"
    "             argmax chain from the current node loops (sample, threshold, custom-cost,\n"
    "             bellman-ford). Column loops: mean re-plans per episode whose chain looped\n"
    "  --controller policy --policy F.tpw: the learned local policy on rendered RGB-D\n"
    "  --paper-replan  re-plan from the nearest node's next hop always (no keep_waypoint)\n"
    "  --nearest-any   the current node is the nearest node, even behind a wall\n"
    "  --out DIR  pictures (default build/demo): episode0_<planner>.png, episode0.gif\n"
    "  --graphs DIR    every built map as a graph file DIR/map_<seed>.json (trainable, with E*)\n"
    "  --json     one JSON object with every episode and the averages\n";

// The shipped planner, wherever the demo runs from: the current directory, the source tree the
// program was built from, next to the program (build/bin/topoplan -> build/bin/../../weights).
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

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  for (std::size_t at = 0, comma; at <= s.size(); at = comma + 1)
    if ((comma = std::min(s.find(',', at), s.size())) > at) out.push_back(s.substr(at, comma - at));
  return out;
}

nlohmann::json episode_json(int world, int episode, const sim::NavEpisodeResult& x) {
  return {{"world", world}, {"episode", episode}, {"target", x.target}, {"hops", x.hops},
          {"geodesic", x.geodesic}, {"success", x.success}, {"spl", x.spl}, {"steps", x.steps},
          {"path_length", x.path_length}, {"final_geodesic", x.final_geodesic},
          {"outcome", nav_outcome_name(x.outcome)}, {"replans", x.replans}, {"loop_replans", x.loop_replans},
          {"plans_computed", x.plans}};
}

int run_demo(const std::vector<std::string>& args) {
  const std::vector<std::string> flags = {"json", "help", "sample", "no-gif", "nearest-any", "paper-replan", "noise-links"};
  Args a(args, flags);
  if (a.has("help")) return std::printf("%s", kUsage), 0;
  std::vector<std::string> known = {"seed", "worlds", "floorplan", "m-per-px", "episodes", "planner", "weights",
                                    "lambda", "threshold", "nodes", "explore-steps", "noise", "replan-steps",
                                    "controller", "policy", "max-steps", "out", "graphs", "min-hops", "min-geodesic",
                                    "fallback", "link-weights"};
  known.insert(known.end(), flags.begin(), flags.end());
  const auto unknown = a.unknown(known);
  if (!unknown.empty()) return usage_error("demo", "unknown option --" + unknown[0] + "\n" + kUsage);
  sim::WorldSource source;
  sim::MapBuildOptions mo;
  sim::EpisodeSampling es;
  sim::NavRunOptions no;
  const uint64_t seed = uint64_t(a.get_int("seed", 1));
  const std::vector<std::string> floorplans = split_list(a.get("floorplan"));
  source.m_per_px = float(a.get_double("m-per-px", source.m_per_px));
  const int worlds = a.get_int32("worlds", floorplans.empty() ? 1 : int(floorplans.size()));
  es.count = a.get_int32("episodes", 10);
  es.min_hops = a.get_int32("min-hops", es.min_hops);
  es.min_geodesic = float(a.get_double("min-geodesic", es.min_geodesic));
  mo.capacity = a.get_int32("nodes", mo.capacity);
  mo.steps = a.get_int32("explore-steps", mo.steps);
  mo.noise = float(a.get_double("noise", mo.noise));
  NavigatorOptions& nav = no.navigator;
  nav.plan.lambda = float(a.get_double("lambda", nav.plan.lambda));
  nav.plan.threshold = float(a.get_double("threshold", nav.plan.threshold));
  nav.replan_steps = a.get_int32("replan-steps", nav.replan_steps);
  nav.max_steps = a.get_int32("max-steps", nav.max_steps);
  nav.keep_waypoint = !a.has("paper-replan");
  LoopFallback fallback = LoopFallback::None;
  if (!parse_loop_fallback(a.get("fallback", "none").c_str(), &fallback))
    return usage_error("demo", "--fallback must be none, sample, threshold, custom-cost or bellman-ford");
  no.node_filter = !a.has("nearest-any");
  if (std::getenv("TOPOPLAN_DEMO_TRACE")) no.trace = stderr;
  const std::string out = a.get("out", "build/demo"), graphs = a.get("graphs");
  const bool json = a.has("json"), gif = !a.has("no-gif");
  if (!a.ok()) return usage_error("demo", a.error());
  if (worlds < 1 || worlds > 1000) return usage_error("demo", "--worlds must be in 1..1000");
  if (es.count < 1 || es.count > 10000) return usage_error("demo", "--episodes must be in 1..10000");
  if (es.min_hops < 1 || !(es.min_geodesic >= 0)) return usage_error("demo", "--min-hops must be >= 1, --min-geodesic >= 0");
  if (mo.capacity < 2 || mo.capacity > 256) return usage_error("demo", "--nodes must be in 2..256");
  if (mo.steps < 10) return usage_error("demo", "--explore-steps must be >= 10");
  if (!(mo.noise >= 0 && mo.noise <= 1)) return usage_error("demo", "--noise must be in [0, 1]");
  if (!(nav.plan.lambda >= 0 && std::isfinite(nav.plan.lambda))) return usage_error("demo", "--lambda must be >= 0");
  if (!(nav.plan.threshold >= 0 && nav.plan.threshold <= 1)) return usage_error("demo", "--threshold must be in [0, 1]");
  if (nav.replan_steps < 1 || nav.max_steps < 1) return usage_error("demo", "--replan-steps and --max-steps must be >= 1");
  if (!(source.m_per_px > 0 && std::isfinite(source.m_per_px))) return usage_error("demo", "--m-per-px must be > 0");
  if (a.has("floorplan") && floorplans.empty()) return usage_error("demo", "--floorplan needs a file");

  // the local controller
  const std::string controller = a.get("controller", "pursuit");
  if (controller != "pursuit" && controller != "policy") return usage_error("demo", "--controller must be pursuit or policy");
  if (controller == "policy" && !a.has("policy")) return usage_error("demo", "--controller policy needs --policy F.tpw");
  ErrorDetail e;
  WeightFile policy_file;
  sim::LearnedController learned;
  if (controller == "policy" && (WeightFile::open(a.get("policy").c_str(), &policy_file, &e) != TP_OK ||
                                 sim::load_learned_controller(policy_file, &learned, &e) != TP_OK))
    return failure("demo", a.get("policy") + ": " + e.text);

  // the link classifier (encoder + f_link): E of the maps, when weights exist
  if (a.has("noise-links") && a.has("link-weights")) return usage_error("demo", "--noise-links and --link-weights exclude each other");
  std::vector<std::string> link_tried;
  const std::string link_weights =
      a.has("noise-links") ? std::string() : a.has("link-weights") ? a.get("link-weights") : find_shipped_weights(kShippedLinkWeights, &link_tried);
  WeightFile link_file;
  std::unique_ptr<LinkClassifier> link;
  if (!link_weights.empty()) {
    if (WeightFile::open(link_weights.c_str(), &link_file, &e) != TP_OK || LinkClassifier::load(link_file, &link, &e) != TP_OK)
      return failure("demo", link_weights + ": " + e.text);
    mo.edges = sim::MapEdges::None;  // the same walk and nodes; E from f_link (sim/learned_map.h)
  } else if (!a.has("noise-links")) {
    std::string paths;
    for (const std::string& p : link_tried) paths += (paths.empty() ? "" : ", ") + p;
    std::fprintf(stderr, "topoplan demo: no link weights at %s: map edges from the noise model (--noise)\n", paths.c_str());
  }

  // the neural planner, when weights exist
  std::vector<std::string> tried;
  const std::string weights = a.has("weights") ? a.get("weights") : find_shipped_weights(kShippedWeights, &tried);
  const std::string planner_arg = a.get("planner", weights.empty() ? "custom-cost" : "neural");
  WeightFile file;
  std::unique_ptr<PlannerGnn> model;
  std::unique_ptr<PlannerState> state;
  if ((planner_arg == "neural" || planner_arg == "all") && !weights.empty()) {
    if (WeightFile::open(weights.c_str(), &file, &e) != TP_OK) return failure("demo", weights + ": " + e.text);
    if (file.kind() != ModelKind::Planner)
      return failure("demo", weights + " holds a " + model_kind_name(file.kind()) + " model, not a planner");
    if (PlannerGnn::load(file, &model, &e) != TP_OK) return failure("demo", weights + ": " + e.text);
    if (model->config().use_visual)
      return failure("demo", weights + ": this planner needs visual features; the demo's maps have none (use a "
                                       "planner trained without visual features)");
    if (mo.capacity > model->config().N) {
      if (a.has("nodes"))
        return usage_error("demo", "--nodes " + std::to_string(mo.capacity) + " exceeds the planner's N = " +
                                       std::to_string(model->config().N));
      mo.capacity = model->config().N;
    }
    if (PlannerState::create(*model, ExecOptions{}, &state, &e) != TP_OK) return failure("demo", e.text);
  }
  std::string paths;
  for (const std::string& p : tried) paths += (paths.empty() ? "" : ", ") + p;
  if (planner_arg == "neural" && !model)
    return failure("demo", "--planner neural needs --weights F.tpw (no planner weights at " + paths +
                               "); try --planner custom-cost");
  if (!model && !a.has("planner"))
    std::fprintf(stderr, "topoplan demo: no planner weights at %s: the neural rows are not run, custom-cost runs instead\n", paths.c_str());
  if (!model && planner_arg == "all")
    std::fprintf(stderr, "topoplan demo: no planner weights at %s: rows neural and neural-sampling dropped (pass --weights F.tpw)\n", paths.c_str());

  // the planners to compare
  std::vector<sim::NavRun> runs;
  if (sim::nav_runs(planner_arg, a.has("sample"), model.get(), &runs, &e) != TP_OK)
    return usage_error("demo", std::string("--planner: ") + e.text);
  // with a loop fallback: the neural rows again with it ("all"), or the neural row with it
  for (std::size_t r = 0, count = runs.size(); fallback != LoopFallback::None && r < count; ++r) {
    if (runs[r].planner != PlannerKind::Neural) continue;
    sim::NavRun with = runs[r];
    with.fallback = fallback;
    with.name += std::string("+") + loop_fallback_name(fallback);
    if (planner_arg == "all") runs.push_back(with);
    else runs[r] = with;
  }

  // every floor plan loads before anything is written
  for (const std::string& f : floorplans) {
    sim::World w;
    if (sim::load_floorplan(f, source.m_per_px, seed, &w, &e) != TP_OK) return failure("demo", f + ": " + e.text);
  }
  for (const std::string& dir : {out, graphs})
    if (!dir.empty() && data::make_directories(dir, &e) != TP_OK) return failure("demo", e.text);
  if (!json) {
    if (model)
      std::printf("neural planner: %s (N = %d, input %s)\n", weights.c_str(), model->config().N,
                  runs.back().on_truth ? "ground-truth adjacency: plans on the ground-truth map" : "edge probabilities");
    if (link) std::printf("map edges: f_link on rendered node views (%s, K = %d)\n", link_weights.c_str(), link->config().K);
    else std::printf("map edges: structured noise model (sigma %.2f)\n", double(mo.noise));
    if (learned.policy) std::printf("local controller: learned policy %s (argmax of the actor)\n", a.get("policy").c_str());
    else std::printf("local controller: pursuit (geometric stand-in for the learned local policy)\n");
  }

  const sim::NavAgent agent = learned.policy ? learned.agent(model.get(), state.get()) : sim::NavAgent{model.get(), state.get()};
  nlohmann::json jworlds = nlohmann::json::array(), jruns = nlohmann::json::array();
  std::vector<std::vector<sim::NavEpisodeResult>> results(runs.size());
  std::vector<std::pair<int, int>> ids;  // (world, episode), the same for every run
  std::vector<std::string> written;
  Progress progress("demo", int64_t(worlds) * es.count * int64_t(runs.size()), "episode");
  int64_t done = 0;
  for (int w = 0; w < worlds; ++w) {
    const uint64_t wseed = seed + uint64_t(w);
    if (!floorplans.empty()) source.floorplan = floorplans[std::size_t(w) % floorplans.size()];
    sim::NavWorld world;  // the world, its map built from exploration, its episodes
    sim::BuiltMap m;
    if (sim::make_nav_world(source, wseed, sim::RobotSpec(), &world, &e) != TP_OK)
      return failure("demo", (source.floorplan.empty() ? "" : source.floorplan + ": ") + e.text);
    sim::FrontierExplorer explorer(world);
    if (sim::build_map(world, explorer, mo, wseed, nullptr, &m, &e) != TP_OK) return failure("demo", std::string("map: ") + e.text);
    if (link && sim::learn_map_links(world, *link, &m, &e) != TP_OK) return failure("demo", std::string("map links: ") + e.text);
    const std::vector<sim::NavEpisode> eps = sim::sample_nav_episodes(world, m, es, wseed);
    const data::Graph graph = sim::map_to_graph(m, mo, source);
    if (!graphs.empty() && data::write_graph_json(graphs + "/map_" + std::to_string(wseed) + ".json", graph, &e) != TP_OK)
      return failure("demo", e.text);
    int true_edges = 0, noisy_edges = 0;
    for (int i = 0; i < graph.n; ++i)
      for (int j = i + 1; j < graph.n; ++j) {
        true_edges += graph.adjacency(i, j) > 0.5f;
        noisy_edges += graph.probability(i, j) > 0.5f;
      }
    jworlds.push_back({{"seed", wseed}, {"nodes", graph.n}, {"node_candidates", m.candidates}, {"coverage", m.coverage},
                       {"true_edges", true_edges}, {"edges_above_half", noisy_edges}, {"episodes", eps.size()}});
    if (!source.floorplan.empty()) jworlds.back()["floorplan"] = source.floorplan;
    if (!json)
      std::printf("world %d (seed %llu%s%s): %d nodes kept of %d dropped, %d true edges, %d with E > 0.5, coverage %.0f%%, "
                  "%zu episodes\n", w, (unsigned long long)wseed, source.floorplan.empty() ? "" : ", ",
                  source.floorplan.c_str(), graph.n, m.candidates, true_edges, noisy_edges, 100.0 * double(m.coverage), eps.size());
    if (int(eps.size()) < es.count)
      std::fprintf(stderr, "topoplan demo: world %d: %zu of %d episodes (no more start-target pairs >= %d hops and >= %g m "
                   "apart; see --min-hops, --min-geodesic)\n", w, eps.size(), es.count, es.min_hops, double(es.min_geodesic));
    for (std::size_t r = 0; r < runs.size(); ++r) {
      for (std::size_t k = 0; k < eps.size(); ++k) {
        sim::NavEpisodeResult res;
        sim::NavRecording rec;
        const bool picture = w == 0 && k == 0;
        if (sim::run_nav_episode(world, m, eps[k], runs[r], no, agent, wseed * 1000003ULL + k, &res, picture ? &rec : nullptr,
                                 &e) != TP_OK)
          return failure("demo", runs[r].name + ": " + e.text);
        if (picture) {
          std::vector<cv::Mat> frames;
          const bool last = gif && r + 1 == runs.size();
          const std::string png = out + "/episode0_" + runs[r].name + ".png";
          if (viz::write_image(png, viz::draw_nav_episode(world, m, eps[k], res, rec, runs[r].name, last ? &frames : nullptr), &e) != TP_OK ||
              (last && viz::write_video(out + "/episode0.gif", frames, 12.0, &e) != TP_OK))
            return failure("demo", e.text);
          written.push_back(png);
          if (last) written.push_back(out + "/episode0.gif");
        }
        results[r].push_back(res);
        if (r == 0) ids.emplace_back(w, int(k));
        progress.update(++done, runs[r].name);
      }
    }
  }
  progress.finish();

  // report
  if (!json)
    std::printf("\n%-28s %9s %8s %8s %9s %9s %7s\n", "planner", "episodes", "success", "SPL", "steps", "passes", "loops");
  for (std::size_t r = 0; r < runs.size(); ++r) {
    const sim::NavSummary s = sim::summarize(results[r]);
    nlohmann::json jeps = nlohmann::json::array();
    for (std::size_t k = 0; k < results[r].size(); ++k) {
      const sim::NavEpisodeResult& x = results[r][k];
      jeps.push_back(episode_json(ids[k].first, ids[k].second, x));
      if (!json && (runs.size() == 1 || es.count <= 10))
        std::printf("  %-14s w%d e%-3d target %2d hops %d geodesic %5.2f m: %-8s SPL %.3f steps %3d path %5.2f m\n",
                    runs[r].name.c_str(), ids[k].first, ids[k].second, x.target, x.hops, double(x.geodesic),
                    x.success ? "success" : nav_outcome_name(x.outcome), double(x.spl), x.steps, double(x.path_length));
    }
    jruns.push_back({{"planner", runs[r].name}, {"episodes", s.episodes}, {"success_rate", s.success_rate},
                     {"spl", s.spl}, {"mean_steps", s.mean_steps}, {"mean_plans_computed", s.mean_plans},
                     {"mean_loop_replans", s.mean_loop_replans}, {"per_episode", jeps}});
    if (!json)
      std::printf("%-28s %9zu %8.3f %8.3f %9.1f %9.2f %7.2f\n", runs[r].name.c_str(), s.episodes, s.success_rate, s.spl,
                  s.mean_steps, s.mean_plans, s.mean_loop_replans);
  }
  if (json) {
    const nlohmann::json j = {{"seed", seed}, {"controller", controller}, {"weights", model ? weights : std::string()},
                              {"lambda", nav.plan.lambda}, {"threshold", nav.plan.threshold}, {"replan_steps", nav.replan_steps},
                              {"max_steps", nav.max_steps}, {"noise", mo.noise}, {"link_weights", link_weights},
                              {"edges", link ? "f_link" : "noise"}, {"worlds", jworlds},
                              {"planners", jruns}, {"files", written}};
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    for (const std::string& f : written) std::printf("wrote %s\n", f.c_str());
  }
  return 0;
}

}  // namespace

static Registration reg{"demo", "navigation demo: world, map from exploration, planner + local controller, success/SPL",
                        run_demo};

}  // namespace tp::cli
