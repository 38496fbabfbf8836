// PPO for the recurrent policy on the batched simulator (the paper's section 4 recipe, DESIGN's
// hyper-parameter table: lr 2.5e-4, Adam eps 1e-5, 16 agents, clip 0.1, entropy 0.001, GAE,
// advantage normalisation, truncated BPTT 128, 64 x 64 observations; the rest as
// habitat-baselines' ppo_pointnav: gamma 0.99, GAE lambda 0.95, 4 PPO epochs, 2 minibatches,
// value coefficient 0.5, gradient-norm clip 0.5).
//
// One update = a rollout of `steps` steps of every environment (the runtime's Policy::step over
// the trainer's parameters, actions sampled from its softmax), GAE over it, then `epochs` passes
// over minibatches of whole trajectories (each env's `steps` steps is one TBPTT chunk; the GRU
// restarts from zero where an episode starts inside a chunk).
//
// Ranks (DD-PPO: options.comm, an MPI job; docs/scale-out.md): rank r steps the environments
// [r*E/P, (r+1)*E/P) and holds their rollout only; every rank holds the whole parameter and Adam
// state and applies the same update, synchronously. The advantage normalisation's moments are
// taken over every environment (the advantages are gathered, E*T floats), each chunk's gradient
// is computed on the rank of its environment, and the chunk buffers are summed in chunk order
// across ranks (dist::OrderedSum with an explicit order): the weights are those of one process,
// bit for bit, whatever the ranks and threads. Rank 0 gathers the environments' state and writes
// the checkpoint; every rank resumes from it and replays its own environments.
//
// Determinism: every random draw is a function of the seed (environments: BatchEnv seeds env k
// with seed + k; action sampling: one stream per env; minibatch order: one stream per update
// and epoch). Each chunk's gradient goes to its own buffer and the buffers are summed in chunk
// order, so the weights depend on the seed only, not on the thread count. A checkpoint stores
// the parameters, Adam's state, each env's episode index and the actions taken in it (the env
// is restored by replaying them, sim::Env::replay), its recurrent state and sampling stream:
// a resumed run repeats the uninterrupted one bit for bit.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "data/safetensors.h"
#include "sim/env.h"
#include "topoplan/core/rng.h"
#include "topoplan/core/worker_pool.h"
#include "train/data_parallel.h"
#include "train/optim.h"
#include "train/ppo_loss.h"
#include "train/ppo_rollout.h"

namespace tp::train {

struct PpoOptions {
  PolicyConfig policy = PolicyConfig::embedded();
  sim::EnvConfig env;           // its robot's camera is set to the policy's image side
  int envs = 16;
  int steps = 128;              // rollout length = TBPTT chunk
  int epochs = 4;
  int minibatches = 2;          // each holds envs / minibatches whole trajectories
  AdamConfig adam{2.5e-4f, 0.9f, 0.999f, 1e-5f, 0.f, false};
  float gamma = 0.99f, lambda = 0.95f;
  PpoLossConfig loss;
  float max_grad_norm = 0.5f;
  bool normalize_advantages = true;
  int threads = 2;                 // per rank
  dist::Communicator* comm = nullptr;  // the job's ranks (not owned); null: the single process
  // The update's matrix products (Tape::set_matmul): Eigen in the tape, or a oneDNN / host
  // AVX-512 context per worker, fp32 or bf16 inputs with fp32 sums. The rollout always runs the
  // runtime's Policy::step on its default backend.
  GemmBackend matmul_backend = GemmBackend::Eigen;
  GemmPrecision matmul_precision = GemmPrecision::F32;
  uint64_t seed = 1;
  int64_t total_updates = 100;
  // Imitation warm start: the first imitation_updates updates collect rollouts in which each
  // step executes the geodesic oracle's action with probability imitation_beta (1: behaviour
  // cloning on the oracle's own trajectories; < 1: DAgger, the policy's own actions labelled
  // by the oracle) and minimise the cross-entropy with the oracle's actions (+ value_coef times
  // the value loss, so PPO starts with a critic); PPO takes over after them.
  int64_t imitation_updates = 0;
  float imitation_beta = 0.5f;
  // Adam's learning rate once PPO takes over from imitation (0: adam.lr for both phases): the
  // imitation phase wants a large step, the PPO phase after it the paper's 2.5e-4 (a PPO phase
  // at 1e-3 after DAgger collapsed, docs/ppo.md).
  float ppo_lr = 0.0f;
  std::string init_weights;         // a .tpw to start from (else random weights from the seed)
  std::string checkpoint_path;      // empty: no checkpoints
  int checkpoint_every_updates = 10;
  std::function<bool()> should_stop;  // polled between updates: true = checkpoint and return
};
Status validate(const PpoOptions& options, ErrorDetail* detail);

struct PpoUpdateRecord {
  int64_t update = 0;  // 1-based count of completed updates
  int64_t frames = 0;  // environment steps so far
  double surrogate = 0, value_loss = 0, entropy = 0;  // means over the last epoch's minibatches
  double approx_kl = 0, clip_fraction = 0, grad_norm = 0;
  int episodes = 0;  // finished during this update's rollout
  double success = 0, spl = 0, episode_reward = 0, episode_steps = 0;  // means over them (0 if none)
  double cells_seen = 0;  // the exploration task's cells first seen per episode (mean; 0 otherwise)
  double mean_reward = 0;  // per step, over the rollout
  bool imitation = false;          // an imitation update (cross_entropy, expert_agreement set)
  double cross_entropy = 0, expert_agreement = 0;
  double sim_s = 0, forward_s = 0, update_s = 0, wall_s = 0;  // this update, this rank
  double frames_per_s = 0;
};

class PpoTrainer {
 public:
  PpoTrainer();
  ~PpoTrainer();
  Status init(const PpoOptions& options, ErrorDetail* detail);

