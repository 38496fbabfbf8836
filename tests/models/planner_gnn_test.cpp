#include "common/alloc_counter.h"
#include "topoplan/models/planner_gnn.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>
#include <string>
#include <vector>

#include "models/model_test_util.h"
#include "topoplan/models/model_init.h"

namespace tp {
namespace {

PlannerConfig tiny_config() {
  PlannerConfig c;
  c.N = 6;
  c.K = 5;
  c.M = 6;
  c.H = 6;
  c.R = 4;
  c.gru_layers = 2;
  c.steps = 3;
  return c;
}

struct Graph {
  int n = 0;
  std::vector<float> features, probs, adj, dist;
  int target = 0;
  PlannerInput input(const PlannerConfig& c, bool with_adj = true) const {
    PlannerInput in;
    in.num_nodes = n;
    in.features = c.use_visual ? features.data() : nullptr;
    in.probabilities = probs.data();
    in.adjacency = with_adj ? adj.data() : nullptr;
    in.distances = dist.data();
    in.target = target;
    return in;
  }
};

Graph random_graph(const PlannerConfig& c, int n, uint64_t seed) {
  Rng rng(seed);
  Graph g;
  g.n = n;
  g.target = int(rng.below(uint32_t(n)));
  g.features.resize(std::size_t(n) * std::max(c.K, 1));
  for (float& v : g.features) v = rng.uniform(0.0f, 1.0f);
  g.probs.resize(std::size_t(n) * n);
  g.adj.resize(std::size_t(n) * n);
  g.dist.resize(std::size_t(n) * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      g.probs[i * n + j] = i == j ? 1.0f : rng.uniform();
      g.adj[i * n + j] = rng.bernoulli(0.4f) ? 1.0f : 0.0f;
      g.dist[i * n + j] = i == j ? 0.0f : rng.uniform(0.5f, 9.0f);
    }
  return g;
}

// ---- a direct reference from the paper's equations, in double ------------------------------

struct Ref {
  const PlannerConfig& c;
  const WeightFile& f;
  const float* t(const std::string& name) const { return f.find(name.c_str())->f32(); }
  // y = W x + b, W [out x in] row-major
  std::vector<double> lin(const std::string& w, const std::string& b, const std::vector<double>& x, int out) const {
    const float* W = t(w);
    const float* B = t(b);
    const int in = int(x.size());
    std::vector<double> y(out);
    for (int o = 0; o < out; ++o) {
      double a = B[o];
      for (int p = 0; p < in; ++p) a += double(W[std::size_t(o) * in + p]) * x[p];
      y[o] = a;
    }
    return y;
  }
  static double sig(double v) { return 1.0 / (1.0 + std::exp(-v)); }
  std::vector<double> gru(int l, const std::vector<double>& x, const std::vector<double>& h) const {
    const std::string s = "_l" + std::to_string(l);
    const int H = c.H;
    auto gi = lin("gru.weight_ih" + s, "gru.bias_ih" + s, x, 3 * H);
    auto gh = lin("gru.weight_hh" + s, "gru.bias_hh" + s, h, 3 * H);
    std::vector<double> out(H);
    for (int u = 0; u < H; ++u) {
      const double r = sig(gi[u] + gh[u]), z = sig(gi[H + u] + gh[H + u]);
      const double n = std::tanh(gi[2 * H + u] + r * gh[2 * H + u]);
      out[u] = (1 - z) * n + z * h[u];
    }
    return out;
  }
  void run(const Graph& g, bool with_adj, std::vector<double>* logits, std::vector<double>* probs) const {
    const int n = g.n, N = c.N;
    double dmax = 0;
    for (float d : g.dist) dmax = std::max(dmax, double(d));
    if (dmax <= 0) dmax = 1;
    std::vector<std::vector<double>> x(n);
    for (int i = 0; i < n; ++i) {
      auto& row = x[i];
      if (c.use_visual)
        for (int k = 0; k < c.K; ++k) row.push_back(g.features[i * c.K + k]);
      auto padded = [&](const std::vector<float>& m, bool present) {
        for (int j = 0; j < N; ++j) row.push_back(present && j < n ? m[i * n + j] : 0.0);
      };
      if (c.input_probabilities) padded(g.probs, true);
      if (c.input_adjacency) padded(g.adj, with_adj);
      row.push_back(i == g.target ? 1.0 : 0.0);
      for (int j = 0; j < N; ++j) row.push_back(j < n ? g.dist[i * n + j] / dmax : 0.0);
      for (int j = 0; j < N; ++j) row.push_back(j == i ? 1.0 : 0.0);
    }
    std::vector<std::vector<double>> r(n, std::vector<double>(c.R, 0.0));
    std::vector<std::vector<std::vector<double>>> h(c.gru_layers, std::vector<std::vector<double>>(n, std::vector<double>(c.H, 0.0)));
    for (int step = 0; step < c.steps; ++step) {
      if (!c.carry_hidden)
        for (auto& layer : h)
          for (auto& v : layer) std::fill(v.begin(), v.end(), 0.0);
      std::vector<std::vector<double>> nv(x);
      for (int i = 0; i < n; ++i) nv[i].insert(nv[i].end(), r[i].begin(), r[i].end());
      std::vector<std::vector<double>> newr(n);
      for (int i = 0; i < n; ++i) {
        std::vector<double> agg(c.M, 0.0);
        for (int j = 0; j < n; ++j) {
          std::vector<double> z = nv[i];
          z.insert(z.end(), nv[j].begin(), nv[j].end());  // [n_i, n_j]
          auto a = lin("msg_w1.weight", "msg_w1.bias", z, c.M);
          auto b = lin("msg_w2.weight", "msg_w2.bias", z, c.M);
          if (c.pair_inputs) {  // + U p_ij, p_ij = [e_ij, a_ij, d_ij / max d]
            std::vector<double> pij;
            if (c.input_probabilities) pij.push_back(g.probs[i * n + j]);
            if (c.input_adjacency) pij.push_back(with_adj ? g.adj[i * n + j] : 0.0);
            pij.push_back(g.dist[i * n + j] / dmax);
            const float* u1 = t("msg_w1.pair");
            const float* u2 = t("msg_w2.pair");
            for (int u = 0; u < c.M; ++u)
              for (std::size_t q = 0; q < pij.size(); ++q) {
                a[u] += double(u1[u * pij.size() + q]) * pij[q];
                b[u] += double(u2[u * pij.size() + q]) * pij[q];
              }
          }
          std::vector<double> m(c.M);
          for (int u = 0; u < c.M; ++u) m[u] = a[u] * sig(b[u]);  // eq. (1)
          if (c.aggregation == Aggregation::Gru) {
            const std::vector<double>* in = &m;
            for (int l = 0; l < c.gru_layers; ++l) {
              h[l][i] = gru(l, *in, h[l][i]);
              in = &h[l][i];
            }
          } else {
            for (int u = 0; u < c.M; ++u) agg[u] += m[u];
          }
        }
        if (c.aggregation == Aggregation::Mean)
          for (double& v : agg) v /= n;
        const std::vector<double>& last = c.aggregation == Aggregation::Gru ? h[c.gru_layers - 1][i] : agg;
        auto a = lin("mlp.0.weight", "mlp.0.bias", last, c.R);
        for (double& v : a) v = std::max(v, 0.0);
        auto b = lin("mlp.2.weight", "mlp.2.bias", a, c.R);
        for (double& v : b) v = std::max(v, 0.0);
        newr[i] = b;
      }
      r.swap(newr);
    }
    logits->assign(std::size_t(n) * n, 0.0);
    probs->assign(std::size_t(n) * n, 0.0);
    for (int i = 0; i < n; ++i) {
      auto z = lin("head.weight", "head.bias", r[i], N);
      double peak = -1e300, sum = 0;
      for (int j = 0; j < n; ++j) peak = std::max(peak, z[j]);
      for (int j = 0; j < n; ++j) sum += std::exp(z[j] - peak);
      for (int j = 0; j < n; ++j) {
        (*logits)[i * n + j] = z[j];
        (*probs)[i * n + j] = std::exp(z[j] - peak) / sum;
      }
    }
  }
};

struct Variant {
  const char* name;
  PlannerConfig config;
  int n;
  bool with_adj;
};

std::vector<Variant> variants() {
  std::vector<Variant> v;
  PlannerConfig c = tiny_config();
  v.push_back({"full", c, c.N, true});
  v.push_back({"masked", c, 4, true});
  v.push_back({"one_node", c, 1, true});
  PlannerConfig nc = c;
  nc.carry_hidden = false;
  v.push_back({"no_carry", nc, 5, true});
  PlannerConfig nv = c;
  nv.use_visual = false;
  nv.gru_layers = 1;
  v.push_back({"no_visual_one_layer", nv, c.N, true});
  PlannerConfig adj = c;
  adj.input_adjacency = true;
  adj.gru_layers = 3;
  v.push_back({"adjacency_three_layers", adj, 5, true});
  v.push_back({"adjacency_null", adj, c.N, false});
  PlannerConfig sum = c;
  sum.aggregation = Aggregation::Sum;
  v.push_back({"sum", sum, 5, true});
  PlannerConfig mean = c;
  mean.aggregation = Aggregation::Mean;
  mean.input_probabilities = false;
  v.push_back({"mean_no_probs", mean, c.N, true});
  PlannerConfig pairs = adj;  // the variant beyond the paper: e_ij, a_ij, d_ij in the messages
  pairs.pair_inputs = true;
  v.push_back({"pair_inputs", pairs, 5, true});
  v.push_back({"pair_inputs_adjacency_null", pairs, c.N, false});
  PlannerConfig pairs_gt = pairs;
  pairs_gt.input_probabilities = false;
  pairs_gt.aggregation = Aggregation::Sum;
  v.push_back({"pair_inputs_gt_sum", pairs_gt, 4, true});
  return v;
}

TEST(PlannerGnn, MatchesDirectEvaluationOfTheEquations) {
  uint64_t seed = 100;
  for (const Variant& var : variants()) {
    test::WeightImage w;
    ASSERT_TRUE(test::make_weights(var.config.spec(), seed++, 0.5f, &w)) << var.name;
    std::unique_ptr<PlannerGnn> model;
    ErrorDetail detail;
    ASSERT_EQ(PlannerGnn::load(w.file, &model, &detail), TP_OK) << var.name << ": " << detail.text;
    const Graph g = random_graph(var.config, var.n, seed++);
    std::vector<double> want_logits, want_probs;
    Ref{var.config, w.file}.run(g, var.with_adj, &want_logits, &want_probs);
    for (GemmBackend backend : {GemmBackend::Eigen, GemmBackend::Dnnl}) {
      if (!gemm_backend_available(backend)) continue;
      for (int threads : {1, 2, 4}) {
        std::unique_ptr<PlannerState> state;
        ASSERT_EQ(PlannerState::create(*model, {backend, threads}, &state, &detail), TP_OK) << detail.text;
        std::vector<float> probs(std::size_t(g.n) * g.n, -1.0f), logits(probs.size(), -1.0f);
        ASSERT_EQ(model->forward(g.input(var.config, var.with_adj), *state, probs.data(), logits.data(), &detail),
                  TP_OK)
            << detail.text;
        for (std::size_t k = 0; k < probs.size(); ++k) {
          ASSERT_NEAR(logits[k], want_logits[k], 1e-4) << var.name << " " << gemm_backend_name(backend)
                                                       << " threads " << threads << " at " << k;
          ASSERT_NEAR(probs[k], want_probs[k], 1e-5) << var.name;
        }
      }
    }
  }
}

class PlannerFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    config_ = tiny_config();
    ASSERT_TRUE(test::make_weights(config_.spec(), 7, 0.5f, &weights_));
    ASSERT_EQ(PlannerGnn::load(weights_.file, &model_, nullptr), TP_OK);
    graph_ = random_graph(config_, 5, 8);
  }
  PlannerConfig config_;
  test::WeightImage weights_;
  std::unique_ptr<PlannerGnn> model_;
  Graph graph_;
};

