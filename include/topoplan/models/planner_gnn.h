// PlannerGnn: the neural planner of the paper (section 3.1).
//
//   x_i  = [v_i (K, optional), e_i (N, optional), a_i (N, optional), t_i (1), d_i (N), s_i (N)]
//   n_i  = [x_i, r_i]                                  r_i^(0) = 0
//   m_ij = W1 [n_i, n_j] ⊙ σ(W2 [n_i, n_j])            eq. (1), all ordered pairs, j = i included,
//                                                      computed as Wa n_i + Wb n_j (pair split)
//   h_i^[j] = GRU(m_ij, h_i^[j-1]), j in index order   eq. (2)-(3), stacked GRU (L layers),
//                                                      hidden carried across the k steps
//   r_i' = MLP(h_i^N) = ReLU(W_b ReLU(W_a h + b_a) + b_b)
//   A_i  = softmax(W r_i + b)                          eq. (5), after k steps, over valid nodes
//
// v = visual features, e = edge probabilities, a = ground-truth adjacency (mod-drop training
// input; zero at deployment), t = target flag, d = distances normalised by the matrix max,
// s = one-hot node id. A graph with n < N nodes uses nodes 0..n-1: padding nodes are neither
// predicted nor passed through (their messages are never fed to the GRU).
//
// Exact conventions of this implementation (the golden vectors check them):
//   - x_i has the fixed width input_dim(); for a graph of n < N nodes the columns j >= n of e, a
//     and d are zero, s_i is one-hot in column i of N; padding nodes' rows never reach a valid
//     node (valid nodes' messages use n_j, j < n, only) and the head's softmax runs over the
//     columns 0..n-1 only (logits of columns >= n are dropped).
//   - d = D / max(D over the valid n x n block); a block that is all zero is left as is.
//   - every layer's GRU state starts at 0 before step 1 and is carried across the k steps
//     (h^[0] of step s+1 = h^[n] of step s, per layer) unless carry_hidden = false, which resets
//     it to 0 at every step. The last layer's final state feeds the MLP.
//   - Aggregation::Sum / Mean (the ablation of the GRU): h_i = sum (or mean) over j < n of m_ij,
//     then the same MLP; it needs H = M and has no GRU tensors (gru_layers is ignored).
//   - the input adjacency a, when input_adjacency is on and PlannerInput::adjacency is null, is 0.
//   - pair_inputs (a variant beyond the paper, off in its model): eq. (1) also reads the pair's
//     own entries p_ij = [e_ij, a_ij, d_ij / max d] (those the config's inputs hold, in that
//     order): m_ij = (W1 [n_i, n_j] + U1 p_ij) ⊙ σ(W2 [n_i, n_j] + U2 p_ij), U1, U2 [M x P]
//     (tensors msg_w1.pair, msg_w2.pair). With rows and one-hot ids alone, a message can only
//     find its own edge through the product of two linear maps; here it reads it directly.
//   - symbolic_inputs (a variant beyond the paper, off in its model): x_i ends with a block s^sym_i
//     that the symbolic planners of map/symbolic_planners.h compute on e and d, one search per
//     method of kPlannerSymbolicMethods toward the target: first one value per method, 1 / (1 +
//     c_i / max d) for node i's path cost c_i (0 when the target is unreachable, 1 at the target),
//     then per method the one-hot of node i's next hop in N columns (all zero at the target and
//     when unreachable). The head also adds the methods' votes: A_i = softmax(W r_i + b +
//     g sum_k beta_k hop_k(i)), beta [kPlannerSymbolicMethods] (tensor head.symbolic, zero when a
//     warm start adds it), g = kPlannerSymbolicVoteGain, so that the planner can give any
//     method's next hop outright and learns when to depart from it. It needs input_probs.
//   - edge_calibration (a variant beyond the paper, off in its model): before anything reads e,
//     E becomes E' = calibrate_edges(E, D, w) (topoplan/map/edge_calibration.h), w [23] the tensor
//     edge_calibration.weight, fitted on the training graphs' E* and then frozen
//     (train/edge_calibration_fit.h): the rows e, p_ij and the symbolic block all read E'. It
//     needs input_probs.
// Performance: the x-part of the pair split (x is constant across steps) is projected once per
// pass and only the r-part per step. Each GRU layer runs over the neighbours j for all nodes i
// at once: on the Eigen backend as an input projection product (a few neighbours at a time)
// followed by the recurrence products and gru_gates(); on the host backend of an AVX-512 CPU as
// one fused kernel per neighbour (input and hidden products and gates in registers, weights
// packed once per state, src/nn/gru_avx512.cpp). With threads > 1 the nodes i are split into
// blocks, one per worker: a block's messages, GRU and MLP need the other blocks only through
// their pair projections, so a pass has one barrier per step.
#pragma once