  Status save_checkpoint(const std::string& path, ErrorDetail* detail) const;
  // (Collective: every rank calls it; rank 0 writes.)
  // Loads a checkpoint of a run with the same options (seed, envs, steps, policy shape), written
  // by any number of ranks and threads; each rank restores its own environments.
  Status resume(const std::string& path, ErrorDetail* detail);
  // The newest usable checkpoint at `path` or its previous one (checkpoint_io.h:
  // resume_latest_checkpoint): *used the file resumed from, *skipped why `path` was not.
  Status resume_latest(const std::string& path, std::string* used, std::string* skipped, ErrorDetail* detail);

  // Runs updates until total_updates (checkpointing as configured); on_update after each.
  Status train(const std::function<void(const PpoUpdateRecord&)>& on_update, ErrorDetail* detail);
  // One rollout and its update.
  Status update_once(PpoUpdateRecord* record, ErrorDetail* detail);

  bool finished() const { return update_ >= options_.total_updates; }
  int64_t updates() const { return update_; }
  int64_t frames() const { return update_ * int64_t(options_.envs) * options_.steps; }
  const PolicyParams& params() const { return *params_; }
  PolicyParams& params() { return *params_; }
  const PpoOptions& options() const { return options_; }
  // this rank's environments: global indices [env_begin(), env_begin() + envs().size())
  const Rollout& rollout() const { return rollout_; }
  sim::BatchEnv& envs() { return envs_; }
  int env_begin() const { return env_begin_; }
  const DataParallel& parallel() const { return *parallel_; }

 private:
  Status resume_from(const data::SafeTensorsFile& file, const std::string& path, ErrorDetail* detail);
  Status collect(PpoUpdateRecord* record, ErrorDetail* detail);
  void optimise(PpoUpdateRecord* record);
  void forward_envs(int t, int worker);   // the policy step of step t for the worker's envs
  void last_values(int worker);
  void chunk_gradients(int worker);
  const float* first_im2col(int env);  // env's first-conv im2col for this update (built on first use)
  // every rank's [T x local envs] step-major rows into the [T x E] rows of one process
  void gather_steps(const FloatVec& local, FloatVec* global, const char* what);

  PpoOptions options_;
  std::unique_ptr<PolicyParams> params_;
  std::unique_ptr<Adam> adam_;
  sim::BatchEnv envs_;
  WorkerPool pool_;
  std::unique_ptr<DataParallel> parallel_;
  int env_begin_ = 0, local_envs_ = 0;  // this rank's environments
  std::vector<int> env_owner_;          // [E]: the rank of each environment
  Rollout rollout_;                     // this rank's environments (local index e - env_begin_)
  int obs_floats_ = 0;
  // per local env
  FloatVec hidden_;                          // [local envs x hidden]
  std::vector<Rng> sample_rng_;
  std::vector<uint8_t> episode_start_;       // the next step is the first of an episode
  std::vector<std::vector<Action>> episode_actions_;
  std::vector<Action> actions_;
  std::vector<sim::StepResult> results_;
  // per worker
  struct Worker;
  std::vector<std::unique_ptr<Worker>> workers_;
  // the minibatch being optimised
  std::vector<int> chunk_envs_;    // [chunks]: global env index
  std::vector<int> chunk_owner_;   // [chunks]: its rank
  std::vector<int> local_chunks_;  // this rank's chunk positions, increasing
  std::vector<FloatVec> chunk_grads_;
  std::vector<FloatVec> im2col_;        // per local env: conv_stack_im2col of its rollout observations
  std::vector<uint8_t> im2col_built_;   // per local env: im2col_ holds this update's
  std::vector<PpoChunkStats> chunk_results_;
  std::vector<ImitationChunkStats> imitation_results_;
  bool imitating() const { return update_ < options_.imitation_updates; }
  FloatVec grad_;
  int forward_t_ = 0;
  int64_t update_ = 0;
};

}  // namespace tp::train