TEST_F(PlannerFixture, RejectsBadInputWithoutWritingOutput) {
  std::unique_ptr<PlannerState> state;
  ASSERT_EQ(PlannerState::create(*model_, {GemmBackend::Eigen, 1}, &state, nullptr), TP_OK);
  std::vector<float> out(36, -3.0f);
  ErrorDetail detail;
  auto expect = [&](PlannerInput in, Status status) {
    detail.clear();
    EXPECT_EQ(model_->forward(in, *state, out.data(), nullptr, &detail), status);
    EXPECT_NE(detail.text[0], '\0');
    for (float v : out) ASSERT_EQ(v, -3.0f);
  };
  PlannerInput in = graph_.input(config_);
  in.num_nodes = 0;
  expect(in, TP_ERR_EMPTY_MAP);
  in.num_nodes = config_.N + 1;
  expect(in, TP_ERR_CAPACITY);
  in = graph_.input(config_);
  in.target = 5;
  expect(in, TP_ERR_OUT_OF_RANGE);
  in.target = -1;
  expect(in, TP_ERR_OUT_OF_RANGE);
  in = graph_.input(config_);
  in.distances = nullptr;
  expect(in, TP_ERR_NULL_ARGUMENT);
  in = graph_.input(config_);
  in.features = nullptr;
  expect(in, TP_ERR_NULL_ARGUMENT);
  in = graph_.input(config_);
  in.probabilities = nullptr;
  expect(in, TP_ERR_NULL_ARGUMENT);
  Graph bad = graph_;
  bad.features[3] = std::numeric_limits<float>::quiet_NaN();
  expect(bad.input(config_), TP_ERR_NOT_FINITE);
  bad = graph_;
  bad.probs[2] = 1.5f;
  expect(bad.input(config_), TP_ERR_PROBABILITY_RANGE);
  bad.probs[2] = std::numeric_limits<float>::quiet_NaN();
  expect(bad.input(config_), TP_ERR_PROBABILITY_RANGE);
  bad = graph_;
  bad.dist[1] = -1.0f;
  expect(bad.input(config_), TP_ERR_INVALID_ARGUMENT);
  bad.dist[1] = std::numeric_limits<float>::infinity();
  expect(bad.input(config_), TP_ERR_NOT_FINITE);
  EXPECT_EQ(model_->forward(graph_.input(config_), *state, nullptr, nullptr, &detail), TP_ERR_NULL_ARGUMENT);
  // a state made for another model
  std::unique_ptr<PlannerGnn> other;
  ASSERT_EQ(PlannerGnn::load(weights_.file, &other, nullptr), TP_OK);
  EXPECT_EQ(other->forward(graph_.input(config_), *state, out.data(), nullptr, &detail), TP_ERR_STATE_MISMATCH);
}

