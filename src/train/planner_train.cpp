#include "train/planner_train.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace tp::train {

std::vector<ParamTensor> planner_tensors(const PlannerConfig& c, std::size_t* total) {
  return param_layout(c.spec(), total);
}

PlannerWeights planner_views(const PlannerConfig& c, const std::vector<ParamTensor>& tensors, const float* base) {
  return PlannerWeights::from_tensors(c, [&](const char* name) {
    for (const ParamTensor& t : tensors) {
      if (t.name == name) return MatView{base + t.offset, t.rows(), t.cols()};
    }
    return MatView{};
  });
}

PlannerParams::PlannerParams(const PlannerConfig& config) : ModelParams(config.spec()), config_(config) {}

PlannerWeights PlannerParams::views(const float* base) const {
  return planner_views(config_, tensors(), base ? base : values().data());
}

Var planner_forward(Tape& tape, const PlannerConfig& c, const std::vector<ParamTensor>& tensors,
                    const float* params, float* grad, const PlannerInput& given) {
  const int n = given.num_nodes;
  const int xdim = c.input_dim(), F = c.node_dim();
  // one tape parameter per tensor; each found through the runtime's view of it (by address)
  std::vector<Var> vars;
  vars.reserve(tensors.size());
  for (const ParamTensor& t : tensors) {
    vars.push_back(tape.param(const_cast<float*>(params) + t.offset, grad ? grad + t.offset : nullptr, t.rows(),
                              t.cols()));
  }
  auto var = [&](const float* view) {
    for (std::size_t k = 0; k < tensors.size(); ++k) {
      if (params + tensors[k].offset == view) return vars[k];
    }
    return Var{};
  };
  const PlannerWeights w = planner_views(c, tensors, params);
  // edge_calibration: E' as the runtime computes it, a constant of the tape (its weights are
  // fitted before training and frozen: train/edge_calibration_fit.h)
  std::vector<float> calibrated(c.edge_calibration ? std::size_t(given.num_nodes) * given.num_nodes : 0);
  const PlannerInput in = planner_model_input(c, w.edge_calibration, given, calibrated.data());
  Var w1 = var(w.msg_w1.data), b1 = var(w.msg_b1), w2 = var(w.msg_w2.data), b2 = var(w.msg_b2);
  Var u1 = c.pair_inputs ? var(w.msg_u1.data) : Var{}, u2 = c.pair_inputs ? var(w.msg_u2.data) : Var{};
  Var gw[kPlannerMaxGruLayers][4];
  if (c.aggregation == Aggregation::Gru) {
    for (int l = 0; l < c.gru_layers; ++l) {
      const GruLayerWeights& g = w.gru[l];
      gw[l][0] = var(g.weight_ih.data);
      gw[l][1] = var(g.weight_hh.data);
      gw[l][2] = var(g.bias_ih);
      gw[l][3] = var(g.bias_hh);
    }
  }
  Var m0 = var(w.mlp0.data), m0b = var(w.mlp0_b), m2 = var(w.mlp2.data), m2b = var(w.mlp2_b);
  Var hw = var(w.head.data), hb = var(w.head_b);

  // x_i = [v, e, a, t, d / max d, s, s^sym]: a constant block, built as the runtime builds it
  Var X = tape.zeros(n, xdim);
  const TensorRef xr = tape.ref(X);
  std::vector<std::uint64_t> symbolic((planner_symbolic_scratch_bytes(c) + 7) / 8);
  planner_node_inputs(c, in, xr.row(0), xr.ld, symbolic.empty() ? nullptr : symbolic.data());
  // pair split of eq. (1): W [n_i, n_j] = Wa n_i + Wb n_j
  Var w1a = tape.slice_cols(w1, 0, F), w1b = tape.slice_cols(w1, F, 2 * F);
  Var w2a = tape.slice_cols(w2, 0, F), w2b = tape.slice_cols(w2, F, 2 * F);
  // pair_inputs: U p_ij per pair (row j*n + i, as the messages), constant across the steps
  Var pair1, pair2;
  if (c.pair_inputs) {
    Var P = tape.zeros(n * n, c.pair_dim());
    const TensorRef pr = tape.ref(P);
    planner_pair_inputs(c, in, pr.row(0), n);
    pair1 = tape.linear(P, u1);
    pair2 = tape.linear(P, u2);
  }
  Var r = tape.zeros(n, c.R);
  Var h[kPlannerMaxGruLayers];
  for (int l = 0; l < c.gru_layers; ++l) h[l] = tape.zeros(n, c.H);
  for (int s = 0; s < c.steps; ++s) {
    Var nodes = tape.concat_cols(X, r);
    Var s1 = tape.linear(nodes, w1a, b1), d1 = tape.linear(nodes, w1b);
    Var s2 = tape.linear(nodes, w2a, b2), d2 = tape.linear(nodes, w2b);
    Var msg = tape.gated_pair(s1, d1, s2, d2, pair1, pair2);  // row j*n + i = m_ij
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
  Var logits = tape.linear(r, hw, hb);  // eq. (5) before the softmax over valid nodes
  if (c.symbolic_inputs) {
    // + g sum_k beta_k hop_k(i)_j: Z row i * N + j holds hop_k(i)_j over k, read from x's block
    int col = 0, width = 0;
    c.input_block(PlannerConfig::InputBlock::Symbolic, &col, &width);
    const int N = c.N, S = kPlannerSymbolicMethods;
    Var Z = tape.zeros(n * N, S);
    const TensorRef zr = tape.ref(Z);
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < S; ++k)
        for (int j = 0; j < N; ++j) zr.row(i * N + j)[k] = xr.row(i)[col + S + k * N + j];
    Var votes = tape.reshape(tape.linear(Z, var(w.head_symbolic)), n, N);
    logits = tape.add(logits, tape.scale(votes, kPlannerSymbolicVoteGain));
  }
  return logits;
}

