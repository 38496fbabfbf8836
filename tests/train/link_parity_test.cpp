// The trainer's link classifier against the runtime's LinkClassifier on the same parameter
// memory (features and f_link logits within 1e-5 scaled), its export through the C API's loader,
// and the whole model's gradient against central finite differences.
#include <cmath>
#include <memory>

#include <gtest/gtest.h>

#include "topoplan.h"
#include "common/temp_files.h"
#include "topoplan/core/arena.h"
#include "topoplan/models/model_init.h"
#include "train/link_train.h"

namespace tp::train {
namespace {

LinkConfig tiny_link() {
  LinkConfig c;
  c.image = 36;  // conv sides 8, 3, 1
  c.K = 6;
  c.link_hidden = 5;
  return c;
}

std::vector<float> random_views(const LinkConfig& c, int count, uint64_t seed) {
  Rng rng(seed);
  std::vector<float> obs(std::size_t(count) * c.channels * c.image * c.image);
  for (float& v : obs) v = rng.uniform(0.f, 1.f);
  return obs;
}

double scaled_err(float a, float b) { return std::fabs(double(a) - b) / std::max(1.0, std::fabs(double(b))); }

void check_runtime_parity(const LinkConfig& c, uint64_t seed) {
  LinkParams p(c);
  p.init(seed);
  Rng r(seed + 1);
  for (auto& v : p.values()) v += 0.02f * r.uniform(-1.f, 1.f);
  const int views = 3;
  const std::vector<float> obs = random_views(c, views, seed + 2);
  const float poses[3][3] = {{0.f, 0.f, 0.3f}, {1.5f, -0.5f, 2.f}, {-2.f, 1.f, -1.f}};
  const int pi[4] = {0, 1, 2, 0}, pj[4] = {1, 0, 0, 2};
  std::vector<float> rel(4 * kRelativePoseDim);
  for (int k = 0; k < 4; ++k) relative_pose(poses[pi[k]], poses[pj[k]], &rel[std::size_t(k) * kRelativePoseDim]);
  Tape tape;
  const LinkTapeParams tp = bind_link_params(tape, p, p.values().data(), nullptr);
  Var feats = link_encode(tape, c, tp, obs.data(), views);
  Var logits = link_logits(tape, tp, feats, pi, pj, rel.data(), 4);
  // the runtime on the same memory
  const LinkClassifier model(c, p.views());
  AlignedBuffer mem = allocate_aligned(model.workspace_bytes());
  Arena arena(mem.get(), model.workspace_bytes());
  GemmContext gemm(GemmBackend::Eigen);
  std::vector<float> f(std::size_t(views) * c.K);
  ErrorDetail d;
  const std::size_t obs_floats = std::size_t(c.channels) * c.image * c.image;
  for (int v = 0; v < views; ++v) {
    ASSERT_EQ(model.encode(obs.data() + v * obs_floats, arena, gemm, f.data() + v * c.K, &d), TP_OK) << d.text;
    for (int k = 0; k < c.K; ++k) EXPECT_LE(scaled_err(tape.ref(feats).row(v)[k], f[std::size_t(v) * c.K + k]), 1e-5);
  }
  int nonzero = 0;
  for (float x : f) nonzero += x != 0.f;
  EXPECT_GT(nonzero, 0);  // the ReLU features are not all dead
  for (int k = 0; k < 4; ++k) {
    float prob = 0.f, logit = 0.f;
    ASSERT_EQ(model.link_probability(f.data() + pi[k] * c.K, f.data() + pj[k] * c.K,
                                     &rel[std::size_t(k) * kRelativePoseDim], arena, gemm, &prob, &d, &logit),
              TP_OK);
    EXPECT_LE(scaled_err(tape.ref(logits).row(k)[0], logit), 1e-5) << k;
  }
}

TEST(LinkParity, TapeEqualsRuntimeTiny) { check_runtime_parity(tiny_link(), 3); }

TEST(LinkParity, TapeEqualsRuntimeEmbedded) { check_runtime_parity(LinkConfig::embedded(), 4); }

TEST(LinkParity, InitExportAndLoad) {
  const LinkConfig c = LinkConfig::embedded();
  LinkParams p(c);
  p.init(17);
  // the initialiser is `topoplan init`'s
  WeightWriter w(ModelKind::LinkClassifier);
  ASSERT_EQ(init_weights(c.spec(), 17, &w, nullptr), TP_OK);
  const std::vector<uint8_t> bytes = w.serialize();
  EXPECT_EQ(bytes, p.serialize_tpw());
  // the export loads through the C API and back into the trainer
  const std::string dir = test::fresh_dir("link_parity", "export");
  ErrorDetail d;
  ASSERT_EQ(p.export_tpw(dir + "/link.tpw", &d), TP_OK) << d.text;
  tp_model* m = nullptr;
  char detail[256];
  ASSERT_EQ(tp_model_load_file((dir + "/link.tpw").c_str(), &m, detail, sizeof detail), TP_OK) << detail;
  EXPECT_EQ(tp_model_get_kind(m), TP_MODEL_LINK);
  tp_model_free(m);
  WeightFile f;
  ASSERT_EQ(WeightFile::open((dir + "/link.tpw").c_str(), &f, &d), TP_OK);
  LinkParams q(c);
  ASSERT_EQ(q.load_tpw(f, &d), TP_OK) << d.text;
  EXPECT_EQ(q.values(), p.values());
  LinkParams other(LinkConfig::paper());
  EXPECT_EQ(other.load_tpw(f, &d), TP_ERR_BAD_HYPERPARAMETER);
}

TEST(LinkParity, GradientMatchesFiniteDifferences) {
  // the whole model (three convs, fc, head, BCE) on two views and three pairs, in double-checked
  // float: eps 1e-2 on a sample of every tensor's entries
  const LinkConfig c = tiny_link();
  LinkParams p(c);
  p.init(5);
  Rng r(6);
  for (auto& v : p.values()) v += 0.05f * r.uniform(-1.f, 1.f);
  const std::vector<float> obs = random_views(c, 2, 7);
  const int pi[3] = {0, 1, 0}, pj[3] = {1, 0, 0};
  const float rel[12] = {1.f, 0.5f, 0.8f, 0.6f, -1.f, 0.2f, 0.8f, -0.6f, 0.f, 0.f, 1.f, 0.f};
  const float labels[3] = {1.f, 0.f, 1.f};
  FloatVec grad(p.size(), 0.f);
  Tape tape;
  auto loss_of = [&](float* g) {
    tape.reset();
    const LinkTapeParams tp = bind_link_params(tape, p, p.values().data(), g);
    Var logits = link_logits(tape, tp, link_encode(tape, c, tp, obs.data(), 2), pi, pj, rel, 3);
    Var loss = tape.bce_logits(logits, labels, nullptr, 3.f);
    if (g) tape.backward(loss);
    return double(tape.scalar(loss));
  };
  loss_of(grad.data());
  int checked = 0;
  for (const ParamTensor& t : p.tensors()) {
    for (std::size_t e = 0; e < t.numel(); e += std::max<std::size_t>(1, t.numel() / 7)) {
      float& x = p.values()[t.offset + e];
      const float keep = x, eps = 1e-2f;
      x = keep + eps;
      const double up = loss_of(nullptr);
      x = keep - eps;
      const double dn = loss_of(nullptr);
      x = keep;
      const double fd = (up - dn) / (2.0 * eps), g = grad[t.offset + e];
      EXPECT_LE(std::fabs(g - fd), 2e-3 + 5e-2 * std::fabs(fd)) << t.name << "[" << e << "] " << g << " vs " << fd;
      ++checked;
    }
  }
  EXPECT_GT(checked, 40);
}

}  // namespace
}  // namespace tp::train
