// PlannerGnn (paper section 3.1): configuration, weights, the per-thread state and the forward
// pass. See planner_gnn.h for the exact semantics; the comments below tell how it is computed.
#include "topoplan/models/planner_gnn.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "models/planner_int8.h"
#include "topoplan/core/worker_pool.h"
#include "topoplan/models/model_spec.h"
#include "topoplan/models/planner_quant.h"

namespace tp {

// ---- configuration --------------------------------------------------------------------------

PlannerConfig PlannerConfig::paper() { return PlannerConfig{}; }

PlannerConfig PlannerConfig::embedded() {
  // the 64-wide peer model: same depth and steps as the paper, 64-wide features and states
  PlannerConfig c;
  c.K = 64;
  c.M = 64;
  c.H = 64;
  c.R = 64;
  return c;
}

bool PlannerConfig::named(const char* name, PlannerConfig* out) { return named_config(name, out); }

void PlannerConfig::input_block(InputBlock b, int* offset, int* width) const {
  const int widths[] = {use_visual ? K : 0, input_probabilities ? N : 0, input_adjacency ? N : 0, 1, N, N,
                        symbolic_inputs ? kPlannerSymbolicMethods * (N + 1) : 0};
  *offset = 0;
  for (int k = 0; k < int(b); ++k) *offset += widths[k];
  *width = b == InputBlock::Count ? 0 : widths[int(b)];
}

int PlannerConfig::input_dim() const {
  int offset = 0, width = 0;
  input_block(InputBlock::Count, &offset, &width);
  return offset;
}

int PlannerConfig::pair_column(PairInput p) const {
  if (!pair_inputs) return -1;
  const bool on[] = {input_probabilities, input_adjacency, true};
  if (!on[int(p)]) return -1;
  int col = 0;
  for (int k = 0; k < int(p); ++k) col += on[k] ? 1 : 0;
  return col;
}

int PlannerConfig::pair_dim() const {
  return pair_inputs ? (input_probabilities ? 1 : 0) + (input_adjacency ? 1 : 0) + 1 : 0;
}

Status PlannerConfig::validate(ErrorDetail* detail) const {
  TP_RETURN_IF_ERROR(check_hparam_ranges(*this, detail));
  if (use_visual && K < 1) {
    return fail(detail, TP_ERR_BAD_HYPERPARAMETER, "planner K = %d is out of range", K);
  }
  if (symbolic_inputs && !input_probabilities) {
    return fail(detail, TP_ERR_BAD_HYPERPARAMETER,
                "planner symbolic_inputs = 1 needs input_probs = 1 (the symbolic planners search on e)");
  }
  if (edge_calibration && !input_probabilities) {
    return fail(detail, TP_ERR_BAD_HYPERPARAMETER,
                "planner edge_calibration = 1 needs input_probs = 1 (it calibrates e)");
  }
  if (aggregation != Aggregation::Gru && H != M) {
    return fail(detail, TP_ERR_BAD_HYPERPARAMETER,
                "planner aggregation by sum/mean needs H = M (H = %d, M = %d)", H, M);
  }
  return TP_OK;
}

namespace {

// The planner's tensors in file order, each with the view of `w` it binds: the one list behind
// spec() (validation, init, the trainer's layout and export) and PlannerWeights::from_tensors.
std::vector<TensorSlot> planner_slots(const PlannerConfig& c, PlannerWeights* w) {
  const int64_t F2 = 2 * int64_t(c.node_dim()), M = c.M, H = c.H, R = c.R, N = c.N;
  std::vector<TensorSlot> t;
  t.push_back({"msg_w1.weight", {M, F2}, InitKind::Linear, &w->msg_w1});
  t.push_back({"msg_w1.bias", {M}, InitKind::Bias, &w->msg_b1});
  t.push_back({"msg_w2.weight", {M, F2}, InitKind::Linear, &w->msg_w2});
  t.push_back({"msg_w2.bias", {M}, InitKind::Bias, &w->msg_b2});
  if (c.pair_inputs) {
    t.push_back({"msg_w1.pair", {M, c.pair_dim()}, InitKind::Linear, &w->msg_u1});
    t.push_back({"msg_w2.pair", {M, c.pair_dim()}, InitKind::Linear, &w->msg_u2});
  }
  if (c.aggregation == Aggregation::Gru) {
    for (int l = 0; l < std::min(c.gru_layers, kPlannerMaxGruLayers); ++l) {
      const std::string suffix = "_l" + std::to_string(l);
      GruLayerWeights& g = w->gru[l];
      t.push_back({"gru.weight_ih" + suffix, {3 * H, l == 0 ? M : H}, InitKind::GruInput, &g.weight_ih});
      t.push_back({"gru.weight_hh" + suffix, {3 * H, H}, InitKind::GruHidden, &g.weight_hh});
      t.push_back({"gru.bias_ih" + suffix, {3 * H}, InitKind::GruBias, &g.bias_ih});
      t.push_back({"gru.bias_hh" + suffix, {3 * H}, InitKind::GruBias, &g.bias_hh});
    }
  }
  t.push_back({"mlp.0.weight", {R, H}, InitKind::Linear, &w->mlp0});
  t.push_back({"mlp.0.bias", {R}, InitKind::Bias, &w->mlp0_b});
  t.push_back({"mlp.2.weight", {R, R}, InitKind::Linear, &w->mlp2});
  t.push_back({"mlp.2.bias", {R}, InitKind::Bias, &w->mlp2_b});
  t.push_back({"head.weight", {N, R}, InitKind::Linear, &w->head});
  t.push_back({"head.bias", {N}, InitKind::Bias, &w->head_b});
  if (c.symbolic_inputs) t.push_back({"head.symbolic", {kPlannerSymbolicMethods}, InitKind::Bias, &w->head_symbolic});
  if (c.edge_calibration) {
    t.push_back({"edge_calibration.weight", {kEdgeCalibrationFeatures}, InitKind::EdgeCalibration, &w->edge_calibration});
  }
  return t;
}

}  // namespace

ModelSpec PlannerConfig::spec() const {
  PlannerWeights unbound;
  return {kKind, hparam_values(*this), slot_specs(planner_slots(*this, &unbound))};
}

Status PlannerConfig::from_file(const WeightFile& file, PlannerConfig* out, ErrorDetail* detail) {
  return config_from_file(file, out, detail);
}

double PlannerConfig::flops(int n) const {
  // multiply-adds x 2 of the products, counted as ONNX peers count them: the pair linear as one
  // [n x F] x [F x 4M] product per step (this implementation projects the x-part once per pass,
  // so it does slightly less), the GRU input projection over all n^2 pairs and the recurrence
  const double nn = double(n) * n, F = node_dim();
  const double pair = 2.0 * n * F * 4.0 * M + 2.0 * nn * pair_dim() * 2.0 * M;
  double agg = 0.0;
  if (aggregation == Aggregation::Gru) {
    for (int l = 0; l < gru_layers; ++l) {
      const double in = l == 0 ? M : H;
      agg += 2.0 * nn * in * 3.0 * H + 2.0 * nn * H * 3.0 * H;
    }
  }
  const double mlp = 2.0 * n * (double(H) * R + double(R) * R);
  const double head = 2.0 * n * R * N;
  return steps * (pair + agg + mlp) + head;
}

// ---- weights --------------------------------------------------------------------------------

Status PlannerWeights::bind(const PlannerConfig& config, const WeightFile& file, PlannerWeights* out,
                            ErrorDetail* detail) {
  return bind_weights(config, file, out, detail);
}

PlannerWeights PlannerWeights::from_tensors(const PlannerConfig& config, FunctionRef<MatView(const char*)> matrix) {
  PlannerWeights w;
  bind_slots(planner_slots(config, &w), matrix);
  return w;
}

Status PlannerGnn::load(const WeightFile& file, std::unique_ptr<PlannerGnn>* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output model");
  const int64_t scheme = planner_quant_scheme(file);
  if (scheme == 0) return load_model(file, out, detail);
  if (scheme != kPlannerQuantScheme) {
    return fail(detail, TP_ERR_BAD_HYPERPARAMETER,
                "hyper-parameter quant = %lld: this runtime knows 0 (float) and %d (the integer planner)%s",
                (long long)scheme, kPlannerQuantScheme,
                scheme == 1 ? "; scheme 1 (every weight int8) is no longer read: run topoplan quantize again" : "");
  }
  // the int8 model: the float file's hyper-parameters, the integer tables derived and checked
  PlannerConfig config;
  TP_RETURN_IF_ERROR(PlannerConfig::from_file(file, &config, detail));
  std::shared_ptr<const PlannerInt8> tables;
  TP_RETURN_IF_ERROR(PlannerInt8::from_file(config, file, &tables, detail));
  std::unique_ptr<PlannerGnn> model(new PlannerGnn(config, PlannerWeights{}));
  model->int8_ = std::move(tables);
  *out = std::move(model);
  return TP_OK;
}

const float* PlannerGnn::edge_calibration() const {
  if (!config_.edge_calibration) return nullptr;
  return int8_ != nullptr ? int8_->edge_calibration.data() : weights_.edge_calibration;
}

// ---- state ----------------------------------------------------------------------------------

struct PlannerWorker {
  int i0 = 0, rows = 0;  // the block of nodes i this worker computes
  GemmContext gemm;
  Arena arena;            // GRU scratch
  float* msgs = nullptr;  // [N * rows x M], row j * rows + (i - i0) = m_ij
  float* pair[2] = {};    // pair_inputs: U1 p_ij, U2 p_ij in the rows of msgs, once per pass
  float* y = nullptr;     // [N * rows x H], a layer's outputs (the next layer's inputs)
  float* mlp = nullptr;   // [rows x R]
  float* logits = nullptr;  // [rows x N]
};

struct PlannerScratch {
  int threads = 1;
  float* x = nullptr;                  // [N x X]
  float* p = nullptr;                  // pair_inputs: p_ij in row j * N + i [N * N x P]
  void* symbolic = nullptr;            // symbolic_inputs: planner_node_inputs' search scratch
  float* calibrated = nullptr;         // edge_calibration: E' [N x N] (planner_model_input)
  float* xp[4] = {};                   // x-part of src1, src2, dst1, dst2 [N x M] (biases in src)
  float* src[2] = {};                  // W1a n_i + b1, W2a n_i + b2 [N x M]
  float* dst[2][2] = {};               // [parity][W1b n_j, W2b n_j], double-buffered over steps
  float* r = nullptr;                  // [N x R]
  float* h[4] = {};                    // per GRU layer [N x H]
  std::vector<PlannerWorker> workers;
  PlannerInt8Scratch q;          // an int8 model's scratch (x above is its float input; its blocks the workers')
  PlannerTap* tap = nullptr;     // calibration (one worker, float models)
  SpinBarrier barrier;
  WorkerPool pool;
  // the current pass
  const PlannerGnn* model = nullptr;
  const PlannerInt8* int8 = nullptr;  // the model's integer tables, for a quantized file
  int n = 0;
  float* out_probs = nullptr;
  float* out_logits = nullptr;

