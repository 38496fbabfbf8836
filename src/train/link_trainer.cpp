#include "train/link_trainer.h"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <system_error>

#include "topoplan/core/rng.h"
#include "train/checkpoint_io.h"

namespace tp::train {
namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// the random stream of one (epoch, position) slot: a pure function of the seed
Rng slot_rng(uint64_t seed, int epoch, int position) {
  return Rng(seed).split((uint64_t(uint32_t(epoch)) << 32) | uint32_t(position));
}

// Mirrors an observation left-right in place (every channel, every row).
void mirror_observation(float* obs, int channels, int side) {
  for (int c = 0; c < channels; ++c)
    for (int y = 0; y < side; ++y) {
      float* row = obs + (std::size_t(c) * side + y) * side;
      std::reverse(row, row + side);
    }
}

}  // namespace

Status load_link_split(const std::string& path, int max_worlds, const LinkConfig& config, LinkSplit* out,
                       ErrorDetail* detail) {
  LinkSplit s;
  TP_RETURN_IF_ERROR(data::read_exploration_file(path, &s.header, &s.worlds, detail, max_worlds));
  if (s.header.image_width != config.image || s.header.image_height != config.image || config.channels != 4)
    return fail(detail, TP_ERR_SIZE_MISMATCH, "%s: %dx%d RGB-D views; the link classifier reads %d x %d x %d",
                path.c_str(), s.header.image_width, s.header.image_height, config.channels, config.image, config.image);
  for (std::size_t w = 0; w < s.worlds.size(); ++w)
    for (std::size_t p = 0; p < s.worlds[w].pairs.size(); ++p) s.pairs.emplace_back(uint32_t(w), uint32_t(p));
  *out = std::move(s);
  return TP_OK;
}

struct LinkTrainer::Worker {
  Tape tape;
  FloatVec grad;
  FloatVec obs;                             // the views of this worker's pairs, encoded once each
  std::vector<uint64_t> keys;               // (world, node, mirrored) of each view
  std::vector<int> li, lj;                  // view rows of each pair
  std::vector<float> poses, labels;         // [pairs x 4], [pairs]
  double loss = 0.0;
};

LinkTrainer::LinkTrainer(const LinkTrainOptions& options, const LinkSplit* train, const LinkSplit* val)
    : options_(options),
      train_(train),
      val_(val),
      params_(options.config),
      best_(options.config),
      adam_(params_.size(), options.adam),
      parallel_(options.comm, options.threads),
      pool_(new WorkerPool()) {
  if (!pool_->start(options.threads))
    throw std::system_error(std::make_error_code(std::errc::resource_unavailable_try_again), "trainer threads");
  params_.init(options_.seed);
  best_.values() = params_.values();
  const std::size_t obs_floats = std::size_t(options_.config.channels) * options_.config.image * options_.config.image;
  const int T = pool_->size();
  const std::size_t per_worker = std::size_t((options_.batch + T - 1) / T);
  for (int w = 0; w < T; ++w) {
    workers_.emplace_back(new Worker());
    Worker& k = *workers_.back();
    k.grad.assign(params_.size(), 0.f);
    k.obs.assign(2 * per_worker * obs_floats, 0.f);
  }
  jobs_.resize(std::size_t(options_.batch));
}

LinkTrainer::~LinkTrainer() = default;

int64_t LinkTrainer::steps_per_epoch() const {
  return (int64_t(train_->pairs.size()) + options_.batch - 1) / options_.batch;
}

void LinkTrainer::epoch_order(int epoch, std::vector<uint32_t>* order) const {
  order->resize(train_->pairs.size());
  for (std::size_t k = 0; k < order->size(); ++k) (*order)[k] = uint32_t(k);
  Rng rng = Rng(options_.seed).split(0xFFFFFFFF00000000ull | uint32_t(epoch));
  for (std::size_t k = order->size(); k > 1; --k) std::swap((*order)[k - 1], (*order)[rng.below(uint32_t(k))]);
}

void LinkTrainer::worker_entry(void* ctx, int worker) { static_cast<LinkTrainer*>(ctx)->run_worker(worker); }

