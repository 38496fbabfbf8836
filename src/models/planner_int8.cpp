// The int8 planner (topoplan/models/planner_quant.h): the quantized file's spec, the tables
// derived from it at load, and the integer forward pass.
#include "models/planner_int8.h"

#include <cinttypes>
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

bool planner_act_is_int16(PlannerAct act) { return act == PlannerAct::PairGate || act == PlannerAct::Logits; }

int64_t planner_quant_scheme(const WeightFile& file) {
  int64_t v = 0;
  return file.hparam(kPlannerQuantKey, &v) ? v : 0;
}

ModelSpec planner_int8_spec(const PlannerConfig& config) {
  ModelSpec spec = config.spec();
  for (TensorSpec& t : spec.tensors) {
    // the weight matrices become i8 per-channel; biases stay f32
    if (t.init == InitKind::Linear || t.init == InitKind::GruInput || t.init == InitKind::GruHidden) {
      t.dtype = DType::I8;
      t.per_channel = true;
    }
  }
  spec.tensors.push_back({kPlannerActScaleTensor, {kPlannerActCount}, InitKind::Bias, DType::F32, false});
  spec.tensors.push_back({kPlannerActZeroTensor, {kPlannerActCount}, InitKind::Bias, DType::I32, false});
  spec.hparams.push_back({kPlannerQuantKey, kPlannerQuantScheme});
  return spec;
}

namespace {

constexpr double kState8Scale = 1.0 / 128.0;  // the GRU state rounded to int8 (q15_to_s8)
constexpr double kQ12 = 4096.0;               // accumulators to Q3.12 units
constexpr double kMaxBias = 1073741824.0;     // 2^30: linear_accumulator's exactness bound

// Columns [col0, col0 + cols) of the i8 per-channel matrix `w` as one layer: the accumulator of
// output o has scale in_scale * s_w[o] and is requantized by in_scale * s_w[o] * out_factor;
// the f32 bias (nullable) is rounded to that scale.
Status make_layer(const TensorInfo& w, int col0, int cols, const TensorInfo* bias, double in_scale, double out_factor,
                  QuantLayer* out, ErrorDetail* detail) {
  const int rows = int(w.shape[0]), width = int(w.shape[1]);
  const int8_t* q = static_cast<const int8_t*>(w.data);
  out->out = rows;
  out->in = cols;
  out->weight.resize(std::size_t(rows) * cols);
  out->requant.resize(std::size_t(rows));
  out->bias.assign(bias != nullptr ? std::size_t(rows) : 0, 0);
  for (int o = 0; o < rows; ++o) {
    std::memcpy(out->weight.data() + std::size_t(o) * cols, q + std::size_t(o) * width + col0, std::size_t(cols));
    const double acc_scale = in_scale * double(w.quant.scale[o]);
    fixed::Requant r;
    if (!fixed::make_requant(acc_scale * out_factor, &r) || !fixed::requant_valid(r)) {
      return fail(detail, TP_ERR_BAD_QUANTIZATION,
                  "tensor %s, channel %d: requantization multiplier %g is outside [2^-32, 2^15)", w.name.c_str(), o,
                  acc_scale * out_factor);
    }
    out->requant[std::size_t(o)] = r;
    if (bias != nullptr) {
      const double b = double(bias->f32()[o]) / acc_scale;
      if (!std::isfinite(b) || std::fabs(b) > kMaxBias) {
        return fail(detail, TP_ERR_BAD_QUANTIZATION, "tensor %s, channel %d: the bias does not fit the int32 accumulator",
                    bias->name.c_str(), o);
      }
      out->bias[std::size_t(o)] = int32_t(std::lround(b));
    }
  }
  return TP_OK;
}

}  // namespace

