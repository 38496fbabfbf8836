#include "train/ppo_trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "data/safetensors.h"
#include "sim/agents.h"
#include "topoplan/core/arena.h"
#include "train/checkpoint_io.h"
#include "train/conv_stack_tape.h"

namespace tp::train {

namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// the seed streams of one run
constexpr uint64_t kSampleStream = 0x5A3B1E00ull;
constexpr uint64_t kOrderStream = 0x0DE50000ull;

// Little-endian packing of the per-environment state and episode records the ranks exchange.
void put_u64(std::string* s, uint64_t v) {
  for (int i = 0; i < 8; ++i) s->push_back(char((v >> (8 * i)) & 0xff));
}
uint64_t take_u64(const std::string& s, std::size_t* at) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= uint64_t(uint8_t(s[*at + std::size_t(i)])) << (8 * i);
  *at += 8;
  return v;
}
void put_f32(std::string* s, float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  for (int i = 0; i < 4; ++i) s->push_back(char((u >> (8 * i)) & 0xff));
}
float take_f32(const std::string& s, std::size_t* at) {
  uint32_t u = 0;
  for (int i = 0; i < 4; ++i) u |= uint32_t(uint8_t(s[*at + std::size_t(i)])) << (8 * i);
  *at += 4;
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}
constexpr std::size_t kEpisodeBytes = 8 + 4 + 4 + 8 + 8;  // success, spl, total reward, steps, cells seen

// The rank that steps environment e of E on P ranks: rank r has [r*E/P, (r+1)*E/P).
int first_env_of(int rank, int envs, int ranks) { return int(int64_t(envs) * rank / ranks); }

}  // namespace

struct PpoTrainer::Worker {
  GemmContext gemm{default_gemm_backend()};  // the rollout's (runtime) products
  std::unique_ptr<GemmContext> tape_gemm;      // the update's, when not Eigen in the tape
  AlignedBuffer memory;
  Arena arena;
  Tape tape;
  std::unique_ptr<Policy> policy;  // the runtime's policy over the trainer's parameters
  PpoChunkScratch scratch;
  double forward_s = 0;
};

constexpr const char* kGoalEncoderKey = "train.goal_encoder_crc32";

Status validate(const PpoOptions& o, ErrorDetail* detail) {
  TP_RETURN_IF_ERROR(o.policy.validate(detail));
  TP_RETURN_IF_ERROR(sim::validate(o.env, detail));
  if (o.env.task == sim::Task::kExploration && o.imitation_updates > 0)
    return fail(detail, TP_ERR_UNSUPPORTED, "ppo: the exploration task has no expert to imitate (imitation updates %lld)",
                (long long)o.imitation_updates);
  if (o.policy.channels != sim::observation_channels(o.env) || o.policy.goal_dim != sim::task_goal_dim(o.env))
    return fail(detail, TP_ERR_INVALID_ARGUMENT,
                "ppo: the %s task feeds %d channels and a %d-float goal, the policy reads %d and %d",
                sim::task_name(o.env.task), sim::observation_channels(o.env),
                sim::task_goal_dim(o.env), o.policy.channels, o.policy.goal_dim);
  if (o.envs < 1 || o.envs > 1024 || o.steps < 1 || o.steps > 4096 || o.epochs < 1 || o.minibatches < 1 ||
      o.envs % o.minibatches != 0)
    return fail(detail, TP_ERR_INVALID_ARGUMENT,
                "ppo: need 1 <= envs <= 1024, 1 <= steps <= 4096, epochs >= 1 and minibatches dividing envs (envs %d, "
                "steps %d, epochs %d, minibatches %d)",
                o.envs, o.steps, o.epochs, o.minibatches);
  if (o.threads < 1 || o.threads > 64) return fail(detail, TP_ERR_INVALID_ARGUMENT, "ppo: threads %d outside 1..64", o.threads);
  if (!(o.adam.lr > 0) || !(o.gamma > 0 && o.gamma <= 1) || !(o.lambda >= 0 && o.lambda <= 1) || !(o.loss.clip > 0) ||
      !(o.max_grad_norm > 0) || !(o.loss.value_coef >= 0) || !(o.loss.entropy_coef >= 0))
    return fail(detail, TP_ERR_INVALID_ARGUMENT,
                "ppo: need lr > 0, 0 < gamma <= 1, 0 <= lambda <= 1, clip > 0, max grad norm > 0, coefficients >= 0");
  if (o.imitation_updates < 0 || !(o.imitation_beta >= 0 && o.imitation_beta <= 1))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "ppo: imitation_updates >= 0 and 0 <= imitation_beta <= 1 needed");
  if (!(o.ppo_lr >= 0 && o.ppo_lr < 1e30f))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "ppo: ppo_lr must be >= 0 (0: lr for both phases) and finite");
  if (o.total_updates < 0 || o.checkpoint_every_updates < 0)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "ppo: total_updates and checkpoint_every_updates must be >= 0");
  return TP_OK;
}

