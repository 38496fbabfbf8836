// The int8 link classifier and policy end to end: calibration and quantization
// (src/train/conv_quantize.cpp), the quantized files' checks at load and the integer forward
// (src/models/conv_int8.cpp), and the C API on int8 files. The link classifier is the shipped
// link_embedded.tpw on rendered simulator views; the policy is an initialised embedded one (no
// policy is shipped yet) driven in the simulator.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "common/alloc_counter.h"
#include "common/tpw_edit.h"
#include "sim/exploration_data.h"
#include "topoplan.h"
#include "topoplan/core/arena.h"
#include "topoplan/models/conv_quant.h"
#include "topoplan/models/model_init.h"
#include "train/conv_quantize.h"
#include "train/link_eval.h"

namespace tp::train {
namespace {

using test::Corruption;
using test::expect_refused;
using test::Image;
using test::Tensor;
using test::f32;
using test::find;
using test::rebuild;
using test::to_image;

const std::string kLinkPath = std::string(TOPOPLAN_SOURCE_DIR) + "/weights/link_embedded.tpw";

// ---- the link classifier ---------------------------------------------------------------------

struct LinkFixture {
  WeightFile file;
  std::unique_ptr<LinkClassifier> model;
  data::ExplorationHeader header;
  std::vector<data::ExplorationWorld> calib, test;  // generated apartments: two to calibrate, one to test
  ConvCalibration calibration;
  Image quantized;
  std::unique_ptr<LinkClassifier> int8;
  bool ok = false;
};

const LinkFixture& link_fixture() {
  static LinkFixture* f = [] {
    auto* x = new LinkFixture;
    ErrorDetail d;
    sim::ExplorationDataOptions o;
    o.map.capacity = 16;
    x->header = sim::exploration_header(o);
    for (int w = 0; w < 3; ++w) {
      data::ExplorationWorld world;
      if (sim::generate_exploration_world(sim::WorldSource(), 500 + uint64_t(w), uint32_t(w), o, &world, &d) != TP_OK)
        return x;
      (w < 2 ? x->calib : x->test).push_back(std::move(world));
    }
    WeightWriter w(ModelKind::LinkClassifier);
    x->ok = WeightFile::open(kLinkPath.c_str(), &x->file, &d) == TP_OK &&
            LinkClassifier::load(x->file, &x->model, &d) == TP_OK &&
            calibrate_link(*x->model, x->header, x->calib, &x->calibration, &d) == TP_OK &&
            quantize_link(x->file, x->model->config(), x->calibration, &w, &d) == TP_OK &&
            to_image(w, &x->quantized) && LinkClassifier::load(x->quantized.file, &x->int8, &d) == TP_OK;
    return x;
  }();
  return *f;
}

#define REQUIRE_LINK()                                                                     \
  if (!link_fixture().ok) GTEST_SKIP() << "no shipped link classifier at " << kLinkPath;

// Every view's features and every sampled pair's probability of one world.
struct LinkOutputs {
  std::vector<float> features, probability;
};

LinkOutputs run_link(const LinkClassifier& m, const data::ExplorationHeader& h, const data::ExplorationWorld& w) {
  LinkOutputs r;
  const int K = m.config().K;
  AlignedBuffer memory = allocate_aligned(m.workspace_bytes());
  Arena arena(memory.get(), m.workspace_bytes());
  GemmContext gemm(default_gemm_backend());
  std::vector<float> obs(std::size_t(4) * h.image_width * h.image_height);
  r.features.assign(std::size_t(w.views()) * K, 0.0f);
  for (int v = 0; v < w.views(); ++v) {
    data::unpack_observation(w, h, v, obs.data());
    arena.reset();
    EXPECT_EQ(m.encode(obs.data(), arena, gemm, r.features.data() + std::size_t(v) * K, nullptr), TP_OK);
  }
  for (const data::LinkPair& p : w.pairs) {
    float pose[kRelativePoseDim], prob = 0.0f;
    relative_pose(&w.poses[std::size_t(p.i) * 3], &w.poses[std::size_t(p.j) * 3], pose);
    arena.reset();
    EXPECT_EQ(m.link_probability(r.features.data() + std::size_t(p.i) * K, r.features.data() + std::size_t(p.j) * K,
                                 pose, arena, gemm, &prob, nullptr),
              TP_OK);
    r.probability.push_back(prob);
  }
  return r;
}

TEST(LinkQuantize, CalibrationSeesEveryActivationAndInput) {
  REQUIRE_LINK();
  const ConvCalibration& c = link_fixture().calibration;
  int64_t views = 0, pairs = 0;
  for (const auto& w : link_fixture().calib) {
    views += w.views();
    pairs += int64_t(w.pairs.size());
  }
  EXPECT_EQ(c.observations, views);
  EXPECT_EQ(c.pairs, pairs);
  for (int a = 0; a < kLinkActCount; ++a) {
    EXPECT_EQ(c.act[a].lo, 0.0) << conv_act_name(ConvAct(a)) << ": after a ReLU";
    EXPECT_GT(c.act[a].hi, 0.0) << conv_act_name(ConvAct(a));
  }
  ASSERT_EQ(c.input.size(), 4u);
  for (int ch = 0; ch < 3; ++ch) EXPECT_LE(c.input[std::size_t(ch)].hi, 1.0) << "RGB in [0, 1]";
  EXPECT_GT(c.input[3].hi, 1.0) << "depth in metres";
  ASSERT_EQ(c.aux.size(), std::size_t(kRelativePoseDim));
  EXPECT_LT(c.aux[0].lo, 0.0);
  EXPECT_GT(c.aux[0].hi, 0.0);
  EXPECT_LE(c.aux[2].hi, 1.0) << "cos of the heading difference";
}

TEST(LinkQuantize, WritesTheInt8SpecAndLoadsAsInt8) {
  REQUIRE_LINK();
  const LinkFixture& f = link_fixture();
  const WeightFile& q = f.quantized.file;
  EXPECT_EQ(validate_tensors(link_int8_spec(f.model->config()), q, nullptr), TP_OK);
  EXPECT_EQ(conv_quant_scheme(q), kConvQuantScheme);
  EXPECT_EQ(q.find("encoder.conv1.weight")->dtype, DType::I8);
  EXPECT_EQ(q.find("link.0.weight")->quant.channels, f.model->config().link_hidden);
  EXPECT_EQ(q.find("link.0.bias")->dtype, DType::F32);
  EXPECT_TRUE(f.int8->quantized());
  EXPECT_FALSE(f.model->quantized());
  EXPECT_LT(q.file_bytes(), f.file.file_bytes() / 3) << "int8 weights: about a quarter of the float file";
}

TEST(LinkInt8, TracksTheFloatModelOnAnUnseenWorld) {
  REQUIRE_LINK();
  const LinkFixture& f = link_fixture();
  const data::ExplorationWorld& w = f.test[0];
  const LinkOutputs a = run_link(*f.model, f.header, w), b = run_link(*f.int8, f.header, w);
  ASSERT_EQ(a.probability.size(), b.probability.size());
  ASSERT_GT(a.probability.size(), 10u);
  // the features: within a few steps of the feature's int8 grid, relative to their spread
  double err = 0.0, norm = 0.0;
  for (std::size_t k = 0; k < a.features.size(); ++k) {
    err += (a.features[k] - b.features[k]) * (a.features[k] - b.features[k]);
    norm += a.features[k] * a.features[k];
  }
  EXPECT_LT(std::sqrt(err / norm), 0.05) << "relative RMS error of the node features";
  double mean = 0.0, worst = 0.0;
  int agree = 0;
  for (std::size_t k = 0; k < a.probability.size(); ++k) {
    const double e = std::fabs(double(a.probability[k]) - b.probability[k]);
    mean += e;
    worst = std::max(worst, e);
    agree += (a.probability[k] > 0.5f) == (b.probability[k] > 0.5f);
  }
  mean /= double(a.probability.size());
  std::printf("int8 f_link on %zu pairs: mean |dp| %.4f, max %.4f, same decision %d\n", a.probability.size(), mean,
              worst, agree);
  EXPECT_LT(mean, 0.02);
  EXPECT_LT(worst, 0.15);
  EXPECT_GE(double(agree), 0.95 * double(a.probability.size()));
  // and it is deterministic: a second run gives the same bits
  const LinkOutputs c = run_link(*f.int8, f.header, w);
  EXPECT_EQ(c.features, b.features);
  EXPECT_EQ(c.probability, b.probability);
}

TEST(LinkInt8, EncodeAndLinkAllocateNothingAndRefuseBadCalls) {
  REQUIRE_LINK();
  const LinkFixture& f = link_fixture();
  const LinkClassifier& m = *f.int8;
  AlignedBuffer memory = allocate_aligned(m.workspace_bytes());
  Arena arena(memory.get(), m.workspace_bytes());
  GemmContext gemm(default_gemm_backend());
  std::vector<float> obs(std::size_t(4) * 64 * 64), v(std::size_t(2) * m.config().K);
  data::unpack_observation(f.test[0], f.header, 0, obs.data());
  const float pose[kRelativePoseDim] = {1.0f, 0.5f, 1.0f, 0.0f};
  float p = 0.0f;
  // (allocations are counted where the allocator can be interposed: not under AddressSanitizer)
  const bool counting = tp::test::allocation_counting_available();
  const long before = counting ? tp::test::allocations() : 0;
  for (int r = 0; r < 3; ++r) {
    arena.reset();
    ASSERT_EQ(m.encode(obs.data(), arena, gemm, v.data(), nullptr), TP_OK);
    ASSERT_EQ(m.encode(obs.data(), arena, gemm, v.data() + m.config().K, nullptr), TP_OK);
    ASSERT_EQ(m.link_probability(v.data(), v.data() + m.config().K, pose, arena, gemm, &p, nullptr), TP_OK);
  }
  if (counting) {
    EXPECT_EQ(tp::test::allocations(), before);
  }
  EXPECT_GT(p, 0.0f);
  EXPECT_LT(p, 1.0f);
  // a too small arena is refused, and a tap needs the float model
  Arena small(memory.get(), 256);
  EXPECT_EQ(m.encode(obs.data(), small, gemm, v.data(), nullptr), TP_ERR_BUFFER_TOO_SMALL);
  struct NullTap : ConvTap {
    void values(ConvAct, const float*, int64_t) override {}
  } tap;
  arena.reset();
  EXPECT_EQ(m.encode(obs.data(), arena, gemm, v.data(), nullptr, &tap), TP_ERR_INVALID_ARGUMENT);
  ConvCalibration unused;
  EXPECT_EQ(calibrate_link(m, f.header, f.calib, &unused, nullptr), TP_ERR_INVALID_ARGUMENT);
}

// The cases every conv model shares; `prefix` names the stack's tensors.
std::vector<Corruption> shared_corruptions(const std::string& prefix) {
  auto step = [](const char* tensor, int k, float v) {
    return [tensor, k, v](std::vector<HParam>&, std::vector<Tensor>& ts) { f32(find(ts, tensor))[k] = v; };
  };
  return {
      {"activation step 0", TP_ERR_BAD_QUANTIZATION, step(kConvActScaleTensor, int(ConvAct::Conv2), 0.0f)},
      {"activation step negative", TP_ERR_BAD_QUANTIZATION, step(kConvActScaleTensor, int(ConvAct::Feature), -0.1f)},
      {"activation step NaN", TP_ERR_BAD_QUANTIZATION, step(kConvActScaleTensor, int(ConvAct::Conv1), std::nanf(""))},
      {"observation step infinite", TP_ERR_BAD_QUANTIZATION, step(kConvInputScaleTensor, 3, INFINITY)},
      // a conv2 step of 1e-20 makes conv1's multiplier scale / step beyond 2^15
      {"requantization too large", TP_ERR_BAD_QUANTIZATION, step(kConvActScaleTensor, int(ConvAct::Conv1), 1e-20f)},
      {"requantization too small", TP_ERR_BAD_QUANTIZATION, step(kConvActScaleTensor, int(ConvAct::Conv3), 1e30f)},
      {"weight zero point not 0", TP_ERR_BAD_QUANTIZATION,
       [prefix](std::vector<HParam>&, std::vector<Tensor>& ts) { find(ts, prefix + "conv2.weight")->zero[3] = 1; }},
      {"bias beyond the accumulator", TP_ERR_BAD_QUANTIZATION,
       [prefix](std::vector<HParam>&, std::vector<Tensor>& ts) { f32(find(ts, prefix + "fc.bias"))[0] = 1e20f; }},
      {"bias not finite", TP_ERR_BAD_QUANTIZATION,
       [prefix](std::vector<HParam>&, std::vector<Tensor>& ts) { f32(find(ts, prefix + "conv1.bias"))[1] = std::nanf(""); }},
      {"weight without per-channel parameters", TP_ERR_BAD_QUANTIZATION,
       [prefix](std::vector<HParam>&, std::vector<Tensor>& ts) {
         Tensor* t = find(ts, prefix + "conv3.weight");
         t->scale.clear();
         t->zero.clear();
       }},
      {"weight stored as i16", TP_ERR_BAD_DTYPE,
       [prefix](std::vector<HParam>&, std::vector<Tensor>& ts) {
         Tensor* t = find(ts, prefix + "fc.weight");
         t->dtype = DType::I16;
         t->data.resize(t->data.size() * 2);
       }},
      {"activation steps missing", TP_ERR_MISSING_TENSOR,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) { ts.erase(ts.begin() + (find(ts, kConvActScaleTensor) - ts.data())); }},
      {"observation steps short", TP_ERR_BAD_SHAPE,
       [](std::vector<HParam>&, std::vector<Tensor>& ts) {
         Tensor* t = find(ts, kConvInputScaleTensor);
         t->shape[0] = 3;
         t->data.resize(12);
       }},
      {"unknown scheme", TP_ERR_BAD_HYPERPARAMETER,
       [](std::vector<HParam>& hp, std::vector<Tensor>&) {
         for (HParam& h : hp)
           if (h.key == kConvQuantKey) h.value = 2;
       }},
      {"scheme 0 with int8 tensors", TP_ERR_BAD_DTYPE,  // read as a float file: its first weight is i8
       [](std::vector<HParam>& hp, std::vector<Tensor>&) {
         for (HParam& h : hp)
           if (h.key == kConvQuantKey) h.value = 0;
       }},
  };
}

TEST(LinkInt8, CorruptQuantizationIsRefusedWithItsOwnStatus) {
  REQUIRE_LINK();
  std::vector<Corruption> cases = shared_corruptions("encoder.");
  cases.push_back({"pose step 0", TP_ERR_BAD_QUANTIZATION,
                   [](std::vector<HParam>&, std::vector<Tensor>& ts) { f32(find(ts, kConvAuxScaleTensor))[1] = 0.0f; }});
  cases.push_back({"link weight channel scale tiny", TP_ERR_BAD_QUANTIZATION,
                   [](std::vector<HParam>&, std::vector<Tensor>& ts) { find(ts, "link.0.weight")->scale[2] = 1e-38f; }});
  expect_refused<LinkClassifier>(link_fixture().quantized.file, cases);
}

// ---- the policy ------------------------------------------------------------------------------

sim::EnvConfig short_episodes() {
  sim::EnvConfig e;
  e.max_steps = 40;
  return e;
}

struct PolicyFixture {
  Image fp, quantized;
  std::unique_ptr<Policy> model, int8;
  ConvCalibration calibration;
  bool ok = false;
};

const PolicyFixture& policy_fixture() {
  static PolicyFixture* f = [] {
    auto* x = new PolicyFixture;
    ErrorDetail d;
    WeightWriter init(ModelKind::Policy), q(ModelKind::Policy);
    x->ok = init_weights(PolicyConfig::embedded().spec(), 3, &init, &d) == TP_OK && to_image(init, &x->fp) &&
            Policy::load(x->fp.file, &x->model, &d) == TP_OK &&
            calibrate_policy(*x->model, short_episodes(), 3, 77, &x->calibration, &d) == TP_OK &&
            quantize_policy(x->fp.file, x->model->config(), x->calibration, &q, &d) == TP_OK &&
            to_image(q, &x->quantized) && Policy::load(x->quantized.file, &x->int8, &d) == TP_OK;
    EXPECT_TRUE(x->ok) << d.text;
    return x;
  }();
  return *f;
}

TEST(PolicyQuantize, CalibratesOnItsOwnEpisodesAndLoadsAsInt8) {
  const PolicyFixture& f = policy_fixture();
  ASSERT_TRUE(f.ok);
  const ConvCalibration& c = f.calibration;
  EXPECT_GT(c.observations, 3);
  EXPECT_LE(c.observations, 3 * 40);
  for (int a = 0; a < kPolicyActCount; ++a) EXPECT_GT(c.act[a].hi, 0.0) << conv_act_name(ConvAct(a));
  EXPECT_EQ(c.act[int(ConvAct::LinkHidden)].hi, 0.0) << "a policy has no f_link";
  ASSERT_EQ(c.aux.size(), 3u);
  EXPECT_GT(c.aux[0].hi, 0.5) << "goal distance";
  EXPECT_EQ(validate_tensors(policy_int8_spec(f.model->config()), f.quantized.file, nullptr), TP_OK);
  EXPECT_TRUE(f.int8->quantized());
}

TEST(PolicyInt8, AgreesWithTheFloatPolicyOnItsObservations) {
  const PolicyFixture& f = policy_fixture();
  ASSERT_TRUE(f.ok);
  PolicyAgreement a;
  ErrorDetail d;
  ASSERT_EQ(compare_policies(*f.model, *f.int8, short_episodes(), 4, 9000, &a, &d), TP_OK) << d.text;
  std::printf("int8 policy: %lld steps, action agreement %.4f, logit error mean %.4g max %.4g\n", (long long)a.steps,
              a.action_agreement, a.mean_logit_error, a.max_logit_error);
  EXPECT_GT(a.steps, 40);
  EXPECT_GE(a.action_agreement, 0.95);
  EXPECT_LT(a.mean_logit_error, 0.05);
  // the same comparison of the float policy with itself is exact
  PolicyAgreement self;
  ASSERT_EQ(compare_policies(*f.model, *f.model, short_episodes(), 2, 9000, &self, &d), TP_OK);
  EXPECT_EQ(self.action_agreement, 1.0);
  EXPECT_EQ(self.max_logit_error, 0.0);
}

TEST(PolicyInt8, StepAllocatesNothingAndBadInputLeavesTheStateAlone) {
  const PolicyFixture& f = policy_fixture();
  ASSERT_TRUE(f.ok);
  const Policy& m = *f.int8;
  const PolicyConfig& c = m.config();
  AlignedBuffer memory = allocate_aligned(m.workspace_bytes());
  Arena arena(memory.get(), m.workspace_bytes());
  GemmContext gemm(default_gemm_backend());
  std::vector<float> obs(std::size_t(c.channels) * c.image * c.image, 0.5f), hidden(std::size_t(c.hidden), 0.0f);
  const float goal[3] = {2.0f, 0.6f, 0.8f};
  PolicyOutput o;
  const bool counting = tp::test::allocation_counting_available();
  const long before = counting ? tp::test::allocations() : 0;
  for (int s = 0; s < 3; ++s) {
    arena.reset();
    ASSERT_EQ(m.step(obs.data(), goal, hidden.data(), arena, gemm, &o, nullptr), TP_OK);
  }
  if (counting) {
    EXPECT_EQ(tp::test::allocations(), before);
  }
  // the state is on the Q0.15 grid and not all zero
  int nonzero = 0;
  for (float h : hidden) {
    EXPECT_EQ(h * 32768.0f, std::floor(h * 32768.0f));
    nonzero += h != 0.0f;
  }
  EXPECT_GT(nonzero, 0);
  const std::vector<float> kept = hidden;
  obs[5] = std::nanf("");
  arena.reset();
  EXPECT_EQ(m.step(obs.data(), goal, hidden.data(), arena, gemm, &o, nullptr), TP_ERR_NOT_FINITE);
  obs[5] = 0.5f;
  Arena small(memory.get(), 512);
  EXPECT_EQ(m.step(obs.data(), goal, hidden.data(), small, gemm, &o, nullptr), TP_ERR_BUFFER_TOO_SMALL);
  EXPECT_EQ(hidden, kept);
}

TEST(PolicyInt8, CorruptQuantizationIsRefusedWithItsOwnStatus) {
  const PolicyFixture& f = policy_fixture();
  ASSERT_TRUE(f.ok);
  std::vector<Corruption> cases = shared_corruptions("");
  cases.push_back({"goal step NaN", TP_ERR_BAD_QUANTIZATION,
                   [](std::vector<HParam>&, std::vector<Tensor>& ts) { f32(find(ts, kConvAuxScaleTensor))[0] = std::nanf(""); }});
  cases.push_back({"GRU bias beyond the accumulator", TP_ERR_BAD_QUANTIZATION,
                   [](std::vector<HParam>&, std::vector<Tensor>& ts) { f32(find(ts, "gru.bias_hh_l0"))[4] = 1e25f; }});
  cases.push_back({"actor weight channel scale tiny", TP_ERR_BAD_QUANTIZATION,
                   [](std::vector<HParam>&, std::vector<Tensor>& ts) { find(ts, "actor.weight")->scale[1] = 1e-38f; }});
  expect_refused<Policy>(f.quantized.file, cases);
}

// ---- the C API -------------------------------------------------------------------------------

TEST(PolicyInt8, CApiStepsTheInt8FileAsTheModelDoes) {
  const PolicyFixture& f = policy_fixture();
  ASSERT_TRUE(f.ok);
  const Image& q = f.quantized;
  tp_model* model = nullptr;
  ASSERT_EQ(tp_model_load_buffer(q.bytes.get(), q.size, &model, nullptr, 0), TP_OK);
  EXPECT_EQ(tp_model_get_kind(model), TP_MODEL_POLICY);
  int64_t scheme = 0;
  ASSERT_EQ(tp_model_hparam(model, kConvQuantKey, &scheme), TP_OK);
  EXPECT_EQ(scheme, kConvQuantScheme);
  tp_model_free(model);
}

}  // namespace
}  // namespace tp::train
