// topoplan eval-nav: the paper's Table 3 in the simulator. On test worlds (generated apartments
// whose seeds no training or tuning run used, or floor plans from files), every row of the table
// navigates the same episodes on the same maps built from exploration (sim/nav_setup.h), driven
// by the learned local policy (the shipped one unless told otherwise); success and SPL with
// percentile bootstrap intervals over episodes (train/bootstrap.h), the neural rows against each
// symbolic one on the same episodes (paired differences), the re-planning period m swept, and
// pictures: a panel of rollouts (rows = episodes, columns = planners, as the paper's figure 6)
// and a video of one episode with the robot's first-person views. docs/navigation.md, "Table 3".
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "data/directories.h"
#include "sim/nav_episode.h"
#include "sim/nav_setup.h"
#include "topoplan/cli.h"
#include "topoplan/nav_cli.h"
#include "train/bootstrap.h"
#include "viz/draw.h"
#include "viz/episode_draw.h"

namespace tp::cli {
namespace {

constexpr const char* kUsage =
    "usage: topoplan eval-nav [--planner table3|all|P] [--replan-steps M1[,M2...]] [--resamples B]\n"
    "                         [--image-goal-policy F.tpw [--goal-encoder LINK.tpw]] [--panels K] [--out DIR]\n"
    "                         [--no-gif] [--json]\n"
    "                         [shared options]\n"
    "  The paper's Table 3 on --worlds W (10) test worlds x --episodes E (10): every row on the same\n"
    "  maps and episodes, driven by the local controller (default: the learned policy). Rows\n"
    "  (--planner table3, the default): random (random actions, an oracle STOP within 0.2 m),\n"
    "  threshold, custom-cost, neural-sampling and neural (with planner weights), oracle (Dijkstra\n"
    "  on the ground-truth graph), and image-goal RL (an end-to-end policy given the target place's\n"
    "  view, no map: --image-goal-policy F.tpw, else weights/policy_imagegoal_embedded.tpw; without\n"
    "  one the row is reported missing; a policy trained with train-policy --goal-encoder reads the\n"
    "  goal through --goal-encoder, by default the maps' f_link file). Success and SPL with 95 %\n"
    "  percentile bootstrap intervals over episodes (B = 1000 resamples, seeded); each neural row\n"
    "  minus each symbolic row on the same episodes (paired).\n"
    "  --replan-steps  the re-planning periods m to sweep (default 10): one table per m\n"
    "  --panels K  panels.png: the first K episodes (rows) by every planner (columns), first m\n"
    "  --out DIR   pictures (default build/eval-nav): panels.png, episode.gif (the first episode of\n"
    "              the neural row, else the last row, with the robot's RGB-D views)\n"
    "  --json      one JSON object: worlds, one table per m (rows, per-episode results,\n"
    "              comparisons, the paper's values), hops, the missing rows and the files written\n"
    "  Hops: the local controller alone on every hop the oracle row's navigation handed it (first\n"
    "  m): a point-goal episode from where the robot was to the waypoint, success = STOP within\n"
    "  0.2 m (geodesic) of it within --max-steps actions.\n"
    "  Test worlds: generated apartments seeded S.. S+W-1 (default 1..10; the symbolic planners'\n"
    "  lambda and threshold were tuned on seeds 101-104, docs/navigation.md), or floor plans.\n"
    "shared options:\n";

// The paper's Table 3 (success, SPL), by our row names.
struct PaperRow {
  const char* row;
  double success, spl;
};
constexpr PaperRow kPaper[] = {{"random", 0.152, 0.111},        {"image-goal-rl", 0.548, 0.248},
                               {"threshold", 0.621, 0.527},     {"custom-cost", 0.707, 0.585},
                               {"neural-sampling", 0.966, 0.796}, {"neural", 0.983, 0.877},
                               {"oracle", 0.963, 0.882}};
const PaperRow* paper_row(const std::string& name) {
  for (const PaperRow& p : kPaper)
    if (name == p.row) return &p;
  return nullptr;
}

using train::interval_json;

struct RowStats {
  train::Interval success, spl;
  double mean_steps = 0;
};

std::vector<double> column(const std::vector<sim::NavEpisodeResult>& rs, bool spl) {
  std::vector<double> v;
  for (const sim::NavEpisodeResult& r : rs) v.push_back(spl ? double(r.spl) : double(r.success));
  return v;
}

// Rows by decreasing success (ties: SPL), as "a > b > c".
std::string ordering(const std::vector<std::pair<std::string, std::pair<double, double>>>& rows) {
  auto sorted = rows;
  std::stable_sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
  std::string out;
  for (const auto& r : sorted) out += (out.empty() ? "" : " > ") + r.first;
  return out;
}

int run_eval_nav(const std::vector<std::string>& args) {
  std::vector<std::string> flags = {"json", "help", "no-gif"};
  for (const std::string& f : nav_cli_flags()) flags.push_back(f);
  Args a(args, flags);
  if (a.has("help")) return std::printf("%s%s", kUsage, kNavCliUsage), 0;
  std::vector<std::string> known = nav_cli_options();
  for (const char* k : {"planner", "out", "resamples", "panels", "image-goal-policy", "goal-encoder"}) known.push_back(k);
  known.insert(known.end(), flags.begin(), flags.end());
  const auto unknown = a.unknown(known);
  if (!unknown.empty()) return usage_error("eval-nav", "unknown option --" + unknown[0] + "\n" + kUsage);
  const std::string planner = a.get("planner", "table3"), out = a.get("out", "build/eval-nav");
  const int resamples = a.get_int32("resamples", 1000), panels = a.get_int32("panels", 3);
  const bool json = a.has("json"), gif = !a.has("no-gif");
  if (!a.ok()) return usage_error("eval-nav", a.error());
  if (resamples < 0 || resamples > 1000000) return usage_error("eval-nav", "--resamples must be in 0..1000000");
  if (panels < 0 || panels > 50) return usage_error("eval-nav", "--panels must be in 0..50");
  NavCliDefaults defaults;
  defaults.worlds = 10;
  defaults.controller = "policy";
  defaults.replan_list = true;
  NavCli c;
  const bool wants_neural = planner == "neural" || planner == "all" || planner == "table3";
  if (const int rc = parse_nav_cli(a, "eval-nav", defaults, wants_neural, &c); rc >= 0) return rc;
  if (planner == "neural" && !c.planner)
    return failure("eval-nav", "--planner neural needs --weights F.tpw (no planner weights at " + c.planner_missing + ")");
  std::vector<sim::NavRun> runs;
  ErrorDetail e;
  if (sim::nav_runs(planner, false, c.planner.get(), &runs, &e) != TP_OK)
    return usage_error("eval-nav", std::string("--planner: ") + e.text);
  if (a.has("image-goal-policy") && planner != "table3")
    return usage_error("eval-nav", "--image-goal-policy is the image-goal row of --planner table3");
  // the image-goal RL row (table3 only): --image-goal-policy, else the shipped one when it exists
  std::vector<std::string> ig_tried;
  const std::string ig_weights = planner != "table3"          ? std::string()
                                 : a.has("image-goal-policy") ? a.get("image-goal-policy")
                                                              : find_shipped_weights(kShippedImageGoalWeights, &ig_tried);
  if (a.has("goal-encoder") && ig_weights.empty())
    return usage_error("eval-nav", "--goal-encoder is the image-goal row's (--planner table3 with an image-goal policy)");
  // the encoder an image-goal policy of 4 channels reads its goal through: --goal-encoder, else the maps' f_link
  const std::string encoder_weights = a.has("goal-encoder") ? a.get("goal-encoder") : c.link_weights;
  std::shared_ptr<const sim::GoalEncoderFile> encoder;
  if (!ig_weights.empty() && !encoder_weights.empty() && sim::load_goal_encoder(encoder_weights, &encoder, &e) != TP_OK)
    return failure("eval-nav", e.text);
  WeightFile ig_file;
  sim::ImageGoalAgent image_goal;
  if (!ig_weights.empty() && (WeightFile::open(ig_weights.c_str(), &ig_file, &e) != TP_OK ||
                              sim::load_image_goal_agent(ig_file, encoder, &image_goal, &e) != TP_OK))
    return failure("eval-nav", ig_weights + ": " + e.text);
  nlohmann::json missing = nlohmann::json::array();
  if (planner == "table3" && image_goal.policy) {
    sim::NavRun ig{"image-goal-rl", PlannerKind::Threshold, false, false};
    ig.image_goal = true;
    runs.insert(runs.begin() + 1, ig);  // after random, as in the paper
  } else if (planner == "table3") {
    std::string paths;
    for (const std::string& p : ig_tried) paths += (paths.empty() ? "" : ", ") + p;
    missing.push_back({{"row", "image-goal-rl"}, {"why", "no image-goal policy at " + paths + " (--image-goal-policy)"}});
  }
  if (planner == "table3" && !c.planner)
    missing.push_back({{"row", "neural, neural-sampling"}, {"why", "no planner weights at " + c.planner_missing}});
  if (data::make_directories(out, &e) != TP_OK) return failure("eval-nav", e.text);
  bool on_truth = false;
  for (const sim::NavRun& r : runs) on_truth = on_truth || (r.planner == PlannerKind::Neural && r.on_truth);
  if (!json) print_nav_setup(c, on_truth);

  // the video's row: the deterministic neural planner when it runs, else the last row
  std::size_t video_row = runs.size() - 1;
  for (std::size_t r = 0; r < runs.size(); ++r)
    if (runs[r].planner == PlannerKind::Neural && !runs[r].sample) video_row = r;

  const std::size_t M = c.replan_steps.size(), R = runs.size();
  std::vector<std::vector<std::vector<sim::NavEpisodeResult>>> results(M, std::vector<std::vector<sim::NavEpisodeResult>>(R));
  std::vector<std::pair<int, int>> ids;  // (world, episode), the same for every row
  std::vector<std::vector<cv::Mat>> panel(std::size_t(panels), std::vector<cv::Mat>(R, cv::Mat()));
  std::vector<cv::Mat> frames;
  std::vector<sim::HopResult> hops;  // the local controller alone on the oracle's hops (first m)
  std::size_t oracle_row = R;
  for (std::size_t r = 0; r < R; ++r)
    if (runs[r].on_truth && runs[r].planner != PlannerKind::Neural) oracle_row = r;
  nlohmann::json jworlds = nlohmann::json::array();
  sim::NavAgent agent = c.agent();
  agent.image_goal = image_goal.policy ? &image_goal : nullptr;
  Progress progress("eval-nav", int64_t(c.worlds) * c.setup.episodes.count * int64_t(R * M), "episode");
  int64_t done = 0;
  for (int w = 0; w < c.worlds; ++w) {
    const uint64_t wseed = c.world_seed(w);
    const sim::NavWorldSetup setup = c.world_setup(w);
    sim::PreparedNavWorld prepared;
    if (sim::prepare_nav_world(setup, wseed, &prepared, &e) != TP_OK) return failure("eval-nav", e.text);
    const data::Graph graph = sim::map_to_graph(prepared.map, setup.map, setup.source);
    jworlds.push_back(describe_nav_world("eval-nav", w, wseed, setup, prepared, graph, json));
    const std::vector<sim::NavEpisode>& eps = prepared.episodes;
    for (std::size_t k = 0; k < eps.size(); ++k) {
      const std::size_t index = ids.size();
      ids.emplace_back(w, int(k));
      for (std::size_t mi = 0; mi < M; ++mi) {
        sim::NavRunOptions options = c.run;
        options.navigator.replan_steps = c.replan_steps[mi];
        for (std::size_t r = 0; r < R; ++r) {
          sim::NavEpisodeResult res;
          const bool picture = mi == 0 && index < std::size_t(panels);
          const bool video = gif && mi == 0 && index == 0 && r == video_row;
          const bool hop_source = mi == 0 && r == oracle_row;
          if ((runs[r].random || runs[r].image_goal) && mi > 0) {
            res = results[0][r].back();  // rows without a planner do not re-plan: the same episode
          } else {
            sim::NavRecording rec;
            const uint64_t eseed = sim::nav_episode_seed(wseed, k);
            if (sim::run_nav_episode(prepared.world, prepared.map, eps[k], runs[r], options, agent, eseed, &res,
                                     picture || video || hop_source ? &rec : nullptr, &e) != TP_OK)
              return failure("eval-nav", runs[r].name + ": " + e.text);
            const std::vector<sim::NavHop> episode_hops = hop_source ? sim::recorded_hops(rec) : std::vector<sim::NavHop>();
            for (std::size_t h = 0; h < episode_hops.size(); ++h) {
              sim::HopResult hr;
              if (sim::run_hop_episode(prepared.world, prepared.map, episode_hops[h], options, agent, eseed * 31 + h, &hr,
                                       &e) != TP_OK)
                return failure("eval-nav", std::string("hop: ") + e.text);
              hops.push_back(hr);
            }
            if (picture || video) {
              const std::string title = runs[r].name + " (world " + std::to_string(w) + ", episode " + std::to_string(k) + ")";
              cv::Mat img = viz::draw_nav_episode(prepared.world, prepared.map, eps[k], res, rec, title, video ? &frames : nullptr);
              if (picture) panel[index][r] = img;
            }
          }
          results[mi][r].push_back(res);
          progress.update(++done, runs[r].name);
        }
      }
    }
  }
  progress.finish();
  if (ids.empty()) return failure("eval-nav", "no episodes: the maps hold no start-target pairs (see --min-hops, --min-geodesic)");

  // pictures
  nlohmann::json files = nlohmann::json::array();
  if (panels > 0) {
    std::vector<std::vector<cv::Mat>> grid;
    for (const auto& row : panel)
      if (std::any_of(row.begin(), row.end(), [](const cv::Mat& m) { return !m.empty(); })) grid.push_back(row);
    if (!grid.empty()) {
      if (viz::write_image(out + "/panels.png", viz::tile_grid(grid, 420), &e) != TP_OK) return failure("eval-nav", e.text);
      files.push_back(out + "/panels.png");
    }
  }
  if (!frames.empty()) {
    if (viz::write_video(out + "/episode.gif", frames, 12.0, &e) != TP_OK) return failure("eval-nav", e.text);
    files.push_back(out + "/episode.gif");
  }

  // the tables
  nlohmann::json tables = nlohmann::json::array();
  for (std::size_t mi = 0; mi < M; ++mi) {
    const int m = c.replan_steps[mi];
    std::vector<RowStats> stats(R);
    nlohmann::json rows = nlohmann::json::array();
    std::vector<std::pair<std::string, std::pair<double, double>>> ours, paper;
    if (!json)
      std::printf("\nm = %d (re-plan every %d actions): %zu episodes on %d worlds, 95 %% bootstrap intervals (%d resamples)\n"
                  "%-22s %-24s %-24s %7s   %s\n", m, m, ids.size(), c.worlds, resamples, "row", "success", "SPL",
                  "steps", "paper success / SPL");
    for (std::size_t r = 0; r < R; ++r) {
      const auto& rs = results[mi][r];
      RowStats& s = stats[r];
      s.success = train::bootstrap_mean(column(rs, false), resamples, 1 + 2 * r);
      s.spl = train::bootstrap_mean(column(rs, true), resamples, 2 + 2 * r);
      s.mean_steps = sim::summarize(rs).mean_steps;
      const PaperRow* p = paper_row(runs[r].name);
      nlohmann::json jeps = nlohmann::json::array();
      for (std::size_t k = 0; k < rs.size(); ++k) jeps.push_back(nav_episode_json(ids[k].first, ids[k].second, rs[k]));
      nlohmann::json row = {{"planner", runs[r].name}, {"episodes", rs.size()}, {"success", interval_json(s.success)},
                            {"spl", interval_json(s.spl)}, {"mean_steps", s.mean_steps}, {"per_episode", jeps}};
      row["paper"] = p ? nlohmann::json{{"success", p->success}, {"spl", p->spl}} : nlohmann::json();
      rows.push_back(row);
      ours.push_back({runs[r].name, {s.success.mean, s.spl.mean}});
      if (p) paper.push_back({runs[r].name, {p->success, p->spl}});
      if (!json) {
        char ref[48] = "";
        if (p) std::snprintf(ref, sizeof ref, "%.3f / %.3f", p->success, p->spl);
        std::printf("%-22s %-24s %-24s %7.1f   %s\n", runs[r].name.c_str(), train::format_interval(s.success).c_str(), train::format_interval(s.spl).c_str(),
                    s.mean_steps, ref);
      }
    }
    if (!json)
      for (const auto& x : missing)
        std::printf("%-22s missing: %s\n", x["row"].get<std::string>().c_str(), x["why"].get<std::string>().c_str());
    // each neural row against each symbolic row, on the same episodes
    nlohmann::json comparisons = nlohmann::json::array();
    for (std::size_t r = 0; r < R; ++r) {
      if (runs[r].planner != PlannerKind::Neural) continue;
      for (std::size_t q = 0; q < R; ++q) {
        if (runs[q].planner == PlannerKind::Neural || runs[q].on_truth || runs[q].random || runs[q].image_goal) continue;
        std::vector<double> ds, dl;
        for (std::size_t k = 0; k < ids.size(); ++k) {
          ds.push_back(double(results[mi][r][k].success) - double(results[mi][q][k].success));
          dl.push_back(double(results[mi][r][k].spl) - double(results[mi][q][k].spl));
        }
        const train::Interval dsi = train::bootstrap_mean(ds, resamples, 100 + r * R + q);
        const train::Interval dli = train::bootstrap_mean(dl, resamples, 100000 + r * R + q);
        const bool separated = stats[r].success.lo > stats[q].success.hi;
        comparisons.push_back({{"planner", runs[r].name}, {"versus", runs[q].name}, {"success_diff", interval_json(dsi)},
                               {"spl_diff", interval_json(dli)}, {"success_intervals_separated", separated}});
        if (!json)
          std::printf("  %s - %s (paired): success %s, SPL %s; success intervals %s\n", runs[r].name.c_str(),
                      runs[q].name.c_str(), train::format_interval(dsi, true).c_str(), train::format_interval(dli, true).c_str(),
                      separated ? "separated (neural above)" : "overlap");
      }
    }
    const std::string ours_order = ordering(ours), paper_order = ordering(paper);
    if (!json) std::printf("  order by success: here %s\n                    paper %s\n", ours_order.c_str(), paper_order.c_str());
    tables.push_back({{"replan_steps", m}, {"rows", rows}, {"comparisons", comparisons},
                      {"order", ours_order}, {"paper_order", paper_order}});
  }

  // the local controller on the hops the graph oracle's navigation issued
  nlohmann::json jhops;
  if (!hops.empty()) {
    std::vector<double> hs, hl;
    double mean_steps = 0;
    for (const sim::HopResult& h : hops) {
      hs.push_back(h.success);
      hl.push_back(h.spl);
      mean_steps += double(h.steps) / double(hops.size());
    }
    const train::Interval hsi = train::bootstrap_mean(hs, resamples, 7001), hli = train::bootstrap_mean(hl, resamples, 7002);
    // where the failures are: how they ended, and success by the hop's geodesic length
    int step_limit = 0, stopped_outside = 0;
    std::vector<double> missed_by;  // a failed hop's final geodesic distance to its waypoint
    const double edges[] = {0.0, 0.5, 1.0, 2.0, 3.0, 5.0, 1e9};
    constexpr int kBins = int(sizeof edges / sizeof edges[0]) - 1;
    int bin_hops[kBins] = {}, bin_success[kBins] = {};
    for (const sim::HopResult& h : hops) {
      if (!h.success) {
        (h.steps >= c.run.navigator.max_steps ? step_limit : stopped_outside) += 1;
        missed_by.push_back(h.final_geodesic);
      }
      int b = 0;
      while (b + 1 < kBins && h.geodesic >= edges[b + 1]) ++b;
      bin_hops[b] += 1;
      bin_success[b] += h.success ? 1 : 0;
    }
    nlohmann::json by_length = nlohmann::json::array();
    std::string length_line;
    for (int b = 0; b < kBins; ++b) {
      if (bin_hops[b] == 0) continue;
      const double rate = double(bin_success[b]) / double(bin_hops[b]);
      by_length.push_back({{"geodesic_min", edges[b]}, {"geodesic_max", b + 1 < kBins ? edges[b + 1] : -1.0},
                           {"hops", bin_hops[b]}, {"success", rate}});
      char range[32], buf[96];
      if (b + 1 < kBins) std::snprintf(range, sizeof range, "%.1f-%.1f m", edges[b], edges[b + 1]);
      else std::snprintf(range, sizeof range, ">= %.1f m", edges[b]);
      std::snprintf(buf, sizeof buf, "%s%s %.3f (%d)", length_line.empty() ? "" : ", ", range, rate, bin_hops[b]);
      length_line += buf;
    }
    jhops = {{"source", runs[oracle_row].name}, {"replan_steps", c.replan_steps[0]}, {"hops", hops.size()},
             {"success", interval_json(hsi)}, {"spl", interval_json(hli)}, {"mean_steps", mean_steps},
             {"failures", {{"step_limit", step_limit}, {"stopped_outside", stopped_outside},
                           {"median_final_geodesic", median_of(missed_by)}}},
             {"by_geodesic", by_length}};
    if (!json)
      std::printf("\nlocal controller alone on the %zu hops the %s row issued (m = %d; point goals, STOP within 0.2 m):\n"
                  "  success %s, SPL %s, %.1f steps per hop; failures: %d at the step limit, %d STOPs outside"
                  " (median %.2f m from the waypoint)\n"
                  "  success by geodesic length: %s\n", hops.size(), runs[oracle_row].name.c_str(),
                  c.replan_steps[0], train::format_interval(hsi).c_str(), train::format_interval(hli).c_str(), mean_steps, step_limit, stopped_outside,
                  median_of(missed_by), length_line.c_str());
  }

  if (json) {
    const NavigatorOptions& nav = c.run.navigator;
    const nlohmann::json j = {{"seed", c.seed}, {"controller", c.controller}, {"policy", c.policy_weights},
                              {"stop_gate", c.learned.controller ? double(c.learned.controller->stop_gate()) : 0.0},
                              {"weights", c.planner ? c.planner_weights : std::string()},
                              {"link_weights", c.link_weights}, {"edges", c.link ? "f_link" : "noise"},
                              {"lambda", nav.plan.lambda}, {"threshold", nav.plan.threshold}, {"max_steps", nav.max_steps},
                              {"noise", c.setup.map.noise}, {"resamples", resamples}, {"worlds", jworlds},
                              {"tables", tables}, {"hops", jhops}, {"missing_rows", missing}, {"files", files}};
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    for (const auto& f : files) std::printf("wrote %s\n", f.get<std::string>().c_str());
  }
  return 0;
}

}  // namespace

static Registration reg{"eval-nav", "the paper's Table 3: every planner on the same test episodes, bootstrap CIs, m sweep",
                        run_eval_nav};

}  // namespace tp::cli