  void run_block(int t);
};

namespace {

// Neighbours per GRU input projection for a full graph: the largest divisor of N up to 8.
int projection_chunk(int N) {
  for (int d = 8; d > 1; --d) {
    if (N % d == 0) return d;
  }
  return 1;
}

// Carves the state's memory from `arena` (a counting arena gives the size).
bool carve(const PlannerConfig& c, bool int8, int threads, Arena& arena, PlannerScratch* s) {
  const int N = c.N, X = c.input_dim(), M = c.M, H = c.H, R = c.R;
  auto take = [&](std::size_t n) { return arena.floats(n); };
  s->x = take(std::size_t(N) * X);
  if (c.symbolic_inputs) s->symbolic = arena.allocate(planner_symbolic_scratch_bytes(c));
  if (c.edge_calibration) s->calibrated = take(std::size_t(N) * N);
  if (int8) {
    s->q.blocks.resize(s->workers.size());
    for (std::size_t b = 0; b < s->workers.size(); ++b) {
      s->q.blocks[b].i0 = s->workers[b].i0;
      s->q.blocks[b].rows = s->workers[b].rows;
    }
    return carve_int8(c, arena, &s->q);
  }
  if (c.pair_inputs) s->p = take(std::size_t(N) * N * c.pair_dim());
  for (auto& p : s->xp) p = take(std::size_t(N) * M);
  for (auto& p : s->src) p = take(std::size_t(N) * M);
  for (auto& par : s->dst)
    for (auto& p : par) p = take(std::size_t(N) * M);
  s->r = take(std::size_t(N) * R);
  for (int l = 0; l < c.gru_layers; ++l) s->h[l] = take(std::size_t(N) * H);
  for (int t = 0; t < threads; ++t) {
    PlannerWorker& w = s->workers[t];
    const int B = w.rows;
    w.msgs = take(std::size_t(N) * B * M);
    if (c.pair_inputs) {
      for (auto& p : w.pair) p = take(std::size_t(N) * B * M);
    }
    w.y = take(std::size_t(N) * B * std::max(H, M));
    w.mlp = take(std::size_t(B) * R);
    w.logits = take(std::size_t(B) * N);
    const std::size_t gru = gru_sequence_scratch_floats(H, N, B, projection_chunk(N)) * sizeof(float) + Arena::kAlignment;
    void* base = arena.allocate(gru);
    w.arena = Arena(base, base == nullptr ? 0 : gru);
  }
  return !arena.exhausted();
}

void split_rows(int N, int threads, std::vector<PlannerWorker>* workers) {
  workers->clear();
  workers->resize(std::size_t(threads));
  int i0 = 0;
  for (int t = 0; t < threads; ++t) {
    const int rows = N / threads + (t < N % threads ? 1 : 0);
    (*workers)[t].i0 = i0;
    (*workers)[t].rows = rows;
    i0 += rows;
  }
}

// at most one worker per node (float and int8 passes alike)
int clamp_threads(const PlannerConfig& c, int threads) { return std::max(1, std::min(threads, c.N)); }

void planner_job(void* context, int worker) { static_cast<PlannerScratch*>(context)->run_block(worker); }

}  // namespace

std::size_t PlannerGnn::workspace_bytes(int threads) const {
  const int t = clamp_threads(config_, threads);
  PlannerScratch s;
  split_rows(config_.N, t, &s.workers);
  Arena counting;
  carve(config_, quantized(), t, counting, &s);
  return counting.high_water();
}

PlannerState::PlannerState() = default;
PlannerState::~PlannerState() = default;

int PlannerState::threads() const { return scratch_ ? scratch_->threads : 1; }

Status PlannerState::set_tap(PlannerTap* tap, ErrorDetail* detail) {
  if (threads() != 1 || model_ == nullptr || model_->quantized()) {
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "a calibration tap needs a one-thread state of a float planner");
  }
  scratch_->tap = tap;
  return TP_OK;
}

