#include "sim/throughput.h"

#include <time.h>

#include <chrono>
#include <vector>

#include "sim/agents.h"
#include "sim/apartment.h"

namespace tp::sim {

namespace {

double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// CPU seconds of this process, all threads
double cpu_seconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

}  // namespace

Status measure_throughput(const ThroughputOptions& o, Throughput* out, ErrorDetail* e) {
  if (o.threads < 1 || o.threads > 64) return fail(e, TP_ERR_INVALID_ARGUMENT, "bench: threads %d outside 1..64", o.threads);
  if (o.envs < 0 || o.envs > 4096) return fail(e, TP_ERR_INVALID_ARGUMENT, "bench: envs %d outside 0..4096", o.envs);
  if (!(o.seconds > 0.1 && o.seconds < 600)) return fail(e, TP_ERR_INVALID_ARGUMENT, "bench: seconds outside (0.1, 600)");
  Throughput t;
  t.threads = o.threads;

  // apartment generation time
  World w;
  const int gens = 20;
  double t0 = wall_seconds();
  for (int k = 0; k < gens; ++k) TP_RETURN_IF_ERROR(generate_apartment(o.env.apartment, uint64_t(k), &w, e));
  t.generate_apartment_ms = (wall_seconds() - t0) * 1e3 / gens;

  // one env on this thread: render + step, render only, step only
  Env env;
  TP_RETURN_IF_ERROR(env.init(o.env, 1, e));
  env.renderer().set_simd(o.simd);
  env.renderer().set_culling(o.culling);
  t.simd = env.renderer().simd();
  t.width = env.width();
  t.height = env.height();
  Rng rng(7);
  int64_t frames = 0, faces = 0;
  t0 = wall_seconds();
  double t1 = t0, c0 = cpu_seconds();
  while ((t1 = wall_seconds()) - t0 < o.seconds / 3) {
    for (int k = 0; k < 256; ++k) {
      if (env.step(random_action(rng)).done) env.reset();
      faces += env.renderer().stats().faces_drawn;
      ++frames;
    }
  }
  t.single_env_frames_per_second = double(frames) / (t1 - t0);
  t.single_env_frames_per_cpu_second = double(frames) / (cpu_seconds() - c0);
  t.faces_drawn_per_frame = double(faces) / double(frames);
  int64_t renders = 0;
  t0 = wall_seconds();
  while ((t1 = wall_seconds()) - t0 < o.seconds / 6) {
    for (int k = 0; k < 256; ++k) {
      env.renderer().render(env.world(), env.pose().x, env.pose().y, env.pose().yaw + float(k) * 0.02f);
      ++renders;
    }
  }
  t.render_only_frames_per_second = double(renders) / (t1 - t0);
  EnvConfig blind_config = o.env;
  blind_config.render = false;
  Env blind;
  TP_RETURN_IF_ERROR(blind.init(blind_config, 1, e));
  int64_t steps = 0;
  t0 = wall_seconds();
  while ((t1 = wall_seconds()) - t0 < o.seconds / 6) {
    for (int k = 0; k < 256; ++k) {
      if (blind.step(random_action(rng)).done) blind.reset();
      ++steps;
    }
  }
  t.step_only_steps_per_second = double(steps) / (t1 - t0);

  // batched envs on T threads
  t.envs = o.envs > 0 ? o.envs : 8 * o.threads;
  BatchEnv batch;
  TP_RETURN_IF_ERROR(batch.init(o.env, t.envs, o.threads, 11, e));
  for (int k = 0; k < t.envs; ++k) {
    batch.env(k).renderer().set_simd(o.simd);
    batch.env(k).renderer().set_culling(o.culling);
  }
  std::vector<Action> acts(static_cast<size_t>(t.envs));
  std::vector<StepResult> res(static_cast<size_t>(t.envs));
  int64_t bframes = 0;
  t0 = wall_seconds();
  c0 = cpu_seconds();
  while ((t1 = wall_seconds()) - t0 < o.seconds / 3) {
    for (int k = 0; k < 16; ++k) {
      for (auto& x : acts) x = random_action(rng);
      batch.step(acts.data(), res.data());
      bframes += t.envs;
    }
  }
  t.frames_per_second = double(bframes) / (t1 - t0);
  t.frames_per_cpu_second = double(bframes) / (cpu_seconds() - c0);  // per CPU-second = per busy core
  *out = t;
  return TP_OK;
}

}  // namespace tp::sim