TEST_F(PlannerFixture, CallerMemoryAndItsSize) {
  const std::size_t need = model_->workspace_bytes(2);
  EXPECT_GT(need, model_->workspace_bytes(1));
  EXPECT_EQ(model_->workspace_bytes(), model_->workspace_bytes(1));
  AlignedBuffer mem = allocate_aligned(need);
  std::unique_ptr<PlannerState> state;
  ErrorDetail detail;
  EXPECT_EQ(PlannerState::create_in(*model_, {GemmBackend::Eigen, 2}, mem.get(), need - 1, &state, &detail),
            TP_ERR_BUFFER_TOO_SMALL);
  EXPECT_EQ(state, nullptr);
  EXPECT_EQ(PlannerState::create_in(*model_, {GemmBackend::Eigen, 2}, mem.get() + 4, need, &state, &detail),
            TP_ERR_INVALID_ARGUMENT);
  ASSERT_EQ(PlannerState::create_in(*model_, {GemmBackend::Eigen, 2}, mem.get(), need, &state, &detail), TP_OK);
  EXPECT_EQ(state->threads(), 2);
  EXPECT_EQ(state->model(), model_.get());
  std::vector<float> a(25), b(25);
  ASSERT_EQ(model_->forward(graph_.input(config_), *state, a.data(), nullptr, nullptr), TP_OK);
  std::unique_ptr<PlannerState> owned;
  ASSERT_EQ(PlannerState::create(*model_, {GemmBackend::Eigen, 1}, &owned, nullptr), TP_OK);
  ASSERT_EQ(model_->forward(graph_.input(config_), *owned, b.data(), nullptr, nullptr), TP_OK);
  for (int k = 0; k < 25; ++k) EXPECT_NEAR(a[k], b[k], 1e-6);
}

