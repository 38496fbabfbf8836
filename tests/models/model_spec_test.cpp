#include "topoplan/models/model_spec.h"

#include <gtest/gtest.h>

#include <limits>

#include <cstring>

#include "models/model_test_util.h"

namespace tp {
namespace {

ModelSpec tiny_spec() {
  ModelSpec s;
  s.kind = ModelKind::LinkClassifier;
  s.hparams = {{"a", 3}, {"b", -2}};
  s.tensors = {{"w", {2, 3}, InitKind::Linear}, {"b", {2}, InitKind::Bias}};
  return s;
}

// a file with the given tensors (f32 unless named in `ints`)
bool make_file(ModelKind kind, const std::vector<TensorSpec>& tensors, test::WeightImage* out,
               const std::vector<std::string>& ints = {}) {
  WeightWriter writer(kind);
  writer.set_hparam("a", 3);
  writer.set_hparam("b", -2);
  for (const TensorSpec& t : tensors) {
    int64_t n = 1;
    for (int64_t d : t.shape) n *= d;
    std::vector<float> v(static_cast<std::size_t>(n), 0.5f);
    bool as_int = false;
    for (const auto& s : ints) as_int |= s == t.name;
    if (writer.add_tensor(t.name, as_int ? DType::I32 : DType::F32, t.shape, v.data()) != TP_OK) return false;
  }
  auto image = writer.serialize();
  out->bytes = allocate_aligned(image.size());
  out->size = image.size();
  std::memcpy(out->bytes.get(), image.data(), image.size());
  return WeightFile::from_buffer(out->bytes.get(), out->size, &out->file, nullptr) == TP_OK;
}

TEST(ValidateTensors, AcceptsExactlyTheSpec) {
  const ModelSpec s = tiny_spec();
  EXPECT_EQ(s.parameter_count(), 8);
  EXPECT_NE(s.find("w"), nullptr);
  EXPECT_EQ(s.find("x"), nullptr);
  test::WeightImage f;
  ASSERT_TRUE(make_file(ModelKind::LinkClassifier, s.tensors, &f));
  ErrorDetail detail;
  EXPECT_EQ(validate_tensors(s, f.file, &detail), TP_OK) << detail.text;
}

TEST(ValidateTensors, OneStatusPerWayToBeWrong) {
  const ModelSpec s = tiny_spec();
  ErrorDetail detail;
  test::WeightImage kind, missing, shape, rank, dtype, extra;
  ASSERT_TRUE(make_file(ModelKind::Policy, s.tensors, &kind));
  EXPECT_EQ(validate_tensors(s, kind.file, &detail), TP_ERR_WRONG_MODEL_KIND);
  ASSERT_TRUE(make_file(ModelKind::LinkClassifier, {s.tensors[0]}, &missing));
  EXPECT_EQ(validate_tensors(s, missing.file, &detail), TP_ERR_MISSING_TENSOR);
  EXPECT_STREQ(detail.text, "missing tensor b");
  ASSERT_TRUE(make_file(ModelKind::LinkClassifier, {{"w", {3, 2}}, s.tensors[1]}, &shape));
  EXPECT_EQ(validate_tensors(s, shape.file, &detail), TP_ERR_BAD_SHAPE);
  EXPECT_NE(std::strstr(detail.text, "[3, 2]"), nullptr) << detail.text;
  ASSERT_TRUE(make_file(ModelKind::LinkClassifier, {{"w", {6}}, s.tensors[1]}, &rank));
  EXPECT_EQ(validate_tensors(s, rank.file, &detail), TP_ERR_BAD_SHAPE);
  ASSERT_TRUE(make_file(ModelKind::LinkClassifier, s.tensors, &dtype, {"b"}));
  EXPECT_EQ(validate_tensors(s, dtype.file, &detail), TP_ERR_BAD_DTYPE);
  auto more = s.tensors;
  more.push_back({"surplus", {1}});
  ASSERT_TRUE(make_file(ModelKind::LinkClassifier, more, &extra));
  EXPECT_EQ(validate_tensors(s, extra.file, &detail), TP_ERR_UNEXPECTED_TENSOR);
  EXPECT_NE(std::strstr(detail.text, "surplus"), nullptr);
}

TEST(ValidateTensors, ANanOrAnInfinityInAFloatTensorIsNotFiniteAndNamed) {
  const ModelSpec s = tiny_spec();
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), -std::numeric_limits<float>::infinity()}) {
    test::WeightImage f;
    ASSERT_TRUE(make_file(ModelKind::LinkClassifier, s.tensors, &f));
    const int64_t last = f.file.find("w")->numel() - 1;
    test::poke_f32(&f, "w", last, bad);
    ErrorDetail detail;
    EXPECT_EQ(validate_tensors(s, f.file, &detail), TP_ERR_NOT_FINITE);
    EXPECT_NE(std::strstr(detail.text, "tensor w: element 5 of 6"), nullptr) << detail.text;
    test::poke_f32(&f, "w", last, std::numeric_limits<float>::max());  // the largest finite float passes
    EXPECT_EQ(validate_tensors(s, f.file, &detail), TP_OK) << detail.text;
  }
}

TEST(ReadHparam, ChecksPresenceAndRange) {
  test::WeightImage f;
  ASSERT_TRUE(make_file(ModelKind::LinkClassifier, tiny_spec().tensors, &f));
  int v = 99;
  ErrorDetail detail;
  EXPECT_EQ(read_hparam(f.file, "a", 0, 10, &v, &detail), TP_OK);
  EXPECT_EQ(v, 3);
  v = 99;
  EXPECT_EQ(read_hparam(f.file, "b", 0, 10, &v, &detail), TP_ERR_BAD_HYPERPARAMETER);
  EXPECT_EQ(v, 99);
  EXPECT_EQ(read_hparam(f.file, "c", 0, 10, &v, &detail), TP_ERR_BAD_HYPERPARAMETER);
  EXPECT_NE(std::strstr(detail.text, "missing"), nullptr);
  EXPECT_EQ(read_hparam(f.file, "b", -2, -2, &v, &detail), TP_OK);
  EXPECT_EQ(v, -2);
}

}  // namespace
}  // namespace tp
