#include "train/planner_trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <system_error>

#include "data/safetensors.h"
#include "train/checkpoint_io.h"
#include "topoplan/nav/plan.h"
#include "train/planner_eval.h"

namespace tp::train {
namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

uint64_t bits(double x) {
  uint64_t u;
  std::memcpy(&u, &x, 8);
  return u;
}
double from_bits(uint64_t u) {
  double x;
  std::memcpy(&x, &u, 8);
  return x;
}

// the random stream of one (epoch, position) slot: a pure function of the seed
Rng slot_rng(uint64_t seed, int epoch, int position) {
  return Rng(seed).split((uint64_t(uint32_t(epoch)) << 32) | uint32_t(position));
}

// a stream's state as checkpoints record it: four decimal words
std::string rng_state_text(const Rng& rng) {
  uint64_t st[4];
  rng.get_state(st);
  return std::to_string(st[0]) + "," + std::to_string(st[1]) + "," + std::to_string(st[2]) + "," + std::to_string(st[3]);
}

struct EvalCtx {
  const PlannerParams* params;
  PlannerInputMode mode;
  const std::vector<PlanGraph>* graphs;
  std::vector<GraphScores>* out;
  int first, stride;  // worker w scores graphs first + w, first + w + stride, ...
};

void eval_worker(void* p, int worker) {
  EvalCtx& c = *static_cast<EvalCtx*>(p);
  Tape tape;
  const PlannerConfig& cfg = c.params->config();
  const std::size_t nn = std::size_t(cfg.N) * cfg.N;
  std::vector<float> probs(nn), adj(nn), dist(nn);
  std::vector<int> pred;
  for (std::size_t g = std::size_t(c.first + worker); g < c.graphs->size(); g += std::size_t(c.stride)) {
    const PlanGraph& pg = (*c.graphs)[g];
    const int n = pg.graph.n;
    pred.assign(std::size_t(n) * n, -1);
    for (int t = 0; t < n; ++t) {
      tape.reset();
      // the inputs as every caller packs them: E* for a ground-truth model, else E (a mod-drop
      // model is evaluated as deployed, with no adjacency)
      PlannerInput in;
      pack_planner_input(cfg, plan_graph_view(pg), t, c.mode == PlannerInputMode::Adjacency, probs.data(), adj.data(),
                         dist.data(), &in, nullptr);
      Var logits = planner_forward(tape, cfg, c.params->tensors(), c.params->values().data(), nullptr, in);
      const TensorRef L = tape.ref(logits);
      for (int i = 0; i < n; ++i) pred[std::size_t(t) * n + i] = next_hop_argmax(L.row(i), n);
    }
    (*c.out)[g] = score_graph(pg.truth, pred.data(), cfg.N);
  }
}

}  // namespace

const char* input_mode_name(PlannerInputMode m) {
  switch (m) {
    case PlannerInputMode::Adjacency: return "gt";
    case PlannerInputMode::Probabilities: return "probs";
    case PlannerInputMode::ModDrop: return "moddrop";
  }
  return "?";
}

bool parse_input_mode(const std::string& s, PlannerInputMode* out) {
  if (s == "gt" || s == "adjacency") *out = PlannerInputMode::Adjacency;
  else if (s == "probs" || s == "probabilities") *out = PlannerInputMode::Probabilities;
  else if (s == "moddrop" || s == "mod-drop") *out = PlannerInputMode::ModDrop;
  else return false;
  return true;
}

void apply_input_mode(PlannerInputMode m, PlannerConfig* c) {
  c->input_adjacency = m != PlannerInputMode::Probabilities;
  c->input_probabilities = m != PlannerInputMode::Adjacency;
}

namespace {

// a graph's scores as doubles, for the gather across ranks
constexpr std::size_t kScoreFields = 7 + 2 * (kPaccMax + 1);
void pack_scores(const GraphScores& s, double* v) {
  v[0] = s.has_pairs, v[1] = s.acc, v[2] = s.hspl, v[3] = s.success, v[4] = s.pairs;
  v[5] = s.acc_near, v[6] = s.rivals;
  for (int k = 0; k <= kPaccMax; ++k) v[7 + k] = s.pacc[k], v[8 + kPaccMax + k] = s.pacc_has[k];
}
GraphScores unpack_scores(const double* v) {
  GraphScores s;
  s.has_pairs = v[0] != 0, s.acc = v[1], s.hspl = v[2], s.success = v[3], s.pairs = int(v[4]);
  s.acc_near = v[5], s.rivals = v[6];
  for (int k = 0; k <= kPaccMax; ++k) s.pacc[k] = v[7 + k], s.pacc_has[k] = v[8 + kPaccMax + k] != 0;
  return s;
}

}  // namespace

