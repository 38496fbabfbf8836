// topoplan demo: the hierarchical navigation of the paper (section 3, Table 3) end to end in the
// simulator: per world (a generated apartment or a floor plan) a map built from an exploration
// walk (sim/explore.h), navigation episodes to places stored as map nodes run with the Navigator
// and a local controller (sim/nav_episode.h), success and SPL per planner, pictures and a GIF of
// the first episode (viz/episode_draw.h). docs/navigation.md describes the protocol.
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "data/directories.h"
#include "data/graph.h"
#include "sim/explore.h"
#include "sim/nav_episode.h"
#include "sim/nav_setup.h"
#include "topoplan/cli.h"
#include "topoplan/nav_cli.h"
#include "viz/episode_draw.h"

namespace tp::cli {
namespace {

constexpr const char* kUsage =
    "usage: topoplan demo [--seed S] [--worlds W] [--floorplan F.png|F.txt[,F2...] [--m-per-px M]]\n"
    "                     [--episodes E] [--planner P] [--weights F.tpw] [--sample] [--fallback F] [--lambda L] [--threshold T]\n"
    "                     [--nodes N] [--explore-steps K] [--noise SIGMA] [--replan-steps M] [--max-steps S]\n"
    "                     [--controller pursuit|policy|policy-sampled] [--policy F.tpw] [--paper-replan] [--nearest-any]\n"
    "                     [--min-hops H] [--min-geodesic G] [--out DIR] [--no-gif] [--graphs DIR] [--json]\n"
    "                     [--link-weights F.tpw | --noise-links]\n"
    "  Per world: a map from exploration, E episodes (default 10) to map nodes, driven by the\n"
    "  Navigator and the local controller (default: the shipped learned policy, argmax; pursuit\n"
    "  when no policy weights are found); success and SPL per planner.\n"
    "  --planner  neural | threshold | custom-cost | bellman-ford | oracle (Dijkstra on the\n"
    "             ground-truth graph: the paper's graph oracle) | random | all (oracle, threshold,\n"
    "             custom-cost, neural deterministic and sampling when weights exist; same episodes)\n"
    "             | table3 (the paper's rows and order). Default: neural when weights exist, else\n"
    "             custom-cost. `topoplan eval-nav` is the evaluation (intervals, m sweep, panels)\n"
    "  --sample   neural: sample the next node from A (seeded) instead of its argmax\n"
    "  --fallback F  the neural rows (with --planner all: added rows) where F chooses when the\n"
    "             argmax chain from the current node loops (sample, threshold, custom-cost,\n"
    "             bellman-ford). Column loops: mean re-plans per episode whose chain looped\n"
    "  --out DIR  pictures (default build/demo): episode0_<planner>.png, episode0.gif\n"
    "  --graphs DIR    every built map as a graph file DIR/map_<seed>.json (trainable, with E*)\n"
    "  --json     one JSON object with every episode and the averages\n"
    "shared options:\n";

int run_demo(const std::vector<std::string>& args) {
  std::vector<std::string> flags = {"json", "help", "sample", "no-gif"};
  for (const std::string& f : nav_cli_flags()) flags.push_back(f);
  Args a(args, flags);
  if (a.has("help")) return std::printf("%s%s", kUsage, kNavCliUsage), 0;
  std::vector<std::string> known = nav_cli_options();
  for (const char* k : {"planner", "out", "graphs", "fallback"}) known.push_back(k);
  known.insert(known.end(), flags.begin(), flags.end());
  const auto unknown = a.unknown(known);
  if (!unknown.empty()) return usage_error("demo", "unknown option --" + unknown[0] + "\n" + kUsage);
  LoopFallback fallback = LoopFallback::None;
  if (!parse_loop_fallback(a.get("fallback", "none").c_str(), &fallback))
    return usage_error("demo", "--fallback must be none, sample, threshold, custom-cost or bellman-ford");
  const std::string out = a.get("out", "build/demo"), graphs = a.get("graphs");
  const bool json = a.has("json"), gif = !a.has("no-gif");
  const std::string planner_arg = a.get("planner", "");
  NavCli c;
  const bool wants_neural = planner_arg.empty() || planner_arg == "neural" || planner_arg == "all" || planner_arg == "table3";
  NavCliDefaults defaults;
  defaults.controller = "policy";  // the shipped local policy when it is found, else pursuit
  if (const int rc = parse_nav_cli(a, "demo", defaults, wants_neural, &c); rc >= 0) return rc;
  const std::string planner = planner_arg.empty() ? (c.planner ? "neural" : "custom-cost") : planner_arg;
  if (planner == "neural" && !c.planner)
    return failure("demo", "--planner neural needs --weights F.tpw (no planner weights at " + c.planner_missing +
                               "); try --planner custom-cost");
  if (!c.planner && planner_arg.empty())
    std::fprintf(stderr, "topoplan demo: no planner weights at %s: the neural rows are not run, custom-cost runs instead\n",
                 c.planner_missing.c_str());
  if (!c.planner && (planner == "all" || planner == "table3"))
    std::fprintf(stderr, "topoplan demo: no planner weights at %s: rows neural and neural-sampling dropped (pass --weights F.tpw)\n",
                 c.planner_missing.c_str());

  // the planners to compare
  std::vector<sim::NavRun> runs;
  ErrorDetail e;
  if (sim::nav_runs(planner, a.has("sample"), c.planner.get(), &runs, &e) != TP_OK)
    return usage_error("demo", std::string("--planner: ") + e.text);
  // with a loop fallback: the neural rows again with it ("all"), or the neural row with it
  for (std::size_t r = 0, count = runs.size(); fallback != LoopFallback::None && r < count; ++r) {
    if (runs[r].planner != PlannerKind::Neural) continue;
    sim::NavRun with = runs[r];
    with.fallback = fallback;
    with.name += std::string("+") + loop_fallback_name(fallback);
    if (planner == "all" || planner == "table3") runs.push_back(with);
    else runs[r] = with;
  }
  for (const std::string& dir : {out, graphs})
    if (!dir.empty() && data::make_directories(dir, &e) != TP_OK) return failure("demo", e.text);
  bool on_truth = false;
  for (const sim::NavRun& r : runs) on_truth = on_truth || (r.planner == PlannerKind::Neural && r.on_truth);
  if (!json) print_nav_setup(c, on_truth);
  const sim::NavRunOptions& no = c.run;
  const NavigatorOptions& nav = no.navigator;
  const sim::MapBuildOptions& mo = c.setup.map;
  const sim::EpisodeSampling& es = c.setup.episodes;

  const sim::NavAgent agent = c.agent();
  nlohmann::json jworlds = nlohmann::json::array(), jruns = nlohmann::json::array();
  std::vector<std::vector<sim::NavEpisodeResult>> results(runs.size());
  std::vector<std::pair<int, int>> ids;  // (world, episode), the same for every run
  std::vector<std::string> written;
  Progress progress("demo", int64_t(c.worlds) * es.count * int64_t(runs.size()), "episode");
  int64_t done = 0;
  for (int w = 0; w < c.worlds; ++w) {
    const uint64_t wseed = c.world_seed(w);
    const sim::NavWorldSetup setup = c.world_setup(w);
    const sim::WorldSource& source = setup.source;
    sim::PreparedNavWorld prepared;  // the world, its map built from exploration, its episodes
    if (sim::prepare_nav_world(setup, wseed, &prepared, &e) != TP_OK) return failure("demo", e.text);
    sim::NavWorld& world = prepared.world;
    const sim::BuiltMap& m = prepared.map;
    const std::vector<sim::NavEpisode>& eps = prepared.episodes;
    const data::Graph graph = sim::map_to_graph(m, mo, source);
    if (!graphs.empty() && data::write_graph_json(graphs + "/map_" + std::to_string(wseed) + ".json", graph, &e) != TP_OK)
      return failure("demo", e.text);
    jworlds.push_back(describe_nav_world("demo", w, wseed, setup, prepared, graph, json));
    for (std::size_t r = 0; r < runs.size(); ++r) {
      for (std::size_t k = 0; k < eps.size(); ++k) {
        sim::NavEpisodeResult res;
        sim::NavRecording rec;
        const bool picture = w == 0 && k == 0;
        if (sim::run_nav_episode(world, m, eps[k], runs[r], no, agent, sim::nav_episode_seed(wseed, k), &res, picture ? &rec : nullptr,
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
      jeps.push_back(nav_episode_json(ids[k].first, ids[k].second, x));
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
    const nlohmann::json j = {{"seed", c.seed}, {"controller", c.controller}, {"policy", c.policy_weights},
                              {"stop_gate", c.learned.controller ? double(c.learned.controller->stop_gate()) : 0.0},
                              {"weights", c.planner ? c.planner_weights : std::string()},
                              {"lambda", nav.plan.lambda}, {"threshold", nav.plan.threshold}, {"replan_steps", nav.replan_steps},
                              {"max_steps", nav.max_steps}, {"noise", mo.noise}, {"link_weights", c.link_weights},
                              {"edges", c.link ? "f_link" : "noise"}, {"worlds", jworlds},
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