void LinkTrainer::run_worker(int worker) {
  // this worker's positions: those of its global number among every rank's workers
  const int T = parallel_.global_workers(), global = parallel_.global_worker(worker);
  Worker& w = *workers_[std::size_t(worker)];
  std::fill(w.grad.begin(), w.grad.end(), 0.f);
  w.loss = 0.0;
  w.keys.clear();
  w.li.clear();
  w.lj.clear();
  w.poses.clear();
  w.labels.clear();
  const LinkConfig& c = params_.config();
  const std::size_t obs_floats = std::size_t(c.channels) * c.image * c.image;
  // this worker's pairs and their views (each view unpacked once, mirrored when its pair is)
  auto view_row = [&](uint32_t world, int node, bool mirror) {
    const uint64_t key = (uint64_t(world) << 32) | (uint64_t(uint32_t(node)) << 1) | (mirror ? 1u : 0u);
    for (std::size_t k = 0; k < w.keys.size(); ++k)
      if (w.keys[k] == key) return int(k);
    float* dst = w.obs.data() + w.keys.size() * obs_floats;
    data::unpack_observation(train_->worlds[world], train_->header, node, dst);
    if (mirror) mirror_observation(dst, c.channels, c.image);
    w.keys.push_back(key);
    return int(w.keys.size() - 1);
  };
  for (std::size_t q = std::size_t(global); q < jobs_.size(); q += std::size_t(T)) {
    const Job& job = jobs_[q];
    const data::ExplorationWorld& world = train_->worlds[job.world];
    const data::LinkPair& p = world.pairs[job.pair];
    w.li.push_back(view_row(job.world, p.i, job.mirror));
    w.lj.push_back(view_row(job.world, p.j, job.mirror));
    float pose[kRelativePoseDim];
    relative_pose(&world.poses[std::size_t(3) * p.i], &world.poses[std::size_t(3) * p.j], pose);
    if (job.mirror) {
      pose[1] = -pose[1];
      pose[3] = -pose[3];
    }
    w.poses.insert(w.poses.end(), pose, pose + kRelativePoseDim);
    w.labels.push_back(p.positive() ? 1.f : 0.f);
  }
  if (w.li.empty()) return;
  Tape& tape = w.tape;
  tape.reset();
  const LinkTapeParams tp = bind_link_params(tape, params_, params_.values().data(), w.grad.data());
  Var feats = link_encode(tape, c, tp, w.obs.data(), int(w.keys.size()));
  Var logits = link_logits(tape, tp, feats, w.li.data(), w.lj.data(), w.poses.data(), int(w.li.size()));
  Var loss = tape.bce_logits(logits, w.labels.data(), nullptr, norm_);
  tape.backward(loss);
  w.loss = double(tape.scalar(loss));
}

double LinkTrainer::train_step(int epoch, int q0, int q1) {
  if (order_epoch_ != epoch) {
    epoch_order(epoch, &order_);
    order_epoch_ = epoch;
  }
  jobs_.resize(std::size_t(q1 - q0));
  for (int q = q0; q < q1; ++q) {
    Job& job = jobs_[std::size_t(q - q0)];
    Rng rng = slot_rng(options_.seed, epoch, q);
    const auto& ref = train_->pairs[order_[std::size_t(q)]];
    job.world = ref.first;
    job.pair = ref.second;
    job.mirror = options_.mirror && rng.below(2) == 1;
  }
  norm_ = float(q1 - q0);  // the loss is the batch mean
  parallel_.begin_step();
  pool_->run(worker_entry, this);
  // deterministic reduction: global worker order, over every rank (train/data_parallel.h)
  FloatVec& g = workers_[0]->grad;
  std::vector<float*> grads;
  std::vector<double> losses;
  for (const auto& k : workers_) {
    grads.push_back(k->grad.data());
    losses.push_back(k->loss);
  }
  const double loss = parallel_.end_step(grads, g.size(), losses, q1 - q0, step_ + 1, "link training");
  clip_grad_norm(g.data(), g.size(), options_.clip);
  adam_.step(params_.values().data(), g.data(), options_.lr.at(epoch));
  ++step_;
  return loss;
}