Status PlannerInt8::from_file(const PlannerConfig& c, const WeightFile& file, std::shared_ptr<const PlannerInt8>* out,
                              ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output tables");
  if (c.aggregation != Aggregation::Gru) {
    return fail(detail, TP_ERR_UNSUPPORTED, "the int8 planner implements GRU aggregation only");
  }
  TP_RETURN_IF_ERROR(validate_tensors(planner_int8_spec(c), file, detail));
  std::shared_ptr<PlannerInt8> q = std::make_shared<PlannerInt8>();

  // the activations: positive finite scales, zero points inside their integer type (0 for int16)
  const float* scale = file.find(kPlannerActScaleTensor)->f32();
  const int32_t* zero = static_cast<const int32_t*>(file.find(kPlannerActZeroTensor)->data);
  for (int a = 0; a < kPlannerActCount; ++a) {
    const PlannerAct act = PlannerAct(a);
    if (!(std::isfinite(scale[a]) && scale[a] > 0.0f)) {
      return fail(detail, TP_ERR_BAD_QUANTIZATION, "activation %s: scale %g is not a positive finite number",
                  planner_act_name(act), double(scale[a]));
    }
    const bool wide = planner_act_is_int16(act);
    if (wide ? zero[a] != 0 : (zero[a] < -128 || zero[a] > 127)) {
      return fail(detail, TP_ERR_BAD_QUANTIZATION, "activation %s: zero point %d is outside %s", planner_act_name(act),
                  int(zero[a]), wide ? "{0} (int16 activations are symmetric)" : "[-128, 127]");
    }
    q->act[a] = {scale[a], zero[a]};
  }
  const double s_x = q->act[int(PlannerAct::Input)].scale, s_gate = q->act[int(PlannerAct::PairGate)].scale;
  const double s_msg = q->act[int(PlannerAct::Message)].scale, s_mlp = q->act[int(PlannerAct::Mlp0)].scale;
  const double s_node = q->act[int(PlannerAct::Node)].scale, s_logit = q->act[int(PlannerAct::Logits)].scale;

  // eq. (1), pair split: W1 to the gate value's scale, W2 to Q3.12; x-parts carry the biases
  const int X = c.input_dim(), F = c.node_dim(), R = c.R;
  const TensorInfo* w[2] = {file.find("msg_w1.weight"), file.find("msg_w2.weight")};
  const TensorInfo* b[2] = {file.find("msg_w1.bias"), file.find("msg_w2.bias")};
  const double factor[2] = {1.0 / s_gate, kQ12};
  for (int side = 0; side < 2; ++side) {      // 0: n_i (src), 1: n_j (dst)
    for (int which = 0; which < 2; ++which) {  // W1, W2
      const int qd = side * 2 + which, col = side * F;
      TP_RETURN_IF_ERROR(make_layer(*w[which], col, X, side == 0 ? b[which] : nullptr, s_x, factor[which],
                                    &q->pair[qd][0], detail));
      TP_RETURN_IF_ERROR(make_layer(*w[which], col + X, R, nullptr, s_node, factor[which], &q->pair[qd][1], detail));
    }
  }
  if (!fixed::make_requant(s_gate / (32768.0 * s_msg), &q->message) || !fixed::requant_valid(q->message)) {
    return fail(detail, TP_ERR_BAD_QUANTIZATION, "the message requantization %g is outside [2^-32, 2^15)",
                s_gate / (32768.0 * s_msg));
  }
  // eq. (2)-(3): gates in Q3.12; layer 0 reads the messages, the others the int8 state
  for (int l = 0; l < c.gru_layers; ++l) {
    const std::string sfx = "_l" + std::to_string(l);
    TP_RETURN_IF_ERROR(make_layer(*file.find(("gru.weight_ih" + sfx).c_str()), 0, l == 0 ? c.M : c.H,
                                  file.find(("gru.bias_ih" + sfx).c_str()), l == 0 ? s_msg : kState8Scale, kQ12,
                                  &q->gru_ih[l], detail));
    TP_RETURN_IF_ERROR(make_layer(*file.find(("gru.weight_hh" + sfx).c_str()), 0, c.H,
                                  file.find(("gru.bias_hh" + sfx).c_str()), kState8Scale, kQ12, &q->gru_hh[l], detail));
  }
  TP_RETURN_IF_ERROR(make_layer(*file.find("mlp.0.weight"), 0, c.H, file.find("mlp.0.bias"), kState8Scale, 1.0 / s_mlp,
                                &q->mlp0, detail));
  TP_RETURN_IF_ERROR(make_layer(*file.find("mlp.2.weight"), 0, c.R, file.find("mlp.2.bias"), s_mlp, 1.0 / s_node,
                                &q->mlp2, detail));
  TP_RETURN_IF_ERROR(make_layer(*file.find("head.weight"), 0, c.R, file.find("head.bias"), s_node, 1.0 / s_logit,
                                &q->head, detail));
  *out = std::move(q);
  return TP_OK;
}

