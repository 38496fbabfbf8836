// The int8 planner end to end: calibration and quantization (src/train/planner_quantize.cpp),
// the quantized file's checks at load and the integer forward (src/models/planner_int8.cpp),
// and the C API on an int8 file. The model is the shipped planner_probs_embedded.tpw.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/alloc_counter.h"
#include "common/tpw_edit.h"
#include "topoplan.h"
#include "topoplan/core/arena.h"
#include "topoplan/models/planner_quant.h"
#include "topoplan/nav/plan.h"
#include "topoplan/nn/qkernels.h"
#include "train/planner_eval.h"
#include "train/planner_quantize.h"
#include "train/planner_train.h"
#include "train/synthetic_graphs.h"

namespace tp::train {
namespace {

using test::Corruption;
using test::Edit;
using test::expect_refused;
using test::Image;
using test::Tensor;
using test::f32;
using test::find;
using test::rebuild;
using test::to_image;

const std::string kFloatPath = std::string(TOPOPLAN_SOURCE_DIR) + "/weights/planner_probs_embedded.tpw";

// synthetic graphs of 8 to 16 nodes (the shipped planner takes up to 32): small passes
std::vector<PlanGraph> graphs(int count, uint64_t seed) {
  SynthConfig sc;
  sc.n_min = 8;
  sc.n_max = 16;
  std::vector<data::Graph> g;
  for (int k = 0; k < count; ++k) g.push_back(generate_graph(sc, seed * 1000 + uint64_t(k)));
  return prepare_graphs(std::move(g));
}

// The float model, its calibration on 4 graphs and the quantized image, made once.
struct Fixture {
  WeightFile file;
  std::unique_ptr<PlannerGnn> model;
  PlannerCalibration calib;
  Image quantized;
  bool ok = false;
};

const Fixture& fixture() {
  static Fixture* f = [] {
    auto* x = new Fixture;
    ErrorDetail d;
    WeightWriter w(ModelKind::Planner);
    x->ok = WeightFile::open(kFloatPath.c_str(), &x->file, &d) == TP_OK &&
            PlannerGnn::load(x->file, &x->model, &d) == TP_OK &&
            calibrate_planner(*x->model, graphs(4, 7), &x->calib, &d) == TP_OK &&
            quantize_planner(x->file, x->model->config(), x->calib, &w, &d) == TP_OK && to_image(w, &x->quantized);
    return x;
  }();
  return *f;
}

#define REQUIRE_FIXTURE()                                                         \
  if (!fixture().ok) GTEST_SKIP() << "no shipped planner at " << kFloatPath;

// The float planner with the quantized file's weights dequantized (scale * q) and the pair
// segments put back together: what the integer forward computes, up to its activation rounding.
bool dequantized_float(const WeightFile& q, const PlannerConfig& c, Image* out) {
  WeightWriter w(ModelKind::Planner);
  const ModelSpec spec = c.spec();
  for (const HParam& h : spec.hparams)
    if (w.set_hparam(h.key, h.value) != TP_OK) return false;
  auto dequant = [](const TensorInfo& t, int64_t row, int64_t k) {
    const int64_t i = row * t.shape[1] + k;
    const int32_t v = t.dtype == DType::I16 ? static_cast<const int16_t*>(t.data)[i] : static_cast<const int8_t*>(t.data)[i];
    return t.quant.scale[row] * float(v);
  };
  for (const TensorSpec& t : spec.tensors) {
    std::vector<float> v(std::size_t(t.shape[0] * (t.shape.size() > 1 ? t.shape[1] : 1)));
    if (t.name == "msg_w1.weight" || t.name == "msg_w2.weight") {
      for (const PlannerPairSegment& s : planner_pair_segments(c)) {
        const TensorInfo& seg = *q.find((t.name + "." + s.name).c_str());
        for (int64_t o = 0; o < t.shape[0]; ++o)
          for (int64_t k = 0; k < s.width; ++k) v[std::size_t(o * t.shape[1] + s.col + k)] = dequant(seg, o, k);
      }
    } else {
      const TensorInfo& src = *q.find(t.name.c_str());
      if (src.dtype == DType::F32) {
        std::memcpy(v.data(), src.data, src.bytes);
      } else {
        for (int64_t o = 0; o < t.shape[0]; ++o)
          for (int64_t k = 0; k < t.shape[1]; ++k) v[std::size_t(o * t.shape[1] + k)] = dequant(src, o, k);
      }
    }
    if (w.add_f32(t.name, t.shape, v.data()) != TP_OK) return false;
  }
  return to_image(w, out);
}

// Logits of every target of `g` (target-major, n x n each), on a state of `threads` workers.
std::vector<float> all_logits(const PlannerGnn& model, const PlanGraph& g, int threads = 1) {
  std::unique_ptr<PlannerState> state;
  ExecOptions options;
  options.threads = threads;
  EXPECT_EQ(PlannerState::create(model, options, &state, nullptr), TP_OK);
  EXPECT_EQ(state->threads(), threads);
  const int n = g.graph.n;
  const std::size_t nn = std::size_t(n) * n;
  std::vector<float> probs(nn), adj(nn), dist(nn), p(nn), out;
  for (int t = 0; t < n; ++t) {
    PlannerInput in;
    EXPECT_EQ(pack_planner_input(model.config(), plan_graph_view(g), t, false, probs.data(), adj.data(), dist.data(),
                                 &in, nullptr),
              TP_OK);
    std::vector<float> logits(nn);
    EXPECT_EQ(model.forward(in, *state, p.data(), logits.data(), nullptr), TP_OK);
    out.insert(out.end(), logits.begin(), logits.end());
  }
  return out;
}

// The neural planner's decisions on every (node, target) pair of the graphs, as the evaluator makes
// them (next_hop_agreement compares two such sets).
std::vector<GraphPlans> neural_plans(const PlannerGnn& model, const std::vector<PlanGraph>& graphs) {
  PlanOptions o;
  o.planner = PlannerKind::Neural;
  std::vector<GraphScores> scores;
  std::vector<GraphPlans> plans;
  EXPECT_EQ(evaluate_planner_on(&model, graphs, o, 1, &scores, &plans, nullptr), TP_OK);
  return plans;
}

// ---- calibration and quantization ------------------------------------------------------------

TEST(PlannerQuantize, CalibrationSeesEveryActivation) {
  REQUIRE_FIXTURE();
  const PlannerCalibration& c = fixture().calib;
  int64_t targets = 0;
  for (const PlanGraph& g : graphs(4, 7)) targets += g.graph.n;
  EXPECT_EQ(c.passes, targets);
  // x is in [0, 1] (probabilities, flags, normalised distances); ReLU outputs are >= 0
  EXPECT_EQ(c.range[int(PlannerAct::Input)].lo, 0.0);
  EXPECT_EQ(c.range[int(PlannerAct::Input)].hi, 1.0);
  EXPECT_EQ(c.range[int(PlannerAct::Node)].lo, 0.0);
  for (int a = 0; a < kPlannerActCount; ++a) EXPECT_GT(c.range[a].hi, 0.0) << planner_act_name(PlannerAct(a));
  EXPECT_LT(c.range[int(PlannerAct::PairGate)].lo, 0.0);
}

TEST(PlannerQuantize, WritesTheInt8SpecAndLoadsAsInt8) {
  REQUIRE_FIXTURE();
  const WeightFile& q = fixture().quantized.file;
  EXPECT_EQ(planner_quant_scheme(q), kPlannerQuantScheme);
  EXPECT_EQ(validate_tensors(planner_int8_spec(fixture().model->config()), q, nullptr), TP_OK);
  // symmetric int8: the largest |q| of each row is 127 unless the row hit the floor scale
  const TensorInfo* w = q.find("gru.weight_hh_l0");
  ASSERT_NE(w, nullptr);
  const int8_t* d = static_cast<const int8_t*>(w->data);
  int rows_at_127 = 0;
  for (int64_t o = 0; o < w->shape[0]; ++o) {
    int m = 0;
    for (int64_t k = 0; k < w->shape[1]; ++k) m = std::max(m, std::abs(int(d[o * w->shape[1] + k])));
    rows_at_127 += m == 127;
  }
  EXPECT_EQ(rows_at_127, w->shape[0]);
  // the pair weights are i16 by segment and the split layers i16, each row's largest |q| the
  // levels of its width (narrow: 2047 for the 32 columns of the one-hot id segment s_i, a dense
  // block where every row has weights; 1023 for the 64 inputs of the GRU's input weights)
  for (const char* name : {"msg_w1.weight.s_i", "gru.weight_ih_l0"}) {
    const TensorInfo* p = q.find(name);
    ASSERT_NE(p, nullptr) << name;
    ASSERT_EQ(p->dtype, DType::I16) << name;
    const bool pair = std::string(name).rfind("msg_", 0) == 0;
    const int levels = planner_int16_levels(int(p->shape[1]), pair);
    EXPECT_EQ(levels, pair ? 2047 : 1023) << name;
    EXPECT_EQ(levels, fixed::narrow_weight_max(int(p->shape[1]))) << name;
    const int16_t* pd = static_cast<const int16_t*>(p->data);
    int rows_at_max = 0;
    for (int64_t o = 0; o < p->shape[0]; ++o) {
      int m = 0;
      for (int64_t k = 0; k < p->shape[1]; ++k) m = std::max(m, std::abs(int(pd[o * p->shape[1] + k])));
      EXPECT_LE(m, levels) << name << " row " << o;
      rows_at_max += m == levels;
    }
    EXPECT_EQ(rows_at_max, p->shape[0]) << name;
  }
  std::unique_ptr<PlannerGnn> m;
  ErrorDetail e;
  ASSERT_EQ(PlannerGnn::load(q, &m, &e), TP_OK) << e.text;
  EXPECT_TRUE(m->quantized());
  EXPECT_FALSE(fixture().model->quantized());
  // a quantized file is smaller: 2 bytes a weight (1 for the GRU's recurrent weights) against 4
  // in the float file; measured 223 KB against 442 KB
  EXPECT_LT(q.file_bytes(), fixture().file.file_bytes() * 6 / 10);
}

// ---- the integer forward ---------------------------------------------------------------------

// Against the float forward of the same (dequantized) weights, the integer pass differs only by
// its int16 activation rounding (steps of 2^-15 of 1.25 x the calibrated range), the Q3.12 gate
// inputs and the sigmoid/tanh tables (1.3 and 3.8 LSB of Q0.15), compounded over 6 steps of
// recurrence through the pair split and the GRU. Measured: the largest logit difference is 0.039
// here (logits up to 10 in magnitude, graphs of 8-16 nodes), 0.105 on graphs of up to 32 nodes
// (more neighbours per GRU sequence); the bound is 0.15.
TEST(PlannerInt8, TracksTheFloatForwardOfItsOwnWeights) {
  REQUIRE_FIXTURE();
  const PlannerConfig& c = fixture().model->config();
  Image deq;
  ASSERT_TRUE(dequantized_float(fixture().quantized.file, c, &deq));
  std::unique_ptr<PlannerGnn> fmodel, qmodel;
  ASSERT_EQ(PlannerGnn::load(deq.file, &fmodel, nullptr), TP_OK);
  ASSERT_EQ(PlannerGnn::load(fixture().quantized.file, &qmodel, nullptr), TP_OK);
  double worst = 0.0, largest = 0.0;
  int argmax_same = 0, rows = 0;
  for (const PlanGraph& g : graphs(3, 11)) {
    const std::vector<float> a = all_logits(*fmodel, g), b = all_logits(*qmodel, g);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t k = 0; k < a.size(); ++k) {
      worst = std::max(worst, double(std::fabs(a[k] - b[k])));
      largest = std::max(largest, double(std::fabs(a[k])));
    }
    const int n = g.graph.n;
    for (std::size_t r = 0; r < a.size() / std::size_t(n); ++r, ++rows) {
      argmax_same += next_hop_argmax(&a[r * n], n) == next_hop_argmax(&b[r * n], n);
    }
  }
  EXPECT_LT(worst, 0.15) << "largest |logit| " << largest;
  EXPECT_GT(largest, 1.0);  // the logits are not trivially small
  EXPECT_GE(double(argmax_same) / rows, 0.99);
}

// Against the float model itself (the file's weights included): next hops on held-out graphs,
// through the evaluator. docs/tpw-format.md gives the measurement on 500 test graphs (0.9954 for
// this planner, 0.9974 for the GT one; 0.973 and 0.984 on 100 when every weight was int8); this
// is the probabilities planner on 6 synthetic graphs: 0.9938 of 804 pairs measured, bound 0.985.
TEST(PlannerInt8, NextHopsAgreeWithTheFloatModel) {
  REQUIRE_FIXTURE();
  std::unique_ptr<PlannerGnn> q;
  ASSERT_EQ(PlannerGnn::load(fixture().quantized.file, &q, nullptr), TP_OK);
  const std::vector<PlanGraph> test = graphs(6, 13);
  const std::vector<GraphPlans> pf = neural_plans(*fixture().model, test), pq = neural_plans(*q, test);
  int64_t pairs = 0;
  const double agreement = next_hop_agreement(pf, pq, &pairs);
  std::printf("next-hop agreement %.4f over %lld pairs\n", agreement, (long long)pairs);
  EXPECT_GE(agreement, 0.985);
  EXPECT_GT(pairs, 100);
  // the agreement of a model with itself is 1, with a shifted copy less
  EXPECT_EQ(next_hop_agreement(pf, pf, nullptr), 1.0);
  std::vector<GraphPlans> shifted = pf;
  for (GraphPlans& g : shifted)
    for (int& p : g.pred) p = p < 0 ? p : (p + 1) % g.n;
  EXPECT_LT(next_hop_agreement(pf, shifted, nullptr), 0.5);
}

TEST(PlannerInt8, DeterministicAcrossPassesAndStates) {
  REQUIRE_FIXTURE();
  std::unique_ptr<PlannerGnn> q;
  ASSERT_EQ(PlannerGnn::load(fixture().quantized.file, &q, nullptr), TP_OK);
  const PlanGraph g = graphs(1, 17)[0];
  const std::vector<float> a = all_logits(*q, g), b = all_logits(*q, g);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(float)), 0);
  // and with the nodes split among workers: the same bits for any count (at 32 threads each
  // worker holds one node, and those past the graph's n hold padding only)
  ASSERT_LT(g.graph.n, q->config().N);
  for (int threads : {2, 3, 4, 32}) {
    const std::vector<float> t = all_logits(*q, g, threads);
    ASSERT_EQ(t.size(), a.size());
    EXPECT_EQ(std::memcmp(t.data(), a.data(), a.size() * sizeof(float)), 0) << threads << " threads";
  }
  EXPECT_GT(q->workspace_bytes(4), q->workspace_bytes(1)) << "each worker has its block's buffers";
}

