#include "train/policy_eval.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include "sim/agents.h"
#include "topoplan/core/arena.h"
#include "topoplan/core/rng.h"
#include "topoplan/core/worker_pool.h"

namespace tp::train {

const char* eval_agent_name(EvalAgent a) {
  switch (a) {
    case EvalAgent::PolicyGreedy: return "policy";
    case EvalAgent::PolicySampled: return "policy-sampled";
    case EvalAgent::Oracle: return "oracle";
    case EvalAgent::Random: return "random";
  }
  return "unknown";
}

namespace {

struct EvalJob {
  const Policy* policy;
  EvalAgent agent;
  sim::EnvConfig env;
  int episodes, threads;
  float stop_gate;
  uint64_t seed;
  std::vector<sim::EpisodeStats>* stats;
  std::vector<Status>* status;
  std::vector<ErrorDetail>* details;
  PolicyStepHook* hook;
};

Status run_episode(const EvalJob& j, int i, GemmContext& gemm, Arena& arena, std::vector<float>& obs,
                   std::vector<float>& goal_vector, std::vector<float>& hidden, sim::EpisodeStats* out,
                   ErrorDetail* detail) {
  sim::Env env;
  TP_RETURN_IF_ERROR(env.init(j.env, j.seed + uint64_t(i), detail));
  Rng rng = Rng(j.seed ^ 0xE7A1ull).split(uint64_t(i));
  std::fill(hidden.begin(), hidden.end(), 0.f);
  if (j.hook != nullptr) j.hook->episode_start(i);
  while (!env.done()) {
    Action a = Action::Stop;
    if (j.agent == EvalAgent::Oracle) {
      a = sim::oracle_action(env);
    } else if (j.agent == EvalAgent::Random) {
      a = sim::random_action(rng);
    } else {
      env.pack_policy_observation(obs.data());
      float* goal = j.policy->config().goal_dim > 0 ? goal_vector.data() : nullptr;
      if (goal != nullptr) env.pack_goal(goal);
      PolicyOutput o;
      ConvTap* tap = nullptr;
      if (j.hook != nullptr) TP_RETURN_IF_ERROR(j.hook->before_step(obs.data(), goal, &tap, detail));
      arena.reset();
      TP_RETURN_IF_ERROR(j.policy->step(obs.data(), goal, hidden.data(), arena, gemm, &o, detail, tap));
      const bool sample = j.agent == EvalAgent::PolicySampled;
      // the STOP gate reads a point goal's distance; an image goal's features have none
      const float* point_goal = j.env.task == sim::Task::kPointGoal ? goal : nullptr;
      a = controller_action(o, point_goal, j.stop_gate, sample, sample ? rng.uniform_double() : 0.0);
      if (j.hook != nullptr) j.hook->after_step(o, a);
    }
    env.step(a);
  }
  *out = env.stats();
  return TP_OK;
}

void eval_worker(void* ctx, int worker) {
  const EvalJob& j = *static_cast<const EvalJob*>(ctx);
  GemmContext gemm(default_gemm_backend());
  AlignedBuffer memory;
  Arena arena;
  std::vector<float> obs, goal, hidden;
  if (j.policy) {
    const std::size_t bytes = j.policy->workspace_bytes();
    memory = allocate_aligned(bytes);
    arena = Arena(memory.get(), bytes);
    const PolicyConfig& c = j.policy->config();
    obs.assign(std::size_t(c.channels) * c.image * c.image, 0.f);
    goal.assign(std::size_t(c.goal_dim), 0.f);
    hidden.assign(std::size_t(c.hidden), 0.f);
  }
  for (int i = worker; i < j.episodes; i += j.threads) {
    (*j.status)[std::size_t(i)] = run_episode(j, i, gemm, arena, obs, goal, hidden, &(*j.stats)[std::size_t(i)],
                                              &(*j.details)[std::size_t(i)]);
  }
}

}  // namespace

Status evaluate_point_goal(const Policy* policy, EvalAgent agent, const sim::EnvConfig& env, int episodes, uint64_t seed,
                           int threads, float stop_gate_m, PolicyEvaluation* out, ErrorDetail* detail,
                           PolicyStepHook* hook) {
  const bool uses_policy = agent == EvalAgent::PolicyGreedy || agent == EvalAgent::PolicySampled;
  if (hook != nullptr && (!uses_policy || threads != 1))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "evaluation: a step hook needs a policy agent and one thread");
  if (out == nullptr || (uses_policy && policy == nullptr))
    return fail(detail, TP_ERR_NULL_ARGUMENT, "evaluation: null output or policy");
  if (episodes < 1 || threads < 1 || threads > 64)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "evaluation: episodes %d < 1 or threads %d outside 1..64", episodes, threads);
  if (!(stop_gate_m >= 0.0f) || !std::isfinite(stop_gate_m))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "evaluation: the STOP gate must be finite and >= 0 metres");
  sim::EnvConfig cfg = env;
  cfg.episodes_per_world = 0;
  if (uses_policy) {
    if (cfg.task == sim::Task::kExploration)
      return fail(detail, TP_ERR_UNSUPPORTED, "evaluation: goal tasks only (point-goal, image-goal)");
    if (policy->config().channels != sim::observation_channels(cfg) || policy->config().goal_dim != sim::task_goal_dim(cfg))
      return fail(detail, TP_ERR_UNSUPPORTED,
                  "evaluation: the %s task feeds %d channels and a %d-float goal, the policy reads %d and %d",
                  cfg.task == sim::Task::kImageGoal ? "image-goal" : "point-goal", sim::observation_channels(cfg),
                  sim::task_goal_dim(cfg), policy->config().channels, policy->config().goal_dim);
    cfg.robot.image_width = cfg.robot.image_height = policy->config().image;
  } else {
    cfg.render = false;
  }
  TP_RETURN_IF_ERROR(sim::validate(cfg, detail));
  std::vector<sim::EpisodeStats> stats(static_cast<std::size_t>(episodes));
  std::vector<Status> status(static_cast<std::size_t>(episodes), TP_OK);
  std::vector<ErrorDetail> details(static_cast<std::size_t>(episodes));
  WorkerPool pool;
  const int w = std::min(threads, episodes);
  if (!pool.start(w)) return fail(detail, TP_ERR_OUT_OF_MEMORY, "evaluation: could not start %d threads", w);
  EvalJob job{uses_policy ? policy : nullptr, agent, cfg, episodes, pool.size(), stop_gate_m, seed, &stats, &status, &details, hook};
  pool.run(eval_worker, &job);
  for (int i = 0; i < episodes; ++i) {
    if (status[std::size_t(i)] != TP_OK) {
      if (detail) *detail = details[std::size_t(i)];
      return status[std::size_t(i)];
    }
  }
  PolicyEvaluation r;
  r.episodes = episodes;
  for (const sim::EpisodeStats& s : stats) {
    r.success += s.success ? 1 : 0;
    r.spl += s.spl;
    r.mean_steps += s.steps;
    r.mean_start_geodesic += s.start_geodesic;
    r.mean_final_geodesic += s.final_geodesic;
  }
  for (double* v : {&r.success, &r.spl, &r.mean_steps, &r.mean_start_geodesic, &r.mean_final_geodesic}) *v /= episodes;
  r.per_episode = std::move(stats);
  *out = std::move(r);
  return TP_OK;
}

}  // namespace tp::train