int64_t PlannerState::gemm_misses() const {
  int64_t total = 0;
  if (scratch_) {
    for (const PlannerWorker& w : scratch_->workers) total += w.gemm.misses();
  }
  return total;
}

Status PlannerState::make(const PlannerGnn& model, const ExecOptions& options, void* memory,
                          std::size_t bytes, AlignedBuffer owned, std::unique_ptr<PlannerState>* out,
                          ErrorDetail* detail) {
  const PlannerConfig& c = model.config();
  const int threads = clamp_threads(c, options.threads);
  std::unique_ptr<PlannerState> state(new PlannerState());
  state->model_ = &model;
  state->options_ = options;
  state->options_.threads = threads;
  state->owned_ = std::move(owned);
  state->arena_ = Arena(memory, bytes);
  state->scratch_.reset(new PlannerScratch());
  PlannerScratch& s = *state->scratch_;
  s.threads = threads;
  split_rows(c.N, threads, &s.workers);
  for (PlannerWorker& w : s.workers) {
    w.gemm = GemmContext(options.backend);
    w.gemm.set_gru_precision(options.gru_precision);
  }
  state->options_.backend = s.workers[0].gemm.backend();
  if (!carve(c, model.quantized(), threads, state->arena_, &s)) {
    return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "planner state needs %zu bytes, got %zu",
                model.workspace_bytes(threads), bytes);
  }
  std::memset(memory, 0, state->arena_.used());
  s.barrier.reset(threads);
  if (!s.pool.start(threads)) {
    if (!TP_HAS_THREADS) return fail(detail, TP_ERR_UNSUPPORTED, "this build has no threads: %d asked for", threads);
    return fail(detail, TP_ERR_OUT_OF_MEMORY, "could not start %d planner worker threads", threads - 1);
  }
  // warm-up: one pass with all N nodes and one with fewer, so that every product shape has its
  // primitive before the first real call
  const int N = c.N;
  std::vector<float> features(std::size_t(N) * std::max(c.K, 1), 0.0f);
  std::vector<float> probs(std::size_t(N) * N, 0.5f), dist(std::size_t(N) * N, 1.0f);
  std::vector<float> result(std::size_t(N) * N);
  for (int n : {N, N > 1 ? N - 1 : N}) {
    PlannerInput in;
    in.num_nodes = n;
    in.features = features.data();
    in.probabilities = probs.data();
    in.distances = dist.data();
    in.target = 0;
    TP_RETURN_IF_ERROR(model.forward(in, *state, result.data(), nullptr, detail));
  }
  *out = std::move(state);
  return TP_OK;
}