TEST(PlannerInt8, ForwardAllocatesNothing) {
  REQUIRE_FIXTURE();
  if (!tp::test::allocation_counting_available()) GTEST_SKIP() << "allocation counting is disabled under AddressSanitizer";
  std::unique_ptr<PlannerGnn> q;
  ASSERT_EQ(PlannerGnn::load(fixture().quantized.file, &q, nullptr), TP_OK);
  std::unique_ptr<PlannerState> st;
  ASSERT_EQ(PlannerState::create(*q, ExecOptions{}, &st, nullptr), TP_OK);
  const PlanGraph g = graphs(1, 19)[0];
  const int n = g.graph.n;
  std::vector<float> probs(std::size_t(n) * n), adj(probs.size()), dist(probs.size()), out(probs.size());
  PlannerInput in;
  ASSERT_EQ(pack_planner_input(q->config(), plan_graph_view(g), 0, false, probs.data(), adj.data(), dist.data(), &in,
                               nullptr),
            TP_OK);
  const long before = tp::test::allocations();
  ASSERT_EQ(q->forward(in, *st, out.data(), nullptr, nullptr), TP_OK);
  EXPECT_EQ(tp::test::allocations(), before);
}

TEST(PlannerInt8, CalibrationTapRefusesInt8AndThreadedStates) {
  REQUIRE_FIXTURE();
  std::unique_ptr<PlannerGnn> q;
  ASSERT_EQ(PlannerGnn::load(fixture().quantized.file, &q, nullptr), TP_OK);
  std::unique_ptr<PlannerState> st;
  ASSERT_EQ(PlannerState::create(*q, ExecOptions{}, &st, nullptr), TP_OK);
  PlannerCalibration c;
  EXPECT_EQ(st->set_tap(nullptr, nullptr), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(calibrate_planner(*q, graphs(1, 3), &c, nullptr), TP_ERR_INVALID_ARGUMENT);
  ExecOptions two;
  two.threads = 2;
  std::unique_ptr<PlannerState> threaded;
  ASSERT_EQ(PlannerState::create(*fixture().model, two, &threaded, nullptr), TP_OK);
  EXPECT_EQ(threaded->set_tap(nullptr, nullptr), TP_ERR_INVALID_ARGUMENT);
}

// The pair-input variant (PlannerConfig::pair_inputs) has no integer pass: calibration and
// quantization refuse its float file, and a quantized file that claims it is refused at load.
// the variants beyond the paper have no integer forward: each refused by the calibration, the
// quantizer and the loader (a quantized file that claims one)
TEST(PlannerInt8, PairInputsAreUnsupported) {
  REQUIRE_FIXTURE();
  PlannerConfig c = fixture().model->config();
  ASSERT_TRUE(c.input_probabilities);
  c.pair_inputs = true;
  PlannerParams p(c);
  p.init(2);
  PlannerGnn variant(c, p.views());
  PlannerCalibration calib;
  ErrorDetail d;
  EXPECT_EQ(calibrate_planner(variant, graphs(1, 3), &calib, &d), TP_ERR_UNSUPPORTED);
  Image f;
  ASSERT_TRUE(to_image(p.serialize_tpw(), &f));
  WeightWriter w(ModelKind::Planner);
  EXPECT_EQ(quantize_planner(f.file, c, fixture().calib, &w, &d), TP_ERR_UNSUPPORTED);
  EXPECT_NE(std::string(d.text).find("pair"), std::string::npos) << d.text;
  Image claims;
  ASSERT_TRUE(rebuild(fixture().quantized.file,
                      [](std::vector<HParam>& h, std::vector<Tensor>&) { h.push_back({"pair_inputs", 1}); }, &claims));
  std::unique_ptr<PlannerGnn> q;
  EXPECT_EQ(PlannerGnn::load(claims.file, &q, &d), TP_ERR_UNSUPPORTED);
  EXPECT_NE(std::string(d.text).find("pair"), std::string::npos) << d.text;
  EXPECT_EQ(q, nullptr);
}

// The symbolic-input variant (planner_gnn.h) quantizes: its block gets pair segments of its own
// (sym_i, sym_j) and the head's votes stay float, added after the int16 logits. The shipped file
// leans on those votes (on a certain map it gives Dijkstra's next hops through them), so a pass
// that dropped them, or read the block from the wrong columns, would not agree with the float
// model. Measured: 0.9950 of 804 pairs here; docs/tpw-format.md has the 100 simulator test
// graphs (0.9963).
TEST(PlannerInt8, SymbolicInputsQuantizeAndAgreeWithTheFloatModel) {
  const std::string path = std::string(TOPOPLAN_SOURCE_DIR) + "/weights/planner_sym_embedded.tpw";
  WeightFile file;
  std::unique_ptr<PlannerGnn> model;
  ASSERT_EQ(WeightFile::open(path.c_str(), &file, nullptr), TP_OK);
  ASSERT_EQ(PlannerGnn::load(file, &model, nullptr), TP_OK);
  const PlannerConfig& c = model->config();
  ASSERT_TRUE(c.symbolic_inputs);
  PlannerCalibration calib;
  ErrorDetail d;
  ASSERT_EQ(calibrate_planner(*model, graphs(4, 7), &calib, &d), TP_OK) << d.text;
  WeightWriter w(ModelKind::Planner);
  ASSERT_EQ(quantize_planner(file, c, calib, &w, &d), TP_OK) << d.text;
  Image image;
  ASSERT_TRUE(to_image(w, &image));
  for (const char* name : {"msg_w1.weight.sym_i", "msg_w2.weight.sym_j", "head.symbolic"})
    EXPECT_NE(image.file.find(name), nullptr) << name;
  EXPECT_EQ(image.file.find("msg_w1.weight.sym_i")->shape[1], kPlannerSymbolicMethods * (c.N + 1));
  std::unique_ptr<PlannerGnn> q;
  ASSERT_EQ(PlannerGnn::load(image.file, &q, &d), TP_OK) << d.text;
  ASSERT_TRUE(q->quantized());
  const std::vector<PlanGraph> test = graphs(6, 13);
  const std::vector<GraphPlans> pf = neural_plans(*model, test), pq = neural_plans(*q, test);
  int64_t pairs = 0;
  const double agreement = next_hop_agreement(pf, pq, &pairs);
  std::printf("symbolic inputs: next-hop agreement %.4f over %lld pairs\n", agreement, (long long)pairs);
  EXPECT_GE(agreement, 0.985);
  EXPECT_GT(pairs, 100);
  // and the logits of the dequantized weights, up to the activations' rounding
  Image deq;
  ASSERT_TRUE(dequantized_float(image.file, c, &deq));
  std::unique_ptr<PlannerGnn> fdeq;
  ASSERT_EQ(PlannerGnn::load(deq.file, &fdeq, nullptr), TP_OK);
  double worst = 0.0;
  const PlanGraph& g = test[0];
  const std::vector<float> a = all_logits(*fdeq, g), b = all_logits(*q, g);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) worst = std::max(worst, double(std::fabs(a[k] - b[k])));
  EXPECT_LT(worst, 0.15);
  // each worker adds its own rows' votes: the same bits on 3 workers
  const std::vector<float> three = all_logits(*q, g, 3);
  ASSERT_EQ(three.size(), b.size());
  EXPECT_EQ(std::memcmp(three.data(), b.data(), b.size() * sizeof(float)), 0);
  // the symbolic searches and the votes run in the state's memory: a pass allocates nothing
  if (tp::test::allocation_counting_available()) {
    std::unique_ptr<PlannerState> st;
    ASSERT_EQ(PlannerState::create(*q, ExecOptions{}, &st, nullptr), TP_OK);
    const int n = g.graph.n;
    std::vector<float> probs(std::size_t(n) * n), adj(probs.size()), dist(probs.size()), out(probs.size());
    PlannerInput in;
    ASSERT_EQ(pack_planner_input(c, plan_graph_view(g), 0, false, probs.data(), adj.data(), dist.data(), &in, nullptr),
              TP_OK);
    const long before = tp::test::allocations();
    ASSERT_EQ(q->forward(in, *st, out.data(), nullptr, nullptr), TP_OK);
    EXPECT_EQ(tp::test::allocations(), before);
  }
}