PpoTrainer::PpoTrainer() = default;
PpoTrainer::~PpoTrainer() = default;

Status PpoTrainer::init(const PpoOptions& options, ErrorDetail* detail) {
  if (params_) return fail(detail, TP_ERR_INVALID_ARGUMENT, "ppo: already initialised");
  TP_RETURN_IF_ERROR(validate(options, detail));
  options_ = options;
  parallel_.reset(new DataParallel(options_.comm, options_.threads));
  const int P = parallel_->ranks(), R = parallel_->rank();
  if (options_.envs < P)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "ppo: %d environments on %d ranks: every rank needs one at least",
                options_.envs, P);
  env_begin_ = first_env_of(R, options_.envs, P);
  local_envs_ = first_env_of(R + 1, options_.envs, P) - env_begin_;
  env_owner_.assign(std::size_t(options_.envs), 0);
  for (int r = 0; r < P; ++r)
    for (int e = first_env_of(r, options_.envs, P); e < first_env_of(r + 1, options_.envs, P); ++e)
      env_owner_[std::size_t(e)] = r;
  options_.env.robot.image_width = options_.env.robot.image_height = options_.policy.image;
  params_.reset(new PolicyParams(options_.policy));
  if (options_.init_weights.empty()) {
    params_->init(options_.seed);
  } else {
    WeightFile file;
    TP_RETURN_IF_ERROR(WeightFile::open(options_.init_weights.c_str(), &file, detail));
    TP_RETURN_IF_ERROR(params_->load_tpw(file, detail));
  }
  adam_.reset(new Adam(params_->size(), options_.adam));
  // env k (global) is seeded seed + k, as one process seeds it
  TP_RETURN_IF_ERROR(envs_.init(options_.env, local_envs_, options_.threads, options_.seed + uint64_t(env_begin_), detail));
  if (!pool_.start(options_.threads)) return fail(detail, TP_ERR_OUT_OF_MEMORY, "ppo: could not start worker threads");
  const int L = local_envs_, G = options_.policy.hidden;
  obs_floats_ = options_.policy.channels * options_.policy.image * options_.policy.image;
  rollout_.resize(RolloutShape{L, options_.steps, obs_floats_, options_.policy.goal_dim, G});
  hidden_.assign(std::size_t(L) * G, 0.f);
  sample_rng_.clear();
  for (int e = 0; e < L; ++e)
    sample_rng_.push_back(Rng(options_.seed ^ kSampleStream).split(uint64_t(env_begin_ + e)));
  episode_start_.assign(std::size_t(L), 1);
  episode_actions_.assign(std::size_t(L), {});
  actions_.assign(std::size_t(L), Action::Forward);
  results_.assign(std::size_t(L), sim::StepResult{});
  const PolicyWeights weights = params_->views();
  for (int w = 0; w < pool_.size(); ++w) {
    std::unique_ptr<Worker> k(new Worker);
    k->policy.reset(new Policy(options_.policy, weights));
    const std::size_t bytes = k->policy->workspace_bytes();
    k->memory = allocate_aligned(bytes);
    if (!k->memory) return fail(detail, TP_ERR_OUT_OF_MEMORY, "ppo: policy workspace of %zu bytes", bytes);
    k->arena = Arena(k->memory.get(), bytes);
    if (options_.matmul_backend != GemmBackend::Eigen || options_.matmul_precision != GemmPrecision::F32) {
      const GemmBackend b = gemm_backend_available(options_.matmul_backend) ? options_.matmul_backend : default_gemm_backend();
      k->tape_gemm.reset(new GemmContext(b));
      k->tape_gemm->set_fused_gru(false);  // weights change between products: nothing packed
      k->tape_gemm->set_host_gemm(false);
      k->tape.set_matmul(k->tape_gemm.get(), options_.matmul_precision);
    }
    workers_.push_back(std::move(k));
  }
  const int chunks = options_.envs / options_.minibatches;
  chunk_envs_.assign(std::size_t(chunks), 0);
  chunk_owner_.assign(std::size_t(chunks), 0);
  chunk_grads_.assign(std::size_t(chunks), FloatVec(params_->size(), 0.f));
  chunk_results_.assign(std::size_t(chunks), PpoChunkStats{});
  imitation_results_.assign(std::size_t(chunks), ImitationChunkStats{});
  grad_.assign(params_->size(), 0.f);
  update_ = 0;
  return TP_OK;
}

// ---- rollout --------------------------------------------------------------------------------

