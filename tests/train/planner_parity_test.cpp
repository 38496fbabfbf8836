// The trainer's planner against (1) the runtime's PlannerGnn::forward on the same parameter
// memory and (2) the PyTorch golden vectors (tests/data/golden, docs/golden-vectors.md):
// logits within 1e-4 scaled, loss within 1e-4 relative, and every parameter gradient within
// 2e-3 of the tensor's RMS gradient entry (max |g - ref| / rms(ref)), norms within 1e-3.
#include <cmath>
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "models/golden_helpers.h"
#include "topoplan/models/model_init.h"
#include "topoplan/models/planner_gnn.h"
#include "train/planner_train.h"
#include "train_test_helpers.h"

namespace tp::train {
namespace {

double scaled_err(const float* a, const float* b, int n) {
  double e = 0;
  for (int i = 0; i < n; ++i) e = std::max(e, std::fabs(double(a[i]) - b[i]) / std::max(1.0, std::fabs(double(b[i]))));
  return e;
}

void check_runtime_parity(PlannerConfig c, int n, uint64_t seed, int threads = 1) {
  PlannerParams p(c);
  p.init(seed);
  Rng r(seed + 1);
  for (auto& v : p.values()) v += 0.02f * r.uniform(-1.f, 1.f);  // biases off 0.1, GRU biases off 0
  const auto graphs = testing::tiny_graphs(1, seed, n, n);
  const PlanGraph& g = graphs[0];
  std::vector<float> feats(std::size_t(n) * std::max(1, c.K));
  for (auto& v : feats) v = r.uniform(-1.f, 1.f);
  PlannerInput in;
  in.num_nodes = n;
  in.features = c.use_visual ? feats.data() : nullptr;
  in.probabilities = c.input_probabilities ? g.graph.edge_probabilities.data() : nullptr;
  in.adjacency = c.input_adjacency ? g.truth.adj.data() : nullptr;
  in.distances = g.dist.data();
  in.target = n / 2;
  Tape tape;
  Var logits = planner_forward(tape, c, p.tensors(), p.values().data(), nullptr, in);
  PlannerGnn gnn(c, p.views());
  std::unique_ptr<PlannerState> state;
  ExecOptions opt;
  opt.backend = GemmBackend::Eigen;
  opt.threads = threads;
  ErrorDetail d;
  ASSERT_EQ(PlannerState::create(gnn, opt, &state, &d), TP_OK) << d.text;
  std::vector<float> probs(std::size_t(n) * n), rt(std::size_t(n) * n);
  ASSERT_EQ(gnn.forward(in, *state, probs.data(), rt.data(), &d), TP_OK) << d.text;
  const TensorRef L = tape.ref(logits);
  std::vector<float> mine(std::size_t(n) * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) mine[std::size_t(i) * n + j] = L.row(i)[j];
  EXPECT_LE(scaled_err(mine.data(), rt.data(), n * n), 1e-5);
}

TEST(PlannerParity, ForwardEqualsRuntimeGruCarry) {
  PlannerConfig c = testing::tiny_config();
  c.N = 12;
  c.M = 10;
  c.H = 14;
  c.R = 9;
  c.steps = 3;
  check_runtime_parity(c, 9, 3);
}

TEST(PlannerParity, ForwardEqualsRuntimeEmbeddedGtAdjacency) {
  PlannerConfig c = PlannerConfig::embedded();
  c.use_visual = false;
  c.input_probabilities = false;
  c.input_adjacency = true;
  check_runtime_parity(c, 20, 4);
}

TEST(PlannerParity, ForwardEqualsRuntimeVisualNoCarryMean) {
  PlannerConfig c = testing::tiny_config();
  c.use_visual = true;
  c.K = 5;
  c.carry_hidden = false;
  check_runtime_parity(c, 6, 5);
  c.aggregation = Aggregation::Mean;
  check_runtime_parity(c, 6, 6);
}

// the variant beyond the paper: p_ij = [e_ij, a_ij, d_ij] in the messages, on one thread and on
// three (whose node blocks start inside the pair matrix), with a partial graph
TEST(PlannerParity, ForwardEqualsRuntimePairInputs) {
  PlannerConfig c = testing::tiny_config();
  c.pair_inputs = true;
  c.input_adjacency = true;
  ASSERT_EQ(c.pair_dim(), 3);
  check_runtime_parity(c, 7, 8);
  check_runtime_parity(c, 7, 9, 3);
  c.input_probabilities = false;  // the ground-truth model: [a_ij, d_ij]
  ASSERT_EQ(c.pair_dim(), 2);
  check_runtime_parity(c, c.N, 10, 3);
  c.use_visual = true;
  c.K = 5;
  c.aggregation = Aggregation::Sum;
  c.H = c.M;
  check_runtime_parity(c, 6, 11);
}

// the variant beyond the paper: the symbolic planners' block in x, full and partial graphs, on
// one thread and on three, with visual features
TEST(PlannerParity, ForwardEqualsRuntimeSymbolicInputs) {
  PlannerConfig c = testing::tiny_config();
  c.symbolic_inputs = true;
  check_runtime_parity(c, 7, 12);
  check_runtime_parity(c, c.N, 13, 3);
  c.use_visual = true;
  c.K = 5;
  c.input_adjacency = true;  // mod-drop
  check_runtime_parity(c, 6, 14, 2);
}

// the edge calibration: the tape reads E' as the runtime does, in the rows, the symbolic block and
// the pair entries
TEST(PlannerParity, ForwardEqualsRuntimeEdgeCalibration) {
  PlannerConfig c = testing::tiny_config();
  c.edge_calibration = true;
  c.symbolic_inputs = true;
  check_runtime_parity(c, 7, 15);
  c.symbolic_inputs = false;
  c.pair_inputs = true;
  check_runtime_parity(c, c.N, 16, 2);
}

// the pair terms are the only difference from the paper's model: with U1 = U2 = 0 a pair model
// gives the logits of the paper's model with the same other weights, and with its U it does not
TEST(PlannerParity, PairInputsAreTheOnlyDifference) {
  PlannerConfig c = testing::tiny_config();
  c.pair_inputs = true;
  c.input_probabilities = false;
  c.input_adjacency = true;
  PlannerConfig rows_only = c;
  rows_only.pair_inputs = false;
  PlannerParams p(c), q(rows_only);
  p.init(3);
  for (const ParamTensor& t : q.tensors()) {
    const ParamTensor* from = p.find(t.name);
    ASSERT_NE(from, nullptr) << t.name;
    std::copy(p.values().begin() + from->offset, p.values().begin() + from->offset + t.numel(), q.values().begin() + t.offset);
  }
  EXPECT_EQ(q.size() + 2 * std::size_t(c.M) * c.pair_dim(), p.size());
  const auto graphs = testing::tiny_graphs(1, 5, 8, 8);
  const PlanGraph& g = graphs[0];
  auto logits = [&](const PlannerParams& m) {
    PlannerInput in;
    in.num_nodes = g.graph.n;
    in.adjacency = g.truth.adj.data();
    in.distances = g.dist.data();
    in.target = 1;
    Tape tape;
    const TensorRef L = tape.ref(planner_forward(tape, m.config(), m.tensors(), m.values().data(), nullptr, in));
    std::vector<float> out;
    for (int row = 0; row < L.rows; ++row) out.insert(out.end(), L.row(row), L.row(row) + L.cols);
    return out;
  };
  const std::vector<float> paper = logits(q), with_u = logits(p);
  for (const char* name : {"msg_w1.pair", "msg_w2.pair"}) {
    const ParamTensor* t = p.find(name);
    ASSERT_NE(t, nullptr);
    std::fill(p.values().begin() + t->offset, p.values().begin() + t->offset + t->numel(), 0.f);
  }
  const std::vector<float> zero_u = logits(p);
  double diff = 0;
  for (std::size_t k = 0; k < paper.size(); ++k) {
    EXPECT_EQ(zero_u[k], paper[k]) << k;
    diff = std::max(diff, std::fabs(double(with_u[k]) - paper[k]));
  }
  EXPECT_GT(diff, 1e-3);
}

TEST(PlannerParity, InitEqualsTopoplanInit) {
  for (bool pairs : {false, true}) {
  SCOPED_TRACE(pairs ? "pair inputs" : "the paper's model");
  PlannerConfig c = testing::tiny_config();
  c.pair_inputs = pairs;
  PlannerParams p(c);
  p.init(17);
  WeightWriter w(ModelKind::Planner);
  ASSERT_EQ(init_weights(c.spec(), 17, &w, nullptr), TP_OK);
  const std::vector<uint8_t> bytes = w.serialize();
  AlignedBuffer buf = allocate_aligned(bytes.size());
  std::memcpy(buf.get(), bytes.data(), bytes.size());
  WeightFile f;
  ASSERT_EQ(WeightFile::from_buffer(buf.get(), bytes.size(), &f, nullptr), TP_OK);
  PlannerParams q(c);
  ASSERT_EQ(q.load_tpw(f, nullptr), TP_OK);
  EXPECT_EQ(p.values(), q.values());
  // and the export round-trips bit for bit
  const std::vector<uint8_t> out = p.serialize_tpw();
  AlignedBuffer buf2 = allocate_aligned(out.size());
  std::memcpy(buf2.get(), out.data(), out.size());
  WeightFile f2;
  ASSERT_EQ(WeightFile::from_buffer(buf2.get(), out.size(), &f2, nullptr), TP_OK);
  ASSERT_EQ(validate_tensors(c.spec(), f2, nullptr), TP_OK);
  PlannerParams r2(c);
  ASSERT_EQ(r2.load_tpw(f2, nullptr), TP_OK);
  EXPECT_EQ(r2.values(), p.values());
  // the file's own hyper-parameters give the same config (pair_inputs written only when on)
  PlannerConfig back;
  ASSERT_EQ(PlannerConfig::from_file(f2, &back, nullptr), TP_OK);
  EXPECT_EQ(back.pair_inputs, pairs);
  int64_t v = 0;
  EXPECT_EQ(f2.hparam("pair_inputs", &v), pairs);
  }
}

class GoldenGradient : public ::testing::TestWithParam<std::string> {};

TEST_P(GoldenGradient, MatchesPyTorch) {
  const std::string name = GetParam();
  const std::string weights = name == "planner_embedded_padded" ? "planner_embedded" : name;
  golden::GoldenFile gold;
  std::string err;
  ASSERT_TRUE(gold.load(golden::data_path(name + ".tpgv"), &err)) << err;
  golden::GoldenWeights gw;
  ErrorDetail d;
  ASSERT_EQ(golden::open_golden_weights(golden::data_path(weights + ".tpw"), &gw, &d), TP_OK) << d.text;
  PlannerConfig c;
  ASSERT_EQ(PlannerConfig::from_file(gw.file, &c, &d), TP_OK) << d.text;
  PlannerParams p(c);
  ASSERT_EQ(p.load_tpw(gw.file, &d), TP_OK) << d.text;

  const int n = gold.i32("num_nodes")[0];
  const std::vector<float> dist = gold.f32("distances"), probs = gold.f32("probabilities"),
                           adj = gold.f32("adjacency"), feats = gold.f32("features"),
                           w = gold.f32("node_weights"), ref_logits = gold.f32("logits");
  const std::vector<int32_t> labels = gold.i32("labels");
  PlannerInput in;
  in.num_nodes = n;
  in.target = gold.i32("target")[0];
  in.distances = dist.data();
  in.probabilities = probs.empty() ? nullptr : probs.data();
  in.adjacency = adj.empty() ? nullptr : adj.data();
  in.features = feats.empty() ? nullptr : feats.data();
  FloatVec grad(p.size(), 0.f);
  Tape tape;
  Var logits = planner_forward(tape, c, p.tensors(), p.values().data(), grad.data(), in);
  PlannerExample ex;
  ex.input = in;
  ex.labels = labels.data();
  ex.weights = w.data();
  Var loss = planner_loss(tape, logits, ex, 1.f);
  tape.backward(loss);

  const TensorRef L = tape.ref(logits);
  std::vector<float> mine(std::size_t(n) * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) mine[std::size_t(i) * n + j] = L.row(i)[j];
  EXPECT_LE(scaled_err(mine.data(), ref_logits.data(), n * n), 1e-4);
  const double ref_loss = gold.f64("loss")[0];
  EXPECT_NEAR(tape.scalar(loss), ref_loss, 1e-4 * std::max(1.0, std::fabs(ref_loss)));
  int checked = 0;
  for (const ParamTensor& t : p.tensors()) {
    const golden::GradientCheck gc = golden::check_gradient(gold, t.name, grad.data() + t.offset, int64_t(t.numel()));
    ASSERT_TRUE(gc.found) << t.name;
    EXPECT_LE(gc.rms_relative(), 2e-3) << name << " " << t.name << " max_abs " << gc.max_abs;
    EXPECT_LE(gc.norm_rel, 1e-3) << name << " " << t.name;
    ++checked;
  }
  EXPECT_EQ(checked, int(p.tensors().size()));
}

INSTANTIATE_TEST_SUITE_P(Golden, GoldenGradient,
                         ::testing::Values("planner_embedded", "planner_embedded_padded", "planner_no_visual",
                                           "planner_no_carry", "planner_adjacency", "planner_sum", "planner_mean",
                                           "planner_paper"),
                         [](const auto& info) { return info.param; });

}  // namespace
}  // namespace tp::train