// ---- corrupt quantized files: one per way the quantization can be wrong ----------------------

TEST(PlannerInt8, CorruptQuantizationIsRefusedWithItsOwnStatus) {
  REQUIRE_FIXTURE();
  auto act = [](int a, float v) {
    return [a, v](std::vector<HParam>&, std::vector<Tensor>& ts) { f32(find(ts, kPlannerActScaleTensor))[a] = v; };
  };
  const std::vector<Corruption> cases = {
      {"activation scale 0", TP_ERR_BAD_QUANTIZATION, act(int(PlannerAct::Message), 0.0f)},
      {"activation scale negative", TP_ERR_BAD_QUANTIZATION, act(int(PlannerAct::Input), -1e-4f)},
      {"activation scale NaN", TP_ERR_BAD_QUANTIZATION, act(int(PlannerAct::Node), std::nanf(""))},
      {"activation scale infinite", TP_ERR_BAD_QUANTIZATION, act(int(PlannerAct::Logits), INFINITY)},
      // a logit scale of 1e-15 makes the head's multiplier s_r s_w / s_logit >= 2^15
      {"requantization too large", TP_ERR_BAD_QUANTIZATION, act(int(PlannerAct::Logits), 1e-15f)},
      // a message scale of 1e30 makes the GRU input multiplier s_m s_w 4096 huge and the
      // message multiplier s_gate / (2^15 s_m) below 2^-32
      {"requantization too small", TP_ERR_BAD_QUANTIZATION, act(int(PlannerAct::Message), 1e30f)},
      {"weight zero point not 0", TP_ERR_BAD_QUANTIZATION,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) { find(ts, "gru.weight_ih_l1")->zero[5] = 3; }},
      {"weight channel scale tiny", TP_ERR_BAD_QUANTIZATION,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) { find(ts, "mlp.2.weight")->scale[0] = 1e-30f; }},
      {"bias beyond the accumulator", TP_ERR_BAD_QUANTIZATION,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) { f32(find(ts, "head.bias"))[2] = 1e20f; }},
      {"bias not finite", TP_ERR_BAD_QUANTIZATION,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) { f32(find(ts, "gru.bias_hh_l0"))[0] = std::nanf(""); }},
      {"weight without per-channel parameters", TP_ERR_BAD_QUANTIZATION,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) {
         Tensor* t = find(ts, "msg_w2.weight.d_j");
         t->scale.clear();
         t->zero.clear();
       }},
      {"recurrent weight stored as i16", TP_ERR_BAD_DTYPE,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) {
         Tensor* t = find(ts, "gru.weight_hh_l0");
         t->dtype = DType::I16;
         t->data.resize(t->data.size() * 2);
       }},
      {"activation scales missing", TP_ERR_MISSING_TENSOR,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) {
         ts.erase(ts.begin() + (find(ts, kPlannerActScaleTensor) - ts.data()));
       }},
      {"activation scales short", TP_ERR_BAD_SHAPE,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) {
         Tensor* t = find(ts, kPlannerActScaleTensor);
         t->shape[0] = kPlannerActCount - 1;
         t->data.resize(t->data.size() - 4);
       }},
      {"unknown scheme", TP_ERR_BAD_HYPERPARAMETER,
       [](std::vector<HParam>& hp, std::vector<Tensor>&) {
         for (HParam& h : hp)
           if (h.key == kPlannerQuantKey) h.value = 3;
       }},
      {"scheme 1 (int8 pair weights, no longer read)", TP_ERR_BAD_HYPERPARAMETER,
       [](std::vector<HParam>& hp, std::vector<Tensor>&) {
         for (HParam& h : hp)
           if (h.key == kPlannerQuantKey) h.value = 1;
       }},
      {"pair weight stored as i8", TP_ERR_BAD_DTYPE,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) {
         Tensor* t = find(ts, "msg_w1.weight.r_i");
         t->dtype = DType::I8;
         t->data.resize(t->data.size() / 2);
       }},
      {"split weight beyond +-32639", TP_ERR_BAD_QUANTIZATION,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) {
         reinterpret_cast<int16_t*>(find(ts, "head.weight")->data.data())[7] = 32700;
       }},
      {"GRU input weight stored as i8", TP_ERR_BAD_DTYPE,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) {
         Tensor* t = find(ts, "gru.weight_ih_l0");
         t->dtype = DType::I8;
         t->data.resize(t->data.size() / 2);
       }},
      {"pair bias beyond the wide accumulator", TP_ERR_BAD_QUANTIZATION,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) { f32(find(ts, "msg_w1.bias"))[1] = 1e30f; }},
      {"pair weight channel scale tiny", TP_ERR_BAD_QUANTIZATION,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) { find(ts, "msg_w2.weight.t_j")->scale[0] = 1e-35f; }},
      {"scheme 0 with int8 tensors", TP_ERR_MISSING_TENSOR,  // read as a float file
       [](std::vector<HParam>& hp, std::vector<Tensor>&) {
         for (HParam& h : hp)
           if (h.key == kPlannerQuantKey) h.value = 0;
       }},
  };
  expect_refused<PlannerGnn>(fixture().quantized.file, cases);
}