#include <cstddef>
#include <memory>

#include "topoplan/core/arena.h"
#include "topoplan/core/function_ref.h"
#include "topoplan/core/tpw.h"
#include "topoplan/map/edge_calibration.h"
#include "topoplan/map/symbolic_planners.h"
#include "topoplan/models/model_spec.h"
#include "topoplan/nn/kernels.h"

namespace tp {

enum class Aggregation : int { Gru = 0, Sum = 1, Mean = 2 };  // Sum/Mean: the GRU ablation

constexpr int kPlannerMaxGruLayers = 4;

struct PlannerConfig {
  static constexpr ModelKind kKind = ModelKind::Planner;
  static constexpr const char* kName = "planner";

  // the paper's model; the meaning and range of each field are in visit_hparams below
  int N = 32;
  int K = 512;
  int M = 256;
  int H = 256;
  int gru_layers = 2;
  int R = 256;
  int steps = 6;
  bool use_visual = true;
  bool input_probabilities = true;
  bool input_adjacency = false;
  bool carry_hidden = true;
  Aggregation aggregation = Aggregation::Gru;
  bool pair_inputs = false;
  bool symbolic_inputs = false;
  bool edge_calibration = false;

  // The hyper-parameters in file order: visit(HParamDef{key, lo, hi, meaning}, field) for each.
  template <typename Self, typename Visit>
  static void visit_hparams(Self& c, Visit&& visit) {
    visit(HParamDef{"N", 1, 1024, "capacity: the most nodes a graph may have"}, c.N);
    visit(HParamDef{"K", 0, 65536, "visual feature size (at least 1 with use_visual)"}, c.K);
    visit(HParamDef{"M", 1, 8192, "message size"}, c.M);
    visit(HParamDef{"H", 1, 8192, "GRU hidden size (= M with sum or mean aggregation)"}, c.H);
    visit(HParamDef{"gru_layers", 1, kPlannerMaxGruLayers, "stacked GRU depth"}, c.gru_layers);
    visit(HParamDef{"R", 1, 8192, "node state size"}, c.R);
    visit(HParamDef{"steps", 1, 64, "k, message-passing steps"}, c.steps);
    visit(HParamDef{"use_visual", 0, 1, "x_i holds the visual features v"}, c.use_visual);
    visit(HParamDef{"input_probs", 0, 1, "x_i holds the edge probabilities e"}, c.input_probabilities);
    visit(HParamDef{"input_adj", 0, 1, "x_i holds the adjacency a (mod-drop / ground-truth input)"},
          c.input_adjacency);
    visit(HParamDef{"carry_hidden", 0, 1, "the GRU state carries across steps (0: reset each step)"},
          c.carry_hidden);
    visit(HParamDef{"aggregation", 0, 2, "0 GRU, 1 sum, 2 mean (the GRU ablation)"}, c.aggregation);
    visit(HParamDef{"pair_inputs", 0, 1, "m_ij also reads e_ij, a_ij, d_ij (a variant beyond the paper; optional, absent = 0)", true},
          c.pair_inputs);
    visit(HParamDef{"symbolic_inputs", 0, 1, "x_i also holds the symbolic planners' costs and next hops (a variant beyond the paper; optional, absent = 0)", true},
          c.symbolic_inputs);
    visit(HParamDef{"edge_calibration", 0, 1, "e, and the symbolic planners, read E calibrated in its graph's context (a variant beyond the paper; optional, absent = 0)", true},
          c.edge_calibration);
  }

  static PlannerConfig paper();     // N=32, K=512, M=H=R=256, 2 GRU layers, k=6
  static PlannerConfig embedded();  // N=32, K=64, M=H=R=64, 2 GRU layers, k=6 (the 64-wide peer)
  // "paper" or "embedded"; false otherwise.
  static bool named(const char* name, PlannerConfig* out);

