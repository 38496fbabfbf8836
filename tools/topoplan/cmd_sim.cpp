// topoplan sim: the simulator from the command line.
//
//   topoplan sim [--seed S] [--floorplan F.png|F.txt [--m-per-px 0.05]] [--robot R.urdf]
//                [--task pointgoal|imagegoal|explore] [--agent random|oracle|script]
//                [--actions FFLRS...] [--episodes N] [--max-steps N] [--size WxH]
//                [--rooms-min N --rooms-max N --size-min M --size-max M --clutter C]
//                [--noise] [--out DIR] [--video FILE.gif|FILE.avi] [--json]
//   topoplan sim --bench [--threads T] [--envs B] [--seconds S] [--no-simd] [--no-cull] [--json]
//
// The first form builds a world (generated from the seed, or a floor plan), plays episodes with
// the chosen agent and prints their statistics; with --out it writes map.png (top-down: rooms,
// obstacles, trajectory, start, goal, cells seen), graph.png (nodes along the first episode,
// line-of-sight edges, opacity = probability), views.png (8 headings from the start, RGB over
// depth), steps.png (the first observations) and the video. The second form measures
// frames_per_second of 64x64 RGB-D render + step on a generated apartment.
#include <cmath>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "topoplan/cli.h"

#include "data/directories.h"
#include "sim/agents.h"
#include "sim/apartment.h"
#include "sim/env.h"
#include "sim/throughput.h"
#include "viz/episode_draw.h"

