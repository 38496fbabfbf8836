// The planner on the tape: full gradient against finite differences (padded graph, n < N),
// parameter layout, and the views the runtime reads.
#include "train/planner_train.h"

#include <cmath>
#include <cstring>
#include <utility>

#include <gtest/gtest.h>

#include "train_test_helpers.h"

namespace tp::train {
namespace {

using testing::tiny_config;

double loss_of(const PlannerConfig& c, PlannerParams& p, float* grad, const PlanGraph& g, int target,
               const std::vector<float>& weights) {
  Tape tape;
  PlannerInput in;
  in.num_nodes = g.graph.n;
  in.probabilities = g.graph.edge_probabilities.data();
  in.adjacency = g.truth.adj.data();
  in.distances = g.dist.data();
  in.target = target;
  Var logits = planner_forward(tape, c, p.tensors(), p.values().data(), grad, in);
  PlannerExample ex;
  ex.input = in;
  ex.labels = g.truth.next.data() + std::size_t(target) * g.graph.n;
  ex.weights = weights.data();
  Var l = planner_loss(tape, logits, ex, 3.f);
  if (grad) tape.backward(l);
  return tape.scalar(l);
}

void check_planner_gradient(PlannerConfig c) {
  PlannerParams p(c);
  p.init(3);
  // perturb so that no parameter sits at a symmetric point
  Rng r(5);
  for (auto& v : p.values()) v += 0.05f * r.uniform(-1.f, 1.f);
  const auto graphs = testing::tiny_graphs(1, 11, 5, 5);  // n = 5 < N = 8: padded
  const PlanGraph& g = graphs[0];
  ASSERT_LT(g.graph.n, c.N);
  std::vector<float> w(std::size_t(c.N), 0.f);
  for (int i = 0; i < g.graph.n; ++i) w[std::size_t(i)] = i == 2 ? 0.f : 1.f + 0.5f * i;
  std::vector<float> grad(p.size(), 0.f);
  loss_of(c, p, grad.data(), g, 2, w);
  // every tensor, a few entries each; eps 2e-3, tolerance 5e-3 + 3e-2 |fd|
  const float eps = 2e-3f;
  int checked = 0;
  for (const ParamTensor& t : p.tensors()) {
    for (std::size_t e = 0; e < t.numel(); e += 1 + t.numel() / 7) {
      float& v = p.values()[t.offset + e];
      const float keep = v;
      v = keep + eps;
      const double up = loss_of(c, p, nullptr, g, 2, w);
      v = keep - eps;
      const double dn = loss_of(c, p, nullptr, g, 2, w);
      v = keep;
      double fd = (up - dn) / (2.0 * eps);
      if (std::fabs(grad[t.offset + e] - fd) > 5e-3 + 3e-2 * std::fabs(fd)) {
        // a ReLU kink inside [v - eps, v + eps] spoils the difference: retry with eps / 8
        const float e2 = eps / 8;
        v = keep + e2;
        const double up2 = loss_of(c, p, nullptr, g, 2, w);
        v = keep - e2;
        const double dn2 = loss_of(c, p, nullptr, g, 2, w);
        v = keep;
        fd = (up2 - dn2) / (2.0 * e2);
      }
      ASSERT_LE(std::fabs(grad[t.offset + e] - fd), 5e-3 + 3e-2 * std::fabs(fd))
          << t.name << "[" << e << "] analytic " << grad[t.offset + e] << " fd " << fd;
      ++checked;
    }
  }
  EXPECT_GT(checked, 50);
}

TEST(PlannerTrain, GradientMatchesFiniteDifferencesGru) { check_planner_gradient(tiny_config()); }

TEST(PlannerTrain, GradientMatchesFiniteDifferencesModDropInputs) {
  PlannerConfig c = tiny_config();
  c.input_adjacency = true;
  c.carry_hidden = false;
  check_planner_gradient(c);
}

TEST(PlannerTrain, GradientMatchesFiniteDifferencesSumAggregation) {
  PlannerConfig c = tiny_config();
  c.aggregation = Aggregation::Mean;
  check_planner_gradient(c);
}

// Two routes from 0 to 3 (via 1: 2.010, via 2: 2.088) and a spur 1 - 4 that leads away.
TEST(PlannerTrain, DetourTargetsWeighEveryTrueHopTowardTheTargetByItsDetour) {
  data::Graph g = data::Graph::zeros(5);
  const float xy[10] = {0, 0, 1, 0.1f, 1, -0.3f, 2, 0, 1, 1.5f};
  std::copy(xy, xy + 10, g.positions.begin());
  g.ground_truth_adjacency.assign(25, 0.f);
  for (auto [i, j] : {std::pair{0, 1}, {1, 3}, {0, 2}, {2, 3}, {1, 4}})
    g.ground_truth_adjacency[i * 5 + j] = g.ground_truth_adjacency[j * 5 + i] = 1.f;
  const GraphTruth t = compute_truth(g);
  auto d = [&](int i, int j) { return std::hypot(double(xy[2 * i] - xy[2 * j]), double(xy[2 * i + 1] - xy[2 * j + 1])); };
  const double c0 = d(0, 1) + d(1, 3), c2 = d(2, 3);
  ASSERT_EQ(t.next[3 * 5 + 0], 1);
  ASSERT_NEAR(t.cost[3 * 5 + 0], c0, 1e-5);
  std::vector<float> q(25, -1.f);
  const float T = 0.1f;
  detour_targets(t, 3, T, q.data());
  // node 0: both first hops; the longer route weighted by exp(-detour / (T c_0))
  const double ratio = std::exp(-(d(0, 2) + c2 - c0) / (T * c0));
  EXPECT_NEAR(q[0 * 5 + 1], 1.0 / (1.0 + ratio), 1e-5);
  EXPECT_NEAR(q[0 * 5 + 2], ratio / (1.0 + ratio), 1e-5);
  EXPECT_EQ(q[0 * 5 + 3], 0.f);  // not an edge
  // node 1: only the target (0 and 4 are farther from it); node 4: only 1
  EXPECT_FLOAT_EQ(q[1 * 5 + 3], 1.f);
  EXPECT_EQ(q[1 * 5 + 0] + q[1 * 5 + 4], 0.f);
  EXPECT_FLOAT_EQ(q[4 * 5 + 1], 1.f);
  // the target's row is zeros; every other row sums to 1
  for (int v = 0; v < 5; ++v) EXPECT_EQ(q[3 * 5 + v], 0.f);
  for (int i : {0, 1, 2, 4}) {
    double sum = 0;
    for (int v = 0; v < 5; ++v) sum += q[std::size_t(i) * 5 + v];
    EXPECT_NEAR(sum, 1.0, 1e-6) << i;
  }
  // a small temperature gives the one-hot next hop, a large one spreads evenly
  detour_targets(t, 3, 1e-4f, q.data());
  EXPECT_FLOAT_EQ(q[0 * 5 + 1], 1.f);
  detour_targets(t, 3, 1e4f, q.data());
  EXPECT_NEAR(q[0 * 5 + 1], 0.5, 1e-4);
  // a node without a path gets zeros: cut 4 off
  g.ground_truth_adjacency[1 * 5 + 4] = g.ground_truth_adjacency[4 * 5 + 1] = 0.f;
  detour_targets(compute_truth(g), 3, T, q.data());
  for (int v = 0; v < 5; ++v) EXPECT_EQ(q[4 * 5 + v], 0.f);
}

TEST(PlannerTrain, TensorNamesAndShapesFollowTheRuntime) {
  PlannerConfig c = tiny_config();
  PlannerParams p(c);
  const int F = c.node_dim();
  EXPECT_EQ(c.input_dim(), 8 + 1 + 8 + 8);
  ASSERT_NE(p.find("msg_w1.weight"), nullptr);
  EXPECT_EQ(p.find("msg_w1.weight")->shape, (std::vector<int64_t>{8, 2 * F}));
  EXPECT_EQ(p.find("gru.weight_ih_l1")->shape, (std::vector<int64_t>{24, 8}));
  EXPECT_EQ(p.find("head.weight")->shape, (std::vector<int64_t>{8, 8}));
  EXPECT_EQ(p.find("gru.weight_hh_l2"), nullptr);
  for (const ParamTensor& t : p.tensors()) EXPECT_EQ(t.offset % 16, 0u) << t.name;
  // views point into the trainer's own buffer
  const PlannerWeights w = p.views();
  EXPECT_EQ(w.msg_w1.data, p.values().data() + p.find("msg_w1.weight")->offset);
  EXPECT_EQ(w.gru[1].weight_hh.rows, 24);
  EXPECT_EQ(w.head_b, p.values().data() + p.find("head.bias")->offset);
}

TEST(PlannerTrain, LayoutIsTheModelSpec) {
  PlannerConfig sum = tiny_config();
  sum.aggregation = Aggregation::Sum;
  PlannerConfig three = tiny_config();
  three.gru_layers = 3;
  three.input_adjacency = true;
  for (const PlannerConfig& c : {tiny_config(), sum, three, PlannerConfig::embedded()}) {
    const ModelSpec spec = c.spec();
    std::size_t total = 0;
    const std::vector<ParamTensor> layout = planner_tensors(c, &total);
    ASSERT_EQ(layout.size(), spec.tensors.size());
    std::size_t end = 0;
    for (std::size_t k = 0; k < layout.size(); ++k) {
      const ParamTensor& t = layout[k];
      EXPECT_EQ(t.name, spec.tensors[k].name);
      EXPECT_EQ(t.shape, spec.tensors[k].shape) << t.name;
      EXPECT_EQ(t.init, spec.tensors[k].init) << t.name;
      EXPECT_EQ(t.offset % 16, 0u) << t.name;
      EXPECT_GE(t.offset, end) << t.name << " overlaps the tensor before it";
      end = t.offset + t.numel();
    }
    EXPECT_LE(end, total);
    EXPECT_EQ(total % 16, 0u);
  }
}

TEST(PlannerTrain, ExportWritesTheHyperParametersTheLoaderReads) {
  PlannerConfig c = tiny_config();
  c.input_adjacency = true;
  c.carry_hidden = false;
  PlannerParams p(c);
  p.init(2);
  const std::vector<uint8_t> bytes = p.serialize_tpw();
  AlignedBuffer buf = allocate_aligned(bytes.size());
  std::memcpy(buf.get(), bytes.data(), bytes.size());
  WeightFile f;
  ASSERT_EQ(WeightFile::from_buffer(buf.get(), bytes.size(), &f, nullptr), TP_OK);
  std::vector<HParamDef> table;  // the table but for the optional keys, off here
  for (const HParamDef& h : hparam_defs<PlannerConfig>())
    if (!h.optional) table.push_back(h);
  ASSERT_EQ(f.hparams().size(), table.size());
  for (std::size_t k = 0; k < table.size(); ++k) EXPECT_EQ(f.hparams()[k].key, table[k].key);
  PlannerConfig back;
  ErrorDetail d;
  ASSERT_EQ(PlannerConfig::from_file(f, &back, &d), TP_OK) << d.text;
  const std::vector<HParam> want = hparam_values(c), got = hparam_values(back);
  for (std::size_t k = 0; k < want.size(); ++k) EXPECT_EQ(got[k].value, want[k].value) << want[k].key;
  // a file of another shape is refused with the loader's own status
  PlannerConfig other = c;
  other.gru_layers = 1;
  PlannerParams q(other);
  EXPECT_EQ(q.load_tpw(f, &d), TP_ERR_UNEXPECTED_TENSOR);
}

TEST(PlannerTrain, InitIsTheAuthorsScheme) {
  PlannerConfig c = tiny_config();
  PlannerParams p(c);
  p.init(9);
  const float* b = p.values().data() + p.find("mlp.0.bias")->offset;
  for (int i = 0; i < c.R; ++i) EXPECT_FLOAT_EQ(b[i], 0.1f);
  const float* gb = p.values().data() + p.find("gru.bias_ih_l0")->offset;
  for (int i = 0; i < 3 * c.H; ++i) EXPECT_EQ(gb[i], 0.f);
  // each hidden gate block is orthogonal: W W^T = I
  const float* whh = p.values().data() + p.find("gru.weight_hh_l0")->offset;
  for (int g = 0; g < 3; ++g)
    for (int i = 0; i < c.H; ++i)
      for (int j = 0; j < c.H; ++j) {
        double s = 0;
        for (int k = 0; k < c.H; ++k) s += double(whh[(g * c.H + i) * c.H + k]) * whh[(g * c.H + j) * c.H + k];
        EXPECT_NEAR(s, i == j ? 1.0 : 0.0, 1e-5);
      }
  // Linear weights with more columns than rows have orthonormal rows
  const ParamTensor* t = p.find("msg_w1.weight");
  const float* w = p.values().data() + t->offset;
  double s = 0;
  for (int k = 0; k < t->cols(); ++k) s += double(w[k]) * w[k];
  EXPECT_NEAR(s, 1.0, 1e-5);
  // different seeds differ, same seed repeats
  PlannerParams q(c), r2(c);
  q.init(9);
  r2.init(10);
  EXPECT_EQ(q.values(), p.values());
  EXPECT_NE(r2.values(), p.values());
}

}  // namespace
}  // namespace tp::train