// ---- the C API -------------------------------------------------------------------------------

TEST(PlannerInt8, CApiPlansWithoutAllocating) {
  REQUIRE_FIXTURE();
  if (!tp::test::allocation_counting_available()) GTEST_SKIP() << "allocation counting is disabled under AddressSanitizer";
  const Image& q = fixture().quantized;
  tp_model* model = nullptr;
  ASSERT_EQ(tp_model_load_buffer(q.bytes.get(), q.size, &model, nullptr, 0), TP_OK);
  EXPECT_EQ(tp_model_get_kind(model), TP_MODEL_PLANNER);
  int64_t scheme = 0;
  ASSERT_EQ(tp_model_hparam(model, kPlannerQuantKey, &scheme), TP_OK);
  EXPECT_EQ(scheme, kPlannerQuantScheme);
  tp_state* state = nullptr;
  ASSERT_EQ(tp_state_create(model, TP_BACKEND_DEFAULT, 1, &state), TP_OK);
  tp_map* map = nullptr;
  ASSERT_EQ(tp_map_create(32, 0, 1.0f, &map), TP_OK);
  Rng rng(5);
  std::vector<float> probs(32);
  for (int i = 0; i < 20; ++i) {
    for (int j = 0; j < i; ++j) probs[std::size_t(j)] = rng.uniform();
    ASSERT_EQ(tp_map_insert(map, float(i % 6) * 1.5f, float(i / 6) * 1.5f, 0, nullptr, probs.data(), probs.data(),
                            nullptr),
              TP_OK);
  }
  // and a state of two threads, which splits each pass by node rows
  tp_state* state2 = nullptr;
  ASSERT_EQ(tp_state_create(model, TP_BACKEND_DEFAULT, 2, &state2), TP_OK);
  tp_plan_request r = tp_plan_request_default();
  r.current_node = 3;
  tp_waypoint w, w2;
  ASSERT_EQ(tp_plan_next_waypoint(map, state, &r, &w), TP_OK);
  ASSERT_EQ(tp_plan_next_waypoint(map, state2, &r, &w2), TP_OK);
  const long before = tp::test::allocations();
  for (int target = 0; target < 20; ++target) {
    r.target_node = target;
    ASSERT_EQ(tp_plan_next_waypoint(map, state, &r, &w), TP_OK);  // a network pass each
    ASSERT_EQ(tp_plan_next_waypoint(map, state2, &r, &w2), TP_OK);
    EXPECT_GE(w.next_node, 0);
    EXPECT_EQ(w2.next_node, w.next_node) << "target " << target;
    EXPECT_EQ(w2.cost, w.cost) << "target " << target;
  }
  EXPECT_EQ(tp::test::allocations(), before) << "allocations inside tp_plan_next_waypoint() on the int8 path";
  EXPECT_GE(tp_state_network_passes(state), 20);
  EXPECT_GE(tp_state_network_passes(state2), 20);
  tp_map_free(map);
  tp_state_free(state2);
  tp_state_free(state);
  tp_model_free(model);
}

}  // namespace
}  // namespace tp::train