TEST_F(PlannerFixture, RepeatedPassesGiveTheSameBitsAndDoNotAllocate) {
  for (GemmBackend backend : {GemmBackend::Eigen, GemmBackend::Dnnl}) {
    if (!gemm_backend_available(backend)) continue;
    for (int threads : {1, 2}) {
      std::unique_ptr<PlannerState> state;
      ASSERT_EQ(PlannerState::create(*model_, {backend, threads}, &state, nullptr), TP_OK);
      std::vector<float> first(25), again(25);
      const Graph small = random_graph(config_, 3, 9);
      const long before = tp::test::allocations();
      const int64_t misses = state->gemm_misses();
      ASSERT_EQ(model_->forward(graph_.input(config_), *state, first.data(), nullptr, nullptr), TP_OK);
      ASSERT_EQ(model_->forward(small.input(config_), *state, again.data(), nullptr, nullptr), TP_OK);
      ASSERT_EQ(model_->forward(graph_.input(config_), *state, again.data(), nullptr, nullptr), TP_OK);
      // the warm-up made every primitive: no new one for full or partial graphs
      EXPECT_EQ(state->gemm_misses(), misses);
      // oneDNN's execute allocates its own bookkeeping (an argument map) per call; the Eigen
      // path allocates nothing
      if (backend == GemmBackend::Eigen) {
        EXPECT_EQ(tp::test::allocations(), before) << "threads " << threads;
      }
      EXPECT_EQ(std::memcmp(first.data(), again.data(), sizeof(float) * 25), 0);
    }
  }
}

TEST(PlannerGnn, NonFiniteWeightsAreRefusedAndAnOverflowIsAnErrorNotANanNextHop) {
  const PlannerConfig c = tiny_config();
  test::WeightImage w;
  ASSERT_TRUE(test::make_weights(c.spec(), 7, 0.5f, &w));
  const std::string name = c.spec().tensors.back().name;
  test::poke_f32(&w, name.c_str(), 0, std::numeric_limits<float>::quiet_NaN());
  std::unique_ptr<PlannerGnn> model;
  ErrorDetail detail;
  EXPECT_EQ(PlannerGnn::load(w.file, &model, &detail), TP_ERR_NOT_FINITE);
  EXPECT_NE(std::string(detail.text).find(name + ": element 0"), std::string::npos) << detail.text;

  test::make_huge(&w);
  ASSERT_EQ(PlannerGnn::load(w.file, &model, &detail), TP_OK) << detail.text;
  // the state's warm-up pass is the first forward pass to meet the overflow
  std::unique_ptr<PlannerState> state;
  EXPECT_EQ(PlannerState::create(*model, {GemmBackend::Eigen, 1}, &state, &detail), TP_ERR_NOT_FINITE);
  EXPECT_NE(std::string(detail.text).find("not a number"), std::string::npos) << detail.text;
  EXPECT_EQ(state, nullptr);
}

TEST(PlannerConfig, NamedConfigsSpecAndFlops) {
  PlannerConfig c;
  ASSERT_TRUE(PlannerConfig::named("paper", &c));
  EXPECT_EQ(c.K, 512);
  EXPECT_EQ(c.H, 256);
  EXPECT_EQ(c.input_dim(), 512 + 32 + 1 + 32 + 32);
  EXPECT_EQ(c.node_dim(), 609 + 256);
  // the peers' count for the paper planner: 10.06 GFLOP per pass
  EXPECT_NEAR(c.flops(32) / 1e9, 10.06, 0.01);
  ModelSpec s = c.spec();
  EXPECT_EQ(s.tensors.size(), 4u + 4u * 2 + 6u);
  ASSERT_NE(s.find("msg_w1.weight"), nullptr);
  EXPECT_EQ(s.find("msg_w1.weight")->shape, (std::vector<int64_t>{256, 2 * 865}));
  EXPECT_EQ(s.find("gru.weight_ih_l1")->shape, (std::vector<int64_t>{768, 256}));
  EXPECT_EQ(s.find("head.weight")->shape, (std::vector<int64_t>{32, 256}));
  EXPECT_EQ(s.hparams.size(), 12u);
  ASSERT_TRUE(PlannerConfig::named("embedded", &c));
  EXPECT_EQ(c.M, 64);
  EXPECT_NEAR(c.flops(32) / 1e9, 0.63, 0.01);
  EXPECT_FALSE(PlannerConfig::named("large", &c));
  EXPECT_FALSE(PlannerConfig::named(nullptr, &c));
  PlannerConfig bad = PlannerConfig::paper();
  bad.aggregation = Aggregation::Sum;
  bad.H = 128;
  EXPECT_EQ(bad.validate(nullptr), TP_ERR_BAD_HYPERPARAMETER);
  bad = PlannerConfig::paper();
  bad.gru_layers = 5;
  EXPECT_EQ(bad.validate(nullptr), TP_ERR_BAD_HYPERPARAMETER);
  PlannerConfig sum = PlannerConfig::embedded();
  sum.aggregation = Aggregation::Mean;
  EXPECT_EQ(sum.validate(nullptr), TP_OK);
  EXPECT_EQ(sum.spec().find("gru.weight_ih_l0"), nullptr);
}