Status LinkTrainer::train(const std::function<void(const LinkEpochRecord&)>& on_epoch,
                          const std::function<void(int64_t, int64_t)>& on_step, ErrorDetail* detail) {
  const int P = int(train_->pairs.size());
  if (P == 0) return fail(detail, TP_ERR_INVALID_ARGUMENT, "no training pairs");
  const int64_t total = steps_per_epoch() * options_.epochs;
  int64_t run_steps = 0, pairs_done = 0;
  double epoch_start = now_s();
  while (epoch_ < options_.epochs) {
    while (position_ < P) {
      if ((options_.stop_after_steps >= 0 && run_steps >= options_.stop_after_steps) ||
          parallel_.stop_requested(options_.should_stop)) {
        if (!options_.checkpoint_path.empty() && parallel_.writes()) TP_RETURN_IF_ERROR(save_checkpoint(options_.checkpoint_path, detail));
        return TP_OK;
      }
      const int q1 = std::min(P, position_ + options_.batch);
      epoch_loss_ += train_step(epoch_, position_, q1);
      ++epoch_steps_;
      pairs_done += q1 - position_;
      position_ = q1;
      ++run_steps;
      if (on_step) on_step(step_, total);
      if (options_.checkpoint_every_steps > 0 && step_ % options_.checkpoint_every_steps == 0 &&
          !options_.checkpoint_path.empty() && parallel_.writes())
        TP_RETURN_IF_ERROR(save_checkpoint(options_.checkpoint_path, detail));
    }
    // epoch end: validation, model selection on the val pairs' ROC AUC
    LinkEpochRecord rec;
    rec.epoch = epoch_ + 1;
    rec.step = step_;
    rec.train_loss = epoch_steps_ > 0 ? epoch_loss_ / double(epoch_steps_) : 0.0;
    rec.lr = options_.lr.at(epoch_);
    const double t_train = now_s() - epoch_start;
    rec.pairs_per_s = t_train > 0 ? double(pairs_done) / t_train : 0.0;
    const bool validated = options_.validate && val_ && !val_->worlds.empty();
    if (validated) {
      const LinkClassifier model(params_.config(), params_.views());
      LinkEvalOptions eo;
      eo.all_pairs = false;
      TP_RETURN_IF_ERROR(evaluate_link(model, val_->header, val_->worlds, eo, pool_.get(), &rec.val, detail));
    }
    rec.best = select_best(params_, validated, rec.val.pairs.auc, rec.epoch, &best_, &best_score_, &best_epoch_);
    ++epoch_;
    position_ = 0;
    epoch_loss_ = 0.0;
    epoch_steps_ = 0;
    rec.wall_s = now_s() - epoch_start;
    // the record is written before the checkpoint: a resume drops records past its epoch
    if (on_epoch) on_epoch(rec);
    if (!options_.checkpoint_path.empty() && parallel_.writes())
      TP_RETURN_IF_ERROR(save_checkpoint(options_.checkpoint_path, detail));
    epoch_start = now_s();
    pairs_done = 0;
  }
  return TP_OK;
}

// ---- checkpoints ----------------------------------------------------------------------------

Status LinkTrainer::save_checkpoint(const std::string& path, ErrorDetail* detail) const {
  data::SafeTensorsFile f;
  put_params(&f, "", params_);
  put_params(&f, "best.", best_);
  Adam& adam = const_cast<Adam&>(adam_);
  put_floats(&f, "optim.adam_m", adam.m().data(), adam.m().size());
  put_floats(&f, "optim.adam_v", adam.v().data(), adam.v().size());
  if (options_.adam.amsgrad) put_floats(&f, "optim.adam_vmax", adam.vmax().data(), adam.vmax().size());
  f.metadata["topoplan.kind"] = "link";
  put_meta(&f, "train.step", uint64_t(step_));
  put_meta(&f, "train.epoch", uint64_t(epoch_));
  put_meta(&f, "train.position", uint64_t(position_));
  put_meta(&f, "train.adam_t", uint64_t(adam_.steps()));
  put_meta_double(&f, "train.epoch_loss_bits", epoch_loss_);
  put_meta(&f, "train.epoch_steps", uint64_t(epoch_steps_));
  put_meta_double(&f, "train.best_score_bits", best_score_);
  put_meta(&f, "train.best_epoch", uint64_t(best_epoch_));
  put_meta(&f, "train.seed", options_.seed);
  // ranks x threads: what decides the bits (how they are split does not; train/data_parallel.h)
  put_meta(&f, "train.threads", uint64_t(parallel_.global_workers()));
  put_meta(&f, "train.batch", uint64_t(options_.batch));
  put_meta(&f, "train.mirror", options_.mirror ? 1u : 0u);
  put_meta(&f, "train.pairs", uint64_t(train_->pairs.size()));
  return write_checkpoint(path, std::move(f), detail);
}

Status LinkTrainer::resume(const std::string& path, ErrorDetail* detail) {
  data::SafeTensorsFile f;
  TP_RETURN_IF_ERROR(read_checkpoint(path, &f, nullptr, detail));
  return resume_from(f, path, detail);
}