void PpoTrainer::forward_envs(int t, int worker) {
  const int L = local_envs_, W = pool_.size(), G = options_.policy.hidden;
  Worker& k = *workers_[std::size_t(worker)];
  const double t0 = now_s();
  for (int e = L * worker / W; e < L * (worker + 1) / W; ++e) {
    sim::Env& env = envs_.env(e);
    float* h = hidden_.data() + std::size_t(e) * G;
    const std::size_t i = rollout_.index(t, e);
    rollout_.starts[i] = episode_start_[std::size_t(e)];
    if (episode_start_[std::size_t(e)]) std::fill(h, h + G, 0.f);
    if (t == 0) std::copy(h, h + G, rollout_.hidden0.data() + std::size_t(e) * G);
    float* obs = rollout_.obs(t, e);
    float* goal = options_.policy.goal_dim > 0 ? rollout_.goal(t, e) : nullptr;
    env.pack_policy_observation(obs);
    if (goal != nullptr) env.pack_goal(goal);
    PolicyOutput out;
    k.arena.reset();
    // validated shapes and finite inputs: a failure here is a non-finite weight
    if (k.policy->step(obs, goal, h, k.arena, k.gemm, &out, nullptr) != TP_OK) {
      std::fill(out.logits, out.logits + kNumActions, 0.f);
      out.value = 0.f;
    }
    int a = int(sampled_action(out, sample_rng_[std::size_t(e)].uniform_double()));
    if (imitating()) {
      const int expert = int(sim::oracle_action(env));
      rollout_.expert[i] = expert;
      if (sample_rng_[std::size_t(e)].uniform() < options_.imitation_beta) a = expert;
    }
    actions_[std::size_t(e)] = Action(a);
    rollout_.actions[i] = a;
    rollout_.logp[i] = log_prob_of(out.logits, kNumActions, a);
    rollout_.values[i] = out.value;
  }
  k.forward_s += now_s() - t0;
}

void PpoTrainer::last_values(int worker) {
  const int L = local_envs_, W = pool_.size(), G = options_.policy.hidden;
  Worker& k = *workers_[std::size_t(worker)];
  std::vector<float> obs(static_cast<std::size_t>(obs_floats_)), h(static_cast<std::size_t>(G));
  std::vector<float> goal(static_cast<std::size_t>(options_.policy.goal_dim));
  for (int e = L * worker / W; e < L * (worker + 1) / W; ++e) {
    sim::Env& env = envs_.env(e);
    const float* he = hidden_.data() + std::size_t(e) * G;
    if (episode_start_[std::size_t(e)]) std::fill(h.begin(), h.end(), 0.f);
    else std::copy(he, he + G, h.begin());
    env.pack_policy_observation(obs.data());
    if (options_.policy.goal_dim > 0) env.pack_goal(goal.data());
    PolicyOutput out;
    k.arena.reset();
    if (k.policy->step(obs.data(), options_.policy.goal_dim > 0 ? goal.data() : nullptr, h.data(), k.arena, k.gemm, &out,
                       nullptr) != TP_OK)
      out.value = 0.f;
    rollout_.last_values[std::size_t(e)] = out.value;
  }
}

void PpoTrainer::gather_steps(const FloatVec& local, FloatVec* global, const char* what) {
  const int E = options_.envs, T = options_.steps, P = parallel_->ranks();
  std::vector<int> counts(static_cast<std::size_t>(P));
  for (int r = 0; r < P; ++r) counts[std::size_t(r)] = T * (first_env_of(r + 1, E, P) - first_env_of(r, E, P));
  FloatVec joined(std::size_t(E) * T);
  ErrorDetail d;
  if (parallel_->comm().all_gather(local.data(), joined.data(), counts, &d) != TP_OK)
    parallel_->abort(what, update_ + 1, d);
  global->resize(joined.size());
  std::size_t at = 0;
  for (int r = 0; r < P; ++r) {
    const int e0 = first_env_of(r, E, P), n = first_env_of(r + 1, E, P) - e0;
    for (int t = 0; t < T; ++t, at += std::size_t(n))
      std::copy(joined.begin() + std::ptrdiff_t(at), joined.begin() + std::ptrdiff_t(at + std::size_t(n)),
                global->begin() + std::ptrdiff_t(std::size_t(t) * E + e0));
  }
}

