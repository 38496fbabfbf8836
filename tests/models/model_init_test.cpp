#include "topoplan/models/model_init.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "topoplan/models/link_classifier.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/policy.h"

namespace tp {
namespace {

double dot(const float* a, const float* b, int n, int stride_a = 1, int stride_b = 1) {
  double s = 0;
  for (int i = 0; i < n; ++i) s += double(a[i * stride_a]) * b[i * stride_b];
  return s;
}

TEST(OrthogonalMatrix, WideHasOrthonormalRowsTallOrthonormalColumns) {
  Rng rng(1);
  std::vector<float> wide(4 * 9), tall(9 * 4);
  orthogonal_matrix(4, 9, rng, wide.data());
  orthogonal_matrix(9, 4, rng, tall.data());
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) {
      EXPECT_NEAR(dot(&wide[a * 9], &wide[b * 9], 9), a == b ? 1.0 : 0.0, 1e-5);
      EXPECT_NEAR(dot(&tall[a], &tall[b], 9, 4, 4), a == b ? 1.0 : 0.0, 1e-5);
    }
}

TEST(InitTensor, FollowsTheAuthorsInit) {
  Rng rng(2);
  std::vector<float> v;
  init_tensor({"b", {5}, InitKind::Bias}, rng, &v);
  for (float x : v) EXPECT_EQ(x, 0.1f);
  init_tensor({"gb", {6}, InitKind::GruBias}, rng, &v);
  for (float x : v) EXPECT_EQ(x, 0.0f);
  init_tensor({"ih", {30, 7}, InitKind::GruInput}, rng, &v);
  const float bound = std::sqrt(6.0f / 37.0f);
  float peak = 0;
  for (float x : v) peak = std::max(peak, std::abs(x));
  EXPECT_LE(peak, bound);
  EXPECT_GT(peak, 0.8f * bound);
  init_tensor({"hh", {3 * 4, 4}, InitKind::GruHidden}, rng, &v);
  for (int g = 0; g < 3; ++g)  // each gate block is orthogonal on its own
    for (int a = 0; a < 4; ++a)
      EXPECT_NEAR(dot(&v[(g * 4 + a) * 4], &v[(g * 4 + a) * 4], 4), 1.0, 1e-5);
  init_tensor({"conv", {8, 2, 3, 3}, InitKind::Linear}, rng, &v);  // seen as [8 x 18]
  ASSERT_EQ(v.size(), 144u);
  for (int a = 0; a < 8; ++a) EXPECT_NEAR(dot(&v[a * 18], &v[a * 18], 18), 1.0, 1e-5);
}

TEST(InitWeights, DeterministicPerSeedAndLoadable) {
  auto image = [](const ModelSpec& spec, uint64_t seed) {
    WeightWriter w(spec.kind);
    EXPECT_EQ(init_weights(spec, seed, &w, nullptr), TP_OK);
    return w.serialize();
  };
  const ModelSpec spec = PlannerConfig::embedded().spec();
  const auto a = image(spec, 5), b = image(spec, 5), c = image(spec, 6);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  AlignedBuffer mem = allocate_aligned(a.size());
  std::memcpy(mem.get(), a.data(), a.size());
  WeightFile file;
  ASSERT_EQ(WeightFile::from_buffer(mem.get(), a.size(), &file, nullptr), TP_OK);
  std::unique_ptr<PlannerGnn> planner;
  ErrorDetail detail;
  EXPECT_EQ(PlannerGnn::load(file, &planner, &detail), TP_OK) << detail.text;
  for (const ModelSpec& s : {LinkConfig::embedded().spec(), PolicyConfig::embedded().spec()}) {
    const auto bytes = image(s, 1);
    AlignedBuffer m = allocate_aligned(bytes.size());
    std::memcpy(m.get(), bytes.data(), bytes.size());
    WeightFile f;
    ASSERT_EQ(WeightFile::from_buffer(m.get(), bytes.size(), &f, nullptr), TP_OK);
    EXPECT_EQ(validate_tensors(s, f, &detail), TP_OK) << detail.text;
  }
  EXPECT_EQ(init_weights(spec, 1, nullptr, &detail), TP_ERR_NULL_ARGUMENT);
}

}  // namespace
}  // namespace tp
