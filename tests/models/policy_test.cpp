#include "topoplan/models/policy.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "models/conv_reference.h"
#include "models/model_test_util.h"

namespace tp {
namespace {

PolicyConfig small_policy(int goal_dim) {
  PolicyConfig c;
  c.image = 44;
  c.fc = 10;
  c.hidden = 7;
  c.goal_dim = goal_dim;
  return c;
}

double sig(double x) { return 1.0 / (1.0 + std::exp(-x)); }

// one PyTorch GRU step over [z, goal] and the two heads
void reference_step(const WeightFile& f, const PolicyConfig& c, const std::vector<double>& z, const float* goal,
                    std::vector<double>* h, double logits[4], double* value) {
  std::vector<double> x = z;
  for (int k = 0; k < c.goal_dim; ++k) x.push_back(goal[k]);
  const int G = c.hidden, in = int(x.size());
  auto t = [&](const char* n) { return f.find(n)->f32(); };
  const float *wih = t("gru.weight_ih_l0"), *whh = t("gru.weight_hh_l0"), *bih = t("gru.bias_ih_l0"),
              *bhh = t("gru.bias_hh_l0");
  std::vector<double> gi(3 * G), gh(3 * G);
  for (int o = 0; o < 3 * G; ++o) {
    gi[o] = bih[o];
    gh[o] = bhh[o];
    for (int p = 0; p < in; ++p) gi[o] += double(wih[o * in + p]) * x[p];
    for (int p = 0; p < G; ++p) gh[o] += double(whh[o * G + p]) * (*h)[p];
  }
  for (int u = 0; u < G; ++u) {
    const double r = sig(gi[u] + gh[u]), zz = sig(gi[G + u] + gh[G + u]);
    const double n = std::tanh(gi[2 * G + u] + r * gh[2 * G + u]);
    (*h)[u] = (1 - zz) * n + zz * (*h)[u];
  }
  const float *aw = t("actor.weight"), *ab = t("actor.bias"), *cw = t("critic.weight"), *cb = t("critic.bias");
  for (int a = 0; a < 4; ++a) {
    logits[a] = ab[a];
    for (int u = 0; u < G; ++u) logits[a] += double(aw[a * G + u]) * (*h)[u];
  }
  *value = cb[0];
  for (int u = 0; u < G; ++u) *value += double(cw[u]) * (*h)[u];
}

TEST(Policy, StepsMatchDirectLoopsWithAndWithoutGoal) {
  for (int goal_dim : {3, 0}) {
    const PolicyConfig c = small_policy(goal_dim);
    test::WeightImage w;
    ASSERT_TRUE(test::make_weights(c.spec(), 5, 0.1f, &w));
    std::unique_ptr<Policy> model;
    ErrorDetail detail;
    ASSERT_EQ(Policy::load(w.file, &model, &detail), TP_OK) << detail.text;
    Rng rng(6);
    std::vector<float> obs(std::size_t(c.channels) * c.image * c.image);
    const float goal[3] = {2.0f, 0.6f, -0.8f};
    for (GemmBackend backend : {GemmBackend::Eigen, GemmBackend::Dnnl}) {
      if (!gemm_backend_available(backend)) continue;
      AlignedBuffer mem = allocate_aligned(model->workspace_bytes());
      Arena arena(mem.get(), model->workspace_bytes());
      GemmContext gemm(backend);
      std::vector<float> hidden(c.hidden, 0.0f);
      std::vector<double> ref_h(c.hidden, 0.0);
      for (int step = 0; step < 3; ++step) {  // the hidden state carries over steps
        for (float& v : obs) v = rng.uniform(0.0f, 1.0f);
        PolicyOutput out;
        ASSERT_EQ(model->step(obs.data(), goal_dim ? goal : nullptr, hidden.data(), arena, gemm, &out, &detail), TP_OK)
            << detail.text;
        EXPECT_EQ(arena.used(), 0u);
        const auto z = test::ref_conv_stack(w.file, "", obs.data(), c.channels, c.image, c.fc);
        double logits[4], value;
        reference_step(w.file, c, z, goal, &ref_h, logits, &value);
        for (int u = 0; u < c.hidden; ++u) EXPECT_NEAR(hidden[u], ref_h[u], 1e-5);
        for (int a = 0; a < 4; ++a) EXPECT_NEAR(out.logits[a], logits[a], 1e-5);
        EXPECT_NEAR(out.value, value, 1e-5);
      }
    }
  }
}

TEST(Policy, BadInputLeavesHiddenAlone) {
  const PolicyConfig c = small_policy(3);
  test::WeightImage w;
  ASSERT_TRUE(test::make_weights(c.spec(), 5, 0.1f, &w));
  std::unique_ptr<Policy> model;
  ASSERT_EQ(Policy::load(w.file, &model, nullptr), TP_OK);
  AlignedBuffer mem = allocate_aligned(model->workspace_bytes());
  Arena arena(mem.get(), model->workspace_bytes());
  std::vector<float> obs(std::size_t(c.channels) * c.image * c.image, 0.5f), hidden(c.hidden, 0.25f);
  const float goal[3] = {1, 0, 1};
  PolicyOutput out;
  ErrorDetail detail;
  EXPECT_EQ(model->step(obs.data(), nullptr, hidden.data(), arena, GemmBackend::Eigen, &out, &detail), TP_ERR_NULL_ARGUMENT);
  EXPECT_EQ(model->step(nullptr, goal, hidden.data(), arena, GemmBackend::Eigen, &out, &detail), TP_ERR_NULL_ARGUMENT);
  obs[5] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(model->step(obs.data(), goal, hidden.data(), arena, GemmBackend::Eigen, &out, &detail), TP_ERR_NOT_FINITE);
  obs[5] = 0.5f;
  const float bad_goal[3] = {1, std::numeric_limits<float>::infinity(), 0};
  EXPECT_EQ(model->step(obs.data(), bad_goal, hidden.data(), arena, GemmBackend::Eigen, &out, &detail), TP_ERR_NOT_FINITE);
  Arena small(mem.get(), 128);
  EXPECT_EQ(model->step(obs.data(), goal, hidden.data(), small, GemmBackend::Eigen, &out, &detail), TP_ERR_BUFFER_TOO_SMALL);
  for (float v : hidden) EXPECT_EQ(v, 0.25f);
  EXPECT_EQ(model->step(obs.data(), goal, hidden.data(), arena, GemmBackend::Eigen, &out, &detail), TP_OK);
  EXPECT_NE(hidden[0], 0.25f);
}

TEST(Policy, NonFiniteWeightsAreRefusedAndAnOverflowLeavesHiddenAlone) {
  const PolicyConfig c = small_policy(3);
  test::WeightImage w;
  ASSERT_TRUE(test::make_weights(c.spec(), 5, 0.1f, &w));
  test::poke_f32(&w, "actor.weight", 3, std::numeric_limits<float>::infinity());
  std::unique_ptr<Policy> model;
  ErrorDetail detail;
  EXPECT_EQ(Policy::load(w.file, &model, &detail), TP_ERR_NOT_FINITE);
  EXPECT_NE(std::string(detail.text).find("actor.weight: element 3"), std::string::npos) << detail.text;

  test::make_huge(&w);
  ASSERT_EQ(Policy::load(w.file, &model, &detail), TP_OK) << detail.text;
  AlignedBuffer mem = allocate_aligned(model->workspace_bytes());
  Arena arena(mem.get(), model->workspace_bytes());
  std::vector<float> obs(std::size_t(c.channels) * c.image * c.image, 0.5f), hidden(c.hidden, 0.25f);
  const float goal[3] = {1, 0, 1};
  PolicyOutput out;
  EXPECT_EQ(model->step(obs.data(), goal, hidden.data(), arena, GemmBackend::Eigen, &out, &detail), TP_ERR_NOT_FINITE);
  EXPECT_NE(std::string(detail.text).find("not a number"), std::string::npos) << detail.text;
  for (float v : hidden) EXPECT_EQ(v, 0.25f);
  EXPECT_EQ(arena.used(), 0u);
}

TEST(PolicyConfig, NamedSpecAndFlops) {
  PolicyConfig c;
  ASSERT_TRUE(PolicyConfig::named("paper", &c));
  EXPECT_EQ(c.hidden, 512);
  const ModelSpec s = c.spec();
  EXPECT_EQ(s.find("gru.weight_ih_l0")->shape, (std::vector<int64_t>{1536, 515}));
  EXPECT_EQ(s.find("fc.weight")->shape, (std::vector<int64_t>{512, 1024}));
  EXPECT_EQ(s.find("actor.weight")->shape, (std::vector<int64_t>{4, 512}));
  // the peers count 11.4 MFLOP for the CNN step (2-dim goal); ours has a 3-dim goal
  EXPECT_NEAR(c.flops() / 1e6, 11.4, 0.1);
  ASSERT_TRUE(PolicyConfig::named("embedded", &c));
  EXPECT_EQ(c.fc, 256);
  EXPECT_FALSE(PolicyConfig::named("", &c));
  c.goal_dim = -1;
  EXPECT_EQ(c.validate(nullptr), TP_ERR_BAD_HYPERPARAMETER);
}

}  // namespace
}  // namespace tp

