#include "topoplan/models/link_classifier.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "models/conv_reference.h"
#include "models/model_test_util.h"

namespace tp {
namespace {

LinkConfig small_link() {
  LinkConfig c;
  c.channels = 4;
  c.image = 44;  // conv sides 10, 4, 2
  c.K = 12;
  c.link_hidden = 9;
  return c;
}

std::vector<float> random_obs(const LinkConfig& c, uint64_t seed) {
  Rng rng(seed);
  std::vector<float> obs(std::size_t(c.channels) * c.image * c.image);
  for (float& v : obs) v = rng.uniform(0.0f, 1.0f);
  return obs;
}

TEST(LinkClassifier, EncoderAndHeadMatchDirectLoops) {
  const LinkConfig c = small_link();
  EXPECT_EQ(c.conv_side(), 2);
  test::WeightImage w;
  ASSERT_TRUE(test::make_weights(c.spec(), 1, 0.1f, &w));
  std::unique_ptr<LinkClassifier> model;
  ErrorDetail detail;
  ASSERT_EQ(LinkClassifier::load(w.file, &model, &detail), TP_OK) << detail.text;
  const auto obs_i = random_obs(c, 2), obs_j = random_obs(c, 3);
  const auto want_i = test::ref_conv_stack(w.file, "encoder.", obs_i.data(), c.channels, c.image, c.K);
  const auto want_j = test::ref_conv_stack(w.file, "encoder.", obs_j.data(), c.channels, c.image, c.K);
  const float pose_a[3] = {1.0f, 2.0f, 0.3f}, pose_b[3] = {3.5f, -1.0f, 2.0f};
  float pose[kRelativePoseDim];
  relative_pose(pose_a, pose_b, pose);
  AlignedBuffer mem = allocate_aligned(model->workspace_bytes());
  for (GemmBackend backend : {GemmBackend::Eigen, GemmBackend::Dnnl}) {
    if (!gemm_backend_available(backend)) continue;
    Arena arena(mem.get(), model->workspace_bytes());
    GemmContext gemm(backend);
    std::vector<float> fi(c.K), fj(c.K);
    ASSERT_EQ(model->encode(obs_i.data(), arena, gemm, fi.data(), &detail), TP_OK) << detail.text;
    ASSERT_EQ(model->encode(obs_j.data(), arena, backend, fj.data(), &detail), TP_OK);
    EXPECT_EQ(arena.used(), 0u);
    for (int k = 0; k < c.K; ++k) {
      EXPECT_NEAR(fi[k], want_i[k], 1e-4);
      EXPECT_NEAR(fj[k], want_j[k], 1e-4);
    }
    // f_link on [v_i, v_j, pose]
    const float* w0 = w.file.find("link.0.weight")->f32();
    const float* b0 = w.file.find("link.0.bias")->f32();
    const float* w2 = w.file.find("link.2.weight")->f32();
    const float* b2 = w.file.find("link.2.bias")->f32();
    std::vector<double> z(fi.begin(), fi.end());
    z.insert(z.end(), fj.begin(), fj.end());
    z.insert(z.end(), pose, pose + kRelativePoseDim);
    double logit = b2[0];
    for (int o = 0; o < c.link_hidden; ++o) {
      double a = b0[o];
      for (std::size_t p = 0; p < z.size(); ++p) a += double(w0[o * z.size() + p]) * z[p];
      logit += double(w2[o]) * std::max(a, 0.0);
    }
    float prob = -1.0f, got_logit = 0.0f;
    ASSERT_EQ(model->link_probability(fi.data(), fj.data(), pose, arena, gemm, &prob, &detail, &got_logit), TP_OK);
    EXPECT_NEAR(got_logit, logit, 1e-5);
    EXPECT_NEAR(prob, 1.0 / (1.0 + std::exp(-logit)), 1e-6);
    float prob2 = -1.0f;
    ASSERT_EQ(model->link_probability(fi.data(), fj.data(), pose, arena, backend, &prob2, &detail), TP_OK);
    EXPECT_EQ(prob, prob2);
  }
}

TEST(LinkClassifier, RejectsBadInput) {
  const LinkConfig c = small_link();
  test::WeightImage w;
  ASSERT_TRUE(test::make_weights(c.spec(), 1, 0.1f, &w));
  std::unique_ptr<LinkClassifier> model;
  ASSERT_EQ(LinkClassifier::load(w.file, &model, nullptr), TP_OK);
  AlignedBuffer mem = allocate_aligned(model->workspace_bytes());
  Arena arena(mem.get(), model->workspace_bytes());
  auto obs = random_obs(c, 4);
  std::vector<float> f(c.K, 5.0f);
  ErrorDetail detail;
  EXPECT_EQ(model->encode(nullptr, arena, GemmBackend::Eigen, f.data(), &detail), TP_ERR_NULL_ARGUMENT);
  obs[17] = std::numeric_limits<float>::infinity();
  EXPECT_EQ(model->encode(obs.data(), arena, GemmBackend::Eigen, f.data(), &detail), TP_ERR_NOT_FINITE);
  obs[17] = 0.5f;
  Arena small(mem.get(), 256);
  EXPECT_EQ(model->encode(obs.data(), small, GemmBackend::Eigen, f.data(), &detail), TP_ERR_BUFFER_TOO_SMALL);
  for (float v : f) EXPECT_EQ(v, 5.0f);
  float p = -2.0f;
  const float pose[4] = {0, 0, 1, 0};
  std::vector<float> g = f;
  g[0] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(model->link_probability(f.data(), g.data(), pose, arena, GemmBackend::Eigen, &p, &detail), TP_ERR_NOT_FINITE);
  EXPECT_EQ(model->link_probability(f.data(), nullptr, pose, arena, GemmBackend::Eigen, &p, &detail), TP_ERR_NULL_ARGUMENT);
  EXPECT_EQ(p, -2.0f);
}

// Found by fuzz_tpw: a file whose weights hold a NaN loaded, and f_link gave TP_OK with a
// probability of NaN. Now the load refuses such a file (TP_ERR_NOT_FINITE, the tensor named), and
// finite weights so huge that f_link's products overflow give TP_ERR_NOT_FINITE, the output untouched.
TEST(LinkClassifier, NonFiniteWeightsAreRefusedAndAnOverflowIsAnErrorNotANanProbability) {
  const LinkConfig c = small_link();
  test::WeightImage w;
  ASSERT_TRUE(test::make_weights(c.spec(), 1, 0.1f, &w));
  test::poke_f32(&w, "link.2.bias", 0, std::numeric_limits<float>::quiet_NaN());
  std::unique_ptr<LinkClassifier> model;
  ErrorDetail detail;
  EXPECT_EQ(LinkClassifier::load(w.file, &model, &detail), TP_ERR_NOT_FINITE);
  EXPECT_NE(std::string(detail.text).find("link.2.bias"), std::string::npos) << detail.text;
  EXPECT_EQ(model, nullptr);

  test::make_huge(&w);
  ASSERT_EQ(LinkClassifier::load(w.file, &model, &detail), TP_OK) << detail.text;
  AlignedBuffer mem = allocate_aligned(model->workspace_bytes());
  Arena arena(mem.get(), model->workspace_bytes());
  const std::vector<float> f(c.K, 0.5f), g(c.K, 0.25f);
  const float pose[4] = {0, 0, 1, 0};
  float p = -2.0f;
  EXPECT_EQ(model->link_probability(f.data(), g.data(), pose, arena, GemmBackend::Eigen, &p, &detail), TP_ERR_NOT_FINITE);
  EXPECT_NE(std::string(detail.text).find("not a number"), std::string::npos) << detail.text;
  EXPECT_EQ(p, -2.0f);
  EXPECT_EQ(arena.used(), 0u);
}

TEST(LinkConfig, NamedSpecAndFile) {
  LinkConfig c;
  ASSERT_TRUE(LinkConfig::named("paper", &c));
  EXPECT_EQ(c.K, 512);
  EXPECT_EQ(c.conv_side(), 4);
  const ModelSpec s = c.spec();
  EXPECT_EQ(s.find("encoder.fc.weight")->shape, (std::vector<int64_t>{512, 1024}));
  EXPECT_EQ(s.find("link.0.weight")->shape, (std::vector<int64_t>{256, 2 * 512 + 4}));
  EXPECT_EQ(s.find("encoder.conv1.weight")->shape, (std::vector<int64_t>{32, 4, 8, 8}));
  ASSERT_TRUE(LinkConfig::named("embedded", &c));
  EXPECT_EQ(c.K, 64);
  EXPECT_FALSE(LinkConfig::named("tiny", &c));
  c.image = 30;
  EXPECT_EQ(c.validate(nullptr), TP_ERR_BAD_HYPERPARAMETER);
  test::WeightImage w;
  ASSERT_TRUE(test::make_weights(small_link().spec(), 1, 0.1f, &w));
  LinkConfig back;
  ASSERT_EQ(LinkConfig::from_file(w.file, &back, nullptr), TP_OK);
  EXPECT_EQ(back.K, 12);
  EXPECT_EQ(back.image, 44);
  EXPECT_NEAR(small_link().encoder_flops(), 2.0 * (32 * 10 * 10 * 256 + 64 * 4 * 4 * 512 + 64 * 2 * 2 * 576 + 12 * 256), 1.0);
}

TEST(RelativePose, IsNodeJInNodeIsFrame) {
  const float a[3] = {1.0f, 1.0f, float(M_PI / 2)}, b[3] = {1.0f, 3.0f, float(M_PI)};
  float p[4];
  relative_pose(a, b, p);
  EXPECT_NEAR(p[0], 2.0f, 1e-6);  // straight ahead of a, which faces +y
  EXPECT_NEAR(p[1], 0.0f, 1e-6);
  EXPECT_NEAR(p[2], 0.0f, 1e-6);  // cos(pi/2)
  EXPECT_NEAR(p[3], 1.0f, 1e-6);
}

}  // namespace
}  // namespace tp