std::vector<GraphScores> evaluate_planner(const PlannerParams& params, PlannerInputMode mode,
                                          const std::vector<PlanGraph>& graphs, WorkerPool* pool,
                                          const DataParallel* parallel) {
  std::vector<GraphScores> out(graphs.size());
  const int threads = pool ? pool->size() : 1;
  const int ranks = parallel ? parallel->ranks() : 1, rank = parallel ? parallel->rank() : 0;
  // graph g goes to global worker g % (ranks * threads), as the positions of a batch do
  EvalCtx ctx{&params, mode, &graphs, &out, rank * threads, ranks * threads};
  if (pool)
    pool->run(eval_worker, &ctx);
  else
    eval_worker(&ctx, 0);
  if (ranks == 1) return out;
  // every graph's scores from the rank that made them (each graph's are the same wherever made)
  const std::size_t G = graphs.size();
  std::vector<double> mine(G * kScoreFields, 0.0), all(G * kScoreFields * std::size_t(ranks));
  for (std::size_t g = 0; g < G; ++g)
    if (int(g) % (ranks * threads) / threads == rank) pack_scores(out[g], mine.data() + g * kScoreFields);
  ErrorDetail d;
  if (parallel->comm().all_gather(mine.data(), mine.size(), all.data(), &d) != TP_OK)
    parallel->comm().abort_job(1, std::string("topoplan: planner validation: ") + d.text);
  for (std::size_t g = 0; g < G; ++g) {
    const std::size_t owner = g % std::size_t(ranks * threads) / std::size_t(threads);
    out[g] = unpack_scores(all.data() + (owner * G + g) * kScoreFields);
  }
  return out;
}

PlannerTrainer::PlannerTrainer(const PlannerTrainOptions& options, const std::vector<PlanGraph>* train,
                               const std::vector<PlanGraph>* val)
    : options_(options),
      train_(train),
      val_(val),
      params_((apply_input_mode(options.mode, &options_.config), options_.config)),
      best_(options_.config),
      adam_(params_.size(), options.adam),
      parallel_(options.comm, options.threads),
      pool_(new WorkerPool()) {
  if (!pool_->start(options.threads)) {  // as std::thread would: no trainer without its threads
    throw std::system_error(std::make_error_code(std::errc::resource_unavailable_try_again), "trainer threads");
  }
  params_.init(options_.seed);
  best_.values() = params_.values();
  hopw_ = hop_weights(*train_, options_.weight_clip);
  if (!options_.hop_balanced_weights)
    for (std::size_t h = 1; h < hopw_.size(); ++h) hopw_[h] = 1.f;
  const int T = pool_->size();
  for (int w = 0; w < T; ++w) {
    tapes_.emplace_back(new Tape());
    if (options_.matmul_precision == GemmPrecision::Bf16 || options_.matmul_backend == GemmBackend::Dnnl) {
      gemms_.emplace_back(new GemmContext(GemmBackend::Dnnl));  // falls back to Eigen without oneDNN
      gemms_.back()->set_host_gemm(false);  // every training product on oneDNN (the --gemm dnnl runs' numbers)
      tapes_.back()->set_matmul(gemms_.back().get(), options_.matmul_precision);
    }
    grads_.emplace_back(params_.size(), 0.f);
    const std::size_t nn = std::size_t(options_.config.N) * options_.config.N;
    in_probs_.emplace_back(nn, 0.f);
    in_adj_.emplace_back(nn, 0.f);
    in_dist_.emplace_back(nn, 0.f);
    if (options_.detour_temperature > 0.f) targets_.emplace_back(nn, 0.f);
  }
  worker_loss_.assign(std::size_t(T), 0.0);
  batch_weights_.assign(std::size_t(options_.batch) * options_.config.N, 0.f);
  jobs_.resize(std::size_t(options_.batch));
}