Status PlannerState::create(const PlannerGnn& model, const ExecOptions& options,
                            std::unique_ptr<PlannerState>* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output state");
  const std::size_t bytes = model.workspace_bytes(options.threads);
  AlignedBuffer owned = allocate_aligned(bytes);
  if (!owned) return fail(detail, TP_ERR_OUT_OF_MEMORY, "could not allocate %zu bytes", bytes);
  void* base = owned.get();
  return make(model, options, base, bytes, std::move(owned), out, detail);
}

Status PlannerState::create_in(const PlannerGnn& model, const ExecOptions& options, void* memory,
                               std::size_t bytes, std::unique_ptr<PlannerState>* out,
                               ErrorDetail* detail) {
  if (out == nullptr || memory == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "null memory or output");
  if (reinterpret_cast<uintptr_t>(memory) % Arena::kAlignment != 0) {
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "state memory must be %zu-byte aligned", Arena::kAlignment);
  }
  const std::size_t need = model.workspace_bytes(options.threads);
  if (bytes < need) {
    return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "planner state needs %zu bytes, got %zu", need, bytes);
  }
  return make(model, options, memory, bytes, AlignedBuffer(), out, detail);
}

// ---- forward --------------------------------------------------------------------------------

namespace {

// C[rows x n] (+)= A[rows x k] * W[:, col0 : col0 + k]^T (+ bias): a column slice of a PyTorch
// weight, so the pair split needs no copy of W1 / W2
void slice_product(GemmContext& gemm, const float* a, int rows, int lda, MatView w, int col0, int k,
                   const float* bias, float* c, int ldc, bool accumulate) {
  GemmArgs g;
  g.m = rows;
  g.n = w.rows;
  g.k = k;
  g.a = a;
  g.lda = lda;
  g.b = w.data + col0;
  g.ldb = w.cols;
  g.trans_b = true;
  g.c = c;
  g.ldc = ldc;
  g.beta = accumulate ? 1.0f : 0.0f;
  g.bias = bias;
  g.b_constant = true;
  gemm.run(g);
}

void dense(GemmContext& gemm, const float* a, int rows, MatView w, const float* bias, float* c) {
  slice_product(gemm, a, rows, w.cols, w, 0, w.cols, bias, c, w.rows, false);
}

}  // namespace