  // The blocks of x_i in order (planner_node_inputs packs them so): visual features v, edge
  // probabilities e, adjacency a, the target flag t, distances d, the one-hot id s, the symbolic
  // planners' costs and next hops (symbolic_inputs). A block the config leaves out has width 0.
  enum class InputBlock : int { Visual = 0, Probabilities, Adjacency, Target, Distances, Identity, Symbolic, Count };
  // first column of block b in x_i, and its width
  void input_block(InputBlock b, int* offset, int* width) const;
  int input_dim() const;  // size of x_i
  // The entries of p_ij with pair_inputs, in order: e_ij (input_probabilities), a_ij
  // (input_adjacency), d_ij / max d. pair_dim() is their count, 0 without pair_inputs.
  enum class PairInput : int { Probability = 0, Adjacency, Distance, Count };
  // column of entry `p` in p_ij, -1 when the config leaves it out
  int pair_column(PairInput p) const;
  int pair_dim() const;
  int node_dim() const { return input_dim() + R; }  // size of n_i (F)
  Status validate(ErrorDetail* detail) const;
  ModelSpec spec() const;
  static Status from_file(const WeightFile& file, PlannerConfig* out, ErrorDetail* detail);
  // Multiply-add FLOPs (x2) of one forward pass over n nodes.
  double flops(int n) const;
};

// One graph, row-major, n x n (or n x K) with n <= N. Pointers borrowed for the call.
struct PlannerInput {
  int num_nodes = 0;
  const float* features = nullptr;       // n x K, required iff use_visual
  const float* probabilities = nullptr;  // n x n, required iff input_probabilities
  const float* adjacency = nullptr;      // n x n, optional when input_adjacency (null = zeros)
  const float* distances = nullptr;      // n x n, raw metres (normalised by their max inside)
  int target = 0;
};

// The symbolic planners behind the block of symbolic_inputs, in column order: threshold
// Dijkstra at tau = 0.3, 0.5, 0.7, 0.9 and custom cost (eq. 8) at lambda = 1, 4, 16, 64.
constexpr int kPlannerSymbolicMethods = 8;
// The fixed gain g of the votes beta (above): a logit of several units is g beta with beta < 1,
// which Adam's steps of about the learning rate reach within an epoch.
constexpr float kPlannerSymbolicVoteGain = 10.0f;
PlanParams planner_symbolic_method(int k);  // k in [0, kPlannerSymbolicMethods)

// Bytes of the scratch planner_node_inputs needs for the symbolic block (0 without
// symbolic_inputs); memory of that size, 8-byte aligned, is passed as `symbolic_scratch`.
std::size_t planner_symbolic_scratch_bytes(const PlannerConfig& config);

// x_i = [v, e, a, t, d / max d, s, s^sym] of nodes i < n into rows `ld` floats apart:
// input_dim() values per row, the columns j >= n of e, a and d zero, a null v, e or a read as
// zeros (a null e gives an all-zero symbolic block: no edges). `symbolic_scratch`
// (planner_symbolic_scratch_bytes) may be null only without symbolic_inputs. The input must be
// valid as forward() checks it (E in [0, 1], D finite and >= 0, the target in range).
// The one builder of x, for the runtime's forward and the trainer's tape alike.
void planner_node_inputs(const PlannerConfig& config, const PlannerInput& input, float* out, int ld,
                         void* symbolic_scratch);

// The input as the model reads it: with edge_calibration, E' of `input` (calibrate_edges with
// `weights`, [kEdgeCalibrationFeatures]) goes into `calibrated` (n x n) and the returned input
// reads it there; otherwise (or with a null E: a dropped modality stays dropped) `input` itself.
// The one place where the planner's E becomes E', for the runtime's forward and the trainer's
// tape alike; the input must be valid as forward() checks it.
PlannerInput planner_model_input(const PlannerConfig& config, const float* weights, const PlannerInput& input,
                                 float* calibrated);

// p_ij of every valid pair (pair_inputs): row j * stride + i (i, j < n) gets pair_dim() values,
// the entries of PlannerConfig::PairInput, a null e or a read as zeros, d normalised as in x.
// The one builder of p, for the runtime's forward and the trainer's tape alike; rows of pairs
// with i or j >= n are not written.
void planner_pair_inputs(const PlannerConfig& config, const PlannerInput& input, float* out, int stride);

// The planner's parameters as views (into a .tpw file or into the trainer's buffers).
struct PlannerWeights {
  MatView msg_w1, msg_w2;          // [M x 2F]
  const float* msg_b1 = nullptr;   // [M]
  const float* msg_b2 = nullptr;   // [M]
  MatView msg_u1, msg_u2;          // [M x P], pair_inputs only
  GruLayerWeights gru[kPlannerMaxGruLayers];  // gru_layers used (Aggregation::Gru only)
  MatView mlp0, mlp2;              // [R x H], [R x R]
  const float* mlp0_b = nullptr;
  const float* mlp2_b = nullptr;
  MatView head;                    // [N x R]
  const float* head_b = nullptr;
  const float* head_symbolic = nullptr;  // [kPlannerSymbolicMethods], symbolic_inputs only
  const float* edge_calibration = nullptr;  // [kEdgeCalibrationFeatures], edge_calibration only
  // Binds views to the tensors of a validated file (float tensors).
  static Status bind(const PlannerConfig& config, const WeightFile& file, PlannerWeights* out,
                     ErrorDetail* detail);
  // Binds every view by tensor name: `matrix(name)` gives the tensor as a matrix view (1-D
  // tensors as one row). The names are the spec's, for .tpw files and the trainer's buffers alike.
  static PlannerWeights from_tensors(const PlannerConfig& config, FunctionRef<MatView(const char* name)> matrix);
};

class PlannerState;
class PlannerTap;
struct PlannerInt8;  // src/models/planner_int8.h: the integer tables of a quantized file

class PlannerGnn {
 public:
  using Config = PlannerConfig;
  using Weights = PlannerWeights;
  // Loads from a validated file; the file must outlive the model (float weights are not copied).
  // A quantized file (hyper-parameter "quant" = 2, topoplan/models/planner_quant.h) gives an
  // int8 model: its integer tables are derived and checked here (TP_ERR_BAD_QUANTIZATION), and
  // forward() runs the integer pass; callers use both kinds of model alike. On failure `out` is
  // untouched.
  static Status load(const WeightFile& file, std::unique_ptr<PlannerGnn>* out, ErrorDetail* detail);
  // For the trainer and tests: weights from any views.
  PlannerGnn(const PlannerConfig& config, const PlannerWeights& weights)
      : config_(config), weights_(weights) {}