namespace tp::cli {
namespace {

bool parse_size(const std::string& s, int* w, int* h) {
  return std::sscanf(s.c_str(), "%dx%d", w, h) == 2 && *w > 0 && *h > 0;
}

int run_bench(Args& a) {
  const int threads = a.get_int32("threads", 1);
  const int envs = a.get_int32("envs", 0);
  const double seconds = a.get_double("seconds", 3.0);
  const bool json = a.has("json");
  if (!a.ok()) return usage_error("sim", a.error());
  if (threads < 1 || threads > 64) return usage_error("sim", "--threads must be in 1..64");
  if (!(seconds > 0.1 && seconds < 600)) return usage_error("sim", "--seconds must be in (0.1, 600)");
  sim::EnvConfig cfg;
  cfg.episodes_per_world = a.get_int32("episodes-per-world", 0);  // fixed world: render + step only
  if (!a.ok()) return usage_error("sim", a.error());
  sim::ThroughputOptions o;
  o.env = cfg;
  o.threads = threads;
  o.envs = envs;
  o.seconds = seconds;
  o.simd = !a.has("no-simd");
  o.culling = !a.has("no-cull");
  sim::Throughput t;
  ErrorDetail e;
  if (sim::measure_throughput(o, &t, &e) != TP_OK) return failure("sim", e.text);
  const double fpsT = t.frames_per_second;
  nlohmann::json j = {{"frames_per_second", fpsT},
                      {"frames_per_second_per_core", fpsT / threads},
                      {"threads", threads},
                      {"envs", t.envs},
                      {"frames_per_cpu_second", t.frames_per_cpu_second},
                      {"single_env_frames_per_second", t.single_env_frames_per_second},
                      {"single_env_frames_per_cpu_second", t.single_env_frames_per_cpu_second},
                      {"render_only_frames_per_second", t.render_only_frames_per_second},
                      {"step_only_steps_per_second", t.step_only_steps_per_second},
                      {"faces_drawn_per_frame", t.faces_drawn_per_frame},
                      {"width", t.width},
                      {"height", t.height},
                      {"simd", t.simd},
                      {"culling", !a.has("no-cull")},
                      {"generate_apartment_ms", t.generate_apartment_ms},
                      {"hardware_threads", int(std::thread::hardware_concurrency())}};
  if (json) {
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("64x64 RGB-D render + step, generated apartment (%s, culling %s)\n",
                t.simd ? "AVX2" : "scalar", a.has("no-cull") ? "off" : "on");
    std::printf("  frames_per_second           %10.0f  (%d threads, %d envs)\n", fpsT, threads, t.envs);
    std::printf("  frames_per_second_per_core  %10.0f\n", fpsT / threads);
    std::printf("  frames per CPU-second       %10.0f  (per busy core; the wall clock also counts other processes)\n", t.frames_per_cpu_second);
    std::printf("  single env, this thread     %10.0f frames/s, %.0f per CPU-second\n", t.single_env_frames_per_second,
                t.single_env_frames_per_cpu_second);
    std::printf("  render only                 %10.0f frames/s  (%.1f faces drawn per frame)\n", t.render_only_frames_per_second,
                t.faces_drawn_per_frame);
    std::printf("  step only (no render)       %10.0f steps/s\n", t.step_only_steps_per_second);
    std::printf("  generate apartment          %10.2f ms\n", t.generate_apartment_ms);
  }
  return 0;
}

int run_sim(const std::vector<std::string>& args) {
  Args a(args, {"json", "bench", "help", "no-simd", "no-cull", "noise"});
  if (a.has("help")) {
    std::printf(
        "topoplan sim [--seed S] [--floorplan F.png|F.txt [--m-per-px M]] [--robot R.urdf]\n"
        "             [--task pointgoal|imagegoal|explore] [--agent random|oracle|script --actions FFLRS]\n"
        "             [--episodes N] [--max-steps N] [--size WxH] [--rooms-min N] [--rooms-max N]\n"
        "             [--size-min M] [--size-max M] [--clutter C] [--noise] [--out DIR] [--video F.gif|F.avi] [--json]\n"
        "topoplan sim --bench [--threads T] [--envs B] [--seconds S] [--no-simd] [--no-cull] [--json]\n");
    return 0;
  }
  const auto unknown = a.unknown({"json", "bench", "help", "no-simd", "no-cull", "noise", "threads", "envs", "seconds",
                                  "episodes-per-world", "seed", "floorplan", "m-per-px", "robot", "task", "agent",
                                  "actions", "episodes", "max-steps", "size", "rooms-min", "rooms-max", "size-min",
                                  "size-max", "clutter", "out", "video"});
  if (!unknown.empty()) return usage_error("sim", "unknown option --" + unknown[0]);
  if (a.has("bench")) return run_bench(a);

  sim::EnvConfig cfg;
  ErrorDetail e;
  const uint64_t seed = uint64_t(a.get_int("seed", 1));
  cfg.floorplan = a.get("floorplan");
  cfg.floorplan_m_per_px = float(a.get_double("m-per-px", 0.05));
  if (a.has("robot") && sim::load_robot_urdf(a.get("robot"), &cfg.robot, &e) != TP_OK) return failure("sim", e.text);
  if (a.has("size") && !parse_size(a.get("size"), &cfg.robot.image_width, &cfg.robot.image_height))
    return usage_error("sim", "--size expects WxH, e.g. 128x96");
  const std::string task = a.get("task", "pointgoal");
  if (task == "pointgoal") cfg.task = sim::Task::kPointGoal;
  else if (task == "imagegoal") cfg.task = sim::Task::kImageGoal;
  else if (task == "explore") cfg.task = sim::Task::kExploration;
  else return usage_error("sim", "--task must be pointgoal, imagegoal or explore");
  cfg.apartment.min_rooms = a.get_int32("rooms-min", cfg.apartment.min_rooms);
  cfg.apartment.max_rooms = a.get_int32("rooms-max", cfg.apartment.max_rooms);
  cfg.apartment.min_size = float(a.get_double("size-min", cfg.apartment.min_size));
  cfg.apartment.max_size = float(a.get_double("size-max", cfg.apartment.max_size));
  cfg.apartment.clutter = float(a.get_double("clutter", cfg.apartment.clutter));
  cfg.max_steps = a.get_int32("max-steps", 500);
  cfg.episodes_per_world = 0;  // all episodes in the one world that is drawn
  if (a.has("noise")) cfg.noise = sim::ActuationNoise{0.1f, 1.0f, 2.0f};
  const int episodes = a.get_int32("episodes", 3);
  const std::string agent = a.get("agent", "random");
  const std::string script = a.get("actions");
  const std::string out = a.get("out");
  const std::string video = a.get("video");
  const bool json = a.has("json");
  if (!a.ok()) return usage_error("sim", a.error());
  if (agent != "random" && agent != "oracle" && agent != "script") return usage_error("sim", "--agent must be random, oracle or script");
  if (agent == "script" && script.empty()) return usage_error("sim", "--agent script needs --actions, e.g. FFFLLFFRS");
  Action letter;
  for (char c : script)
    if (!sim::action_from_letter(c, &letter)) return usage_error("sim", "--actions may only hold F, L, R, S");
  if (episodes < 1 || episodes > 100000) return usage_error("sim", "--episodes must be in 1..100000");

  sim::Env env;
  if (env.init(cfg, seed, &e) != TP_OK) return failure("sim", e.text);
  if (!out.empty() && data::make_directories(out, &e) != TP_OK) return failure("sim", e.text);
  viz::MapView view{&env.world(), 40};

  // views from the first start: 8 headings
  cv::Mat views;
  if (!out.empty() &&
      (viz::draw_heading_views(env.world(), cfg.robot, env.width(), env.height(), env.pose(), 8, &views, &e) != TP_OK ||
       viz::write_image(out + "/views.png", views, &e) != TP_OK))
    return failure("sim", e.text);

  Rng rng(seed * 7 + 3);
  nlohmann::json eps = nlohmann::json::array();
  std::vector<sim::Pose2> path;
  std::vector<cv::Mat> frames;
  std::vector<std::vector<uint8_t>> first_rgb;
  std::vector<std::vector<float>> first_depth;
  double sum_success = 0, sum_spl = 0, sum_steps = 0, sum_reward = 0;
  Progress progress("sim", episodes, "episode");
  for (int ep = 0; ep < episodes; ++ep) {
    if (ep > 0 && env.reset(&e) != TP_OK) return failure("sim", e.text);
    const sim::Pose2 start = env.pose();
    if (ep == 0) path.push_back(start);
    size_t cursor = 0;
    for (;;) {
      Action act = Action::Stop;
      if (agent == "oracle") {
        // exploration has no oracle: uniform over forward, left, right
        act = cfg.task == sim::Task::kExploration ? Action(rng.below(3)) : sim::oracle_action(env);
      } else if (agent == "script") {
        // past its end a script STOPs (a no-op in exploration: it runs to max_steps)
        if (cursor < script.size()) sim::action_from_letter(script[cursor++], &act);
      } else {
        act = sim::random_action(rng);
      }
      const sim::StepResult res = env.step(act);
      if (ep == 0) {
        path.push_back(env.pose());
        if (first_rgb.size() < 8 && (path.size() % 4 == 2)) {
          first_rgb.emplace_back(env.rgb(), env.rgb() + size_t(env.width() * env.height() * 3));
          first_depth.emplace_back(env.depth(), env.depth() + size_t(env.width() * env.height()));
        }
        if (!video.empty() && frames.size() < 600) frames.push_back(viz::draw_sim_frame(view, env, path));
      }
      if (res.done) break;
    }
    const sim::EpisodeStats& s = env.stats();
    sum_success += s.success;
    sum_spl += s.spl;
    sum_steps += s.steps;
    sum_reward += s.total_reward;
    eps.push_back({{"episode", ep}, {"steps", s.steps}, {"success", s.success}, {"spl", s.spl},
                   {"start_geodesic", s.start_geodesic}, {"final_geodesic", s.final_geodesic},
                   {"path_length", s.path_length}, {"collisions", s.collisions}, {"cells_seen", s.cells_seen},
                   {"total_reward", s.total_reward}});
    if (ep == 0 && !out.empty()) {
      if (viz::write_image(out + "/map.png", viz::draw_sim_episode(view, env, path, start), &e) != TP_OK ||
          viz::write_image(out + "/graph.png", viz::draw_sight_graph(view, path), &e) != TP_OK)
        return failure("sim", e.text);
      if (!first_rgb.empty()) {
        std::vector<const uint8_t*> rp;
        std::vector<const float*> dp;
        for (size_t k = 0; k < first_rgb.size(); ++k) { rp.push_back(first_rgb[k].data()); dp.push_back(first_depth[k].data()); }
        if (viz::write_image(out + "/steps.png", viz::observation_strip(rp, dp, env.width(), env.height(), 5.0f, 2), &e) != TP_OK)
          return failure("sim", e.text);
      }
      if (cfg.task == sim::Task::kImageGoal) {
        std::vector<const uint8_t*> rp{env.goal_rgb(0)};
        std::vector<const float*> dp{env.goal_depth(0)};
        viz::write_image(out + "/goal.png", viz::observation_strip(rp, dp, env.width(), env.height(), 5.0f, 4), &e);
      }
    }
    progress.update(ep + 1);
  }
  progress.finish();
  if (!video.empty() && viz::write_video(video, frames, 10.0, &e) != TP_OK) return failure("sim", e.text);

  const sim::World& w = env.world();
  nlohmann::json j = {{"seed", seed},
                      {"task", task},
                      {"agent", agent},
                      {"world", {{"width_m", float(w.grid.width) * w.grid.resolution},
                                 {"height_m", float(w.grid.height) * w.grid.resolution},
                                 {"rooms", w.rooms.size()},
                                 {"faces", w.faces.size()},
                                 {"materials", w.materials.size()},
                                 {"hash", std::to_string(w.hash())}}},
                      {"robot", {{"name", cfg.robot.name}, {"radius", cfg.robot.radius},
                                 {"camera_height", cfg.robot.camera_height}, {"hfov_deg", cfg.robot.hfov_deg},
                                 {"width", env.width()}, {"height", env.height()}}},
                      {"episodes", eps},
                      {"mean", {{"success", sum_success / episodes}, {"spl", sum_spl / episodes},
                                {"steps", sum_steps / episodes}, {"reward", sum_reward / episodes}}}};
  if (json) {
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("world: %.1f x %.1f m, %zu rooms, %zu faces (seed %llu%s%s)\n", double(w.grid.width) * w.grid.resolution,
                double(w.grid.height) * w.grid.resolution, w.rooms.size(), w.faces.size(), static_cast<unsigned long long>(seed),
                cfg.floorplan.empty() ? "" : ", ", cfg.floorplan.c_str());
    std::printf("robot: %s, radius %.3f m, camera %.2f m, hfov %.1f deg, %dx%d\n", cfg.robot.name.c_str(),
                double(cfg.robot.radius), double(cfg.robot.camera_height), double(cfg.robot.hfov_deg), env.width(), env.height());
    std::printf("%-8s %6s %8s %6s %9s %9s %8s %8s\n", "episode", "steps", "success", "spl", "geo_start", "geo_final",
                "reward", "seen");
    for (const auto& x : eps)
      std::printf("%-8d %6d %8s %6.3f %9.2f %9.2f %8.2f %8d\n", x["episode"].get<int>(), x["steps"].get<int>(),
                  x["success"].get<bool>() ? "yes" : "no", x["spl"].get<double>(), x["start_geodesic"].get<double>(),
                  x["final_geodesic"].get<double>(), x["total_reward"].get<double>(), x["cells_seen"].get<int>());
    std::printf("mean: success %.3f  spl %.3f  steps %.1f  reward %.2f\n", sum_success / episodes, sum_spl / episodes,
                sum_steps / episodes, sum_reward / episodes);
    if (!out.empty())
      std::printf("wrote %s/{map,graph,views,steps}.png%s%s\n", out.c_str(), video.empty() ? "" : ", ", video.c_str());
  }
  return 0;
}

Registration reg{"sim", "simulator: generate/load a world, render views, play episodes, --bench frames/s", run_sim};

}  // namespace
}  // namespace tp::cli