void planner_symbolic_votes(const PlannerConfig& c, const float* beta, const float* x, int ldx, int rows, int cols,
                            float* logits, int ldl) {
  int col = 0, width = 0;
  c.input_block(PlannerConfig::InputBlock::Symbolic, &col, &width);
  for (int i = 0; i < rows; ++i) {
    const float* hops = x + std::size_t(i) * ldx + col + kPlannerSymbolicMethods;
    for (int j = 0; j < cols; ++j) {
      float v = 0.0f;
      for (int k = 0; k < kPlannerSymbolicMethods; ++k) v += beta[k] * hops[k * c.N + j];
      logits[std::size_t(i) * ldl + j] += kPlannerSymbolicVoteGain * v;
    }
  }
}

void PlannerScratch::run_block(int t) {
  const PlannerConfig& c = model->config();
  if (int8 != nullptr) {
    planner_int8_block(*int8, c, q, t, barrier, x, n, out_probs, out_logits);
    return;
  }
  const PlannerWeights& w = model->weights();
  PlannerWorker& wk = workers[std::size_t(t)];
  const int N = c.N, X = c.input_dim(), F = c.node_dim(), M = c.M, H = c.H, R = c.R;
  const int B = wk.rows, i0 = wk.i0;
  const bool active = i0 < n;  // a block of padding nodes only computes nothing
  const int full_chunk = projection_chunk(N);
  GemmContext& gemm = wk.gemm;
  const MatView w1 = w.msg_w1, w2 = w.msg_w2;
  // (weight, column offset of the x-part, bias) of src1, src2, dst1, dst2
  const MatView pw[4] = {w1, w2, w1, w2};
  const int pcol[4] = {0, 0, F, F};
  const float* pbias[4] = {w.msg_b1, w.msg_b2, nullptr, nullptr};

  // the x-part of the pair split, once per pass (x does not change across steps), and with
  // pair_inputs U p_ij for the block's pairs (rows j * B + i - i0, as the messages)
  if (active) {
    for (int q = 0; q < 4; ++q) {
      slice_product(gemm, x + std::size_t(i0) * X, B, X, pw[q], pcol[q], X, pbias[q],
                    xp[q] + std::size_t(i0) * M, M, false);
    }
    if (c.pair_inputs) {
      const int P = c.pair_dim();
      const MatView u[2] = {w.msg_u1, w.msg_u2};
      // t = U p, P <= 3 terms per output: a plain loop (a general product would add an Eigen
      // GEMM kernel to every build, firmware included, for a float-only variant)
      for (int q = 0; q < 2; ++q) {
        for (int j = 0; j < n; ++j) {
          for (int b = 0; b < B; ++b) {
            const float* pij = p + (std::size_t(j) * N + i0 + b) * P;
            float* t = wk.pair[q] + (std::size_t(j) * B + b) * M;
            for (int o = 0; o < M; ++o) {
              float acc = 0.0f;
              for (int e = 0; e < P; ++e) acc += u[q].data[std::size_t(o) * P + e] * pij[e];
              t[o] = acc;
            }
          }
        }
      }
    }
  }
  for (int step = 0; step < c.steps; ++step) {
    const int par = step & 1;
    float* outs[4] = {src[0], src[1], dst[par][0], dst[par][1]};
    // eq. (1), pair split: Wa n_i + b and Wb n_j for this block, n_i = [x_i, r_i]
    if (active) {
      for (int q = 0; q < 4; ++q) {
        float* o = outs[q] + std::size_t(i0) * M;
        std::memcpy(o, xp[q] + std::size_t(i0) * M, sizeof(float) * std::size_t(B) * M);
        if (step > 0) {  // r^(0) = 0
          slice_product(gemm, r + std::size_t(i0) * R, B, R, pw[q], pcol[q] + X, R, nullptr, o, M, true);
        }
      }
    }
    barrier.wait();  // every block's dst of this step is written
    if (!active) continue;
    const int valid = std::min(B, n - i0);
    if (tap != nullptr) tap->pair_sums(src[0] + std::size_t(i0) * M, valid, dst[par][0], n, M);

    // m_ij for the block's i and every valid j, j-major
    gated_pair_messages({src[0] + std::size_t(i0) * M, B, M}, {dst[par][0], n, M},
                        {src[1] + std::size_t(i0) * M, B, M}, {dst[par][1], n, M},
                        {wk.msgs, n * B, M}, wk.pair[0], wk.pair[1]);
    if (tap != nullptr) {
      for (int j = 0; j < n; ++j) tap->values(PlannerAct::Message, wk.msgs + std::size_t(j) * B * M, valid, M, M);
    }
    const float* last = nullptr;
    if (c.aggregation == Aggregation::Gru) {
      // eq. (2)-(3): the stacked GRU of node i over j = 0..n-1. The input is projected a few
      // neighbours at a time (so that the projections stay in L2 until the recurrence reads
      // them), one at a time for a partial graph, so that the product shapes stay those of
      // the warm-up
      const int chunk = n == N ? full_chunk : 1;
      MatView in{wk.msgs, n * B, M};
      for (int l = 0; l < c.gru_layers; ++l) {
        MutMatView hl{h[l] + std::size_t(i0) * H, B, H};
        if (!c.carry_hidden || step == 0) std::memset(hl.data, 0, sizeof(float) * std::size_t(B) * H);
        const bool top = l == c.gru_layers - 1;
        MutMatView yl = top ? MutMatView{} : MutMatView{wk.y, n * B, H};
        gru_layer_sequence(gemm, w.gru[l], in, n, B, hl, yl, wk.arena, chunk);
        in = MatView{wk.y, n * B, H};
      }
      last = h[c.gru_layers - 1] + std::size_t(i0) * H;
    } else {
      // the ablation: sum or mean of the messages over j
      RowMap agg(wk.y, B, M);
      agg = ConstRowMap(wk.msgs, B, M);
      for (int j = 1; j < n; ++j) agg += ConstRowMap(wk.msgs + std::size_t(j) * B * M, B, M);
      if (c.aggregation == Aggregation::Mean) agg *= 1.0f / float(n);
      last = wk.y;
    }
    // r_i = ReLU(W_b ReLU(W_a h + b_a) + b_b)
    dense(gemm, last, B, w.mlp0, w.mlp0_b, wk.mlp);
    relu_inplace(wk.mlp, int64_t(B) * R);
    dense(gemm, wk.mlp, B, w.mlp2, w.mlp2_b, r + std::size_t(i0) * R);
    relu_inplace(r + std::size_t(i0) * R, int64_t(B) * R);
    if (tap != nullptr) {
      tap->values(PlannerAct::Mlp0, wk.mlp, valid, R, R);
      tap->values(PlannerAct::Node, r + std::size_t(i0) * R, valid, R, R);
    }
  }
  if (!active) return;
  // eq. (5): A_i = softmax over the valid nodes of W r_i + b
  dense(gemm, r + std::size_t(i0) * R, B, w.head, w.head_b, wk.logits);
  const int valid_rows = std::min(B, n - i0);
  // the calibration sees the head's own logits, which the integer pass computes in int16; the
  // votes are added after it, in float, by both passes
  if (tap != nullptr) tap->values(PlannerAct::Logits, wk.logits, valid_rows, n, N);
  if (c.symbolic_inputs) planner_symbolic_votes(c, w.head_symbolic, x + std::size_t(i0) * X, X, valid_rows, N, wk.logits, N);
  if (out_logits != nullptr) {
    for (int i = 0; i < valid_rows; ++i) {
      std::memcpy(out_logits + std::size_t(i0 + i) * n, wk.logits + std::size_t(i) * N, sizeof(float) * n);
    }
  }
  softmax_rows({wk.logits, valid_rows, N}, n);
  for (int i = 0; i < valid_rows; ++i) {
    std::memcpy(out_probs + std::size_t(i0 + i) * n, wk.logits + std::size_t(i) * N, sizeof(float) * n);
  }
}