PlannerTrainer::~PlannerTrainer() = default;

int64_t PlannerTrainer::gemm_misses() const {
  int64_t m = 0;
  for (const auto& g : gemms_) m += g->misses();
  return m;
}

int64_t PlannerTrainer::steps_per_epoch() const {
  const int64_t g = int64_t(train_->size());
  return (g + options_.batch - 1) / options_.batch;
}

void PlannerTrainer::epoch_order(int epoch, std::vector<int>* order) const {
  order->resize(train_->size());
  for (std::size_t k = 0; k < order->size(); ++k) (*order)[k] = int(k);
  Rng rng = Rng(options_.seed).split(0xFFFFFFFF00000000ull | uint32_t(epoch));
  for (std::size_t k = order->size(); k > 1; --k) std::swap((*order)[k - 1], (*order)[rng.below(uint32_t(k))]);
}

void PlannerTrainer::worker_entry(void* ctx, int worker) { static_cast<PlannerTrainer*>(ctx)->run_worker(worker); }

void PlannerTrainer::run_worker(int worker) {
  // this worker's positions: those of global worker rank * threads + worker among all of them
  const int T = parallel_.global_workers(), global = parallel_.global_worker(worker);
  Tape& tape = *tapes_[std::size_t(worker)];
  float* grad = grads_[std::size_t(worker)].data();
  std::fill(grads_[std::size_t(worker)].begin(), grads_[std::size_t(worker)].end(), 0.f);
  double loss = 0.0;
  const PlannerConfig& cfg = params_.config();
  for (std::size_t q = std::size_t(global); q < jobs_.size(); q += std::size_t(T)) {
    const Job& job = jobs_[q];
    const PlanGraph& pg = (*train_)[std::size_t(job.graph)];
    const int n = pg.graph.n;
    tape.reset();
    // every input the model reads, packed as every caller packs them, then mod-drop's mask: a
    // masked input is zeros
    PlannerInput in;
    pack_planner_input(cfg, plan_graph_view(pg, job.certain_map), job.target, cfg.input_adjacency,
                       in_probs_[std::size_t(worker)].data(), in_adj_[std::size_t(worker)].data(),
                       in_dist_[std::size_t(worker)].data(), &in, nullptr);
    if (job.mask_adjacency) in.adjacency = nullptr;
    if (job.mask_probabilities) in.probabilities = nullptr;
    Var logits = planner_forward(tape, cfg, params_.tensors(), params_.values().data(), grad, in);
    PlannerExample ex;
    ex.input = in;
    ex.labels = pg.truth.next.data() + std::size_t(job.target) * n;
    ex.weights = batch_weights_.data() + q * std::size_t(cfg.N);
    // detour targets on E only: on the certain map the true next hop is known, so a certain-map
    // example keeps the one-hot target
    if (options_.detour_temperature > 0.f && !job.certain_map) {
      float* dist = targets_[std::size_t(worker)].data();
      detour_targets(pg.truth, job.target, options_.detour_temperature, dist);
      ex.target_dist = dist;
    }
    Var l = planner_loss(tape, logits, ex, norm_);
    tape.backward(l);
    loss += tape.scalar(l);
  }
  worker_loss_[std::size_t(worker)] = loss;
}