// The STOP gate (controller_action): STOP is masked only while the goal vector reads more than
// the gate; then the action is the best other one, or a draw from the softmax of the other three;
// inside the gate it is greedy_action / sampled_action unchanged.
TEST(PolicyAction, StopGateMasksOnlyFarStops) {
  tp::PolicyOutput o{};
  const float logits[4] = {0.5f, 1.5f, -1.0f, 3.0f};  // STOP first, then turn left
  for (int a = 0; a < 4; ++a) o.logits[a] = logits[a];
  const float far[3] = {0.25f, 1.0f, 0.0f}, near[3] = {0.15f, 1.0f, 0.0f}, edge[3] = {0.18f, 1.0f, 0.0f};
  EXPECT_EQ(tp::controller_action(o, far, tp::kStopGateMetres, false, 0.0), tp::Action::TurnLeft);
  EXPECT_EQ(tp::controller_action(o, near, tp::kStopGateMetres, false, 0.0), tp::Action::Stop);
  EXPECT_EQ(tp::controller_action(o, edge, tp::kStopGateMetres, false, 0.0), tp::Action::Stop);  // not above it
  EXPECT_EQ(tp::controller_action(o, far, 0.0f, false, 0.0), tp::Action::Stop);                  // gate off
  EXPECT_EQ(tp::controller_action(o, nullptr, tp::kStopGateMetres, false, 0.0), tp::Action::Stop);  // no goal
  tp::PolicyOutput fwd = o;
  fwd.logits[0] = 5.0f;
  EXPECT_EQ(tp::controller_action(fwd, far, tp::kStopGateMetres, false, 0.0), tp::Action::Forward);
  // sampling over a fine grid of uniforms: inside the gate, sampled_action's draws; beyond it,
  // the softmax of the other three and never STOP
  const int n = 100000;
  int counts[4] = {};
  double z = 0;
  for (int a = 0; a < 3; ++a) z += std::exp(double(logits[a]));
  for (int i = 0; i < n; ++i) {
    const double u = (i + 0.5) / n;
    EXPECT_EQ(tp::controller_action(o, near, tp::kStopGateMetres, true, u), tp::sampled_action(o, u));
    counts[int(tp::controller_action(o, far, tp::kStopGateMetres, true, u))]++;
  }
  EXPECT_EQ(counts[3], 0);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(double(counts[a]) / n, std::exp(double(logits[a])) / z, 1e-3) << a;
  EXPECT_EQ(tp::controller_action(o, far, tp::kStopGateMetres, true, std::nextafter(1.0, 0.0)), tp::Action::TurnRight);
}
