// Supervised training of the link classifier (encoder + f_link, paper section 3.3) on the pairs
// of an exploration data set (data/exploration_set.h): binary cross-entropy on line of sight,
// Adam, batches of pairs, gradient-norm clipping, model selection on validation ROC AUC.
// The paper trains f_link as an auxiliary loss of its PPO explorer (Adam lr 2.5e-4, eps 1e-5);
// here it is trained on its own from the data set, with a larger learning rate (1e-3) and
// horizontal mirroring as augmentation (both views mirrored, the relative pose with them:
// dy -> -dy, sin -> -sin; line of sight is unchanged by a mirror).
//
// Determinism: every random choice (the epoch's pair permutation, the mirroring of each pair) is
// a pure function of (seed, epoch, position in the epoch). Data parallel over a fixed thread
// pool: the pairs of a batch go to workers by position (q % threads), each worker encodes its
// pairs' views once each and accumulates into its own gradient buffer, and the buffers are
// summed in worker order: same seed and thread count -> same weights, bit for bit, also across
// a checkpoint and resume() at any step. Across the ranks of an MPI job (options.comm):
// train/data_parallel.h, P ranks x T threads = 1 rank x P*T threads, bit for bit; rank 0 writes
// the checkpoints, whose thread count is ranks x threads.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "data/exploration_set.h"
#include "data/safetensors.h"
#include "topoplan/core/worker_pool.h"
#include "train/data_parallel.h"
#include "train/link_eval.h"
#include "train/link_train.h"
#include "train/optim.h"

namespace tp::train {

// One split of a data set in memory, with its pairs listed (world, pair) in file order.
struct LinkSplit {
  data::ExplorationHeader header;
  std::vector<data::ExplorationWorld> worlds;
  std::vector<std::pair<uint32_t, uint32_t>> pairs;
};
// Reads a split file (max_worlds >= 0: its first worlds only) whose views fit `config`
// (TP_ERR_SIZE_MISMATCH otherwise).
Status load_link_split(const std::string& path, int max_worlds, const LinkConfig& config, LinkSplit* out,
                       ErrorDetail* detail);

struct LinkTrainOptions {
  LinkConfig config = LinkConfig::embedded();
  int epochs = 20;
  int batch = 64;  // pairs
  int threads = 2;
  uint64_t seed = 1;
  AdamConfig adam{1e-3f, 0.9f, 0.999f, 1e-8f, 0.f, false};
  float clip = 5.f;
  StepLr lr{1e-3f, 1 << 30, 1.f};  // constant unless a step is given
  bool mirror = true;              // horizontal mirroring (see above), half of the pairs
  int checkpoint_every_steps = 0;  // 0: only at epoch ends
  std::string checkpoint_path;     // empty: no checkpoints
  int64_t stop_after_steps = -1;   // >= 0: stop this run after that many steps (tests)
  bool validate = true;            // evaluate val at each epoch end
  std::function<bool()> should_stop;  // polled before each step: true = checkpoint and return
                                      // (across ranks: rank 0's answer)
  dist::Communicator* comm = nullptr; // the ranks of the job (not owned); null: the single process
};

struct LinkEpochRecord {
  int epoch = 0;  // 1-based count of completed epochs
  int64_t step = 0;
  double train_loss = 0.0;
  float lr = 0.f;
  LinkEvaluation val;
  bool best = false;
  double wall_s = 0.0;
  double pairs_per_s = 0.0;
};

class LinkTrainer {
 public:
  LinkTrainer(const LinkTrainOptions& options, const LinkSplit* train, const LinkSplit* val);
  ~LinkTrainer();

  // Checks a checkpoint of save_checkpoint (weights, best weights, Adam moments, the position in
  // the run) against this run (seed, threads, batch, mirroring, the number of pairs), then loads
  // it; nothing changes on error.
  Status resume(const std::string& path, ErrorDetail* detail);
  // resume()'s checks and load on a checkpoint already read (read_checkpoint); `name` names it.
  Status resume_from(const data::SafeTensorsFile& file, const std::string& name, ErrorDetail* detail);
  // The newest usable checkpoint of the run: `path`, else the previous one (checkpoint_io.h).
  Status resume_latest(const std::string& path, std::string* used, std::string* skipped, ErrorDetail* detail);
  Status save_checkpoint(const std::string& path, ErrorDetail* detail) const;

  // Trains until all epochs are done, stop_after_steps is hit or should_stop says so.
  Status train(const std::function<void(const LinkEpochRecord&)>& on_epoch,
               const std::function<void(int64_t step, int64_t total)>& on_step, ErrorDetail* detail);
  // One optimisation step over batch positions [q0, q1) of epoch `epoch`; returns the summed loss.
  double train_step(int epoch, int q0, int q1);

  bool finished() const { return epoch_ >= options_.epochs; }
  int64_t step() const { return step_; }
  int epoch() const { return epoch_; }
  int64_t steps_per_epoch() const;
  const LinkParams& params() const { return params_; }
  LinkParams& params() { return params_; }
  const LinkParams& best() const { return best_; }
  double best_score() const { return best_score_; }
  int best_epoch() const { return best_epoch_; }
  WorkerPool& pool() { return *pool_; }
  // The ranks and workers of the run, and where this rank's time went.
  const DataParallel& parallel() const { return parallel_; }

 private:
  struct Job {
    uint32_t world = 0, pair = 0;
    bool mirror = false;
  };
  struct Worker;
  static void worker_entry(void* ctx, int worker);
  void run_worker(int worker);
  void epoch_order(int epoch, std::vector<uint32_t>* order) const;

  LinkTrainOptions options_;
  const LinkSplit* train_;
  const LinkSplit* val_;
  LinkParams params_, best_;
  Adam adam_;
  DataParallel parallel_;
  std::unique_ptr<WorkerPool> pool_;
  std::vector<std::unique_ptr<Worker>> workers_;
  std::vector<Job> jobs_;
  std::vector<uint32_t> order_;
  int order_epoch_ = -1;
  float norm_ = 1.f;
  int64_t step_ = 0;
  int epoch_ = 0;     // completed epochs
  int position_ = 0;  // next batch position in the current epoch (pairs)
  double epoch_loss_ = 0.0;
  int64_t epoch_steps_ = 0;
  double best_score_ = -1.0;
  int best_epoch_ = 0;
};

}  // namespace tp::train