TEST(PlannerConfig, FromFileChecksKindHyperParametersAndTensors) {
  test::WeightImage w;
  ASSERT_TRUE(test::make_weights(tiny_config().spec(), 3, 0.5f, &w));
  PlannerConfig c;
  ASSERT_EQ(PlannerConfig::from_file(w.file, &c, nullptr), TP_OK);
  EXPECT_EQ(c.N, 6);
  EXPECT_EQ(c.steps, 3);
  EXPECT_TRUE(c.carry_hidden);
  // a missing tensor
  test::WeightImage missing;
  ASSERT_TRUE(test::make_weights(tiny_config().spec(), 3, 0.5f, &missing, {"gru.bias_hh_l1"}));
  std::unique_ptr<PlannerGnn> model;
  ErrorDetail detail;
  EXPECT_EQ(PlannerGnn::load(missing.file, &model, &detail), TP_ERR_MISSING_TENSOR);
  EXPECT_NE(std::string(detail.text).find("gru.bias_hh_l1"), std::string::npos);
  // hyper-parameters that disagree with the tensors
  ModelSpec spec = tiny_config().spec();
  for (HParam& p : spec.hparams)
    if (p.key == "R") p.value = 5;
  test::WeightImage shape;
  ASSERT_TRUE(test::make_weights(spec, 3, 0.5f, &shape));
  EXPECT_EQ(PlannerGnn::load(shape.file, &model, &detail), TP_ERR_BAD_SHAPE);
  // out-of-range hyper-parameter
  spec = tiny_config().spec();
  for (HParam& p : spec.hparams)
    if (p.key == "aggregation") p.value = 3;
  test::WeightImage range;
  ASSERT_TRUE(test::make_weights(spec, 3, 0.5f, &range));
  EXPECT_EQ(PlannerGnn::load(range.file, &model, &detail), TP_ERR_BAD_HYPERPARAMETER);
  EXPECT_EQ(model, nullptr);
}

// pair_inputs came after files were shipped: a file without the entry is the paper's model, a
// file of the paper's model is written without it, and a bad value or a missing pair tensor is
// refused
TEST(PlannerConfig, PairInputsIsAnOptionalHyperParameter) {
  const PlannerConfig paper = tiny_config();
  for (const HParam& h : paper.spec().hparams) EXPECT_NE(h.key, "pair_inputs");
  test::WeightImage w;
  ASSERT_TRUE(test::make_weights(paper.spec(), 3, 0.5f, &w));
  PlannerConfig c;
  c.pair_inputs = true;
  ASSERT_EQ(PlannerConfig::from_file(w.file, &c, nullptr), TP_OK);
  EXPECT_FALSE(c.pair_inputs);

  PlannerConfig pairs = paper;
  pairs.pair_inputs = true;
  EXPECT_EQ(pairs.pair_dim(), 2);  // e_ij, d_ij
  EXPECT_EQ(pairs.pair_column(PlannerConfig::PairInput::Adjacency), -1);
  EXPECT_EQ(pairs.pair_column(PlannerConfig::PairInput::Distance), 1);
  test::WeightImage wp;
  ASSERT_TRUE(test::make_weights(pairs.spec(), 3, 0.5f, &wp));
  std::unique_ptr<PlannerGnn> model;
  ErrorDetail detail;
  ASSERT_EQ(PlannerGnn::load(wp.file, &model, &detail), TP_OK) << detail.text;
  EXPECT_TRUE(model->config().pair_inputs);
  model.reset();
  test::WeightImage missing;
  ASSERT_TRUE(test::make_weights(pairs.spec(), 3, 0.5f, &missing, {"msg_w2.pair"}));
  EXPECT_EQ(PlannerGnn::load(missing.file, &model, &detail), TP_ERR_MISSING_TENSOR);
  EXPECT_NE(std::string(detail.text).find("msg_w2.pair"), std::string::npos);
  ModelSpec spec = pairs.spec();
  for (HParam& p : spec.hparams)
    if (p.key == "pair_inputs") p.value = 2;
  test::WeightImage range;
  ASSERT_TRUE(test::make_weights(spec, 3, 0.5f, &range));
  EXPECT_EQ(PlannerGnn::load(range.file, &model, &detail), TP_ERR_BAD_HYPERPARAMETER);
  // the paper's model given the pair tensors: they are not part of it
  test::WeightImage extra;
  ModelSpec no_flag = pairs.spec();
  no_flag.hparams = paper.spec().hparams;
  ASSERT_TRUE(test::make_weights(no_flag, 3, 0.5f, &extra));
  EXPECT_EQ(PlannerGnn::load(extra.file, &model, &detail), TP_ERR_UNEXPECTED_TENSOR);
  EXPECT_EQ(model, nullptr);
}

