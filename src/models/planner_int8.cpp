// The int8 planner (topoplan/models/planner_quant.h): the quantized file's spec, the tables
// derived from it at load, and the integer forward pass.
#include "models/planner_int8.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

#include "topoplan/nn/kernels.h"

namespace tp {

// ---- the file --------------------------------------------------------------------------------

const char* planner_act_name(PlannerAct act) {
  switch (act) {
    case PlannerAct::Input: return "input";
    case PlannerAct::PairGate: return "pair_gate";
    case PlannerAct::Message: return "message";
    case PlannerAct::Mlp0: return "mlp0";
    case PlannerAct::Node: return "node";
    case PlannerAct::Logits: return "logits";
  }
  return "?";
}

int32_t planner_int16_levels(int in, bool pair_segment) {
  const int32_t narrow = fixed::narrow_weight_max(in), full = pair_segment ? 32767 : fixed::kSplitWeightMax;
  return narrow >= kPlannerNarrowLevels ? std::min(narrow, full) : full;
}

int64_t planner_quant_scheme(const WeightFile& file) {
  int64_t v = 0;
  return file.hparam(kPlannerQuantKey, &v) ? v : 0;
}

std::vector<PlannerPairSegment> planner_pair_segments(const PlannerConfig& c) {
  // x_i = [v, e, a, t, d, s, sym] (planner_gnn.h), then r_i; the same for n_j from column F
  const struct {
    const char* name;
    int width;
  } parts[7] = {{"v", c.use_visual ? c.K : 0}, {"e", c.input_probabilities ? c.N : 0},
                {"a", c.input_adjacency ? c.N : 0}, {"t", 1}, {"d", c.N}, {"s", c.N},
                {"sym", c.symbolic_inputs ? kPlannerSymbolicMethods * (c.N + 1) : 0}};
  std::vector<PlannerPairSegment> out;
  for (int side = 0; side < 2; ++side) {
    const char* tail = side == 0 ? "_i" : "_j";
    int x_col = 0;
    for (const auto& p : parts) {
      if (p.width == 0) continue;
      out.push_back({std::string(p.name) + tail, side * c.node_dim() + x_col, p.width, x_col, false, side == 1});
      x_col += p.width;
    }
    out.push_back({std::string("r") + tail, side * c.node_dim() + c.input_dim(), c.R, 0, true, side == 1});
  }
  return out;
}

ModelSpec planner_int8_spec(const PlannerConfig& config) {
  const ModelSpec fspec = config.spec();
  ModelSpec spec{fspec.kind, fspec.hparams, {}};
  spec.non_finite = TP_ERR_BAD_QUANTIZATION;  // its f32 tensors: biases and activation scales
  for (const TensorSpec& t : fspec.tensors) {
    const bool matrix = t.init == InitKind::Linear || t.init == InitKind::GruInput || t.init == InitKind::GruHidden;
    // int16 weights but for the GRU's recurrent ones (planner_quant.h)
    const DType wtype = t.init == InitKind::GruHidden ? DType::I8 : DType::I16;
    if (t.name == "msg_w1.weight" || t.name == "msg_w2.weight") {
      // the pair weights by input segment, in segment order
      for (const PlannerPairSegment& s : planner_pair_segments(config)) {
        spec.tensors.push_back({t.name + "." + s.name, {t.shape[0], s.width}, t.init, DType::I16, true});
      }
      continue;
    }
    spec.tensors.push_back({t.name, t.shape, t.init, matrix ? wtype : DType::F32, matrix});
  }
  spec.tensors.push_back({kPlannerActScaleTensor, {kPlannerActCount}, InitKind::Bias, DType::F32, false});
  spec.hparams.push_back({kPlannerQuantKey, kPlannerQuantScheme});
  return spec;
}

namespace {

constexpr double kStateScale = 1.0 / 32768.0;  // the GRU state, Q0.15
constexpr double kQ12 = 4096.0;                // accumulators to Q3.12 units

}  // namespace

Status planner_int8_supported(const PlannerConfig& c, ErrorDetail* detail) {
  if (c.aggregation != Aggregation::Gru) {
    return fail(detail, TP_ERR_UNSUPPORTED, "the int8 planner implements GRU aggregation only");
  }
  if (c.pair_inputs) {
    return fail(detail, TP_ERR_UNSUPPORTED, "the int8 planner has no pair inputs (pair_inputs = 1): run the float file");
  }
  if (c.M > 256 || c.H > 256 || c.R > 256) {  // products of int16 inputs are exact in int32 up to 256 of them
    return fail(detail, TP_ERR_UNSUPPORTED, "the int8 planner takes M, H, R <= 256 (M = %d, H = %d, R = %d)", c.M, c.H,
                c.R);
  }
  return TP_OK;
}

Status PlannerInt8::from_file(const PlannerConfig& c, const WeightFile& file, std::shared_ptr<const PlannerInt8>* out,
                              ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output tables");
  TP_RETURN_IF_ERROR(planner_int8_supported(c, detail));
  TP_RETURN_IF_ERROR(validate_tensors(planner_int8_spec(c), file, detail));
  std::shared_ptr<PlannerInt8> q = std::make_shared<PlannerInt8>();

  // the activations: positive finite scales
  const float* scale = file.find(kPlannerActScaleTensor)->f32();
  for (int a = 0; a < kPlannerActCount; ++a) {
    if (!(std::isfinite(scale[a]) && scale[a] > 0.0f)) {
      return fail(detail, TP_ERR_BAD_QUANTIZATION, "activation %s: scale %g is not a positive finite number",
                  planner_act_name(PlannerAct(a)), double(scale[a]));
    }
    q->act[a] = scale[a];
  }
  const double s_x = q->act[int(PlannerAct::Input)], s_gate = q->act[int(PlannerAct::PairGate)];
  const double s_msg = q->act[int(PlannerAct::Message)], s_mlp = q->act[int(PlannerAct::Mlp0)];
  const double s_node = q->act[int(PlannerAct::Node)], s_logit = q->act[int(PlannerAct::Logits)];

  // eq. (1), pair split: W1 to the gate value's scale, W2 to Q3.12, one layer per segment; the
  // first segment of n_i carries the bias
  const char* names[2] = {"msg_w1", "msg_w2"};
  const double factor[2] = {1.0 / s_gate, kQ12};
  for (int which = 0; which < 2; ++which) {
    for (const PlannerPairSegment& seg : planner_pair_segments(c)) {
      const int qd = (seg.dst ? 2 : 0) + which;
      const bool first = q->pair[qd].empty();
      const std::string wname = std::string(names[which]) + ".weight." + seg.name;
      const TensorInfo* bias = !seg.dst && first ? file.find((std::string(names[which]) + ".bias").c_str()) : nullptr;
      PairSegmentLayer layer;
      layer.x_col = seg.x_col;
      layer.node_state = seg.node_state;
      TP_RETURN_IF_ERROR(make_layer(*file.find(wname.c_str()), bias, seg.node_state ? s_node : s_x, factor[which],
                                    &layer.layer, detail));
      pack_for_host(&layer.layer);  // where it is narrow
      q->pair[qd].push_back(std::move(layer));
    }
  }
  if (!fixed::make_requant(s_gate / (32768.0 * s_msg), &q->message) || !fixed::requant_valid(q->message)) {
    return fail(detail, TP_ERR_BAD_QUANTIZATION, "the message requantization %g is outside [2^-32, 2^15)",
                s_gate / (32768.0 * s_msg));
  }
  // eq. (2)-(3): gates in Q3.12; layer 0 reads the messages, the others the state below
  for (int l = 0; l < c.gru_layers; ++l) {
    const std::string sfx = "_l" + std::to_string(l);
    TP_RETURN_IF_ERROR(make_split_layer(*file.find(("gru.weight_ih" + sfx).c_str()),
                                        file.find(("gru.bias_ih" + sfx).c_str()), l == 0 ? s_msg : kStateScale, kQ12,
                                        &q->gru_ih[l], detail));
    TP_RETURN_IF_ERROR(make_layer(*file.find(("gru.weight_hh" + sfx).c_str()), file.find(("gru.bias_hh" + sfx).c_str()),
                                  kStateScale, kQ12, &q->gru_hh[l], detail));
  }
  TP_RETURN_IF_ERROR(make_split_layer(*file.find("mlp.0.weight"), file.find("mlp.0.bias"), kStateScale, 1.0 / s_mlp,
                                      &q->mlp0, detail));
  TP_RETURN_IF_ERROR(make_split_layer(*file.find("mlp.2.weight"), file.find("mlp.2.bias"), s_mlp, 1.0 / s_node,
                                      &q->mlp2, detail));
  TP_RETURN_IF_ERROR(make_split_layer(*file.find("head.weight"), file.find("head.bias"), s_node, 1.0 / s_logit,
                                      &q->head, detail));
  // the host paths' layouts of the other products: the recurrent weights widened to int16
  // once (24 KB per layer at the embedded size, in cache, read by n rows per neighbour and
  // step), the split layers whole where they are narrow
  for (int l = 0; l < c.gru_layers; ++l) {
    pack_widened_for_host(&q->gru_hh[l]);
    pack_for_host(&q->gru_ih[l]);
  }
  pack_for_host(&q->mlp0);
  pack_for_host(&q->mlp2);
  pack_for_host(&q->head);
  if (c.symbolic_inputs) {
    const float* beta = file.find("head.symbolic")->f32();
    q->head_symbolic.assign(beta, beta + kPlannerSymbolicMethods);
  }
  if (c.edge_calibration) {
    const float* w = file.find("edge_calibration.weight")->f32();
    q->edge_calibration.assign(w, w + kEdgeCalibrationFeatures);
  }
  *out = std::move(q);
  return TP_OK;
}

// ---- state -----------------------------------------------------------------------------------

bool carve_int8(const PlannerConfig& c, Arena& arena, PlannerInt8Scratch* s) {
  const std::size_t N = std::size_t(c.N), X = std::size_t(c.input_dim()), M = std::size_t(c.M);
  const std::size_t H = std::size_t(c.H), R = std::size_t(c.R);
  auto s16 = [&](std::size_t n) { return static_cast<int16_t*>(arena.allocate(n * 2)); };
  auto s32 = [&](std::size_t n) { return static_cast<int32_t*>(arena.allocate(n * 4)); };
  s->x16 = s16(N * X);
  for (auto& p : s->xpart) p = s32(N * M);
  for (auto& parity : s->proj)
    for (auto& p : parity) p = s32(N * M);
  s->r16 = s16(N * R);
  for (int l = 0; l < c.gru_layers; ++l) s->h[l] = s16(N * H);
  s->logits = arena.floats(N * N);
  for (PlannerInt8Block& b : s->blocks) {
    const std::size_t rows = std::size_t(b.rows);
    b.msgs = s16(rows * M);
    b.gi = s16(rows * 3 * H);
    b.gh = s16(rows * 3 * H);
    b.mlp16 = s16(rows * R);
    b.logits16 = s16(rows * N);
    b.split = s32(2 * std::size_t(fixed::kSplitRows) * std::max({3 * H, R, N}));
  }
  return !arena.exhausted();
}

// ---- forward ---------------------------------------------------------------------------------

namespace {

void relu_s16(int16_t* x, std::size_t n) {
  for (std::size_t k = 0; k < n; ++k) x[k] = x[k] > 0 ? x[k] : int16_t(0);
}

int16_t to_s16(float v, float scale) {
  const double q = std::floor(double(v) / double(scale) + 0.5);
  return int16_t(q > 32767.0 ? 32767 : q < -32767.0 ? -32767 : q);
}

}  // namespace

void planner_int8_block(const PlannerInt8& q, const PlannerConfig& c, PlannerInt8Scratch& s, int block,
                        SpinBarrier& barrier, const float* x, int n, float* out_probs, float* out_logits) {
  const int N = c.N, X = c.input_dim(), M = c.M, H = c.H, R = c.R, L = c.gru_layers;
  PlannerInt8Block& bk = s.blocks[std::size_t(block)];
  const int i0 = bk.i0;
  // the block's valid rows (none when it holds padding nodes only: it still waits each step)
  const int B = std::max(0, std::min(bk.rows, n - i0));
  const std::size_t x0 = std::size_t(i0) * X, m0 = std::size_t(i0) * M, h0 = std::size_t(i0) * H;
  const std::size_t r0 = std::size_t(i0) * R;

  // x to int16, and its part of the pair split once per pass (x does not change across steps);
  // only valid nodes are computed: padding nodes never reach a valid one
  const float s_x = q.act[int(PlannerAct::Input)];
  for (std::size_t k = 0; k < std::size_t(B) * X; ++k) s.x16[x0 + k] = to_s16(x[x0 + k], s_x);
  for (int qd = 0; qd < 4 && B > 0; ++qd) {
    bool first = true;
    for (const PairSegmentLayer& seg : q.pair[qd]) {
      if (seg.node_state) continue;
      fixed::linear_s32_wide(q.path, seg.layer.view(), s.x16 + x0 + seg.x_col, B, X, s.xpart[qd] + m0, M, !first);
      first = false;
    }
  }

  for (int step = 0; step < c.steps; ++step) {
    int32_t* const* proj = s.proj[step % 2];
    // eq. (1), pair split: Wa n_i + b and Wb n_j with n = [x, r] for the block's rows; r^(0) = 0
    for (int qd = 0; qd < 4 && B > 0; ++qd) {
      std::memcpy(proj[qd] + m0, s.xpart[qd] + m0, sizeof(int32_t) * std::size_t(B) * M);
      if (step == 0) continue;
      for (const PairSegmentLayer& seg : q.pair[qd]) {
        if (seg.node_state) fixed::linear_s32_wide(q.path, seg.layer.view(), s.r16 + r0, B, R, proj[qd] + m0, M, true);
      }
    }
    barrier.wait();  // every row's projections of this step are written
    if (B == 0) continue;
    // eq. (2)-(3): the stacked GRU of every node i of the block over j = 0..n-1, one neighbour at
    // a time: the messages m_ij = value * sigma(gate) of the block's i for this j, each layer's
    // input projection and its recurrence, the layer's new state the next layer's input. (Layer l
    // at j needs layer l at j - 1 and layer l - 1 at j only, so this order gives every value of
    // the layer-by-layer one; the state holds one neighbour's messages and projections, not all
    // n^2.)
    for (int l = 0; l < L; ++l) {
      if (!c.carry_hidden || step == 0) std::memset(s.h[l] + h0, 0, sizeof(int16_t) * std::size_t(B) * H);
    }
    for (int j = 0; j < n; ++j) {
      fixed::gated_pair_messages_s16(q.path, proj[0] + m0, proj[2] + std::size_t(j) * M, proj[1] + m0,
                                     proj[3] + std::size_t(j) * M, B, 1, M, q.message, bk.msgs);
      const int16_t* in = bk.msgs;
      for (int l = 0; l < L; ++l) {
        int16_t* h = s.h[l] + h0;
        fixed::linear_q12_s16_split(q.path, q.gru_ih[l].view(), in, B, l == 0 ? M : H, bk.gi, 3 * H, bk.split);
        fixed::linear_q12_s16(q.path, q.gru_hh[l].view(), h, B, H, bk.gh, 3 * H);
        fixed::gru_gates_q15(q.path, bk.gi, bk.gh, h, h, B, H);
        in = h;
      }
    }

    // r_i = ReLU(W_b ReLU(W_a h + b_a) + b_b) on the last layer's state
    fixed::linear_q12_s16_split(q.path, q.mlp0.view(), s.h[L - 1] + h0, B, H, bk.mlp16, R, bk.split);
    relu_s16(bk.mlp16, std::size_t(B) * R);
    fixed::linear_q12_s16_split(q.path, q.mlp2.view(), bk.mlp16, B, R, s.r16 + r0, R, bk.split);
    relu_s16(s.r16 + r0, std::size_t(B) * R);
  }
  if (B == 0) return;

  // eq. (5): the logits in int16, then the float tail: A_i = softmax over the valid nodes
  fixed::linear_q12_s16_split(q.path, q.head.view(), s.r16 + r0, B, R, bk.logits16, N, bk.split);
  const float s_logit = q.act[int(PlannerAct::Logits)];
  float* logits = s.logits + std::size_t(i0) * N;
  for (int i = 0; i < B; ++i) {
    for (int j = 0; j < n; ++j) logits[std::size_t(i) * N + j] = s_logit * float(bk.logits16[std::size_t(i) * N + j]);
  }
  if (c.symbolic_inputs) planner_symbolic_votes(c, q.head_symbolic.data(), x + x0, X, B, n, logits, N);
  if (out_logits != nullptr) {
    for (int i = 0; i < B; ++i)
      std::memcpy(out_logits + std::size_t(i0 + i) * n, logits + std::size_t(i) * N, sizeof(float) * n);
  }
  softmax_rows({logits, B, N}, n);
  for (int i = 0; i < B; ++i) {
    std::memcpy(out_probs + std::size_t(i0 + i) * n, logits + std::size_t(i) * N, sizeof(float) * n);
  }
}

}  // namespace tp