Status PpoTrainer::collect(PpoUpdateRecord* rec, ErrorDetail*) {
  const int L = local_envs_, T = options_.steps;
  // fresh GEMM contexts: a runtime context keeps packed copies of the weights it has seen
  // (GemmContext::packed_gru_hidden, b_constant products), and the update changed them
  for (auto& k : workers_) {
    k->forward_s = 0;
    k->gemm = GemmContext(default_gemm_backend());
  }
  double sim_s = 0, fwd_s = 0;
  for (int t = 0; t < T; ++t) {
    forward_t_ = t;
    const double a = now_s();
    pool_.run([](void* self, int w) {
      auto* me = static_cast<PpoTrainer*>(self);
      me->forward_envs(me->forward_t_, w);
    }, this);
    const double b = now_s();
    envs_.step(actions_.data(), results_.data());
    sim_s += now_s() - b;
    fwd_s += b - a;
    for (int e = 0; e < L; ++e) {
      const std::size_t i = rollout_.index(t, e);
      rollout_.rewards[i] = results_[std::size_t(e)].reward;
      rollout_.done[i] = results_[std::size_t(e)].done ? 1 : 0;
      episode_start_[std::size_t(e)] = rollout_.done[i];
      if (rollout_.done[i]) episode_actions_[std::size_t(e)].clear();
      else episode_actions_[std::size_t(e)].push_back(actions_[std::size_t(e)]);
    }
  }
  const double a = now_s();
  pool_.run([](void* self, int w) { static_cast<PpoTrainer*>(self)->last_values(w); }, this);
  fwd_s += now_s() - a;
  rec->sim_s = sim_s;
  rec->forward_s = fwd_s;
  // the rollout's figures over every rank's environments, summed in one process's order
  FloatVec rewards;
  gather_steps(rollout_.rewards, &rewards, "policy training: the rewards of update");
  double reward = 0;
  for (float r : rewards) reward += r;
  rec->mean_reward = reward / double(rewards.size());
  std::string mine;
  for (const sim::EpisodeStats& s : envs_.take_finished()) {
    put_u64(&mine, s.success ? 1 : 0);
    put_f32(&mine, s.spl);
    put_f32(&mine, s.total_reward);
    put_u64(&mine, uint64_t(s.steps));
    put_u64(&mine, uint64_t(s.cells_seen));
  }
  std::vector<std::string> all;
  ErrorDetail d;
  if (parallel_->comm().all_gather(mine, &all, &d) != TP_OK)
    parallel_->abort("policy training: the episodes of update", update_ + 1, d);
  int episodes = 0;
  for (const std::string& ranks_episodes : all)
    for (std::size_t at = 0; at + kEpisodeBytes <= ranks_episodes.size(); ++episodes) {
      rec->success += take_u64(ranks_episodes, &at) ? 1.0 : 0.0;
      rec->spl += take_f32(ranks_episodes, &at);
      rec->episode_reward += take_f32(ranks_episodes, &at);
      rec->episode_steps += double(take_u64(ranks_episodes, &at));
      rec->cells_seen += double(take_u64(ranks_episodes, &at));
    }
  rec->episodes = episodes;
  if (episodes > 0) {
    const double n = double(episodes);
    rec->success /= n;
    rec->spl /= n;
    rec->episode_reward /= n;
    rec->episode_steps /= n;
    rec->cells_seen /= n;
  }
  return TP_OK;
}

// ---- optimisation ---------------------------------------------------------------------------

const float* PpoTrainer::first_im2col(int env) {
  // built by the one worker that runs this env's chunk, at its first epoch of the update
  FloatVec& col = im2col_[std::size_t(env)];
  if (!im2col_built_[std::size_t(env)]) {
    const PolicyConfig& c = options_.policy;
    col.resize(conv_stack_im2col_floats(c.channels, c.image, options_.steps));
    conv_stack_im2col(c.channels, c.image, rollout_.obs(0, env), options_.steps,
                      std::size_t(rollout_.shape().envs) * std::size_t(rollout_.shape().obs_floats), col.data());
    im2col_built_[std::size_t(env)] = 1;
  }
  return col.data();
}

void PpoTrainer::chunk_gradients(int worker) {
  const int W = pool_.size();
  const int rows = int(chunk_envs_.size()) * options_.steps;
  Worker& k = *workers_[std::size_t(worker)];
  // this rank's chunks of the minibatch (their environments live here)
  for (std::size_t i = std::size_t(worker); i < local_chunks_.size(); i += std::size_t(W)) {
    const std::size_t c = std::size_t(local_chunks_[i]);
    const int env = chunk_envs_[c] - env_begin_;
    FloatVec& g = chunk_grads_[c];
    std::fill(g.begin(), g.end(), 0.f);
    const float* im2col = first_im2col(env);
    if (imitating())
      imitation_results_[c] = imitation_chunk_gradient(k.tape, *params_, rollout_, env, rows, options_.loss.value_coef,
                                                       &k.scratch, g.data(), im2col);
    else
      chunk_results_[c] =
          ppo_chunk_gradient(k.tape, *params_, rollout_, env, rows, options_.loss, &k.scratch, g.data(), im2col);
  }
}