double PlannerTrainer::train_step(int epoch, int q0, int q1) {
  if (order_epoch_ != epoch) {
    epoch_order(epoch, &order_);
    order_epoch_ = epoch;
  }
  const PlannerConfig& cfg = params_.config();
  // the jobs of this batch: graph, target, mod-drop mask, per-node weights
  jobs_.resize(std::size_t(q1 - q0));
  double wsum = 0.0;
  const float p_mask_adj =
      0.5f + 0.5f * std::min(1.f, float(epoch) / std::max(1.f, options_.moddrop_taper_fraction * options_.epochs));
  for (int q = q0; q < q1; ++q) {
    Job& job = jobs_[std::size_t(q - q0)];
    Rng rng = slot_rng(options_.seed, epoch, q);
    job.graph = order_[std::size_t(q)];
    const PlanGraph& pg = (*train_)[std::size_t(job.graph)];
    const int n = pg.graph.n;
    job.target = int(rng.below(uint32_t(n)));
    job.mask_adjacency = job.mask_probabilities = false;
    if (options_.mode == PlannerInputMode::ModDrop) {
      if (rng.uniform() < p_mask_adj)
        job.mask_adjacency = true;
      else
        job.mask_probabilities = true;
    }
    job.certain_map = false;
    if (options_.certain_map_share > 0.f)  // no draw without it: the streams of earlier runs stay
      job.certain_map = !job.mask_probabilities && rng.uniform() < options_.certain_map_share;
    float* w = batch_weights_.data() + std::size_t(q - q0) * cfg.N;
    std::fill(w, w + cfg.N, 0.f);
    for (int i = 0; i < n; ++i) {
      const int h = pg.truth.hops[std::size_t(job.target) * n + i];
      w[i] = (h >= 1 && std::size_t(h) < hopw_.size()) ? hopw_[std::size_t(h)] : 0.f;
      wsum += w[i];
    }
  }
  norm_ = float(std::max(wsum, 1e-6));
  parallel_.begin_step();
  pool_->run(worker_entry, this);
  // deterministic reduction: global worker order, over every rank (train/data_parallel.h)
  FloatVec& g = grads_[0];
  std::vector<float*> local;
  for (FloatVec& b : grads_) local.push_back(b.data());
  const double loss = parallel_.end_step(local, g.size(), worker_loss_, q1 - q0, step_ + 1, "planner training");
  clip_grad_norm(g.data(), g.size(), options_.clip);
  // the edge calibration is fitted once and frozen: no gradient reaches it, and this keeps the
  // weight decay of Adam's step off it too
  const ParamTensor* frozen = cfg.edge_calibration ? params_.find("edge_calibration.weight") : nullptr;
  float keep[kEdgeCalibrationFeatures];
  if (frozen != nullptr) std::copy_n(params_.values().data() + frozen->offset, kEdgeCalibrationFeatures, keep);
  adam_.step(params_.values().data(), g.data(), options_.lr.at(epoch));
  if (frozen != nullptr) std::copy_n(keep, kEdgeCalibrationFeatures, params_.values().data() + frozen->offset);
  ++step_;
  return loss;
}

Status PlannerTrainer::fit_edge_calibration(EdgeCalibrationFit* report, ErrorDetail* detail,
                                            const std::function<void(int, double)>& on_iteration) {
  const ParamTensor* t = params_.config().edge_calibration ? params_.find("edge_calibration.weight") : nullptr;
  if (t == nullptr) return fail(detail, TP_ERR_INVALID_ARGUMENT, "the planner has no edge calibration to fit");
  float w[kEdgeCalibrationFeatures];
  TP_RETURN_IF_ERROR(train::fit_edge_calibration(*train_, w, report, detail, on_iteration));
  std::copy_n(w, kEdgeCalibrationFeatures, params_.values().data() + t->offset);
  std::copy_n(w, kEdgeCalibrationFeatures, best_.values().data() + t->offset);
  return TP_OK;
}