namespace {

// d's normaliser: the largest distance of the valid block (an all-zero block is left as is)
float distance_scale(const PlannerInput& input) {
  const int n = input.num_nodes;
  float dmax = 0.0f;
  for (std::size_t k = 0; k < std::size_t(n) * n; ++k) dmax = std::max(dmax, input.distances[k]);
  return dmax > 0.0f ? dmax : 1.0f;
}

}  // namespace

void planner_pair_inputs(const PlannerConfig& c, const PlannerInput& input, float* out, int stride) {
  const int n = input.num_nodes, P = c.pair_dim();
  if (P == 0) return;
  const float dscale = distance_scale(input);
  const int ce = c.pair_column(PlannerConfig::PairInput::Probability);
  const int ca = c.pair_column(PlannerConfig::PairInput::Adjacency);
  const int cd = c.pair_column(PlannerConfig::PairInput::Distance);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      float* row = out + (std::size_t(j) * stride + i) * P;
      const std::size_t ij = std::size_t(i) * n + j;
      if (ce >= 0) row[ce] = input.probabilities != nullptr ? input.probabilities[ij] : 0.0f;
      if (ca >= 0) row[ca] = input.adjacency != nullptr ? input.adjacency[ij] : 0.0f;
      row[cd] = input.distances[ij] / dscale;
    }
  }
}

