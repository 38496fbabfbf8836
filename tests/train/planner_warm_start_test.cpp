// train-planner --init across input modes: a ground-truth model starts a mod-drop run as itself
// (the new probability columns at zero), and a file of another architecture is refused without
// touching the run's weights.
#include "train/planner_warm_start.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "common/tpw_edit.h"
#include "topoplan/core/rng.h"
#include "train/autograd.h"
#include "train_test_helpers.h"

namespace tp::train {
namespace {

using testing::tiny_config;

std::vector<float> logits_of(const PlannerParams& p, const PlanGraph& g, int target, const float* probabilities) {
  Tape tape;
  PlannerInput in;
  in.num_nodes = g.graph.n;
  in.probabilities = probabilities;
  in.adjacency = g.truth.adj.data();
  in.distances = g.dist.data();
  in.target = target;
  const Var l = planner_forward(tape, p.config(), p.tensors(), p.values().data(), nullptr, in);
  const TensorRef& r = tape.ref(l);
  std::vector<float> out;
  for (int row = 0; row < r.rows; ++row) out.insert(out.end(), r.row(row), r.row(row) + r.cols);
  return out;
}

// the tiny ground-truth-input config (adjacency, no probabilities)
PlannerConfig tiny_gt_config() {
  PlannerConfig gt = tiny_config();
  gt.input_probabilities = false;
  gt.input_adjacency = true;
  return gt;
}

// A model of `c` (init(seed), every value moved by up to 0.05) and its file.
PlannerParams moved_model(const PlannerConfig& c, uint64_t seed, test::Image* file) {
  PlannerParams p(c);
  p.init(seed);
  Rng r(seed + 2);
  for (float& v : p.values()) v += 0.05f * r.uniform(-1.f, 1.f);
  EXPECT_TRUE(test::to_image(p.serialize_tpw(), file));
  return p;
}

// A run of config `to` (init(1) first) warm-started from `file`.
PlannerParams warm_started(const PlannerConfig& to, const test::Image& file) {
  PlannerParams p(to);
  p.init(1);
  ErrorDetail d;
  EXPECT_EQ(warm_start_planner(file.file, &p, &d), TP_OK) << d.text;
  return p;
}

TEST(PlannerWarmStart, GroundTruthModelStartsAModDropRunAsItself) {
  const PlannerConfig gt = tiny_gt_config();
  test::Image f;
  const PlannerParams from = moved_model(gt, 4, &f);
  PlannerConfig moddrop = gt;
  moddrop.input_probabilities = true;
  PlannerParams to = warm_started(moddrop, f);
  if (::testing::Test::HasFailure()) return;
  Rng r(7);
  ErrorDetail d;
  // the probability columns are zero: any E gives the ground-truth model's logits
  const auto graphs = testing::tiny_graphs(2, 21, 6, 8);
  for (const PlanGraph& g : graphs) {
    std::vector<float> noise(g.graph.edge_probabilities.size());
    for (float& v : noise) v = r.uniform(0.f, 1.f);
    for (int target : {0, g.graph.n - 1}) {
      const std::vector<float> want = logits_of(from, g, target, nullptr);
      const std::vector<float> got = logits_of(to, g, target, noise.data());
      ASSERT_EQ(want.size(), got.size());
      for (std::size_t k = 0; k < want.size(); ++k) EXPECT_NEAR(got[k], want[k], 1e-5f) << k;
    }
  }
  // a copy that is not the identity: some column of msg_w1 is zero, the rest is the file's
  int zero_cols = 0;
  const ParamTensor& w = *to.find("msg_w1.weight");
  for (int c = 0; c < w.cols(); ++c) {
    bool zero = true;
    for (int row = 0; row < w.rows(); ++row) zero = zero && to.values()[w.offset + std::size_t(row) * w.cols() + c] == 0.f;
    zero_cols += zero;
  }
  EXPECT_EQ(zero_cols, 2 * moddrop.N);  // the e block of x_i and of x_j

  // the same input mode: a plain copy
  PlannerParams same(gt);
  ASSERT_EQ(warm_start_planner(f.file, &same, &d), TP_OK) << d.text;
  for (const ParamTensor& t : same.tensors())
    for (std::size_t k = 0; k < t.numel(); ++k) ASSERT_EQ(same.values()[t.offset + k], from.values()[t.offset + k]) << t.name;
}

// the pair-input variant started from the paper's model: its U at zero, so it plans as the file
// does; and from a pair-input GT model into a pair-input mod-drop one, the a and d entries of U
// are kept and the new e entry starts at zero
TEST(PlannerWarmStart, PairInputsStartFromThePapersModel) {
  const PlannerConfig gt = tiny_gt_config();
  PlannerParams from(gt);
  from.init(4);
  test::Image f;
  ASSERT_TRUE(test::to_image(from.serialize_tpw(), &f));
  PlannerConfig pairs = gt;
  pairs.pair_inputs = true;
  PlannerParams to(pairs);
  to.init(1);
  ErrorDetail d;
  ASSERT_EQ(warm_start_planner(f.file, &to, &d), TP_OK) << d.text;
  const auto graphs = testing::tiny_graphs(1, 22, 6, 8);
  for (int target : {0, graphs[0].graph.n - 1}) {
    const std::vector<float> want = logits_of(from, graphs[0], target, nullptr);
    const std::vector<float> got = logits_of(to, graphs[0], target, nullptr);
    for (std::size_t k = 0; k < want.size(); ++k) EXPECT_NEAR(got[k], want[k], 1e-6f) << k;
  }

  Rng r(3);
  for (float& v : to.values()) v += 0.05f * r.uniform(-1.f, 1.f);
  test::Image fp;
  ASSERT_TRUE(test::to_image(to.serialize_tpw(), &fp));
  PlannerConfig moddrop = pairs;
  moddrop.input_probabilities = true;  // p_ij = [e, a, d] from [a, d]
  PlannerParams md(moddrop);
  md.init(2);
  ASSERT_EQ(warm_start_planner(fp.file, &md, &d), TP_OK) << d.text;
  const ParamTensor& u_from = *to.find("msg_w1.pair");
  const ParamTensor& u_to = *md.find("msg_w1.pair");
  ASSERT_EQ(u_from.cols(), 2);
  ASSERT_EQ(u_to.cols(), 3);
  for (int row = 0; row < u_to.rows(); ++row) {
    const float* a = to.values().data() + u_from.offset + std::size_t(row) * 2;
    const float* b = md.values().data() + u_to.offset + std::size_t(row) * 3;
    EXPECT_EQ(b[0], 0.f);
    EXPECT_EQ(b[1], a[0]);
    EXPECT_EQ(b[2], a[1]);
  }
}

// a symbolic run from a model without the block starts as that model: the block's columns are 0
TEST(PlannerWarmStart, SymbolicInputsStartAsTheModelWithout) {
  const PlannerConfig plain = tiny_config();
  test::Image f;
  const PlannerParams from = moved_model(plain, 6, &f);
  PlannerConfig sym = plain;
  sym.symbolic_inputs = true;
  PlannerParams to = warm_started(sym, f);
  if (::testing::Test::HasFailure()) return;
  Rng r(8);
  const auto graphs = testing::tiny_graphs(1, 23, 7, 8);
  const float* e = graphs[0].graph.edge_probabilities.data();
  for (int target : {0, 3, graphs[0].graph.n - 1}) {
    const std::vector<float> want = logits_of(from, graphs[0], target, e);
    const std::vector<float> got = logits_of(to, graphs[0], target, e);
    ASSERT_EQ(got.size(), want.size());
    for (std::size_t k = 0; k < want.size(); ++k) EXPECT_NEAR(got[k], want[k], 1e-6f) << k;
  }
  // and the block is really read once its columns move
  for (float& v : to.values()) v += 0.05f * r.uniform(-1.f, 1.f);
  test::Image fm;
  ASSERT_TRUE(test::to_image(to.serialize_tpw(), &fm));
  const PlannerParams moved = warm_started(plain, fm);  // drops the block
  const std::vector<float> with = logits_of(to, graphs[0], 3, e), without = logits_of(moved, graphs[0], 3, e);
  double diff = 0;
  for (std::size_t k = 0; k < with.size(); ++k) diff = std::max(diff, double(std::fabs(with[k] - without[k])));
  EXPECT_GT(diff, 1e-4);
}

// an edge-calibration run from a model without it: every other tensor copied, the calibration
// at its default (the two directions' mean), which the trainer then fits; and back again
TEST(PlannerWarmStart, EdgeCalibrationStartsAtItsDefault) {
  PlannerConfig plain = tiny_config();
  plain.symbolic_inputs = true;
  test::Image f;
  const PlannerParams from = moved_model(plain, 7, &f);
  PlannerConfig cal = plain;
  cal.edge_calibration = true;
  PlannerParams to = warm_started(cal, f);
  if (::testing::Test::HasFailure()) return;
  for (const ParamTensor& t : to.tensors()) {
    const float* v = to.values().data() + t.offset;
    if (t.name == "edge_calibration.weight") {
      for (int k = 0; k < kEdgeCalibrationFeatures; ++k) EXPECT_EQ(v[k], k == kEdgeCalibrationLogitSum ? 0.5f : 0.f) << k;
      continue;
    }
    const ParamTensor* src = from.find(t.name);
    ASSERT_NE(src, nullptr) << t.name;
    EXPECT_TRUE(std::equal(v, v + t.numel(), from.values().data() + src->offset)) << t.name;
  }
  test::Image back;
  ASSERT_TRUE(test::to_image(to.serialize_tpw(), &back));
  const PlannerParams round_trip = warm_started(plain, back);
  for (const ParamTensor& t : round_trip.tensors()) {
    const float* v = round_trip.values().data() + t.offset;
    EXPECT_TRUE(std::equal(v, v + t.numel(), from.values().data() + from.find(t.name)->offset)) << t.name;
  }
}

TEST(PlannerWarmStart, AnotherArchitectureIsRefusedAndNothingChanges) {
  PlannerConfig c = tiny_config();
  PlannerParams from(c);
  from.init(4);
  test::Image f;
  ASSERT_TRUE(test::to_image(from.serialize_tpw(), &f));
  for (int variant = 0; variant < 2; ++variant) {
    PlannerConfig other = c;
    if (variant == 0) other.M = c.M * 2;
    else other.steps = c.steps + 1;
    PlannerParams to(other);
    to.init(1);
    const FloatVec before = to.values();
    ErrorDetail d;
    EXPECT_EQ(warm_start_planner(f.file, &to, &d), TP_ERR_BAD_HYPERPARAMETER);
    EXPECT_NE(std::string(d.text).find(variant == 0 ? "M = " : "steps = "), std::string::npos) << d.text;
    EXPECT_EQ(to.values(), before);
  }
}

}  // namespace
}  // namespace tp::train