Status PlannerTrainer::train(const std::function<void(const EpochRecord&)>& on_epoch,
                             const std::function<void(int64_t, int64_t)>& on_step, ErrorDetail* detail) {
  const int G = int(train_->size());
  if (G == 0) return fail(detail, TP_ERR_INVALID_ARGUMENT, "no training graphs");
  const int64_t total = steps_per_epoch() * options_.epochs;
  int64_t run_steps = 0;
  double epoch_start = now_s();
  int64_t graphs_done = 0;
  // a checkpoint of the state the last one of this process already holds is not written again:
  // it would push the one before out of the previous slot
  int saved_epoch = -1, saved_position = -1;
  auto checkpoint = [&]() -> Status {
    if (options_.checkpoint_path.empty() || (epoch_ == saved_epoch && position_ == saved_position)) return TP_OK;
    // rank 0 writes (atomically, checkpoint_io.h); every rank holds the same state
    if (parallel_.writes()) TP_RETURN_IF_ERROR(save_checkpoint(options_.checkpoint_path, detail));
    saved_epoch = epoch_;
    saved_position = position_;
    return TP_OK;
  };
  while (epoch_ < options_.epochs) {
    while (position_ < G) {
      if ((options_.stop_after_steps >= 0 && run_steps >= options_.stop_after_steps) ||
          parallel_.stop_requested(options_.should_stop)) {
        TP_RETURN_IF_ERROR(checkpoint());
        return TP_OK;
      }
      const int q1 = std::min(G, position_ + options_.batch);
      epoch_loss_ += train_step(epoch_, position_, q1);
      ++epoch_steps_;
      graphs_done += q1 - position_;
      position_ = q1;
      ++run_steps;
      if (on_step) on_step(step_, total);
      // (the end of an epoch is checkpointed just below, after its validation)
      if (options_.checkpoint_every_steps > 0 && step_ % options_.checkpoint_every_steps == 0 && position_ < G)
        TP_RETURN_IF_ERROR(checkpoint());
    }
    // epoch end: validation, model selection on PAcc_2
    EpochRecord rec;
    rec.epoch = epoch_ + 1;
    rec.step = step_;
    rec.train_loss = epoch_steps_ > 0 ? epoch_loss_ / double(epoch_steps_) : 0.0;
    rec.lr = options_.lr.at(epoch_);
    const double t_train = now_s() - epoch_start;
    rec.graphs_per_s = t_train > 0 ? double(graphs_done) / t_train : 0.0;
    const bool validated = options_.validate && val_ && !val_->empty();
    if (validated)
      rec.val = aggregate_scores(evaluate_planner(params_, options_.mode, *val_, pool_.get(), &parallel_), 0);
    rec.best = select_best(params_, validated, validated ? rec.val.pacc[2].mean : 0.0, rec.epoch, &best_, &best_score_,
                           &best_epoch_);
    ++epoch_;
    position_ = 0;
    epoch_loss_ = 0.0;
    epoch_steps_ = 0;
    rec.wall_s = now_s() - epoch_start;
    // the record is written before the checkpoint: a resume truncates records past its epoch
    if (on_epoch) on_epoch(rec);
    TP_RETURN_IF_ERROR(checkpoint());
    epoch_start = now_s();
    graphs_done = 0;
  }
  return TP_OK;
}

// ---- checkpoints ----------------------------------------------------------------------------

namespace {

data::SafeTensor f32_tensor(const std::string& name, const std::vector<int64_t>& shape, const float* p, std::size_t n) {
  data::SafeTensor t;
  t.name = name;
  t.dtype = DType::F32;
  t.shape = shape;
  t.bytes.resize(n * sizeof(float));
  std::memcpy(t.bytes.data(), p, n * sizeof(float));
  return t;
}

}  // namespace

Status PlannerTrainer::save_checkpoint(const std::string& path, ErrorDetail* detail) const {
  data::SafeTensorsFile f;
  for (const ParamTensor& t : params_.tensors())
    f.tensors.push_back(f32_tensor(t.name, t.shape, params_.values().data() + t.offset, t.numel()));
  for (const ParamTensor& t : best_.tensors())
    f.tensors.push_back(f32_tensor("best." + t.name, t.shape, best_.values().data() + t.offset, t.numel()));
  auto flat = [&](const std::string& name, const FloatVec& v) {
    f.tensors.push_back(f32_tensor(name, {int64_t(v.size())}, v.data(), v.size()));
  };
  Adam& adam = const_cast<Adam&>(adam_);
  flat("optim.adam_m", adam.m());
  flat("optim.adam_v", adam.v());
  if (options_.adam.amsgrad) flat("optim.adam_vmax", adam.vmax());
  auto& md = f.metadata;
  md["topoplan.kind"] = "planner";
  md["train.step"] = std::to_string(step_);
  md["train.epoch"] = std::to_string(epoch_);
  md["train.position"] = std::to_string(position_);
  md["train.adam_t"] = std::to_string(adam_.steps());
  md["train.epoch_loss_bits"] = std::to_string(bits(epoch_loss_));
  md["train.epoch_steps"] = std::to_string(epoch_steps_);
  md["train.best_score_bits"] = std::to_string(bits(best_score_));
  md["train.best_epoch"] = std::to_string(best_epoch_);
  md["train.seed"] = std::to_string(options_.seed);
  // ranks x threads: what decides the bits (how they are split does not; train/data_parallel.h)
  md["train.threads"] = std::to_string(parallel_.global_workers());
  md["train.batch"] = std::to_string(options_.batch);
  md["train.mode"] = input_mode_name(options_.mode);
  md["train.precision"] = gemm_precision_name(options_.matmul_precision);
  md["train.graphs"] = std::to_string(train_->size());
  if (options_.detour_temperature > 0.f)  // absent: the one-hot targets
    md["train.detour_temperature_bits"] = std::to_string(bits(double(options_.detour_temperature)));
  if (options_.certain_map_share > 0.f)  // absent: E always
    md["train.certain_map_share_bits"] = std::to_string(bits(double(options_.certain_map_share)));
  // the stream of the next slot: everything random is derived from (seed, epoch, position)
  md["train.rng_state"] = rng_state_text(slot_rng(options_.seed, epoch_, position_));
  return write_checkpoint(path, std::move(f), detail);
}