PlanParams planner_symbolic_method(int k) {
  static constexpr float kThresholds[] = {0.3f, 0.5f, 0.7f, 0.9f};
  static constexpr float kLambdas[] = {1.0f, 4.0f, 16.0f, 64.0f};
  PlanParams p;
  if (k < 4) {
    p.planner = PlannerKind::Threshold;
    p.threshold = kThresholds[k];
  } else {
    p.planner = PlannerKind::CustomCost;
    p.lambda = kLambdas[k - 4];
  }
  return p;
}

namespace {

// The symbolic scratch of capacity N: one search's PlanScratch, then its next hops and costs
// (N each), at these byte offsets; `end` is its size. The one layout of the placement and the size.
struct SymbolicScratchLayout {
  std::size_t next, cost, end;
  explicit SymbolicScratchLayout(int N) {
    auto round8 = [](std::size_t b) { return (b + 7) & ~std::size_t(7); };
    next = round8(PlanScratch::bytes(N));
    cost = next + round8(sizeof(int) * std::size_t(N));
    end = cost + round8(sizeof(float) * std::size_t(N));
  }
};

// Writes the symbolic block (planner_gnn.h) of rows i < n, zeroed by the caller, at column `col`
// of rows `ld` apart.
void symbolic_block(const PlannerConfig& c, const PlannerInput& input, float dscale, void* memory,
                    float* out, int ld, int col) {
  const int n = input.num_nodes, N = c.N;
  unsigned char* base = static_cast<unsigned char*>(memory);
  const SymbolicScratchLayout layout(N);
  PlanScratch plan(N, base);
  int* next = reinterpret_cast<int*>(base + layout.next);
  float* cost = reinterpret_cast<float*>(base + layout.cost);
  if (input.probabilities == nullptr) return;  // no edges: nothing is reachable
  GraphView g;
  g.n = n;
  g.stride = n;
  g.probabilities = input.probabilities;
  g.distances = input.distances;
  for (int k = 0; k < kPlannerSymbolicMethods; ++k) {
    // forward() has checked what plan_symbolic checks; a failure leaves the method's columns 0
    if (plan_symbolic(g, input.target, planner_symbolic_method(k), plan, next, cost, nullptr) != TP_OK) continue;
    for (int i = 0; i < n; ++i) {
      float* row = out + std::size_t(i) * ld + col;
      if (next[i] == kNoNode || !std::isfinite(cost[i])) continue;
      row[k] = 1.0f / (1.0f + cost[i] / dscale);
      if (i != input.target) row[kPlannerSymbolicMethods + k * N + next[i]] = 1.0f;
    }
  }
}

}  // namespace

std::size_t planner_symbolic_scratch_bytes(const PlannerConfig& c) {
  if (!c.symbolic_inputs) return 0;
  return SymbolicScratchLayout(c.N).end;
}

PlannerInput planner_model_input(const PlannerConfig& c, const float* weights, const PlannerInput& input,
                                 float* calibrated) {
  if (!c.edge_calibration || input.probabilities == nullptr) return input;
  calibrate_edges(input.num_nodes, input.probabilities, input.distances, weights, calibrated);
  PlannerInput out = input;
  out.probabilities = calibrated;
  return out;
}

