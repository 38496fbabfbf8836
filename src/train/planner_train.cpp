#include "train/planner_train.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "topoplan/models/model_init.h"

namespace tp::train {
namespace {

std::size_t round16(std::size_t x) { return (x + 15) & ~std::size_t(15); }

}  // namespace

int planner_input_dim(const PlannerConfig& c) {
  return (c.use_visual ? c.K : 0) + (c.input_probabilities ? c.N : 0) + (c.input_adjacency ? c.N : 0) +
         1 + c.N + c.N;
}

std::vector<ParamTensor> planner_tensors(const PlannerConfig& c, std::size_t* total) {
  const int F = planner_input_dim(c) + c.R;
  std::vector<ParamTensor> t;
  auto add = [&](const std::string& name, std::vector<int64_t> shape, InitKind init) {
    ParamTensor p;
    p.name = name;
    p.shape = std::move(shape);
    p.init = init;
    t.push_back(p);
  };
  add("msg_w1.weight", {c.M, 2 * F}, InitKind::Linear);
  add("msg_w1.bias", {c.M}, InitKind::Bias);
  add("msg_w2.weight", {c.M, 2 * F}, InitKind::Linear);
  add("msg_w2.bias", {c.M}, InitKind::Bias);
  if (c.aggregation == Aggregation::Gru) {
    for (int l = 0; l < c.gru_layers; ++l) {
      const std::string s = std::to_string(l);
      add("gru.weight_ih_l" + s, {3 * c.H, l == 0 ? c.M : c.H}, InitKind::GruInput);
      add("gru.weight_hh_l" + s, {3 * c.H, c.H}, InitKind::GruHidden);
      add("gru.bias_ih_l" + s, {3 * c.H}, InitKind::GruBias);
      add("gru.bias_hh_l" + s, {3 * c.H}, InitKind::GruBias);
    }
  }
  add("mlp.0.weight", {c.R, c.H}, InitKind::Linear);
  add("mlp.0.bias", {c.R}, InitKind::Bias);
  add("mlp.2.weight", {c.R, c.R}, InitKind::Linear);
  add("mlp.2.bias", {c.R}, InitKind::Bias);
  add("head.weight", {c.N, c.R}, InitKind::Linear);
  add("head.bias", {c.N}, InitKind::Bias);
  std::size_t off = 0;
  for (auto& p : t) {
    p.offset = off;
    off += round16(p.numel());
  }
  if (total) *total = off;
  return t;
}

PlannerParams::PlannerParams(const PlannerConfig& config) : config_(config) {
  std::size_t total = 0;
  tensors_ = planner_tensors(config, &total);
  values_.assign(total, 0.f);
}

const ParamTensor* PlannerParams::find(const std::string& name) const {
  for (auto& t : tensors_)
    if (t.name == name) return &t;
  return nullptr;
}

void PlannerParams::init(uint64_t seed) {
  // the models' initialiser, in spec order from one stream: equal to `topoplan init --seed`
  Rng rng(seed);
  std::fill(values_.begin(), values_.end(), 0.f);
  std::vector<float> buf;
  for (const ParamTensor& t : tensors_) {
    TensorSpec spec;
    spec.name = t.name;
    spec.shape = t.shape;
    spec.init = t.init;
    init_tensor(spec, rng, &buf);
    std::copy(buf.begin(), buf.end(), values_.begin() + std::ptrdiff_t(t.offset));
  }
}

PlannerWeights PlannerParams::views(const float* base) const {
  if (!base) base = values_.data();
  return PlannerWeights::from_tensors(config_, [&](const char* name) {
    const ParamTensor* t = find(name);
    return t ? MatView{base + t->offset, t->rows(), t->cols()} : MatView{};
  });
}

Var planner_forward(Tape& tape, const PlannerConfig& c, const std::vector<ParamTensor>& tensors,
                    const float* params, float* grad, const PlannerInput& in) {
  const int n = in.num_nodes, N = c.N;
  const int xdim = planner_input_dim(c), F = xdim + c.R;
  std::size_t k = 0;
  auto next = [&]() {
    const ParamTensor& t = tensors[k++];
    return tape.param(const_cast<float*>(params) + t.offset, grad ? grad + t.offset : nullptr, t.rows(),
                      t.cols());
  };
  // parameters in planner_tensors() order
  Var w1 = next(), b1 = next(), w2 = next(), b2 = next();
  Var gw[4][4];
  if (c.aggregation == Aggregation::Gru)
    for (int l = 0; l < c.gru_layers; ++l)
      for (int q = 0; q < 4; ++q) gw[l][q] = next();
  Var m0 = next(), m0b = next(), m2 = next(), m2b = next(), hw = next(), hb = next();

  // x_i = [v, e, a, t, d / max d, s]: a constant block built once
  Var X = tape.zeros(n, xdim);
  {
    const TensorRef xr = tape.ref(X);
    float dmax = 0.f;
    for (int i = 0; i < n * n; ++i) dmax = std::max(dmax, in.distances[i]);
    const float dscale = dmax > 0.f ? 1.f / dmax : 0.f;
    for (int i = 0; i < n; ++i) {
      float* row = xr.row(i);
      int o = 0;
      if (c.use_visual) {
        if (in.features) std::memcpy(row, in.features + std::size_t(i) * c.K, sizeof(float) * c.K);
        o += c.K;
      }
      if (c.input_probabilities) {
        if (in.probabilities) std::memcpy(row + o, in.probabilities + std::size_t(i) * n, sizeof(float) * n);
        o += N;
      }
      if (c.input_adjacency) {
        if (in.adjacency) std::memcpy(row + o, in.adjacency + std::size_t(i) * n, sizeof(float) * n);
        o += N;
      }
      row[o++] = i == in.target ? 1.f : 0.f;
      for (int j = 0; j < n; ++j) row[o + j] = in.distances[std::size_t(i) * n + j] * dscale;
      o += N;
      row[o + i] = 1.f;
    }
  }
  // pair split of eq. (1): W [n_i, n_j] = Wa n_i + Wb n_j
  Var w1a = tape.slice_cols(w1, 0, F), w1b = tape.slice_cols(w1, F, 2 * F);
  Var w2a = tape.slice_cols(w2, 0, F), w2b = tape.slice_cols(w2, F, 2 * F);
  Var r = tape.zeros(n, c.R);
  Var h[4];
  for (int l = 0; l < c.gru_layers && l < 4; ++l) h[l] = tape.zeros(n, c.H);
  for (int s = 0; s < c.steps; ++s) {
    Var nodes = tape.concat_cols(X, r);
    Var s1 = tape.linear(nodes, w1a, b1), d1 = tape.linear(nodes, w1b);
    Var s2 = tape.linear(nodes, w2a, b2), d2 = tape.linear(nodes, w2b);
    Var msg = tape.gated_pair(s1, d1, s2, d2);  // row j*n + i = m_ij
    Var hn;
    if (c.aggregation == Aggregation::Gru) {
      // eqs. (2)-(3): node i's GRU reads m_i0 .. m_i(n-1) in index order, stacked layers
      Var seq = msg;
      for (int l = 0; l < c.gru_layers; ++l) {
        Var h0 = c.carry_hidden ? h[l] : tape.zeros(n, c.H);
        Var y = tape.gru(seq, h0, n, gw[l][0], gw[l][1], gw[l][2], gw[l][3]);
        h[l] = tape.slice_rows(y, (n - 1) * n, n * n);
        seq = y;
      }
      hn = h[c.gru_layers - 1];
    } else {
      hn = tape.sum_steps(msg, n, c.aggregation == Aggregation::Mean ? 1.f / float(n) : 1.f);
    }
    // eq. (4): r' = MLP(h)
    r = tape.relu(tape.linear(tape.relu(tape.linear(hn, m0, m0b)), m2, m2b));
  }
  return tape.linear(r, hw, hb);  // eq. (5) before the softmax over valid nodes
}

Var planner_loss(Tape& tape, Var logits, const PlannerExample& ex, float norm) {
  return tape.softmax_xent(logits, ex.input.num_nodes, ex.labels, ex.weights, norm);
}

}  // namespace tp::train
