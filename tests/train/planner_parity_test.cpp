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

void check_runtime_parity(PlannerConfig c, int n, uint64_t seed) {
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

TEST(PlannerParity, InitEqualsTopoplanInit) {
  PlannerConfig c = testing::tiny_config();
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