void planner_node_inputs(const PlannerConfig& c, const PlannerInput& input, float* out, int ld,
                         void* symbolic_scratch) {
  const int n = input.num_nodes, N = c.N;
  const float dscale = distance_scale(input);
  for (int i = 0; i < n; ++i) {
    float* row = out + std::size_t(i) * ld;
    std::memset(row, 0, sizeof(float) * c.input_dim());
    // row i of a matrix with `cols` columns into the next `width` columns (a null matrix: zeros)
    auto block = [&](const float* m, int cols, int width) {
      if (m != nullptr) std::memcpy(row, m + std::size_t(i) * cols, sizeof(float) * cols);
      row += width;
    };
    if (c.use_visual) block(input.features, c.K, c.K);
    if (c.input_probabilities) block(input.probabilities, n, N);
    if (c.input_adjacency) block(input.adjacency, n, N);
    *row++ = i == input.target ? 1.0f : 0.0f;
    for (int j = 0; j < n; ++j) row[j] = input.distances[std::size_t(i) * n + j] / dscale;
    row += N;
    row[i] = 1.0f;
  }
  if (c.symbolic_inputs) {
    int col = 0, width = 0;
    c.input_block(PlannerConfig::InputBlock::Symbolic, &col, &width);
    symbolic_block(c, input, dscale, symbolic_scratch, out, ld, col);
  }
}

Status PlannerGnn::forward(const PlannerInput& input, PlannerState& state, float* out_probs,
                           float* out_logits, ErrorDetail* detail) const {
  const PlannerConfig& c = config_;
  const int n = input.num_nodes, N = c.N;
  // check everything before touching the state
  if (state.model_ != this || !state.scratch_) {
    return fail(detail, TP_ERR_STATE_MISMATCH, "the planner state was made for another model");
  }
  if (out_probs == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "out_probs is null");
  if (n < 1) return fail(detail, TP_ERR_EMPTY_MAP, "the graph has %d nodes", n);
  if (n > N) return fail(detail, TP_ERR_CAPACITY, "the graph has %d nodes, the planner takes %d", n, N);
  if (input.target < 0 || input.target >= n) {
    return fail(detail, TP_ERR_OUT_OF_RANGE, "target %d is not a node of the graph (%d nodes)", input.target, n);
  }
  const std::size_t nn = std::size_t(n) * n;
  if (input.distances == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "distances are null");
  if (c.use_visual && input.features == nullptr) {
    return fail(detail, TP_ERR_NULL_ARGUMENT, "features are null but the planner uses visual features");
  }
  if (c.input_probabilities && input.probabilities == nullptr) {
    return fail(detail, TP_ERR_NULL_ARGUMENT, "edge probabilities are null");
  }
  if (c.use_visual && !all_finite(input.features, std::size_t(n) * c.K)) {
    return fail(detail, TP_ERR_NOT_FINITE, "a feature is not finite");
  }
  for (std::size_t k = 0; k < nn; ++k) {
    const float d = input.distances[k];
    if (!std::isfinite(d)) return fail(detail, TP_ERR_NOT_FINITE, "distance %zu is not finite", k);
    if (d < 0.0f) return fail(detail, TP_ERR_INVALID_ARGUMENT, "distance %zu is negative", k);
  }
  auto check_unit = [&](const float* p, const char* what) -> Status {
    for (std::size_t k = 0; k < nn; ++k) {
      if (!(p[k] >= 0.0f && p[k] <= 1.0f)) {
        return fail(detail, TP_ERR_PROBABILITY_RANGE, "%s %zu is outside [0, 1]", what, k);
      }
    }
    return TP_OK;
  };
  if (c.input_probabilities) TP_RETURN_IF_ERROR(check_unit(input.probabilities, "edge probability"));
  if (c.input_adjacency && input.adjacency != nullptr) {
    TP_RETURN_IF_ERROR(check_unit(input.adjacency, "adjacency entry"));
  }

  // x, its padding rows >= n zero
  PlannerScratch& s = *state.scratch_;
  const int X = c.input_dim();
  const PlannerInput in = planner_model_input(c, edge_calibration(), input, s.calibrated);
  planner_node_inputs(c, in, s.x, X, s.symbolic);
  std::memset(s.x + std::size_t(n) * X, 0, sizeof(float) * std::size_t(N - n) * X);
  if (c.pair_inputs && int8_ == nullptr) {
    std::memset(s.p, 0, sizeof(float) * std::size_t(N) * N * c.pair_dim());
    planner_pair_inputs(c, in, s.p, N);
  }
  if (s.tap != nullptr) s.tap->values(PlannerAct::Input, s.x, n, X, X);
  s.model = this;
  s.int8 = int8_.get();
  s.n = n;
  s.out_probs = out_probs;
  s.out_logits = out_logits;
  s.pool.run(planner_job, &s);
  if (int8_ != nullptr) return TP_OK;  // integers and tables: always finite
  // finite inputs and weights (the loader refuses NaN and infinite ones) can still overflow
  // in a product when the weights are huge: a NaN distribution is an error, never a next hop
  if (!all_finite(out_probs, nn)) {
    return fail(detail, TP_ERR_NOT_FINITE, "the planner's output is not a number: its weights overflow on this input");
  }
  return TP_OK;
}

}  // namespace tp