void PpoTrainer::optimise(PpoUpdateRecord* rec) {
  const int E = options_.envs, T = options_.steps, nl = local_envs_;
  const std::size_t n = std::size_t(E) * T;
  // GAE per environment (this rank's); the normalisation's moments over every environment, from
  // the advantages of all ranks laid out as one process holds them
  compute_gae(rollout_.rewards.data(), rollout_.values.data(), rollout_.done.data(), rollout_.last_values.data(), T, nl,
              options_.gamma, options_.lambda, rollout_.advantages.data(), rollout_.returns.data());
  if (options_.normalize_advantages) {
    FloatVec all;
    gather_steps(rollout_.advantages, &all, "policy training: the advantages of update");
    normalize_advantages(all.data(), n);
    for (int t = 0; t < T; ++t)
      std::copy(all.begin() + std::ptrdiff_t(std::size_t(t) * E + env_begin_),
                all.begin() + std::ptrdiff_t(std::size_t(t) * E + env_begin_ + nl),
                rollout_.advantages.begin() + std::ptrdiff_t(std::size_t(t) * nl));
  }
  rec->imitation = imitating();
  // the first conv's im2col of each env's observations: built once, read by every epoch
  im2col_.resize(std::size_t(nl));
  im2col_built_.assign(std::size_t(nl), 0);
  const int chunks = E / options_.minibatches;
  constexpr int kStats = 5;  // per chunk: the figures of PpoChunkStats / ImitationChunkStats
  std::vector<double> stats(std::size_t(chunks) * kStats), all_stats(stats.size() * std::size_t(parallel_->ranks()));
  std::vector<float*> local;
  std::vector<int> order(static_cast<std::size_t>(E));
  for (int epoch = 0; epoch < options_.epochs; ++epoch) {
    // a permutation of the envs per (update, epoch), dealt out in minibatches of whole trajectories
    for (int e = 0; e < E; ++e) order[std::size_t(e)] = e;
    Rng rng = Rng(options_.seed ^ kOrderStream).split(uint64_t(update_)).split(uint64_t(epoch));
    for (int e = E - 1; e > 0; --e) std::swap(order[std::size_t(e)], order[rng.below(uint32_t(e + 1))]);
    double surrogate = 0, value = 0, entropy = 0, kl = 0, clipped = 0, norm = 0;
    for (int mb = 0; mb < options_.minibatches; ++mb) {
      local_chunks_.clear();
      for (int c = 0; c < chunks; ++c) {
        const int env = order[std::size_t(mb * chunks + c)];
        chunk_envs_[std::size_t(c)] = env;
        chunk_owner_[std::size_t(c)] = env_owner_[std::size_t(env)];
        if (chunk_owner_[std::size_t(c)] == parallel_->rank()) local_chunks_.push_back(c);
      }
      pool_.run([](void* self, int w) { static_cast<PpoTrainer*>(self)->chunk_gradients(w); }, this);
      // chunk order over every rank: the same sum whatever the ranks and threads
      local.clear();
      for (const int c : local_chunks_) local.push_back(chunk_grads_[std::size_t(c)].data());
      parallel_->sum_in_order(local, chunk_owner_, grad_.size(), grad_.data(), update_ + 1,
                              "policy training: the gradient sum of update");
      norm += clip_grad_norm(grad_.data(), grad_.size(), options_.max_grad_norm);
      adam_->step(params_->values().data(), grad_.data(),
                  rec->imitation || options_.ppo_lr <= 0 ? options_.adam.lr : options_.ppo_lr);
      // the chunks' figures from their ranks, summed in chunk order
      std::fill(stats.begin(), stats.end(), 0.0);
      for (const int c : local_chunks_) {
        double* v = stats.data() + std::size_t(c) * kStats;
        if (rec->imitation) {
          const ImitationChunkStats& r = imitation_results_[std::size_t(c)];
          v[0] = r.cross_entropy;  // (reported as cross_entropy below)
          v[1] = r.value;
          v[4] = r.agree;
        } else {
          const PpoChunkStats& r = chunk_results_[std::size_t(c)];
          v[0] = r.surrogate, v[1] = r.value, v[2] = r.entropy, v[3] = r.kl_sum, v[4] = r.clipped;
        }
      }
      ErrorDetail d;
      if (parallel_->comm().all_gather(stats.data(), stats.size(), all_stats.data(), &d) != TP_OK)
        parallel_->abort("policy training: the losses of update", update_ + 1, d);
      for (int c = 0; c < chunks; ++c) {
        const double* v = all_stats.data() + stats.size() * std::size_t(chunk_owner_[std::size_t(c)]) + std::size_t(c) * kStats;
        surrogate += v[0];
        value += v[1];
        entropy += v[2];
        kl += v[3];
        clipped += v[4];
      }
    }
    const double m = options_.minibatches;
    rec->surrogate = surrogate / m;
    rec->value_loss = value / m;
    rec->entropy = entropy / m;
    rec->approx_kl = kl / double(n);
    rec->clip_fraction = clipped / double(n);
    rec->grad_norm = norm / m;
    if (rec->imitation) {
      rec->cross_entropy = rec->surrogate;
      rec->expert_agreement = rec->clip_fraction;
      rec->surrogate = rec->clip_fraction = 0;
    }
  }
}