Status PlannerTrainer::resume(const std::string& path, ErrorDetail* detail) {
  data::SafeTensorsFile f;
  TP_RETURN_IF_ERROR(read_checkpoint(path, &f, nullptr, detail));
  return resume_from(f, path, detail);
}

Status PlannerTrainer::resume_from(const data::SafeTensorsFile& f, const std::string& source, ErrorDetail* detail) {
  const char* file = source.c_str();
  // every number strictly (checkpoint_io.h): digits only, no sign, in range of its field
  auto text = [&](const char* key, std::string* out) { return get_meta_text(f, source, key, out, detail); };
  auto number = [&](const char* key, uint64_t max, uint64_t* out) { return get_meta(f, source, key, out, detail, max); };
  const uint64_t kAny = UINT64_MAX, kInt = uint64_t(INT32_MAX), kSteps = uint64_t(INT64_MAX);
  uint64_t step = 0, epoch = 0, position = 0, adam_t = 0, eloss = 0, esteps = 0, bscore = 0, bepoch = 0, seed = 0,
           graphs = 0, threads = 0;
  std::string kind = "planner", rng_state;
  if (f.metadata.count("topoplan.kind")) TP_RETURN_IF_ERROR(text("topoplan.kind", &kind));
  if (kind != "planner")
    return fail(detail, TP_ERR_WRONG_MODEL_KIND, "checkpoint %s is of a %s, not a planner", file, kind.c_str());
  TP_RETURN_IF_ERROR(number("train.step", kSteps, &step));
  TP_RETURN_IF_ERROR(number("train.epoch", kInt, &epoch));
  TP_RETURN_IF_ERROR(number("train.position", kInt, &position));
  TP_RETURN_IF_ERROR(number("train.adam_t", kSteps, &adam_t));
  TP_RETURN_IF_ERROR(number("train.epoch_loss_bits", kAny, &eloss));
  TP_RETURN_IF_ERROR(number("train.epoch_steps", kSteps, &esteps));
  TP_RETURN_IF_ERROR(number("train.best_score_bits", kAny, &bscore));
  TP_RETURN_IF_ERROR(number("train.best_epoch", kInt, &bepoch));
  TP_RETURN_IF_ERROR(number("train.seed", kAny, &seed));
  TP_RETURN_IF_ERROR(number("train.graphs", kAny, &graphs));
  TP_RETURN_IF_ERROR(number("train.threads", kInt, &threads));
  TP_RETURN_IF_ERROR(text("train.rng_state", &rng_state));

  // the options that decide the bits must be this run's
  if (seed != options_.seed || graphs != train_->size())
    return fail(detail, TP_ERR_STATE_MISMATCH, "checkpoint %s was written by a run with another seed or data set", file);
  TP_RETURN_IF_ERROR(check_threads(source, threads, parallel_.global_workers(), detail));
  if (f.metadata.count("train.batch")) {  // recorded since 0.2.1
    uint64_t batch = 0;
    TP_RETURN_IF_ERROR(number("train.batch", kInt, &batch));
    if (batch != uint64_t(options_.batch))
      return fail(detail, TP_ERR_STATE_MISMATCH, "checkpoint %s was written with batch %llu, this run has %d", file,
                  (unsigned long long)batch, options_.batch);
  }
  // options beyond the paper, recorded only when on (absent: 0)
  auto same_option = [&](const char* key, float value, const char* what) -> Status {
    uint64_t recorded = bits(0.0);
    if (f.metadata.count(key)) TP_RETURN_IF_ERROR(number(key, kAny, &recorded));
    if (from_bits(recorded) != double(value))
      return fail(detail, TP_ERR_STATE_MISMATCH, "checkpoint %s was written with %s %g, this run has %g", file, what,
                  from_bits(recorded), double(value));
    return TP_OK;
  };
  TP_RETURN_IF_ERROR(same_option("train.detour_temperature_bits", options_.detour_temperature, "detour temperature"));
  TP_RETURN_IF_ERROR(same_option("train.certain_map_share_bits", options_.certain_map_share, "certain-map share"));
  const auto prec = f.metadata.find("train.precision");  // older checkpoints: fp32
  const std::string precision = prec == f.metadata.end() ? "fp32" : prec->second;
  if (precision != gemm_precision_name(options_.matmul_precision))
    return fail(detail, TP_ERR_STATE_MISMATCH, "checkpoint %s was written by a %s run, this one is %s", file,
                precision.c_str(), gemm_precision_name(options_.matmul_precision));

  // the progress fields agree with each other and with this run (checkpoint_io.h)
  CheckpointProgress progress;
  progress.step = step;
  progress.epoch = epoch;
  progress.position = position;
  progress.adam_t = adam_t;
  progress.epoch_steps = esteps;
  progress.best_epoch = bepoch;
  TP_RETURN_IF_ERROR(check_progress(source, progress, train_->size(), uint64_t(options_.batch),
                                    uint64_t(options_.epochs), detail));
  const double epoch_loss = from_bits(eloss), best_score = from_bits(bscore);
  if (!std::isfinite(epoch_loss) || epoch_loss < 0 || !(best_score == -1.0 || (best_score >= 0 && best_score <= 1)))
    return fail(detail, TP_ERR_PARSE, "checkpoint %s: epoch loss %g or best score %g out of range", file, epoch_loss,
                best_score);
  if (rng_state != rng_state_text(slot_rng(options_.seed, int(epoch), int(position))))
    return fail(detail, TP_ERR_PARSE, "checkpoint %s: train.rng_state is not the stream of epoch %llu, position %llu",
                file, (unsigned long long)epoch, (unsigned long long)position);

  auto check = [&](const std::string& name, std::size_t n) { return check_floats(f, source, name, n, detail); };
  // check everything first, then copy: a bad file changes no state
  for (const ParamTensor& t : params_.tensors()) {
    TP_RETURN_IF_ERROR(check(t.name, t.numel()));
    TP_RETURN_IF_ERROR(check("best." + t.name, t.numel()));
  }
  TP_RETURN_IF_ERROR(check("optim.adam_m", adam_.m().size()));
  TP_RETURN_IF_ERROR(check("optim.adam_v", adam_.v().size()));
  if (options_.adam.amsgrad) TP_RETURN_IF_ERROR(check("optim.adam_vmax", adam_.vmax().size()));
  for (const ParamTensor& t : params_.tensors()) {
    std::memcpy(params_.values().data() + t.offset, f.find(t.name)->f32(), t.numel() * sizeof(float));
    std::memcpy(best_.values().data() + t.offset, f.find("best." + t.name)->f32(), t.numel() * sizeof(float));
  }
  auto copy = [&](const char* name, FloatVec& v) {
    std::memcpy(v.data(), f.find(name)->f32(), v.size() * sizeof(float));
  };
  copy("optim.adam_m", adam_.m());
  copy("optim.adam_v", adam_.v());
  if (options_.adam.amsgrad) copy("optim.adam_vmax", adam_.vmax());
  adam_.set_steps(int64_t(adam_t));
  step_ = int64_t(step);
  epoch_ = int(epoch);
  position_ = int(position);
  epoch_loss_ = epoch_loss;
  epoch_steps_ = int64_t(esteps);
  best_score_ = best_score;
  best_epoch_ = int(bepoch);
  return TP_OK;
}

Status PlannerTrainer::resume_latest(const std::string& path, std::string* used, std::string* skipped,
                                     ErrorDetail* detail) {
  const CheckpointLoader load = [this](const data::SafeTensorsFile& f, const std::string& name, ErrorDetail* d) {
    return resume_from(f, name, d);
  };
  return resume_latest_checkpoint(path, load, used, skipped, detail);
}

}  // namespace tp::train