// ---- state -----------------------------------------------------------------------------------

bool carve_int8(const PlannerConfig& c, Arena& arena, PlannerInt8Scratch* s) {
  const std::size_t N = std::size_t(c.N), X = std::size_t(c.input_dim()), M = std::size_t(c.M);
  const std::size_t H = std::size_t(c.H), R = std::size_t(c.R);
  auto s8 = [&](std::size_t n) { return static_cast<int8_t*>(arena.allocate(n)); };
  auto s16 = [&](std::size_t n) { return static_cast<int16_t*>(arena.allocate(n * 2)); };
  auto s32 = [&](std::size_t n) { return static_cast<int32_t*>(arena.allocate(n * 4)); };
  s->x8 = s8(N * X);
  for (auto& p : s->xpart) p = s32(N * M);
  for (auto& p : s->proj) p = s32(N * M);
  s->r8 = s8(N * R);
  s->msgs = s8(N * N * M);
  s->gi = s16(N * N * 3 * H);
  s->gh = s16(N * 3 * H);
  for (int l = 0; l < c.gru_layers; ++l) s->h[l] = s16(N * H);
  s->h8 = s8(N * H);
  s->y8 = s8(N * N * H);
  s->mlp8 = s8(N * R);
  s->logits16 = s16(N * N);
  s->logits = arena.floats(N * N);
  return !arena.exhausted();
}

// ---- forward ---------------------------------------------------------------------------------

namespace {

// y[r, o] (+)= requantize(accumulator), kept as int32 (saturating): the pair parts, which are
// summed before they are clamped
void linear_s32(const QuantLayer& layer, const int8_t* x, int rows, int ldx, int32_t x_zero, int32_t* y, int ldy,
                bool accumulate) {
  const fixed::QuantLinear v = layer.view();
  for (int r = 0; r < rows; ++r) {
    for (int o = 0; o < layer.out; ++o) {
      const int32_t t = fixed::requantize(fixed::linear_accumulator(v, x + int64_t(r) * ldx, x_zero, o), v.requant[o]);
      int32_t& out = y[int64_t(r) * ldy + o];
      out = accumulate ? fixed::saturate_int32(int64_t(out) + t) : t;
    }
  }
}

fixed::QuantOutput relu_format(const ActFormat& a) { return {a.zero_point, a.zero_point, 127}; }

}  // namespace