Status PpoTrainer::update_once(PpoUpdateRecord* rec, ErrorDetail* detail) {
  *rec = PpoUpdateRecord{};
  parallel_->begin_step();
  const double t0 = now_s();
  TP_RETURN_IF_ERROR(collect(rec, detail));
  const double t1 = now_s();
  optimise(rec);
  rec->update_s = now_s() - t1;
  ++update_;
  rec->update = update_;
  rec->frames = frames();
  rec->wall_s = now_s() - t0;
  rec->frames_per_s = double(options_.envs) * options_.steps / std::max(1e-9, rec->wall_s);
  parallel_->finish_step(int64_t(local_envs_) * options_.steps);
  return TP_OK;
}

Status PpoTrainer::train(const std::function<void(const PpoUpdateRecord&)>& on_update, ErrorDetail* detail) {
  while (!finished()) {
    if (parallel_->stop_requested(options_.should_stop)) break;
    PpoUpdateRecord r;
    TP_RETURN_IF_ERROR(update_once(&r, detail));
    if (on_update) on_update(r);
    if (!options_.checkpoint_path.empty() && options_.checkpoint_every_updates > 0 &&
        update_ % options_.checkpoint_every_updates == 0)
      TP_RETURN_IF_ERROR(save_checkpoint(options_.checkpoint_path, detail));
  }
  if (!options_.checkpoint_path.empty()) TP_RETURN_IF_ERROR(save_checkpoint(options_.checkpoint_path, detail));
  return TP_OK;
}

// ---- checkpoints ----------------------------------------------------------------------------

Status PpoTrainer::save_checkpoint(const std::string& path, ErrorDetail* detail) const {
  const int E = options_.envs, G = options_.policy.hidden;
  // every rank's environments (episode, start flag, sampling stream, actions, recurrent state)
  // to rank 0, which writes them as one process would
  std::string mine;
  for (int j = 0; j < local_envs_; ++j) {
    put_u64(&mine, uint64_t(const_cast<sim::BatchEnv&>(envs_).env(j).episode()));
    put_u64(&mine, episode_start_[std::size_t(j)]);
    uint64_t st[4];
    sample_rng_[std::size_t(j)].get_state(st);
    for (const uint64_t v : st) put_u64(&mine, v);
    const std::vector<Action>& acts = episode_actions_[std::size_t(j)];
    put_u64(&mine, acts.size());
    for (const Action a : acts) mine.push_back(char('0' + int(a)));
    for (int i = 0; i < G; ++i) put_f32(&mine, hidden_[std::size_t(j) * G + std::size_t(i)]);
  }
  std::vector<std::string> all;
  TP_RETURN_IF_ERROR(parallel_->comm().all_gather(mine, &all, detail));
  if (!parallel_->writes()) return TP_OK;
  const std::size_t ne = static_cast<std::size_t>(E);
  std::vector<uint64_t> episode(ne), start(ne), rng(ne * 4);
  std::vector<std::string> letters(ne);
  FloatVec hidden(std::size_t(E) * G);
  for (int r = 0, e = 0; r < parallel_->ranks(); ++r) {
    const std::string& b = all[std::size_t(r)];
    for (std::size_t at = 0; e < first_env_of(r + 1, E, parallel_->ranks()); ++e) {
      episode[std::size_t(e)] = take_u64(b, &at);
      start[std::size_t(e)] = take_u64(b, &at);
      for (int j = 0; j < 4; ++j) rng[std::size_t(e) * 4 + std::size_t(j)] = take_u64(b, &at);
      const std::size_t count = std::size_t(take_u64(b, &at));
      letters[std::size_t(e)] = b.substr(at, count);
      at += count;
      for (int i = 0; i < G; ++i) hidden[std::size_t(e) * G + std::size_t(i)] = take_f32(b, &at);
    }
  }
  data::SafeTensorsFile f;
  put_params(&f, "", *params_);
  Adam& adam = *adam_;
  put_floats(&f, "optim.adam_m", adam.m().data(), adam.m().size());
  put_floats(&f, "optim.adam_v", adam.v().data(), adam.v().size());
  put_floats(&f, "ppo.hidden", hidden.data(), hidden.size());
  f.metadata["topoplan.kind"] = "ppo-policy";
  put_meta(&f, "train.update", uint64_t(update_));
  put_meta(&f, "train.adam_t", uint64_t(adam.steps()));
  put_meta(&f, "train.seed", options_.seed);
  put_meta(&f, "train.envs", uint64_t(E));
  put_meta(&f, "train.steps", uint64_t(options_.steps));
  put_meta(&f, "train.epochs", uint64_t(options_.epochs));
  put_meta(&f, "train.minibatches", uint64_t(options_.minibatches));
  put_meta(&f, "train.imitation_updates", uint64_t(options_.imitation_updates));
  if (options_.env.goal_encoder) put_meta(&f, kGoalEncoderKey, uint64_t(options_.env.goal_encoder->crc32()));
  for (int e = 0; e < E; ++e) {
    const std::string k = "env." + std::to_string(e) + ".";
    put_meta(&f, k + "episode", episode[std::size_t(e)]);
    put_meta(&f, k + "start", start[std::size_t(e)]);
    for (int j = 0; j < 4; ++j) put_meta(&f, k + "rng" + std::to_string(j), rng[std::size_t(e) * 4 + std::size_t(j)]);
    f.metadata[k + "actions"] = letters[std::size_t(e)];
  }
  return write_checkpoint(path, std::move(f), detail);
}

