// .safetensors reading/writing and the .tpw <-> .safetensors mapping used by `topoplan convert`.
#include "data/safetensors.h"

#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "topoplan/core/arena.h"

namespace tp::data {
namespace {

std::vector<uint8_t> header_file(const std::string& json, std::size_t data_bytes) {
  std::vector<uint8_t> out(8 + json.size() + data_bytes, 0);
  const uint64_t n = json.size();
  for (int i = 0; i < 8; ++i) out[std::size_t(i)] = uint8_t(n >> (8 * i));
  std::memcpy(out.data() + 8, json.data(), json.size());
  return out;
}

Status parse(const std::vector<uint8_t>& b, SafeTensorsFile* f = nullptr) {
  SafeTensorsFile local;
  return parse_safetensors(b.data(), b.size(), f ? f : &local, nullptr);
}

TEST(SafeTensors, RoundTrip) {
  SafeTensorsFile f;
  f.metadata["topoplan.kind"] = "policy";
  f.metadata["topoplan.hparam.hidden"] = "8";
  SafeTensor a;
  a.name = "fc.weight";
  a.shape = {2, 3};
  a.bytes.resize(24);
  for (int i = 0; i < 6; ++i) {
    const float v = float(i) - 2.5f;
    std::memcpy(&a.bytes[std::size_t(i) * 4], &v, 4);
  }
  SafeTensor b;
  b.name = "fc.bias";
  b.dtype = DType::I32;
  b.shape = {2};
  b.bytes.assign(8, 7);
  f.tensors = {a, b};
  const auto bytes = serialize_safetensors(f);
  // data starts 8-byte aligned, as PyTorch's writer does
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | bytes[std::size_t(i)];
  EXPECT_EQ((8 + n) % 8, 0u);
  SafeTensorsFile g;
  ASSERT_EQ(parse(bytes, &g), TP_OK);
  ASSERT_EQ(g.tensors.size(), 2u);
  const SafeTensor* ga = g.find("fc.weight");
  ASSERT_NE(ga, nullptr);
  EXPECT_EQ(ga->shape, a.shape);
  EXPECT_EQ(ga->bytes, a.bytes);
  EXPECT_EQ(g.find("fc.bias")->dtype, DType::I32);
  EXPECT_EQ(g.metadata, f.metadata);
  EXPECT_EQ(serialize_safetensors(g), bytes);
}

TEST(SafeTensors, TpwRoundTripKeepsEverything) {
  WeightWriter w(ModelKind::Planner);
  ASSERT_EQ(w.set_hparam("N", 4), TP_OK);
  ASSERT_EQ(w.set_hparam("steps", 6), TP_OK);
  std::vector<float> x(12);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = float(i) * 0.25f;
  ASSERT_EQ(w.add_f32("head.weight", {4, 3}, x.data()), TP_OK);
  ASSERT_EQ(w.add_f32("head.bias", {4}, x.data()), TP_OK);
  const auto tpw = w.serialize();
  AlignedBuffer buf = allocate_aligned(tpw.size());
  std::memcpy(buf.get(), tpw.data(), tpw.size());
  WeightFile f;
  ASSERT_EQ(WeightFile::from_buffer(buf.get(), tpw.size(), &f, nullptr), TP_OK);
  Status s;
  SafeTensorsFile st = tpw_to_safetensors(f, nullptr, &s);
  ASSERT_EQ(s, TP_OK);
  EXPECT_EQ(st.metadata.at("topoplan.kind"), "planner");
  EXPECT_EQ(st.metadata.at("topoplan.hparam.N"), "4");
  // back to .tpw: the same bytes as the original file
  SafeTensorsFile parsed;
  const auto bytes = serialize_safetensors(st);
  ASSERT_EQ(parse(bytes, &parsed), TP_OK);
  ModelKind kind;
  ASSERT_EQ(model_kind_from_metadata(parsed, &kind, nullptr), TP_OK);
  EXPECT_EQ(kind, ModelKind::Planner);
  WeightWriter w2(kind);
  ASSERT_EQ(safetensors_to_tpw(parsed, &w2, nullptr), TP_OK);
  // tensors come back in file order (offset order), hparams in key order: compare contents
  const auto tpw2 = w2.serialize();
  AlignedBuffer buf2 = allocate_aligned(tpw2.size());
  std::memcpy(buf2.get(), tpw2.data(), tpw2.size());
  WeightFile f2;
  ASSERT_EQ(WeightFile::from_buffer(buf2.get(), tpw2.size(), &f2, nullptr), TP_OK);
  ASSERT_EQ(f2.tensors().size(), f.tensors().size());
  for (const auto& t : f.tensors()) {
    const TensorInfo* u = f2.find(t.name.c_str());
    ASSERT_NE(u, nullptr) << t.name;
    ASSERT_EQ(u->bytes, t.bytes);
    EXPECT_EQ(std::memcmp(u->data, t.data, t.bytes), 0);
    EXPECT_EQ(u->ndim, t.ndim);
  }
  int64_t v = 0;
  EXPECT_TRUE(f2.hparam("steps", &v));
  EXPECT_EQ(v, 6);
}

TEST(SafeTensors, MalformedFiles) {
  EXPECT_EQ(parse({1, 2, 3}), TP_ERR_FILE_TRUNCATED);
  EXPECT_EQ(parse(header_file("{}", 0)), TP_OK);
  auto too_long = header_file("{}", 0);
  too_long[0] = 200;
  EXPECT_EQ(parse(too_long), TP_ERR_FILE_TRUNCATED);
  EXPECT_EQ(parse(header_file("{not json", 0)), TP_ERR_PARSE);
  EXPECT_EQ(parse(header_file("[1, 2]", 0)), TP_ERR_PARSE);
  EXPECT_EQ(parse(header_file(R"({"a": {"dtype": "F32", "shape": [2]}})", 8)), TP_ERR_PARSE);
  EXPECT_EQ(parse(header_file(R"({"a": {"dtype": "F64", "shape": [2], "data_offsets": [0, 16]}})", 16)), TP_ERR_BAD_DTYPE);
  EXPECT_EQ(parse(header_file(R"({"a": {"dtype": "F32", "shape": [2], "data_offsets": [0, 12]}})", 12)), TP_ERR_BAD_SHAPE);
  EXPECT_EQ(parse(header_file(R"({"a": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]}})", 4)), TP_ERR_BAD_OFFSET);
  EXPECT_EQ(parse(header_file(R"({"a": {"dtype": "F32", "shape": [-2], "data_offsets": [0, 8]}})", 8)), TP_ERR_BAD_SHAPE);
  EXPECT_EQ(parse(header_file(R"({"a": {"dtype": "F32", "shape": [4294967296, 4294967296, 4294967296], "data_offsets": [0, 8]}})", 8)),
            TP_ERR_SIZE_OVERFLOW);
  EXPECT_EQ(parse(header_file(R"({"a": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]},
                                 "b": {"dtype": "F32", "shape": [2], "data_offsets": [4, 12]}})", 12)),
            TP_ERR_OVERLAP);
  EXPECT_EQ(parse(header_file(R"({"__metadata__": {"x": 3}})", 0)), TP_ERR_PARSE);
  EXPECT_EQ(parse(header_file(R"({"": {"dtype": "F32", "shape": [1], "data_offsets": [0, 4]}})", 4)), TP_ERR_BAD_NAME);
}

TEST(SafeTensors, ConversionRejectsBadMetadata) {
  SafeTensorsFile f;
  ModelKind kind;
  EXPECT_EQ(model_kind_from_metadata(f, &kind, nullptr), TP_ERR_BAD_HYPERPARAMETER);
  f.metadata["topoplan.kind"] = "toaster";
  EXPECT_EQ(model_kind_from_metadata(f, &kind, nullptr), TP_ERR_BAD_HYPERPARAMETER);
  f.metadata["topoplan.kind"] = "link";
  f.metadata["topoplan.hparam.K"] = "sixty";
  WeightWriter w(ModelKind::LinkClassifier);
  EXPECT_EQ(safetensors_to_tpw(f, &w, nullptr), TP_ERR_BAD_HYPERPARAMETER);
  f.metadata["topoplan.hparam.K"] = "64";
  SafeTensor t;
  t.name = "x";
  t.dtype = DType::I8;
  t.shape = {1};
  t.bytes = {1};
  f.tensors.push_back(t);
  WeightWriter w2(ModelKind::LinkClassifier);
  EXPECT_EQ(safetensors_to_tpw(f, &w2, nullptr), TP_ERR_BAD_DTYPE);
}

}  // namespace
}  // namespace tp::data