void planner_int8_forward(const PlannerInt8& q, const PlannerConfig& c, PlannerInt8Scratch& s, const float* x, int n,
                          float* out_probs, float* out_logits) {
  const int N = c.N, X = c.input_dim(), M = c.M, H = c.H, R = c.R, L = c.gru_layers;
  const ActFormat& ax = q.act[int(PlannerAct::Input)];
  const ActFormat& am = q.act[int(PlannerAct::Message)];
  const ActFormat& amlp = q.act[int(PlannerAct::Mlp0)];
  const ActFormat& ar = q.act[int(PlannerAct::Node)];
  const fixed::QuantOutput message_format{am.zero_point, -128, 127};
  const std::size_t nn = std::size_t(n) * n;

  // x to int8, and its part of the pair split once per pass (x does not change across steps);
  // only the n valid nodes are computed: padding nodes never reach a valid one
  for (std::size_t k = 0; k < std::size_t(n) * X; ++k) s.x8[k] = fixed::quantize_int8(x[k], ax.scale, ax.zero_point);
  for (int qd = 0; qd < 4; ++qd) linear_s32(q.pair[qd][0], s.x8, n, X, ax.zero_point, s.xpart[qd], M, false);

  for (int step = 0; step < c.steps; ++step) {
    // eq. (1), pair split: Wa n_i + b and Wb n_j with n = [x, r]; r^(0) = 0
    for (int qd = 0; qd < 4; ++qd) {
      std::memcpy(s.proj[qd], s.xpart[qd], sizeof(int32_t) * std::size_t(n) * M);
      if (step > 0) linear_s32(q.pair[qd][1], s.r8, n, R, ar.zero_point, s.proj[qd], M, true);
    }
    // m_ij = value * sigma(gate) for every valid pair, j-major
    fixed::gated_pair_messages_s8_ref(s.proj[0], s.proj[2], s.proj[1], s.proj[3], n, n, M, q.message, message_format,
                                      s.msgs);

    // eq. (2)-(3): the stacked GRU of every node i over j = 0..n-1; the input projection of all
    // pairs at once, then the recurrence one neighbour at a time
    const int8_t* in = s.msgs;
    int32_t in_zero = am.zero_point;
    int in_width = M;
    for (int l = 0; l < L; ++l) {
      fixed::linear_q12(q.path, q.gru_ih[l].view(), in, int(nn), in_width, in_zero, s.gi, 3 * H);
      int16_t* h = s.h[l];
      if (!c.carry_hidden || step == 0) std::memset(h, 0, sizeof(int16_t) * std::size_t(n) * H);
      const bool top = l == L - 1;
      for (int j = 0; j < n; ++j) {
        fixed::q15_to_s8(h, s.h8, int64_t(n) * H);
        fixed::linear_q12(q.path, q.gru_hh[l].view(), s.h8, n, H, 0, s.gh, 3 * H);
        fixed::gru_gates_q15_ref(s.gi + std::size_t(j) * n * 3 * H, s.gh, h, h, n, H);
        if (!top) fixed::q15_to_s8(h, s.y8 + std::size_t(j) * n * H, int64_t(n) * H);
      }
      in = s.y8;
      in_zero = 0;
      in_width = H;
    }

    // r_i = ReLU(W_b ReLU(W_a h + b_a) + b_b) on the last layer's state
    fixed::q15_to_s8(s.h[L - 1], s.h8, int64_t(n) * H);
    fixed::linear_s8(q.path, q.mlp0.view(), s.h8, n, H, 0, relu_format(amlp), s.mlp8, R);
    fixed::linear_s8(q.path, q.mlp2.view(), s.mlp8, n, R, amlp.zero_point, relu_format(ar), s.r8, R);
  }

  // eq. (5): the logits in int16, then the float tail: A_i = softmax over the valid nodes
  fixed::linear_q12(q.path, q.head.view(), s.r8, n, R, ar.zero_point, s.logits16, N);
  const float s_logit = q.act[int(PlannerAct::Logits)].scale;
  for (int i = 0; i < n; ++i) {
    float* row = s.logits + std::size_t(i) * N;
    for (int j = 0; j < n; ++j) row[j] = s_logit * float(s.logits16[std::size_t(i) * N + j]);
    if (out_logits != nullptr) std::memcpy(out_logits + std::size_t(i) * n, row, sizeof(float) * n);
  }
  softmax_rows({s.logits, n, N}, n);
  for (int i = 0; i < n; ++i) {
    std::memcpy(out_probs + std::size_t(i) * n, s.logits + std::size_t(i) * N, sizeof(float) * n);
  }
}

}  // namespace tp