Status LinkTrainer::resume_latest(const std::string& path, std::string* used, std::string* skipped,
                                  ErrorDetail* detail) {
  const CheckpointLoader load = [this](const data::SafeTensorsFile& f, const std::string& name, ErrorDetail* d) {
    return resume_from(f, name, d);
  };
  return resume_latest_checkpoint(path, load, used, skipped, detail);
}

Status LinkTrainer::resume_from(const data::SafeTensorsFile& f, const std::string& path, ErrorDetail* detail) {
  const auto kind = f.metadata.find("topoplan.kind");
  if (kind == f.metadata.end() || kind->second != "link")
    return fail(detail, TP_ERR_WRONG_MODEL_KIND, "checkpoint %s is not a link classifier's", path.c_str());
  uint64_t step = 0, epoch = 0, position = 0, adam_t = 0, esteps = 0, bepoch = 0, seed = 0, threads = 0, batch = 0,
           mirror = 0, pairs = 0;
  double eloss = 0, bscore = 0;
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.step", &step, detail, uint64_t(INT64_MAX)));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.epoch", &epoch, detail, uint64_t(INT32_MAX)));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.position", &position, detail, uint64_t(INT32_MAX)));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.adam_t", &adam_t, detail, uint64_t(INT64_MAX)));
  TP_RETURN_IF_ERROR(get_meta_double(f, path, "train.epoch_loss_bits", &eloss, detail));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.epoch_steps", &esteps, detail, uint64_t(INT64_MAX)));
  TP_RETURN_IF_ERROR(get_meta_double(f, path, "train.best_score_bits", &bscore, detail));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.best_epoch", &bepoch, detail, uint64_t(INT32_MAX)));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.seed", &seed, detail));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.threads", &threads, detail, uint64_t(INT32_MAX)));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.batch", &batch, detail, uint64_t(INT32_MAX)));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.mirror", &mirror, detail, 1));
  TP_RETURN_IF_ERROR(get_meta(f, path, "train.pairs", &pairs, detail));
  TP_RETURN_IF_ERROR(check_threads(path, threads, parallel_.global_workers(), detail));
  if (seed != options_.seed || pairs != train_->pairs.size() || batch != uint64_t(options_.batch) ||
      (mirror != 0) != options_.mirror)
    return fail(detail, TP_ERR_STATE_MISMATCH,
                "checkpoint %s was written by another run (seed %llu, batch %llu, mirror %llu, %llu pairs); this one "
                "has seed %llu, batch %d, mirror %d, %zu pairs",
                path.c_str(), (unsigned long long)seed, (unsigned long long)batch, (unsigned long long)mirror,
                (unsigned long long)pairs, (unsigned long long)options_.seed, options_.batch, options_.mirror ? 1 : 0,
                train_->pairs.size());
  CheckpointProgress progress;
  progress.step = step;
  progress.epoch = epoch;
  progress.position = position;
  progress.adam_t = adam_t;
  progress.epoch_steps = esteps;
  progress.best_epoch = bepoch;
  TP_RETURN_IF_ERROR(
      check_progress(path, progress, pairs, uint64_t(options_.batch), uint64_t(options_.epochs), detail));
  // everything checked before anything is copied: a bad file changes no state
  TP_RETURN_IF_ERROR(check_params(f, path, "", params_, detail));
  TP_RETURN_IF_ERROR(check_params(f, path, "best.", best_, detail));
  TP_RETURN_IF_ERROR(check_floats(f, path, "optim.adam_m", adam_.m().size(), detail));
  TP_RETURN_IF_ERROR(check_floats(f, path, "optim.adam_v", adam_.v().size(), detail));
  if (options_.adam.amsgrad) TP_RETURN_IF_ERROR(check_floats(f, path, "optim.adam_vmax", adam_.vmax().size(), detail));
  copy_params(f, "", &params_);
  copy_params(f, "best.", &best_);
  copy_floats(f, "optim.adam_m", adam_.m().data(), adam_.m().size());
  copy_floats(f, "optim.adam_v", adam_.v().data(), adam_.v().size());
  if (options_.adam.amsgrad) copy_floats(f, "optim.adam_vmax", adam_.vmax().data(), adam_.vmax().size());
  adam_.set_steps(int64_t(adam_t));
  step_ = int64_t(step);
  epoch_ = int(epoch);
  position_ = int(position);
  epoch_loss_ = eloss;
  epoch_steps_ = int64_t(esteps);
  best_score_ = bscore;
  best_epoch_ = int(bepoch);
  return TP_OK;
}

}  // namespace tp::train
