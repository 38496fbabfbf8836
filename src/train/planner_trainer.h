// Supervised planner training (the paper's section 4 and supplementary hyper-parameter table;
// docs/architecture.md "Planner training recipe" says which choices come from the authors' code):
// one random target per graph per pass, cross-entropy over all nodes weighted per node (on the
// one-hot next hop, or on detour_targets with --detour-temperature),
// batch 32, Adam lr 1e-3, weight decay 1e-4, grad-norm clip 2, step LR, mod-drop with its
// tapering schedule, model selection on validation PAcc_2.
//
// Determinism: every random choice (epoch permutation, targets, mod-drop masks) is a pure
// function of (seed, epoch, position in the epoch), so a run resumed from a checkpoint taken at
// any step repeats the uninterrupted run exactly. Data parallel over a fixed thread pool: the
// graphs of a batch are dealt to workers by position (q % threads), each worker accumulates into
// its own gradient buffer, and the buffers are summed in worker order: same seed and thread
// count -> same weights, bit for bit.
// Across the ranks of an MPI job (options.comm): train/data_parallel.h, the positions dealt by
// q % (ranks * threads) and summed in global worker order, so P ranks x T threads give the
// weights of 1 rank x P*T threads; the thread count a checkpoint records is ranks x threads (a
// checkpoint of 2 ranks x 1 thread resumes on 1 rank x 2 threads and back). Validation is dealt
// the same way and its scores gathered. Only rank 0 writes checkpoints; every rank resumes from
// the same file.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "data/safetensors.h"
#include "dist/communicator.h"
#include "train/checkpoint_io.h"
#include "train/data_parallel.h"
#include "topoplan/core/worker_pool.h"
#include "train/optim.h"
#include "train/planner_metrics.h"
#include "train/edge_calibration_fit.h"
#include "train/planner_train.h"
#include "train/synthetic_graphs.h"

namespace tp::train {

enum class PlannerInputMode : int { Adjacency = 0, Probabilities = 1, ModDrop = 2 };
const char* input_mode_name(PlannerInputMode mode);
bool parse_input_mode(const std::string& name, PlannerInputMode* out);
// Sets the config's input flags for a mode (GT adjacency: a only; probabilities: e only;
// mod-drop: both, with a zeroed at evaluation / deployment).
void apply_input_mode(PlannerInputMode mode, PlannerConfig* config);

struct PlannerTrainOptions {
  PlannerConfig config;
  PlannerInputMode mode = PlannerInputMode::Adjacency;
  int epochs = 500;
  int batch = 32;
  int threads = 2;
  uint64_t seed = 1;
  AdamConfig adam{1e-3f, 0.9f, 0.999f, 1e-8f, 1e-4f, false};
  float clip = 2.f;
  StepLr lr{1e-3f, 120, 0.1f};
  // Per-node loss weights: hop-balanced (w = min(clip, 1 / (freq(h) * H)), see hop_weights) or
  // uniform (1 for every node with a path, the target excluded).
  bool hop_balanced_weights = true;
  // Matrix products of the training step (forward and backward), Tape::set_matmul: fp32 on Eigen
  // in the tape (the default; what the shipped models used), fp32 on a oneDNN context
  // (matmul_backend = Dnnl), or bf16 inputs with fp32 sums and fp32 master weights (always on a
  // oneDNN context where built). Validation and export stay fp32 on Eigen.
  GemmBackend matmul_backend = GemmBackend::Eigen;
  GemmPrecision matmul_precision = GemmPrecision::F32;
  float weight_clip = 1000.f;
  // > 0: soft targets over the true hops that make progress (detour_targets, a target beyond the
  // paper); 0: the one-hot next hop (the paper's loss)
  float detour_temperature = 0.f;
  float moddrop_taper_fraction = 0.5f;  // GT-adjacency masking 50 % -> 100 % over this fraction
  // In [0, 1], for a model that reads E: the share of training examples, drawn per example, that
  // see the certain map (E = E*, plan_graph_view's certain_map) in place of E, so that one model
  // learns both the uncertain map and the Table 2b case; 0 (the default): E always
  float certain_map_share = 0.f;
  int checkpoint_every_steps = 0;       // 0: only at epoch ends
  std::string checkpoint_path;          // empty: no checkpoints
  int64_t stop_after_steps = -1;        // >= 0: stop this run after that many steps (tests)
  bool validate = true;                 // evaluate val at each epoch end
  std::function<bool()> should_stop;    // polled before each step: true = checkpoint and return
                                        // (across ranks: rank 0's answer, broadcast)
  dist::Communicator* comm = nullptr;   // the ranks of the job (not owned); null: the single process
};


struct EpochRecord {
  int epoch = 0;  // 1-based count of completed epochs
  int64_t step = 0;
  double train_loss = 0.0;
  float lr = 0.f;
  SetScores val;
  bool best = false;
  double wall_s = 0.0;     // of this epoch in this process
  double graphs_per_s = 0.0;
};

// Evaluates `params` on graphs (every target of every graph), predictions from the tape forward.
// With `parallel` (nullable) over several ranks, each rank scores its share (graph g on global
// worker g % (ranks x threads)) and every rank returns every graph's scores.
std::vector<GraphScores> evaluate_planner(const PlannerParams& params, PlannerInputMode mode,
                                          const std::vector<PlanGraph>& graphs, WorkerPool* pool,
                                          const DataParallel* parallel = nullptr);

// Checkpoint files (previous_checkpoint_path, read_checkpoint, write_checkpoint): train/checkpoint_io.h.

class PlannerTrainer {
 public:
  PlannerTrainer(const PlannerTrainOptions& options, const std::vector<PlanGraph>* train,
                 const std::vector<PlanGraph>* val);
  ~PlannerTrainer();