  const PlannerConfig& config() const { return config_; }
  // The float weights (null views for an int8 model).
  const PlannerWeights& weights() const { return weights_; }
  // True for a model loaded from a quantized file (the integer forward).
  bool quantized() const { return int8_ != nullptr; }
  // edge_calibration: its weights [kEdgeCalibrationFeatures] (float and int8 models alike); null
  // without it.
  const float* edge_calibration() const;

  // Bytes of scratch one forward pass needs (at n = N), for a state with `threads` workers.
  std::size_t workspace_bytes() const { return workspace_bytes(1); }
  std::size_t workspace_bytes(int threads) const;

  // Runs the k message-passing steps and writes A: out_probs is n x n, row i = distribution of
  // node i's next hop over nodes 0..n-1. out_logits (n x n, optional) gets the pre-softmax values
  // (an int8 model: its int16 logits dequantized, and the softmax in float over them).
  // Never allocates: scratch comes from `state`.
  Status forward(const PlannerInput& input, PlannerState& state, float* out_probs,
                 float* out_logits, ErrorDetail* detail) const;

 private:
  PlannerConfig config_;
  PlannerWeights weights_;
  std::shared_ptr<const PlannerInt8> int8_;  // set for a quantized file
};

struct PlannerScratch;  // planner_gnn.cpp: layout, GEMM contexts, worker threads

// Per-thread mutable memory of a planner: scratch arena sized up front (owned or caller memory).
// With options.threads > 1 the state owns threads - 1 worker threads (started at create, joined
// at destruction) and one GemmContext per worker; create() runs one warm-up pass at n = N and
// one at n < N so that the oneDNN primitives of every shape exist before the first real call.
// A state is used by one thread at a time. A state of an int8 model splits the nodes among its
// threads the same way (src/models/planner_int8.h), with the same bits for any thread count.
class PlannerState {
 public:
  ~PlannerState();
  // Owns its memory.
  static Status create(const PlannerGnn& model, const ExecOptions& options,
                       std::unique_ptr<PlannerState>* out, ErrorDetail* detail);
  // Uses caller memory of at least model.workspace_bytes() bytes.
  static Status create_in(const PlannerGnn& model, const ExecOptions& options, void* memory,
                          std::size_t bytes, std::unique_ptr<PlannerState>* out, ErrorDetail* detail);

  Arena& arena() { return arena_; }
  const ExecOptions& options() const { return options_; }
  GemmBackend backend() const { return options_.backend; }
  const PlannerGnn* model() const { return model_; }
  int threads() const;
  // oneDNN primitives created so far by the state's GEMM contexts (all made at create time).
  int64_t gemm_misses() const;
  // Calibration: `tap` (borrowed; null to remove) sees the activations of every later pass of a
  // float model (planner_quant.h). TP_ERR_INVALID_ARGUMENT for a state with threads > 1 or of an
  // int8 model.
  Status set_tap(PlannerTap* tap, ErrorDetail* detail);

 private:
  friend class PlannerGnn;
  PlannerState();
  static Status make(const PlannerGnn& model, const ExecOptions& options, void* memory,
                     std::size_t bytes, AlignedBuffer owned, std::unique_ptr<PlannerState>* out,
                     ErrorDetail* detail);
  const PlannerGnn* model_ = nullptr;
  ExecOptions options_;
  AlignedBuffer owned_;
  Arena arena_;
  std::unique_ptr<PlannerScratch> scratch_;
};

}  // namespace tp