TEST(PlannerNodeInputs, LayoutOfXForAPaddedGraph) {
  PlannerConfig c = tiny_config();  // N = 6, K = 5, visual and probabilities on
  c.input_adjacency = true;
  const int n = 3, X = c.input_dim(), ld = X + 2;
  EXPECT_EQ(X, 5 + 6 + 6 + 1 + 6 + 6);
  // input_block names the columns this test checks below (the warm start copies by it)
  using B = PlannerConfig::InputBlock;
  // the symbolic block (width 0 here: symbolic_inputs off), then Count
  const int want_blocks[][2] = {{0, 5}, {5, 6}, {11, 6}, {17, 1}, {18, 6}, {24, 6}, {30, 0}, {30, 0}};
  static_assert(sizeof(want_blocks) / sizeof(want_blocks[0]) == int(B::Count) + 1, "one row per block");
  for (int b = 0; b <= int(B::Count); ++b) {
    int offset = -1, width = -1;
    c.input_block(B(b), &offset, &width);
    EXPECT_EQ(offset, want_blocks[b][0]) << b;
    EXPECT_EQ(width, want_blocks[b][1]) << b;
  }
  PlannerConfig no_probs = c;
  no_probs.input_probabilities = false;
  int offset = -1, width = -1;
  no_probs.input_block(B::Probabilities, &offset, &width);
  EXPECT_EQ(width, 0);
  no_probs.input_block(B::Adjacency, &offset, &width);
  EXPECT_EQ(offset, 5);
  std::vector<float> features(std::size_t(n) * c.K), probs(std::size_t(n) * n), dist(std::size_t(n) * n);
  for (std::size_t k = 0; k < features.size(); ++k) features[k] = 0.5f + float(k);
  for (std::size_t k = 0; k < probs.size(); ++k) probs[k] = 0.1f * float(k);
  for (std::size_t k = 0; k < dist.size(); ++k) dist[k] = 2.0f * float(k);  // max 16
  PlannerInput in;
  in.num_nodes = n;
  in.features = features.data();
  in.probabilities = probs.data();
  in.adjacency = nullptr;  // reads as zeros
  in.distances = dist.data();
  in.target = 1;
  std::vector<float> x(std::size_t(n) * ld, -7.0f);
  planner_node_inputs(c, in, x.data(), ld, nullptr);
  for (int i = 0; i < n; ++i) {
    const float* row = x.data() + std::size_t(i) * ld;
    std::vector<float> want(std::size_t(X), 0.0f);
    int o = 0;
    for (int k = 0; k < c.K; ++k) want[std::size_t(o + k)] = features[std::size_t(i) * c.K + k];
    o += c.K;
    for (int j = 0; j < n; ++j) want[std::size_t(o + j)] = probs[std::size_t(i) * n + j];
    o += c.N + c.N;  // e, then a (null: zeros)
    want[std::size_t(o++)] = i == in.target ? 1.0f : 0.0f;
    for (int j = 0; j < n; ++j) want[std::size_t(o + j)] = dist[std::size_t(i) * n + j] / 16.0f;
    o += c.N;
    want[std::size_t(o + i)] = 1.0f;
    for (int k = 0; k < X; ++k) EXPECT_EQ(row[k], want[std::size_t(k)]) << "x[" << i << "][" << k << "]";
    EXPECT_EQ(row[X], -7.0f) << "columns past input_dim() are not written";
  }
  // an all-zero distance block stays zero
  std::fill(dist.begin(), dist.end(), 0.0f);
  planner_node_inputs(c, in, x.data(), ld, nullptr);
  for (int j = 0; j < n; ++j) EXPECT_EQ(x[std::size_t(c.K + 2 * c.N + 1 + j)], 0.0f);
}

// ---- symbolic_inputs: the block of the symbolic planners' costs and next hops ----------------

// Path costs to `target` by Floyd-Warshall over edge_cost(): a reference independent of the
// Dijkstra of map/symbolic_planners.cpp.
std::vector<double> brute_force_costs(const Graph& g, int target, const PlanParams& params) {
  const int n = g.n;
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> d(std::size_t(n) * n, inf);
  for (int i = 0; i < n; ++i) {
    d[std::size_t(i) * n + i] = 0.0;
    for (int j = 0; j < n; ++j) {
      if (i == j) continue;
      const float c = edge_cost(g.probs[std::size_t(i) * n + j], g.dist[std::size_t(i) * n + j], params);
      if (std::isfinite(c)) d[std::size_t(i) * n + j] = c;
    }
  }
  for (int k = 0; k < n; ++k)
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        d[std::size_t(i) * n + j] = std::min(d[std::size_t(i) * n + j], d[std::size_t(i) * n + k] + d[std::size_t(k) * n + j]);
  std::vector<double> out(n);
  for (int i = 0; i < n; ++i) out[i] = d[std::size_t(i) * n + target];
  return out;
}

PlannerConfig symbolic_config() {
  PlannerConfig c = tiny_config();
  c.N = 12;
  c.use_visual = false;
  c.symbolic_inputs = true;
  return c;
}