Var planner_loss(Tape& tape, Var logits, const PlannerExample& ex, float norm) {
  if (ex.target_dist) return tape.softmax_xent_soft(logits, ex.input.num_nodes, ex.target_dist, ex.weights, norm);
  return tape.softmax_xent(logits, ex.input.num_nodes, ex.labels, ex.weights, norm);
}

void detour_targets(const GraphTruth& t, int target, float temperature, float* out) {
  const int n = t.n;
  std::fill(out, out + std::size_t(n) * n, 0.f);
  const float* cost = t.cost.data() + std::size_t(target) * n;
  const int* next = t.next.data() + std::size_t(target) * n;
  const int* hops = t.hops.data() + std::size_t(target) * n;
  for (int i = 0; i < n; ++i) {
    if (hops[i] < 1 || next[i] < 0 || next[i] >= n) continue;
    float* q = out + std::size_t(i) * n;
    const double ci = cost[i], scale = 1.0 / (double(temperature) * std::max(ci, 1e-6));
    // the detours, shifted so that the smallest (the true next hop's, 0 up to rounding) is 0
    auto detour = [&](int v) { return double(t.dist[std::size_t(i) * n + v]) + double(cost[v]) - ci; };
    auto progress = [&](int v) {
      return v == next[i] || (v != i && t.adj[std::size_t(i) * n + v] > 0.f && hops[v] >= 0 && cost[v] < ci);
    };
    double lowest = detour(next[i]);
    for (int v = 0; v < n; ++v)
      if (progress(v)) lowest = std::min(lowest, detour(v));
    double sum = 0.0;
    for (int v = 0; v < n; ++v)
      if (progress(v)) sum += (q[v] = float(std::exp(-(detour(v) - lowest) * scale)));
    for (int v = 0; v < n; ++v) q[v] = float(q[v] / sum);
  }
}

}  // namespace tp::train
