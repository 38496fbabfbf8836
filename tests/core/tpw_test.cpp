// .tpw reader/writer: round trip, zero-copy, and one handcrafted bad file per way a file can be
// wrong, each rejected with its own status (these tests run in Release too).
#include "topoplan/core/tpw.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "topoplan/core/arena.h"
#include "topoplan/core/crc32.h"

namespace tp {
namespace {

// little-endian field patching for handcrafted files
void put32(std::vector<uint8_t>& b, std::size_t off, uint32_t v) {
  for (int i = 0; i < 4; ++i) b[off + i] = uint8_t(v >> (8 * i));
}
void put64(std::vector<uint8_t>& b, std::size_t off, uint64_t v) {
  for (int i = 0; i < 8; ++i) b[off + i] = uint8_t(v >> (8 * i));
}
uint64_t get64(const std::vector<uint8_t>& b, std::size_t off) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | b[off + i];
  return v;
}
void fix_crc(std::vector<uint8_t>& b) {
  put32(b, 40, 0);
  put32(b, 40, crc32(b.data(), b.size()));
}

// Parses bytes through an aligned copy (the reader demands 64-byte alignment).
Status parse_bytes(const std::vector<uint8_t>& bytes, WeightFile* out = nullptr, ErrorDetail* detail = nullptr) {
  AlignedBuffer buf = allocate_aligned(bytes.size() + 64);
  if (!bytes.empty()) std::memcpy(buf.get(), bytes.data(), bytes.size());
  WeightFile local;
  const Status s = WeightFile::from_buffer(buf.get(), bytes.size(), &local, detail);
  if (s == TP_OK && out != nullptr) {
    // re-parse into caller storage that outlives this buffer: only used for metadata checks
    *out = WeightFile();
  }
  return s;
}

std::vector<float> iota(std::size_t n, float start = 0.0f) {
  std::vector<float> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = start + float(i) * 0.5f;
  return v;
}

// A small valid file: two hyper-parameters, three tensors (f32 2-D, f32 1-D, quantized i8).
std::vector<uint8_t> sample_file() {
  WeightWriter w(ModelKind::Policy);
  EXPECT_EQ(w.set_hparam("hidden", 8), TP_OK);
  EXPECT_EQ(w.set_hparam("goal_dim", 3), TP_OK);
  const auto a = iota(24);
  const auto b = iota(5, -1.0f);
  EXPECT_EQ(w.add_f32("layer.weight", {6, 4}, a.data()), TP_OK);
  EXPECT_EQ(w.add_f32("layer.bias", {5}, b.data()), TP_OK);
  std::vector<int8_t> q = {1, -2, 3, -4, 5, -6};
  const float scale[3] = {0.5f, 0.25f, 2.0f};
  const int32_t zp[3] = {0, 1, -1};
  EXPECT_EQ(w.add_quantized("q.weight", DType::I8, {3, 2}, q.data(), 0, scale, zp), TP_OK);
  return w.serialize();
}

// Offsets inside sample_file(): header 64, 2 hparams (64 bytes), table of 3 records.
constexpr std::size_t kTable = 64 + 2 * 32;
std::size_t rec(int i) { return kTable + std::size_t(i) * 128; }

TEST(Tpw, RoundTripBuffer) {
  const auto bytes = sample_file();
  AlignedBuffer buf = allocate_aligned(bytes.size());
  std::memcpy(buf.get(), bytes.data(), bytes.size());
  WeightFile f;
  ErrorDetail d;
  ASSERT_EQ(WeightFile::from_buffer(buf.get(), bytes.size(), &f, &d), TP_OK) << d.text;
  EXPECT_EQ(f.kind(), ModelKind::Policy);
  int64_t v = 0;
  ASSERT_TRUE(f.hparam("hidden", &v));
  EXPECT_EQ(v, 8);
  EXPECT_FALSE(f.hparam("absent", &v));
  ASSERT_EQ(f.tensors().size(), 3u);
  const TensorInfo* t = f.find("layer.weight");
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(t->ndim, 2);
  EXPECT_EQ(t->shape[0], 6);
  EXPECT_EQ(t->shape[1], 4);
  // zero-copy: the data pointer lies inside the caller's buffer and is 64-byte aligned
  EXPECT_GE(static_cast<const uint8_t*>(t->data), buf.get());
  EXPECT_LT(static_cast<const uint8_t*>(t->data), buf.get() + bytes.size());
  EXPECT_EQ(reinterpret_cast<uintptr_t>(t->data) % 64, 0u);
  const auto expect = iota(24);
  for (int i = 0; i < 24; ++i) EXPECT_EQ(t->f32()[i], expect[i]);
  const MatView m = t->matrix();
  EXPECT_EQ(m.rows, 6);
  EXPECT_EQ(m.cols, 4);
  const TensorInfo* q = f.find("q.weight");
  ASSERT_NE(q, nullptr);
  EXPECT_EQ(q->dtype, DType::I8);
  ASSERT_EQ(q->quant.channels, 3);
  EXPECT_EQ(q->quant.scale[2], 2.0f);
  EXPECT_EQ(q->quant.zero_point[2], -1);
  EXPECT_EQ(static_cast<const int8_t*>(q->data)[3], -4);
}

TEST(Tpw, OpenFromPathAndMove) {
  const auto bytes = sample_file();
  const std::string path = ::testing::TempDir() + "tpw_open_test.tpw";
  ASSERT_EQ(write_file_atomically(path, bytes.data(), bytes.size(), nullptr), TP_OK);
  WeightFile f;
  ErrorDetail d;
  ASSERT_EQ(WeightFile::open(path.c_str(), &f, &d), TP_OK) << d.text;
  WeightFile g = std::move(f);
  EXPECT_EQ(f.tensors().size(), 0u);
  ASSERT_NE(g.find("layer.bias"), nullptr);
  EXPECT_EQ(g.find("layer.bias")->f32()[4], 1.0f);
  EXPECT_EQ(g.file_bytes(), bytes.size());
  std::remove(path.c_str());
}

TEST(Tpw, OpenMissingOrEmptyFile) {
  WeightFile f;
  EXPECT_EQ(WeightFile::open("/nonexistent/dir/x.tpw", &f, nullptr), TP_ERR_IO);
  const std::string path = ::testing::TempDir() + "tpw_empty.tpw";
  ASSERT_EQ(write_file_atomically(path, "", 0, nullptr), TP_OK);
  EXPECT_EQ(WeightFile::open(path.c_str(), &f, nullptr), TP_ERR_FILE_TRUNCATED);
  std::remove(path.c_str());
  EXPECT_EQ(WeightFile::open(nullptr, &f, nullptr), TP_ERR_NULL_ARGUMENT);
}

TEST(Tpw, FailedParseLeavesOutputUntouched) {
  const auto good = sample_file();
  AlignedBuffer buf = allocate_aligned(good.size());
  std::memcpy(buf.get(), good.data(), good.size());
  WeightFile f;
  ASSERT_EQ(WeightFile::from_buffer(buf.get(), good.size(), &f, nullptr), TP_OK);
  auto bad = good;
  bad[0] = 'X';
  AlignedBuffer buf2 = allocate_aligned(bad.size());
  std::memcpy(buf2.get(), bad.data(), bad.size());
  EXPECT_EQ(WeightFile::from_buffer(buf2.get(), bad.size(), &f, nullptr), TP_ERR_BAD_MAGIC);
  ASSERT_NE(f.find("layer.weight"), nullptr);  // still the good file
  EXPECT_EQ(f.bytes(), buf.get());
}

TEST(Tpw, MisalignedBufferRejected) {
  const auto bytes = sample_file();
  AlignedBuffer buf = allocate_aligned(bytes.size() + 64);
  std::memcpy(buf.get() + 4, bytes.data(), bytes.size());
  WeightFile f;
  EXPECT_EQ(WeightFile::from_buffer(buf.get() + 4, bytes.size(), &f, nullptr), TP_ERR_MISALIGNED);
  EXPECT_EQ(WeightFile::from_buffer(nullptr, 10, &f, nullptr), TP_ERR_NULL_ARGUMENT);
}

TEST(Tpw, TruncatedAtEveryLength) {
  const auto good = sample_file();
  // every prefix of the file is rejected as truncated (never accepted, never a crash)
  for (std::size_t len = 0; len < good.size(); ++len) {
    std::vector<uint8_t> cut(good.begin(), good.begin() + long(len));
    ErrorDetail d;
    const Status s = parse_bytes(cut, nullptr, &d);
    ASSERT_EQ(s, len < 4 || len >= 4 ? TP_ERR_FILE_TRUNCATED : TP_OK) << "length " << len << ": " << d.text;
  }
}

struct BadCase {
  const char* what;
  Status expected;
  void (*mutate)(std::vector<uint8_t>&);
  bool refix_crc;
};

const BadCase kBadCases[] = {
    {"bad magic", TP_ERR_BAD_MAGIC, [](std::vector<uint8_t>& b) { b[1] = 'Q'; }, true},
    {"major version 2", TP_ERR_BAD_VERSION, [](std::vector<uint8_t>& b) { b[4] = 2; }, true},
    {"major version 0", TP_ERR_BAD_VERSION, [](std::vector<uint8_t>& b) { b[4] = 0; }, true},
    {"header size", TP_ERR_BAD_HEADER, [](std::vector<uint8_t>& b) { put32(b, 8, 72); }, true},
    {"model kind 0", TP_ERR_BAD_HEADER, [](std::vector<uint8_t>& b) { put32(b, 12, 0); }, true},
    {"model kind 9", TP_ERR_BAD_HEADER, [](std::vector<uint8_t>& b) { put32(b, 12, 9); }, true},
    {"reserved byte", TP_ERR_BAD_HEADER, [](std::vector<uint8_t>& b) { b[50] = 1; }, true},
    {"flags", TP_ERR_BAD_HEADER, [](std::vector<uint8_t>& b) { put32(b, 44, 1); }, true},
    {"wrong crc", TP_ERR_BAD_CHECKSUM, [](std::vector<uint8_t>& b) { b[b.size() - 70] ^= 0x5a; }, false},
    {"crc field flipped", TP_ERR_BAD_CHECKSUM, [](std::vector<uint8_t>& b) { b[41] ^= 1; }, false},
    {"trailing bytes", TP_ERR_BAD_HEADER, [](std::vector<uint8_t>& b) { b.push_back(0); }, false},
    {"file_bytes too large", TP_ERR_FILE_TRUNCATED, [](std::vector<uint8_t>& b) { put64(b, 24, b.size() + 64); }, true},
    {"huge tensor count", TP_ERR_SIZE_OVERFLOW, [](std::vector<uint8_t>& b) { put32(b, 20, 0x7fffffff); }, true},
    {"huge hparam count", TP_ERR_SIZE_OVERFLOW, [](std::vector<uint8_t>& b) { put32(b, 16, 100000); }, true},
    {"tensor count past end", TP_ERR_FILE_TRUNCATED, [](std::vector<uint8_t>& b) { put32(b, 20, 4000); }, true},
    {"data offset wrong", TP_ERR_BAD_HEADER, [](std::vector<uint8_t>& b) { put64(b, 32, get64(b, 32) + 64); }, true},
    {"empty hparam key", TP_ERR_BAD_HEADER, [](std::vector<uint8_t>& b) { std::memset(&b[64], 0, 24); }, true},
    {"unterminated hparam key", TP_ERR_BAD_HEADER, [](std::vector<uint8_t>& b) { std::memset(&b[64], 'k', 24); }, true},
    {"duplicate hparam", TP_ERR_BAD_HEADER, [](std::vector<uint8_t>& b) { std::memcpy(&b[96], &b[64], 32); }, true},
    {"empty tensor name", TP_ERR_BAD_NAME, [](std::vector<uint8_t>& b) { std::memset(&b[rec(1)], 0, 64); }, true},
    {"unterminated tensor name", TP_ERR_BAD_NAME, [](std::vector<uint8_t>& b) { std::memset(&b[rec(1)], 'n', 64); }, true},
    {"non-ascii tensor name", TP_ERR_BAD_NAME, [](std::vector<uint8_t>& b) { b[rec(1)] = 0xff; }, true},
    {"garbage after name NUL", TP_ERR_BAD_NAME, [](std::vector<uint8_t>& b) { b[rec(1) + 62] = 'x'; }, true},
    {"duplicate tensor name", TP_ERR_BAD_NAME, [](std::vector<uint8_t>& b) { std::memcpy(&b[rec(1)], &b[rec(0)], 64); }, true},
    {"unknown dtype", TP_ERR_BAD_DTYPE, [](std::vector<uint8_t>& b) { put32(b, rec(0) + 64, 7); }, true},
    {"zero dims", TP_ERR_BAD_SHAPE, [](std::vector<uint8_t>& b) { put32(b, rec(0) + 68, 0); }, true},
    {"five dims", TP_ERR_BAD_SHAPE, [](std::vector<uint8_t>& b) { put32(b, rec(0) + 68, 5); }, true},
    {"zero dimension", TP_ERR_BAD_SHAPE, [](std::vector<uint8_t>& b) { put32(b, rec(0) + 72, 0); }, true},
    {"unused dimension set", TP_ERR_BAD_SHAPE, [](std::vector<uint8_t>& b) { put32(b, rec(0) + 80, 3); }, true},
    {"bytes disagree with shape", TP_ERR_BAD_SHAPE, [](std::vector<uint8_t>& b) { put64(b, rec(0) + 96, 92); }, true},
    {"element count overflows", TP_ERR_SIZE_OVERFLOW, [](std::vector<uint8_t>& b) {
       put32(b, rec(0) + 68, 4);
       for (int d = 0; d < 4; ++d) put32(b, rec(0) + 72 + 4 * d, 0xffffffffu);
     }, true},
    {"byte count overflows", TP_ERR_SIZE_OVERFLOW, [](std::vector<uint8_t>& b) {
       put32(b, rec(0) + 68, 3);
       put32(b, rec(0) + 72, 0xffffffffu);
       put32(b, rec(0) + 76, 0xffffffffu);
       put32(b, rec(0) + 80, 0x40000000u);
     }, true},
    {"offset + size overflows", TP_ERR_SIZE_OVERFLOW, [](std::vector<uint8_t>& b) { put64(b, rec(0) + 88, ~uint64_t(0) - 63); }, true},
    {"offset before data section", TP_ERR_BAD_OFFSET, [](std::vector<uint8_t>& b) { put64(b, rec(0) + 88, 64); }, true},
    {"offset past end", TP_ERR_FILE_TRUNCATED, [](std::vector<uint8_t>& b) { put64(b, rec(0) + 88, b.size() - 64); }, true},
    {"misaligned offset", TP_ERR_MISALIGNED, [](std::vector<uint8_t>& b) { put64(b, rec(0) + 88, get64(b, rec(0) + 88) + 4); }, true},
    {"overlapping tensors", TP_ERR_OVERLAP, [](std::vector<uint8_t>& b) { put64(b, rec(1) + 88, get64(b, rec(0) + 88)); }, true},
    {"reserved tensor bytes", TP_ERR_BAD_HEADER, [](std::vector<uint8_t>& b) { b[rec(0) + 121] = 1; }, true},
    {"quant fields without kind", TP_ERR_BAD_QUANTIZATION, [](std::vector<uint8_t>& b) { put32(b, rec(0) + 112, 1); }, true},
    {"quantized f32", TP_ERR_BAD_QUANTIZATION, [](std::vector<uint8_t>& b) {
       put32(b, rec(0) + 116, 1);
       put64(b, rec(0) + 104, get64(b, rec(2) + 104));
     }, true},
    {"quant axis out of range", TP_ERR_BAD_QUANTIZATION, [](std::vector<uint8_t>& b) { put32(b, rec(2) + 112, 2); }, true},
    {"unknown quant kind", TP_ERR_BAD_QUANTIZATION, [](std::vector<uint8_t>& b) { put32(b, rec(2) + 116, 3); }, true},
    {"quant block outside", TP_ERR_BAD_OFFSET, [](std::vector<uint8_t>& b) { put64(b, rec(2) + 104, b.size()); }, true},
    {"quant block misaligned", TP_ERR_MISALIGNED, [](std::vector<uint8_t>& b) { put64(b, rec(2) + 104, get64(b, rec(2) + 104) + 8); }, true},
    {"quant block overlaps data", TP_ERR_OVERLAP, [](std::vector<uint8_t>& b) { put64(b, rec(2) + 104, get64(b, rec(2) + 88)); }, true},
    {"zero scale", TP_ERR_BAD_QUANTIZATION, [](std::vector<uint8_t>& b) { put32(b, get64(b, rec(2) + 104), 0); }, true},
    {"NaN scale", TP_ERR_BAD_QUANTIZATION, [](std::vector<uint8_t>& b) { put32(b, get64(b, rec(2) + 104) + 4, 0x7fc00000u); }, true},
};

TEST(Tpw, HandcraftedBadFiles) {
  const auto good = sample_file();
  ASSERT_EQ(parse_bytes(good), TP_OK);
  for (const BadCase& c : kBadCases) {
    auto bad = good;
    c.mutate(bad);
    if (c.refix_crc) fix_crc(bad);
    ErrorDetail d;
    EXPECT_EQ(parse_bytes(bad, nullptr, &d), c.expected) << c.what << ": got '" << d.text << "'";
    EXPECT_NE(d.text[0], '\0') << c.what << ": no detail message";
  }
}

TEST(Tpw, WriterRejectsBadInput) {
  WeightWriter w(ModelKind::Planner);
  const float x[4] = {1, 2, 3, 4};
  EXPECT_EQ(w.set_hparam("", 1), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(w.set_hparam(std::string(24, 'k'), 1), TP_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(w.add_f32("", {4}, x), TP_ERR_BAD_NAME);
  EXPECT_EQ(w.add_f32(std::string(64, 'n'), {4}, x), TP_ERR_BAD_NAME);
  EXPECT_EQ(w.add_f32("a", {}, x), TP_ERR_BAD_SHAPE);
  EXPECT_EQ(w.add_f32("a", {0}, x), TP_ERR_BAD_SHAPE);
  EXPECT_EQ(w.add_f32("a", {1, 1, 1, 1, 1}, x), TP_ERR_BAD_SHAPE);
  EXPECT_EQ(w.add_f32("a", {4}, nullptr), TP_ERR_NULL_ARGUMENT);
  EXPECT_EQ(w.add_f32("a", {4}, x), TP_OK);
  EXPECT_EQ(w.add_f32("a", {4}, x), TP_ERR_BAD_NAME);
  const float bad_scale[2] = {1.0f, -1.0f};
  const int32_t zp[2] = {0, 0};
  const int8_t q[2] = {1, 2};
  EXPECT_EQ(w.add_quantized("q", DType::I8, {2}, q, 0, bad_scale, zp), TP_ERR_BAD_QUANTIZATION);
  EXPECT_EQ(w.add_quantized("q", DType::F32, {2}, q, 0, bad_scale, zp), TP_ERR_BAD_QUANTIZATION);
  EXPECT_EQ(w.add_quantized("q", DType::I8, {2}, q, 1, bad_scale, zp), TP_ERR_BAD_QUANTIZATION);
  // the failed calls added nothing: the file holds exactly one tensor
  const auto bytes = w.serialize();
  AlignedBuffer buf = allocate_aligned(bytes.size());
  std::memcpy(buf.get(), bytes.data(), bytes.size());
  WeightFile f;
  ASSERT_EQ(WeightFile::from_buffer(buf.get(), bytes.size(), &f, nullptr), TP_OK);
  EXPECT_EQ(f.tensors().size(), 1u);
}

TEST(Tpw, EmptyFileOfAKindIsValid) {
  WeightWriter w(ModelKind::LinkClassifier);
  const auto bytes = w.serialize();
  EXPECT_EQ(bytes.size(), 64u);
  EXPECT_EQ(parse_bytes(bytes), TP_OK);
}

TEST(Crc32, KnownVectors) {
  EXPECT_EQ(crc32("", 0), 0u);
  EXPECT_EQ(crc32("123456789", 9), 0xCBF43926u);  // the CRC-32/ISO-HDLC check value
  const char* s = "The quick brown fox jumps over the lazy dog";
  EXPECT_EQ(crc32(s, std::strlen(s)), 0x414FA339u);
  EXPECT_EQ(crc32_update(crc32(s, 10), s + 10, std::strlen(s) - 10), 0x414FA339u);
}

}  // namespace
}  // namespace tp