TEST(PlannerNodeInputs, SymbolicBlockHoldsEachPlannersCostAndNextHop) {
  const PlannerConfig c = symbolic_config();
  const int n = 9, N = c.N, S = kPlannerSymbolicMethods;
  Graph g = random_graph(c, n, 17);
  // node 4 has no edge in or out: unreachable for every method; low probabilities elsewhere
  // make the thresholds differ
  for (int j = 0; j < n; ++j) {
    if (j == 4) continue;
    g.probs[std::size_t(4) * n + j] = g.probs[std::size_t(j) * n + 4] = 0.0f;
  }
  g.target = 2;
  int col = 0, width = 0;
  c.input_block(PlannerConfig::InputBlock::Symbolic, &col, &width);
  ASSERT_EQ(width, S * (N + 1));
  ASSERT_EQ(col + width, c.input_dim());
  const int ld = c.input_dim() + 2;
  std::vector<float> x(std::size_t(n) * ld, -7.0f);
  std::vector<std::uint64_t> scratch((planner_symbolic_scratch_bytes(c) + 7) / 8);
  planner_node_inputs(c, g.input(c), x.data(), ld, scratch.data());
  float dmax = 0.0f;
  for (float d : g.dist) dmax = std::max(dmax, d);
  int reachable = 0, differ = 0;
  std::vector<int> first_hops(n, -2);
  for (int k = 0; k < S; ++k) {
    const PlanParams params = planner_symbolic_method(k);
    const std::vector<double> cost = brute_force_costs(g, g.target, params);
    for (int i = 0; i < n; ++i) {
      const float* row = x.data() + std::size_t(i) * ld + col;
      const float* hop = row + S + k * N;
      int ones = 0, next = -1;
      for (int j = 0; j < N; ++j) {
        ASSERT_TRUE(hop[j] == 0.0f || hop[j] == 1.0f) << "method " << k << " node " << i;
        if (hop[j] == 1.0f) ++ones, next = j;
      }
      if (!std::isfinite(cost[i])) {
        EXPECT_EQ(row[k], 0.0f) << "method " << k << " node " << i << " is unreachable";
        EXPECT_EQ(ones, 0);
        continue;
      }
      EXPECT_NEAR(row[k], 1.0 / (1.0 + cost[i] / dmax), 1e-5) << "method " << k << " node " << i;
      if (i == g.target) {
        EXPECT_EQ(row[k], 1.0f);
        EXPECT_EQ(ones, 0);
        continue;
      }
      ++reachable;
      ASSERT_EQ(ones, 1) << "method " << k << " node " << i;
      ASSERT_LT(next, n);
      // the hop lies on a shortest path: its edge plus its own cost is node i's cost
      const double via = double(edge_cost(g.probs[std::size_t(i) * n + next], g.dist[std::size_t(i) * n + next], params));
      EXPECT_NEAR(via + cost[next], cost[i], 1e-4 * (1.0 + cost[i])) << "method " << k << " node " << i;
      if (first_hops[i] == -2) first_hops[i] = next;
      else if (first_hops[i] != next) ++differ;
    }
  }
  EXPECT_GT(reachable, S * (n - 3));
  EXPECT_GT(differ, 0) << "the methods should not all agree on this graph";
  for (int i = 0; i < n; ++i) EXPECT_EQ(x[std::size_t(i) * ld + c.input_dim()], -7.0f) << "past input_dim()";
  // no probabilities: no edges, the block is zero
  PlannerInput none = g.input(c);
  none.probabilities = nullptr;
  planner_node_inputs(c, none, x.data(), ld, scratch.data());
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < width; ++k) EXPECT_EQ(x[std::size_t(i) * ld + col + k], 0.0f);
}

TEST(PlannerConfig, SymbolicInputsIsOptionalAndNeedsProbabilities) {
  const PlannerConfig paper = tiny_config();
  for (const HParam& h : paper.spec().hparams) EXPECT_NE(h.key, "symbolic_inputs");
  EXPECT_EQ(planner_symbolic_scratch_bytes(paper), 0u);
  PlannerConfig c = symbolic_config();
  EXPECT_EQ(c.input_dim(), paper.input_dim() - paper.K - 3 * paper.N + 3 * c.N + kPlannerSymbolicMethods * (c.N + 1));
  EXPECT_EQ(c.validate(nullptr), TP_OK);
  c.input_probabilities = false;
  c.input_adjacency = true;
  ErrorDetail detail;
  EXPECT_EQ(c.validate(&detail), TP_ERR_BAD_HYPERPARAMETER);
  EXPECT_NE(std::string(detail.text).find("symbolic_inputs"), std::string::npos);
  // the methods: four thresholds, then four custom costs
  EXPECT_EQ(planner_symbolic_method(0).planner, PlannerKind::Threshold);
  EXPECT_EQ(planner_symbolic_method(2).threshold, 0.7f);
  EXPECT_EQ(planner_symbolic_method(kPlannerSymbolicMethods - 1).planner, PlannerKind::CustomCost);
  EXPECT_EQ(planner_symbolic_method(6).lambda, 16.0f);
}

