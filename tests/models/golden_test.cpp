// Parity of the three networks with an independent reference: PyTorch (float64) written from the
// paper's equations by tools/golden/make_golden.py; the files are in tests/data/golden
// (docs/golden-vectors.md). Each case runs with every available GEMM backend.
//
// Tolerance: |c++ - reference| <= 1e-4 * max(1, |reference|) for every logit, probability,
// feature, value and hidden entry (absolute below 1, relative above).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "models/golden_helpers.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/policy.h"

namespace tp {
namespace {

constexpr double kTolerance = 1e-4;

using golden::GoldenFile;
using golden::GoldenWeights;
using golden::max_scaled_error;

std::vector<GemmBackend> backends() {
  std::vector<GemmBackend> out{GemmBackend::Eigen};
  if (gemm_backend_available(GemmBackend::Dnnl)) out.push_back(GemmBackend::Dnnl);
  return out;
}

struct Case {
  const char* name;     // the .tpgv file
  const char* weights;  // the .tpw file
};

struct Param {
  Case c;
  GemmBackend backend;
  int threads;
};

// readable test names in ctest and gtest output
void PrintTo(const Param& p, std::ostream* os) {
  *os << p.c.name << " (" << gemm_backend_name(p.backend) << ", " << p.threads << " thread" << (p.threads > 1 ? "s" : "")
      << ")";
}

std::string param_name(const testing::TestParamInfo<Param>& info) {
  std::string name = std::string(info.param.c.name) + "_" + gemm_backend_name(info.param.backend);
  if (info.param.threads > 1) name += "_" + std::to_string(info.param.threads) + "threads";
  return name;
}

// Every case with every backend; with `threads` > 1 also a multi-threaded run per backend.
std::vector<Param> params_for(const std::vector<Case>& cases, int threads = 1) {
  std::vector<Param> out;
  for (const Case& c : cases) {
    for (GemmBackend b : backends()) {
      out.push_back({c, b, 1});
      if (threads > 1) out.push_back({c, b, threads});
    }
  }
  return out;
}

// Loads the golden vectors and the weights of a case; checks that the reader's CRC is zlib's.
void load_case(const Case& c, GoldenFile* gold, GoldenWeights* weights) {
  std::string error;
  ASSERT_TRUE(gold->load(golden::data_path(std::string(c.name) + ".tpgv"), &error)) << error;
  ErrorDetail detail;
  ASSERT_EQ(golden::open_golden_weights(golden::data_path(std::string(c.weights) + ".tpw"), weights, &detail),
            TP_OK)
      << detail.text;
  const std::vector<int32_t> crc = gold->i32("tpw_crc32");
  ASSERT_EQ(crc.size(), 1u);
  EXPECT_EQ(weights->original_crc, uint32_t(crc[0]));
}

void expect_close(const char* what, const std::vector<float>& got, const std::vector<float>& want) {
  ASSERT_EQ(got.size(), want.size()) << what;
  int64_t worst = -1;
  const double err = max_scaled_error(got.data(), want.data(), int64_t(want.size()), &worst);
  std::printf("    %-10s max scaled error %.3g (over %zu values)\n", what, err, want.size());
  EXPECT_LE(err, kTolerance) << what << ": entry " << worst << " is " << got[std::size_t(worst)] << ", reference "
                             << want[std::size_t(worst)];
}

// ---------------------------------------------------------------------------------------------
// planner
// ---------------------------------------------------------------------------------------------

const std::vector<Case> kPlannerCases = {
    {"planner_paper", "planner_paper"},          // paper config, 32 nodes
    {"planner_embedded", "planner_embedded"},    // embedded config, 32 nodes
    {"planner_embedded_padded", "planner_embedded"},  // same weights, 20 of 32 nodes
    {"planner_no_visual", "planner_no_visual"},  // use_visual = 0, every width different
    {"planner_no_carry", "planner_no_carry"},    // carry_hidden = 0
    {"planner_adjacency", "planner_adjacency"},  // adjacency input only, 3 GRU layers, 9 of 12
    {"planner_sum", "planner_sum"},              // Aggregation::Sum, 10 of 12 nodes
    {"planner_mean", "planner_mean"},            // Aggregation::Mean, 10 of 12 nodes
};

struct PlannerRun {
  std::vector<float> probs, logits;
};

// Runs the planner on the golden graph.
Status run_planner(const PlannerGnn& model, const GoldenFile& gold, GemmBackend backend, int threads,
                   PlannerRun* run, ErrorDetail* detail) {
  const int n = gold.i32("num_nodes")[0];
  const std::vector<float> features = gold.f32("features");
  const std::vector<float> probabilities = gold.f32("probabilities");
  const std::vector<float> adjacency = gold.f32("adjacency");
  const std::vector<float> distances = gold.f32("distances");
  PlannerInput input;
  input.num_nodes = n;
  input.features = features.empty() ? nullptr : features.data();
  input.probabilities = probabilities.empty() ? nullptr : probabilities.data();
  input.adjacency = adjacency.empty() ? nullptr : adjacency.data();
  input.distances = distances.data();
  input.target = gold.i32("target")[0];
  std::unique_ptr<PlannerState> state;
  ExecOptions options;
  options.backend = backend;
  options.threads = threads;
  TP_RETURN_IF_ERROR(PlannerState::create(model, options, &state, detail));
  run->probs.assign(std::size_t(n) * n, NAN);
  run->logits.assign(std::size_t(n) * n, NAN);
  return model.forward(input, *state, run->probs.data(), run->logits.data(), detail);
}

class PlannerParity : public testing::TestWithParam<Param> {};

TEST_P(PlannerParity, MatchesReference) {
  GoldenFile gold;
  GoldenWeights weights;
  ASSERT_NO_FATAL_FAILURE(load_case(GetParam().c, &gold, &weights));
  ErrorDetail detail;
  std::unique_ptr<PlannerGnn> model;
  ASSERT_EQ(PlannerGnn::load(weights.file, &model, &detail), TP_OK) << detail.text;
  const int n = gold.i32("num_nodes")[0];
  ASSERT_LE(n, model->config().N);

  PlannerRun run;
  ASSERT_EQ(run_planner(*model, gold, GetParam().backend, GetParam().threads, &run, &detail), TP_OK)
      << detail.text;
  expect_close("logits", run.logits, gold.f32("logits"));
  expect_close("probs", run.probs, gold.f32("probs"));
  for (int i = 0; i < n; ++i) {
    double sum = 0.0;
    for (int j = 0; j < n; ++j) sum += run.probs[std::size_t(i) * n + j];
    EXPECT_NEAR(sum, 1.0, 1e-5) << "row " << i;
  }

  // the same inputs give the same bits
  PlannerRun again;
  ASSERT_EQ(run_planner(*model, gold, GetParam().backend, GetParam().threads, &again, &detail), TP_OK)
      << detail.text;
  EXPECT_EQ(std::memcmp(run.logits.data(), again.logits.data(), run.logits.size() * sizeof(float)), 0);
}

INSTANTIATE_TEST_SUITE_P(Golden, PlannerParity, testing::ValuesIn(params_for(kPlannerCases, 2)), param_name);

// The comparison can fail: one head bias off by 1e-3 is caught.
TEST(PlannerParityCheck, DetectsAPerturbedWeight) {
  GoldenFile gold;
  GoldenWeights weights;
  ASSERT_NO_FATAL_FAILURE(load_case({"planner_embedded_padded", "planner_embedded"}, &gold, &weights));
  ErrorDetail detail;
  PlannerConfig config;
  ASSERT_EQ(PlannerConfig::from_file(weights.file, &config, &detail), TP_OK) << detail.text;
  PlannerWeights views;
  ASSERT_EQ(PlannerWeights::bind(config, weights.file, &views, &detail), TP_OK) << detail.text;
  std::vector<float> head_b(views.head_b, views.head_b + config.N);
  head_b[3] += 1e-3f;
  views.head_b = head_b.data();
  PlannerGnn perturbed(config, views);
  PlannerRun run;
  ASSERT_EQ(run_planner(perturbed, gold, GemmBackend::Eigen, 1, &run, &detail), TP_OK) << detail.text;
  const std::vector<float> want = gold.f32("logits");
  EXPECT_GT(max_scaled_error(run.logits.data(), want.data(), int64_t(want.size())), kTolerance);
}

// ---------------------------------------------------------------------------------------------
// link classifier: encoder features, f_link probability, relative pose
// ---------------------------------------------------------------------------------------------

const std::vector<Case> kLinkCases = {
    {"link_paper", "link_paper"},
    {"link_embedded", "link_embedded"},
};

class LinkParity : public testing::TestWithParam<Param> {};

TEST_P(LinkParity, MatchesReference) {
  GoldenFile gold;
  GoldenWeights weights;
  ASSERT_NO_FATAL_FAILURE(load_case(GetParam().c, &gold, &weights));
  ErrorDetail detail;
  std::unique_ptr<LinkClassifier> model;
  ASSERT_EQ(LinkClassifier::load(weights.file, &model, &detail), TP_OK) << detail.text;
  const LinkConfig& config = model->config();
  const GemmBackend backend = GetParam().backend;

  std::vector<uint8_t> memory(model->workspace_bytes() + Arena::kAlignment);
  void* base = memory.data() + (Arena::kAlignment - reinterpret_cast<uintptr_t>(memory.data()) % Arena::kAlignment);
  Arena arena(base, model->workspace_bytes());

  const std::vector<float> obs = gold.f32("obs");
  const std::size_t obs_size = std::size_t(config.channels) * config.image * config.image;
  ASSERT_EQ(obs.size(), 2 * obs_size);
  std::vector<float> features(2 * std::size_t(config.K), NAN);
  for (int i = 0; i < 2; ++i) {
    ASSERT_EQ(model->encode(obs.data() + i * obs_size, arena, backend, features.data() + i * config.K, &detail),
              TP_OK)
        << detail.text;
  }
  const std::vector<float> want_features = gold.f32("features");
  expect_close("features", features, want_features);

  // f_link on the reference features and poses, pairs (0, 1) and (1, 0)
  const std::vector<float> poses = gold.f32("poses");
  const std::vector<float> pose_ij = gold.f32("pose_ij");
  const std::vector<int32_t> pairs = gold.i32("pair_index");
  std::vector<float> probability(2, NAN), pose(2 * kRelativePoseDim, NAN);
  for (int p = 0; p < 2; ++p) {
    const int i = pairs[2 * p], j = pairs[2 * p + 1];
    relative_pose(&poses[3 * i], &poses[3 * j], &pose[p * kRelativePoseDim]);
    ASSERT_EQ(model->link_probability(&want_features[std::size_t(i) * config.K],
                                      &want_features[std::size_t(j) * config.K], &pose_ij[p * kRelativePoseDim],
                                      arena, backend, &probability[p], &detail),
              TP_OK)
        << detail.text;
  }
  expect_close("pose_ij", pose, pose_ij);
  expect_close("link_prob", probability, gold.f32("link_prob"));
}

INSTANTIATE_TEST_SUITE_P(Golden, LinkParity, testing::ValuesIn(params_for(kLinkCases)), param_name);

// ---------------------------------------------------------------------------------------------
// policy: two consecutive steps from h = 0 (the recurrence is checked)
// ---------------------------------------------------------------------------------------------

const std::vector<Case> kPolicyCases = {
    {"policy_paper", "policy_paper"},        // paper config (goal_dim 3, GRU 512)
    {"policy_embedded", "policy_embedded"},  // embedded config (fc 256, GRU 256, goal_dim 3)
    {"policy_explore", "policy_explore"},    // goal_dim 0 (explorative), 48 x 48, widths 40 / 24
};

class PolicyParity : public testing::TestWithParam<Param> {};

TEST_P(PolicyParity, MatchesReference) {
  GoldenFile gold;
  GoldenWeights weights;
  ASSERT_NO_FATAL_FAILURE(load_case(GetParam().c, &gold, &weights));
  ErrorDetail detail;
  std::unique_ptr<Policy> model;
  ASSERT_EQ(Policy::load(weights.file, &model, &detail), TP_OK) << detail.text;
  const PolicyConfig& config = model->config();

  std::vector<uint8_t> memory(model->workspace_bytes() + Arena::kAlignment);
  void* base = memory.data() + (Arena::kAlignment - reinterpret_cast<uintptr_t>(memory.data()) % Arena::kAlignment);
  Arena arena(base, model->workspace_bytes());

  const std::vector<float> obs = gold.f32("obs");
  const std::vector<float> goal = gold.f32("goal");
  const std::size_t obs_size = std::size_t(config.channels) * config.image * config.image;
  const int steps = int(gold.shape("logits")[0]);
  ASSERT_EQ(obs.size(), steps * obs_size);
  ASSERT_EQ(goal.size(), std::size_t(steps) * config.goal_dim);
  std::vector<float> hidden(std::size_t(config.hidden), 0.0f);
  std::vector<float> logits, values, hiddens;
  for (int t = 0; t < steps; ++t) {
    PolicyOutput out;
    ASSERT_EQ(model->step(obs.data() + t * obs_size, config.goal_dim ? goal.data() + t * config.goal_dim : nullptr,
                          hidden.data(), arena, GetParam().backend, &out, &detail),
              TP_OK)
        << detail.text;
    logits.insert(logits.end(), out.logits, out.logits + kNumActions);
    values.push_back(out.value);
    hiddens.insert(hiddens.end(), hidden.begin(), hidden.end());
  }
  expect_close("logits", logits, gold.f32("logits"));
  expect_close("value", values, gold.f32("value"));
  expect_close("hidden", hiddens, gold.f32("hidden"));
}

INSTANTIATE_TEST_SUITE_P(Golden, PolicyParity, testing::ValuesIn(params_for(kPolicyCases)), param_name);

// The golden "paper" and "embedded" files are the named configurations of the runtime; if one of
// them changes, regenerate the golden vectors (docs/golden-vectors.md).
TEST(GoldenConfigs, MatchTheNamedConfigurations) {
  ErrorDetail detail;
  GoldenWeights w;
  const auto open = [&](const char* name) {
    return golden::open_golden_weights(golden::data_path(std::string(name) + ".tpw"), &w, &detail);
  };
  const auto same_planner = [](const PlannerConfig& a, const PlannerConfig& b) {
    return a.N == b.N && a.K == b.K && a.M == b.M && a.H == b.H && a.gru_layers == b.gru_layers && a.R == b.R &&
           a.steps == b.steps && a.use_visual == b.use_visual && a.input_probabilities == b.input_probabilities &&
           a.input_adjacency == b.input_adjacency && a.carry_hidden == b.carry_hidden &&
           a.aggregation == b.aggregation;
  };
  PlannerConfig planner;
  ASSERT_EQ(open("planner_paper"), TP_OK) << detail.text;
  ASSERT_EQ(PlannerConfig::from_file(w.file, &planner, &detail), TP_OK) << detail.text;
  EXPECT_TRUE(same_planner(planner, PlannerConfig::paper()));
  ASSERT_EQ(open("planner_embedded"), TP_OK) << detail.text;
  ASSERT_EQ(PlannerConfig::from_file(w.file, &planner, &detail), TP_OK) << detail.text;
  EXPECT_TRUE(same_planner(planner, PlannerConfig::embedded()));

  for (const char* name : {"link_paper", "link_embedded"}) {
    LinkConfig link, want = std::strcmp(name, "link_paper") == 0 ? LinkConfig::paper() : LinkConfig::embedded();
    ASSERT_EQ(open(name), TP_OK) << detail.text;
    ASSERT_EQ(LinkConfig::from_file(w.file, &link, &detail), TP_OK) << detail.text;
    EXPECT_TRUE(link.channels == want.channels && link.image == want.image && link.K == want.K &&
                link.link_hidden == want.link_hidden)
        << name;
  }
  for (const char* name : {"policy_paper", "policy_embedded"}) {
    PolicyConfig policy, want = std::strcmp(name, "policy_paper") == 0 ? PolicyConfig::paper() : PolicyConfig::embedded();
    ASSERT_EQ(open(name), TP_OK) << detail.text;
    ASSERT_EQ(PolicyConfig::from_file(w.file, &policy, &detail), TP_OK) << detail.text;
    EXPECT_TRUE(policy.channels == want.channels && policy.image == want.image && policy.fc == want.fc &&
                policy.hidden == want.hidden && policy.goal_dim == want.goal_dim)
        << name;
  }
}

// The gradient checker the trainer's tests use: full records and summaries, both able to fail.
TEST(GoldenGradients, CheckerReadsFullAndSummaryRecords) {
  GoldenFile gold;
  std::string error;
  ASSERT_TRUE(gold.load(golden::data_path("planner_paper.tpgv"), &error)) << error;
  // full record (head.bias, 32 entries): the reference itself passes, a moved entry does not
  std::vector<float> head_b = gold.f32("grad/head.bias");
  ASSERT_EQ(head_b.size(), 32u);
  golden::GradientCheck ok = golden::check_gradient(gold, "head.bias", head_b.data(), 32);
  EXPECT_TRUE(ok.found);
  EXPECT_FALSE(ok.summary);
  EXPECT_EQ(ok.max_abs, 0.0);
  EXPECT_LT(ok.norm_rel, 1e-6);
  head_b[5] += 1e-3f;
  EXPECT_GE(golden::check_gradient(gold, "head.bias", head_b.data(), 32).max_abs, 0.9e-3);
  // summary (msg_w1.weight, 256 x 1730): sampled entries in place, the rest zero
  const std::vector<int32_t> index = gold.i32("gradsum/msg_w1.weight/index");
  const std::vector<float> value = gold.f32("gradsum/msg_w1.weight/value");
  ASSERT_EQ(index.size(), 512u);
  const int64_t numel = 256 * 1730;
  std::vector<float> g(std::size_t(numel), 0.0f);
  for (std::size_t k = 0; k < index.size(); ++k) g[std::size_t(index[k])] = value[k];
  golden::GradientCheck sum = golden::check_gradient(gold, "msg_w1.weight", g.data(), numel);
  EXPECT_TRUE(sum.found);
  EXPECT_TRUE(sum.summary);
  EXPECT_EQ(sum.max_abs, 0.0);
  EXPECT_GT(sum.norm_rel, 0.1);  // most of the gradient is missing: the norm says so
  EXPECT_FALSE(golden::check_gradient(gold, "no.such.param", g.data(), numel).found);
  EXPECT_FALSE(golden::check_gradient(gold, "head.bias", head_b.data(), 31).found);  // wrong size
}

// ---------------------------------------------------------------------------------------------
// the golden container reader rejects malformed files (so a damaged file cannot pass silently)
// ---------------------------------------------------------------------------------------------

TEST(GoldenFileReader, RejectsMalformedFiles) {
  std::FILE* f = std::fopen(golden::data_path("planner_no_visual.tpgv").c_str(), "rb");
  ASSERT_NE(f, nullptr);
  std::vector<uint8_t> bytes(1 << 20);
  bytes.resize(std::fread(bytes.data(), 1, bytes.size(), f));
  std::fclose(f);
  GoldenFile gold;
  std::string error;
  ASSERT_TRUE(gold.parse(bytes.data(), bytes.size(), &error)) << error;
  ASSERT_TRUE(gold.has("logits"));
  EXPECT_TRUE(gold.f32("num_nodes").empty());  // an i32 record is not an f32 one
  EXPECT_FALSE(gold.has("no such record"));

  // every truncation is rejected
  for (std::size_t len = 0; len < bytes.size(); len += 97) {
    GoldenFile g;
    EXPECT_FALSE(g.parse(bytes.data(), len, &error)) << "length " << len;
  }
  // trailing bytes, bad magic, bad version
  std::vector<uint8_t> longer = bytes;
  longer.push_back(0);
  EXPECT_FALSE(GoldenFile().parse(longer.data(), longer.size(), &error));
  std::vector<uint8_t> magic = bytes;
  magic[0] = 'X';
  EXPECT_FALSE(GoldenFile().parse(magic.data(), magic.size(), &error));
  std::vector<uint8_t> version = bytes;
  version[4] = 2;
  EXPECT_FALSE(GoldenFile().parse(version.data(), version.size(), &error));
  // a failed parse leaves the previous content
  EXPECT_FALSE(gold.parse(magic.data(), magic.size(), &error));
  EXPECT_TRUE(gold.has("logits"));
}

}  // namespace
}  // namespace tp