Status PpoTrainer::resume(const std::string& path, ErrorDetail* detail) {
  data::SafeTensorsFile f;
  TP_RETURN_IF_ERROR(read_checkpoint(path, &f, nullptr, detail));
  return resume_from(f, path, detail);
}

Status PpoTrainer::resume_latest(const std::string& path, std::string* used, std::string* skipped,
                                 ErrorDetail* detail) {
  const CheckpointLoader load = [this](const data::SafeTensorsFile& f, const std::string& name, ErrorDetail* d) {
    return resume_from(f, name, d);
  };
  return resume_latest_checkpoint(path, load, used, skipped, detail);
}

Status PpoTrainer::resume_from(const data::SafeTensorsFile& f, const std::string& path, ErrorDetail* detail) {
  const int E = options_.envs;
  const auto kind = f.metadata.find("topoplan.kind");
  if (kind == f.metadata.end() || kind->second != "ppo-policy")
    return fail(detail, TP_ERR_WRONG_MODEL_KIND, "checkpoint %s is not a PPO policy run's", path.c_str());
  uint64_t update = 0, adam_t = 0, seed = 0, envs = 0, steps = 0, epochs = 0, minibatches = 0;
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.update", &update, detail, uint64_t(INT32_MAX)));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.adam_t", &adam_t, detail, uint64_t(INT64_MAX)));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.seed", &seed, detail));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.envs", &envs, detail));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.steps", &steps, detail));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.epochs", &epochs, detail));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.minibatches", &minibatches, detail));
  uint64_t imitation = 0;
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.imitation_updates", &imitation, detail));
  if (imitation != uint64_t(options_.imitation_updates) && update < std::max<uint64_t>(imitation, uint64_t(options_.imitation_updates)))
    return fail(detail, TP_ERR_STATE_MISMATCH,
                "checkpoint %s was written by another run (%llu imitation updates; this one has %lld) before its "
                "imitation phase ended",
                path.c_str(), (unsigned long long)imitation, (long long)options_.imitation_updates);
  // the encoder an image-goal run reads its goals through (absent: none)
  uint64_t encoder = 0;
  if (f.metadata.count(kGoalEncoderKey)) TP_RETURN_IF_ERROR(get_meta(f, path, kGoalEncoderKey, &encoder, detail, UINT32_MAX));
  const uint64_t own_encoder = options_.env.goal_encoder ? options_.env.goal_encoder->crc32() : 0;
  if (encoder != own_encoder)
    return fail(detail, TP_ERR_STATE_MISMATCH,
                "checkpoint %s was written by a run with %s goal encoder (CRC-32 %08llx); this one has %s (%08llx)",
                path.c_str(), encoder ? "a" : "no", (unsigned long long)encoder,
                own_encoder ? options_.env.goal_encoder->path.c_str() : "none", (unsigned long long)own_encoder);
  if (seed != options_.seed || envs != uint64_t(E) || steps != uint64_t(options_.steps) ||
      epochs != uint64_t(options_.epochs) || minibatches != uint64_t(options_.minibatches))
    return fail(detail, TP_ERR_STATE_MISMATCH,
                "checkpoint %s was written by another run (seed %llu, %llu envs, %llu steps, %llu epochs, %llu "
                "minibatches); this one has seed %llu, %d envs, %d steps, %d epochs, %d minibatches",
                path.c_str(), (unsigned long long)seed, (unsigned long long)envs, (unsigned long long)steps,
                (unsigned long long)epochs, (unsigned long long)minibatches, (unsigned long long)options_.seed, E,
                options_.steps, options_.epochs, options_.minibatches);
  if (adam_t != update * uint64_t(options_.epochs * options_.minibatches))
    return fail(detail, TP_ERR_STATE_MISMATCH, "checkpoint %s: %llu Adam steps do not fit %llu updates", path.c_str(),
                (unsigned long long)adam_t, (unsigned long long)update);
  // everything checked before anything is copied: a bad file changes no state
  TP_RETURN_IF_ERROR(check_params(f, path, "", *params_, detail));
  TP_RETURN_IF_ERROR(check_floats(f, path, "optim.adam_m", adam_->m().size(), detail));
  TP_RETURN_IF_ERROR(check_floats(f, path, "optim.adam_v", adam_->v().size(), detail));
  const std::size_t G = std::size_t(options_.policy.hidden);
  TP_RETURN_IF_ERROR(check_floats(f, path, "ppo.hidden", std::size_t(E) * G, detail));
  const std::size_t ne = static_cast<std::size_t>(E);
  std::vector<uint64_t> episodes(ne), starts(ne), rng(ne * 4);
  std::vector<std::vector<Action>> actions(ne);
  for (int e = 0; e < E; ++e) {
    const std::string k = "env." + std::to_string(e) + ".";
    TP_RETURN_IF_ERROR(get_meta(f, path, k + "episode", &episodes[std::size_t(e)], detail, uint64_t(INT64_MAX)));
    TP_RETURN_IF_ERROR(get_meta(f, path, k + "start", &starts[std::size_t(e)], detail, 1));
    for (int j = 0; j < 4; ++j)
      TP_RETURN_IF_ERROR(get_meta(f, path, k + "rng" + std::to_string(j), &rng[std::size_t(e) * 4 + j], detail));
    const auto it = f.metadata.find(k + "actions");
    if (it == f.metadata.end())
      return fail(detail, TP_ERR_PARSE, "checkpoint %s: metadata %sactions is missing", path.c_str(), k.c_str());
    for (char ch : it->second) {
      if (ch < '0' || ch >= char('0' + kNumActions))
        return fail(detail, TP_ERR_PARSE, "checkpoint %s: metadata %sactions has '%c'", path.c_str(), k.c_str(), ch);
      actions[std::size_t(e)].push_back(Action(ch - '0'));
    }
  }
  if (update > uint64_t(options_.total_updates))
    return fail(detail, TP_ERR_STATE_MISMATCH, "checkpoint %s stands at update %llu, past this run's %lld", path.c_str(),
                (unsigned long long)update, (long long)options_.total_updates);
  // this rank's environments, replayed to where the checkpoint left them on copies (a replay the
  // file's actions cannot make changes nothing)
  std::vector<sim::Env> restored;
  for (int j = 0; j < local_envs_; ++j) {
    const std::size_t e = std::size_t(env_begin_ + j);
    restored.push_back(envs_.env(j));
    const std::vector<Action>& a = actions[e];
    const Status st = restored.back().replay(int64_t(episodes[e]), a.data(), int(a.size()), detail);
    if (st != TP_OK) {
      if (detail) {
        const std::string why = detail->text;
        return fail(detail, st, "checkpoint %s: env %zu: %s", path.c_str(), e, why.c_str());
      }
      return st;
    }
  }
  for (int j = 0; j < local_envs_; ++j) envs_.env(j) = std::move(restored[std::size_t(j)]);
  envs_.take_finished();
  copy_params(f, "", params_.get());
  copy_floats(f, "optim.adam_m", adam_->m().data(), adam_->m().size());
  copy_floats(f, "optim.adam_v", adam_->v().data(), adam_->v().size());
  FloatVec hidden(std::size_t(E) * G);
  copy_floats(f, "ppo.hidden", hidden.data(), hidden.size());
  std::copy(hidden.begin() + std::ptrdiff_t(std::size_t(env_begin_) * G),
            hidden.begin() + std::ptrdiff_t(std::size_t(env_begin_ + local_envs_) * G), hidden_.begin());
  adam_->set_steps(int64_t(adam_t));
  for (int j = 0; j < local_envs_; ++j) {
    const std::size_t e = std::size_t(env_begin_ + j);
    episode_start_[std::size_t(j)] = uint8_t(starts[e] != 0);
    episode_actions_[std::size_t(j)] = actions[e];
    sample_rng_[std::size_t(j)].set_state(&rng[e * 4]);
  }
  update_ = int64_t(update);
  return TP_OK;
}

}  // namespace tp::train