  // Loads a checkpoint written by save_checkpoint (weights, Adam moments, step, epoch position,
  // best model). Everything is checked before anything changes: the checksum, every tensor's
  // size, every metadata field parsed strictly and in range (step, epoch and position agree
  // with each other and with this run's data and batch), and the options that decide the bits:
  // seed, data set size, batch, thread count and precision must match the run that wrote it
  // (TP_ERR_STATE_MISMATCH); a damaged file is TP_ERR_BAD_CHECKSUM or TP_ERR_PARSE, named.
  Status resume(const std::string& path, ErrorDetail* detail);
  // The checks and the load of resume() on a checkpoint already read (read_checkpoint: its
  // checksum checked); `name` names it in messages.
  Status resume_from(const data::SafeTensorsFile& file, const std::string& name, ErrorDetail* detail);
  // Resumes from the newest usable checkpoint of a run: `path`, or else the previous one
  // (previous_checkpoint_path) when `path` is missing or damaged (any refusal but
  // TP_ERR_STATE_MISMATCH, which the previous would share). *used (nullable) receives the file
  // resumed from, *skipped (nullable) why `path` was not used (empty when it was). When neither
  // can be used: the error of `path` (TP_ERR_IO when neither exists), nothing changed.
  Status resume_latest(const std::string& path, std::string* used, std::string* skipped, ErrorDetail* detail);
  // The run's state through write_checkpoint: a run keeps its last two checkpoints.
  Status save_checkpoint(const std::string& path, ErrorDetail* detail) const;

  // edge_calibration: fits the calibration on the training graphs (fit_edge_calibration) and
  // sets it in the weights (and the best model's); every later step keeps it as it is. A run
  // calls it before its first step unless its --init file brought one. Nothing changes on error;
  // TP_ERR_INVALID_ARGUMENT for a model without edge_calibration.
  Status fit_edge_calibration(EdgeCalibrationFit* report, ErrorDetail* detail,
                              const std::function<void(int, double)>& on_iteration = {});

  // Trains until all epochs are done or stop_after_steps is hit.
  Status train(const std::function<void(const EpochRecord&)>& on_epoch,
               const std::function<void(int64_t step, int64_t total)>& on_step, ErrorDetail* detail);

  bool finished() const { return epoch_ >= options_.epochs; }
  int64_t step() const { return step_; }
  int epoch() const { return epoch_; }
  int64_t steps_per_epoch() const;
  const PlannerParams& params() const { return params_; }
  PlannerParams& params() { return params_; }
  const PlannerParams& best() const { return best_; }
  double best_score() const { return best_score_; }
  int best_epoch() const { return best_epoch_; }
  const PlannerTrainOptions& options() const { return options_; }
  WorkerPool& pool() { return *pool_; }
  // oneDNN primitive creations so far, over the workers' contexts (0 on Eigen products).
  int64_t gemm_misses() const;
  // One optimisation step over batch positions [q0, q1) of epoch `epoch`; returns the loss.
  // Across ranks a failed collective aborts the job (dist::Communicator::abort_job).
  double train_step(int epoch, int q0, int q1);
  // The ranks and workers of the run, and where this rank's time went.
  const DataParallel& parallel() const { return parallel_; }

 private:
  struct Job {
    int graph = 0, target = 0;
    bool mask_adjacency = false, mask_probabilities = false;
    bool certain_map = false;  // E* as E (certain_map_share)
  };
  static void worker_entry(void* ctx, int worker);
  void run_worker(int worker);
  void epoch_order(int epoch, std::vector<int>* order) const;

  PlannerTrainOptions options_;
  const std::vector<PlanGraph>* train_;
  const std::vector<PlanGraph>* val_;
  PlannerParams params_, best_;
  Adam adam_;
  DataParallel parallel_;
  std::unique_ptr<WorkerPool> pool_;
  std::vector<float> hopw_;
  // per-worker state
  std::vector<std::unique_ptr<Tape>> tapes_;
  std::vector<std::unique_ptr<GemmContext>> gemms_;  // per worker, bf16 only
  std::vector<FloatVec> grads_;
  std::vector<std::vector<float>> in_probs_, in_adj_, in_dist_;  // per worker: the packed inputs
  std::vector<std::vector<float>> targets_;  // per worker: detour_targets (with detour_temperature)
  std::vector<double> worker_loss_;
  FloatVec batch_weights_;  // [batch x N]
  std::vector<Job> jobs_;
  std::vector<int> order_;
  int order_epoch_ = -1;
  float norm_ = 1.f;
  // progress
  int64_t step_ = 0;
  int epoch_ = 0;      // completed epochs
  int position_ = 0;   // next batch position in the current epoch (graphs)
  double epoch_loss_ = 0.0;
  int64_t epoch_steps_ = 0;
  double best_score_ = -1.0;
  int best_epoch_ = 0;
};

}  // namespace tp::train