// a symbolic model runs from a file, gives the same bits again and allocates nothing
TEST(PlannerGnn, SymbolicInputsRunFromAFileWithoutAllocating) {
  const PlannerConfig c = symbolic_config();
  test::WeightImage w;
  ASSERT_TRUE(test::make_weights(c.spec(), 5, 0.3f, &w));
  std::unique_ptr<PlannerGnn> model;
  ErrorDetail detail;
  ASSERT_EQ(PlannerGnn::load(w.file, &model, &detail), TP_OK) << detail.text;
  ASSERT_TRUE(model->config().symbolic_inputs);
  const Graph g = random_graph(c, 10, 4), small = random_graph(c, 5, 6);
  for (int threads : {1, 2}) {
    std::unique_ptr<PlannerState> state;
    ASSERT_EQ(PlannerState::create(*model, {GemmBackend::Eigen, threads}, &state, &detail), TP_OK) << detail.text;
    std::vector<float> first(100), again(100);
    const long before = tp::test::allocations();
    ASSERT_EQ(model->forward(g.input(c), *state, first.data(), nullptr, &detail), TP_OK) << detail.text;
    ASSERT_EQ(model->forward(small.input(c), *state, again.data(), nullptr, &detail), TP_OK) << detail.text;
    ASSERT_EQ(model->forward(g.input(c), *state, again.data(), nullptr, &detail), TP_OK) << detail.text;
    EXPECT_EQ(tp::test::allocations(), before) << "threads " << threads;
    EXPECT_EQ(std::memcmp(first.data(), again.data(), sizeof(float) * 100), 0);
  }
}

}  // namespace
}  // namespace tp

namespace tp {
namespace {

// edge_calibration: the model reads E' everywhere it reads e (the rows, the symbolic block, the
// pair inputs): it gives the bits of the same model without the flag given E' as its E
TEST(PlannerGnn, EdgeCalibrationFeedsTheCalibratedEToEveryReader) {
  for (int variant = 0; variant < 2; ++variant) {
    PlannerConfig c = symbolic_config();
    if (variant == 1) {
      c.symbolic_inputs = false;
      c.pair_inputs = true;
    }
    c.edge_calibration = true;
    ASSERT_EQ(c.validate(nullptr), TP_OK);
    test::WeightImage w;
    ASSERT_TRUE(test::make_weights(c.spec(), 9, 0.3f, &w));
    std::unique_ptr<PlannerGnn> model;
    ErrorDetail detail;
    ASSERT_EQ(PlannerGnn::load(w.file, &model, &detail), TP_OK) << detail.text;
    ASSERT_NE(model->weights().edge_calibration, nullptr);
    PlannerConfig plain_config = c;
    plain_config.edge_calibration = false;
    PlannerWeights plain_weights = model->weights();
    plain_weights.edge_calibration = nullptr;
    const PlannerGnn plain(plain_config, plain_weights);
    for (int n : {c.N, 7}) {
      Graph g = random_graph(c, n, 40 + n);
      Graph calibrated = g;
      calibrate_edges(n, g.probs.data(), g.dist.data(), model->weights().edge_calibration, calibrated.probs.data());
      ASSERT_NE(calibrated.probs, g.probs);
      std::unique_ptr<PlannerState> s1, s2;
      ASSERT_EQ(PlannerState::create(*model, {GemmBackend::Eigen, 1}, &s1, &detail), TP_OK) << detail.text;
      ASSERT_EQ(PlannerState::create(plain, {GemmBackend::Eigen, 1}, &s2, &detail), TP_OK) << detail.text;
      std::vector<float> a(std::size_t(n) * n), b(a.size()), unchanged = g.probs;
      const long before = tp::test::allocations();
      ASSERT_EQ(model->forward(g.input(c), *s1, a.data(), nullptr, &detail), TP_OK) << detail.text;
      EXPECT_EQ(tp::test::allocations(), before);
      ASSERT_EQ(plain.forward(calibrated.input(plain_config), *s2, b.data(), nullptr, &detail), TP_OK) << detail.text;
      EXPECT_EQ(std::memcmp(a.data(), b.data(), sizeof(float) * a.size()), 0) << "variant " << variant << " n " << n;
      EXPECT_EQ(g.probs, unchanged) << "the caller's E is read, never written";
      // and the calibration matters: the plain model on the raw E plans otherwise
      ASSERT_EQ(plain.forward(g.input(plain_config), *s2, b.data(), nullptr, &detail), TP_OK) << detail.text;
      EXPECT_NE(std::memcmp(a.data(), b.data(), sizeof(float) * a.size()), 0);
    }
  }
}

TEST(PlannerConfig, EdgeCalibrationIsOptionalAndNeedsProbabilities) {
  const PlannerConfig paper = tiny_config();
  for (const HParam& h : paper.spec().hparams) EXPECT_NE(h.key, "edge_calibration");
  for (const TensorSpec& t : paper.spec().tensors) EXPECT_NE(t.name, "edge_calibration.weight");
  PlannerConfig c = tiny_config();
  c.edge_calibration = true;
  const ModelSpec spec = c.spec();
  ASSERT_EQ(spec.tensors.back().name, "edge_calibration.weight");
  EXPECT_EQ(spec.tensors.back().shape, std::vector<int64_t>{kEdgeCalibrationFeatures});
  EXPECT_EQ(c.input_dim(), paper.input_dim());
  c.input_probabilities = false;
  c.input_adjacency = true;
  ErrorDetail detail;
  EXPECT_EQ(c.validate(&detail), TP_ERR_BAD_HYPERPARAMETER);
  EXPECT_NE(std::string(detail.text).find("edge_calibration"), std::string::npos);
  // init: the two directions' mean
  c.input_probabilities = true;
  c.input_adjacency = false;
  Rng rng(1);
  std::vector<float> init;
  init_tensor(c.spec().tensors.back(), rng, &init);
  std::vector<float> expected(kEdgeCalibrationFeatures, 0.f);
  expected[kEdgeCalibrationLogitSum] = 0.5f;
  EXPECT_EQ(init, expected);
}

}  // namespace
}  // namespace tp
