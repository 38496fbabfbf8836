// Each model kind's two tables (include/topoplan/models/model_spec.h): the hyper-parameters that
// spec() writes (init, export, convert) are the ones from_file reads, with the ranges that
// validate() checks; the names from_tensors binds are the spec's tensors, in file order.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "models/model_test_util.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/models/model_init.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/policy.h"

namespace tp {
namespace {

template <typename Config>
std::vector<Config> variants() {
  return {Config::paper(), Config::embedded()};
}

template <>
std::vector<PlannerConfig> variants<PlannerConfig>() {
  std::vector<PlannerConfig> v = {PlannerConfig::paper(), PlannerConfig::embedded()};
  PlannerConfig c = PlannerConfig::embedded();  // every flag and the enum off their defaults
  c.use_visual = false;
  c.K = 0;
  c.input_adjacency = true;
  c.carry_hidden = false;
  c.aggregation = Aggregation::Mean;
  v.push_back(c);
  c = PlannerConfig::embedded();
  c.gru_layers = 3;
  v.push_back(c);
  c = PlannerConfig::embedded();
  c.pair_inputs = true;  // the optional key, written because it is on
  v.push_back(c);
  c = PlannerConfig::embedded();
  c.symbolic_inputs = true;  // the other optional key
  v.push_back(c);
  return v;
}

std::vector<std::string> keys(const std::vector<HParam>& hparams) {
  std::vector<std::string> k;
  for (const HParam& h : hparams) k.push_back(h.key);
  return k;
}

// The keys a file of `c` holds: the table's, but for an optional key at its default.
template <typename Config>
std::vector<std::string> written_keys(const Config& c) {
  std::vector<std::string> k;
  const Config defaults{};
  std::vector<int> d;
  Config::visit_hparams(defaults, [&](const HParamDef&, const auto& field) { d.push_back(hparam_field::get(field)); });
  std::size_t i = 0;
  Config::visit_hparams(c, [&](const HParamDef& def, const auto& field) {
    if (!def.optional || hparam_field::get(field) != d[i]) k.push_back(def.key);
    ++i;
  });
  return k;
}

// A weight file of the spec with hyper-parameter `key` left out (drop) or set to `value` (added
// when the spec leaves it out: an optional key at its default).
bool file_with(ModelSpec spec, const std::string& key, bool drop, int64_t value, test::WeightImage* out) {
  std::vector<HParam> kept;
  bool found = false;
  for (HParam h : spec.hparams) {
    if (h.key == key && drop) continue;
    if (h.key == key) h.value = value, found = true;
    kept.push_back(h);
  }
  if (!drop && !found) kept.push_back({key, value});
  spec.hparams = kept;
  return test::make_weights(spec, 1, 0.1f, out);
}

template <typename Model>
class ModelTables : public ::testing::Test {};

using Models = ::testing::Types<PlannerGnn, LinkClassifier, Policy>;
TYPED_TEST_SUITE(ModelTables, Models);

TYPED_TEST(ModelTables, InitWritesExactlyTheTableAndFromFileReadsItBack) {
  using Config = typename TypeParam::Config;
  for (const Config& c : variants<Config>()) {
    ASSERT_EQ(c.validate(nullptr), TP_OK);
    const ModelSpec spec = c.spec();
    const std::vector<std::string> table = written_keys(c);
    EXPECT_EQ(keys(spec.hparams), table);
    WeightWriter writer(spec.kind);
    ASSERT_EQ(init_weights(spec, 7, &writer, nullptr), TP_OK);
    const std::vector<uint8_t> bytes = writer.serialize();
    AlignedBuffer mem = allocate_aligned(bytes.size());
    std::memcpy(mem.get(), bytes.data(), bytes.size());
    WeightFile file;
    ASSERT_EQ(WeightFile::from_buffer(mem.get(), bytes.size(), &file, nullptr), TP_OK);
    EXPECT_EQ(keys(file.hparams()), table);
    Config back;
    ErrorDetail detail;
    ASSERT_EQ(Config::from_file(file, &back, &detail), TP_OK) << detail.text;
    const std::vector<HParam> want = hparam_values(c), got = hparam_values(back);
    ASSERT_EQ(got.size(), want.size());
    for (std::size_t k = 0; k < want.size(); ++k) EXPECT_EQ(got[k].value, want[k].value) << want[k].key;
  }
}

// What docs/tpw-format.md says of the tables: the order of hyper-parameters and of tensors does
// not matter, a hyper-parameter the model does not know is ignored, a tensor it does not know is
// refused (TP_ERR_UNEXPECTED_TENSOR).
TYPED_TEST(ModelTables, OrderDoesNotMatterUnknownKeysAreIgnoredUnknownTensorsRefused) {
  using Config = typename TypeParam::Config;
  const ModelSpec spec = Config::embedded().spec();
  std::unique_ptr<TypeParam> model;
  ErrorDetail detail;
  ModelSpec reversed = spec;
  std::reverse(reversed.hparams.begin(), reversed.hparams.end());
  std::reverse(reversed.tensors.begin(), reversed.tensors.end());
  test::WeightImage a;
  ASSERT_TRUE(test::make_weights(reversed, 1, 0.1f, &a));
  EXPECT_EQ(TypeParam::load(a.file, &model, &detail), TP_OK) << detail.text;
  ModelSpec extra_key = spec;
  extra_key.hparams.push_back({"a_later_key", 5});
  test::WeightImage b;
  ASSERT_TRUE(test::make_weights(extra_key, 1, 0.1f, &b));
  EXPECT_EQ(TypeParam::load(b.file, &model, &detail), TP_OK) << detail.text;
  ModelSpec extra_tensor = spec;
  extra_tensor.tensors.push_back(TensorSpec{"extra.weight", {4}, InitKind::Bias});
  test::WeightImage c;
  ASSERT_TRUE(test::make_weights(extra_tensor, 1, 0.1f, &c));
  EXPECT_EQ(TypeParam::load(c.file, &model, &detail), TP_ERR_UNEXPECTED_TENSOR);
  EXPECT_NE(std::strstr(detail.text, "extra.weight"), nullptr) << detail.text;
}

TYPED_TEST(ModelTables, EveryKeyIsReadAndEveryRangeChecked) {
  using Config = typename TypeParam::Config;
  const Config c = Config::embedded();
  const ModelSpec spec = c.spec();
  Config out;
  ErrorDetail detail;
  for (const HParamDef& d : hparam_defs<Config>()) {
    SCOPED_TRACE(d.key);
    EXPECT_NE(d.meaning[0], '\0');
    test::WeightImage missing, low, high, edge;
    ASSERT_TRUE(file_with(spec, d.key, true, 0, &missing));
    if (d.optional) {  // absent: the default (docs/tpw-format.md)
      EXPECT_EQ(Config::from_file(missing.file, &out, &detail), TP_OK) << detail.text;
    } else {
      EXPECT_EQ(Config::from_file(missing.file, &out, &detail), TP_ERR_BAD_HYPERPARAMETER);
      EXPECT_NE(std::strstr(detail.text, d.key), nullptr) << detail.text;
    }
    ASSERT_TRUE(file_with(spec, d.key, false, int64_t(d.lo) - 1, &low));
    EXPECT_EQ(Config::from_file(low.file, &out, &detail), TP_ERR_BAD_HYPERPARAMETER);
    ASSERT_TRUE(file_with(spec, d.key, false, int64_t(d.hi) + 1, &high));
    EXPECT_EQ(Config::from_file(high.file, &out, &detail), TP_ERR_BAD_HYPERPARAMETER);
  }
  // validate() checks the same ranges on a config (a bool field cannot leave its range)
  for (const HParamDef& d : hparam_defs<Config>()) {
    for (const int64_t v : {int64_t(d.lo) - 1, int64_t(d.hi) + 1}) {
      Config bad = c;
      bool settable = false;
      Config::visit_hparams(bad, [&](const HParamDef& e, auto& field) {
        if (std::strcmp(e.key, d.key) != 0 || std::is_same<std::decay_t<decltype(field)>, bool>::value) return;
        hparam_field::set(field, int(v));
        settable = true;
      });
      if (settable) {
        EXPECT_EQ(bad.validate(nullptr), TP_ERR_BAD_HYPERPARAMETER) << d.key << " = " << v;
      }
    }
  }
}

TYPED_TEST(ModelTables, BindingAsksForTheSpecsTensorsInFileOrder) {
  using Config = typename TypeParam::Config;
  for (const Config& c : variants<Config>()) {
    std::vector<std::string> asked;
    static const float dummy[1] = {0.0f};
    TypeParam::Weights::from_tensors(c, [&](const char* name) {
      asked.push_back(name);
      return MatView{dummy, 1, 1};
    });
    std::vector<std::string> spec_names;
    for (const TensorSpec& t : c.spec().tensors) spec_names.push_back(t.name);
    EXPECT_EQ(asked, spec_names);
  }
}

}  // namespace
}  // namespace tp
