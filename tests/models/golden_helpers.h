// Golden vectors written by tools/golden/make_golden.py (PyTorch, float64): a reader for the
// .tpgv container and a loader for the golden weight files. Header-only on purpose, so that
// other suites (tests/train for the gradient vectors) can include "models/golden_helpers.h"
// without linking anything. Format and file list: docs/golden-vectors.md.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "topoplan/core/arena.h"
#include "topoplan/core/tpw.h"

namespace tp {
namespace golden {

// Where the committed files live (tests/data/golden).
inline std::string data_path(const std::string& file) {
#ifdef TOPOPLAN_TEST_DATA_DIR
  return std::string(TOPOPLAN_TEST_DATA_DIR) + "/golden/" + file;
#else
  return "tests/data/golden/" + file;
#endif
}

enum : uint32_t { kF32 = 1, kI32 = 4, kF64 = 5 };

struct Record {
  std::string name;
  uint32_t dtype = 0;
  std::vector<int64_t> shape;
  std::vector<uint8_t> bytes;  // little-endian elements, row-major

  int64_t numel() const {
    int64_t n = 1;
    for (int64_t d : shape) n *= d;
    return n;
  }
};

// A parsed .tpgv file:
//   "TPGV" u32 version (1) u32 count u32 reserved (0), then `count` records of
//   u32 name_len, name bytes, u32 dtype (1 f32, 4 i32, 5 f64), u32 ndim (0..4), u32 shape[ndim],
//   product(shape) elements. Nothing may follow the last record.
class GoldenFile {
 public:
  bool parse(const uint8_t* data, std::size_t size, std::string* error) {
    std::vector<Record> records;
    std::size_t pos = 0;
    auto u32 = [&](uint32_t* v) {
      if (size - pos < 4) return false;
      *v = uint32_t(data[pos]) | uint32_t(data[pos + 1]) << 8 | uint32_t(data[pos + 2]) << 16 |
           uint32_t(data[pos + 3]) << 24;
      pos += 4;
      return true;
    };
    auto bad = [&](const std::string& why) {
      if (error) *error = why + " at byte " + std::to_string(pos);
      return false;
    };
    if (size < 16 || std::memcmp(data, "TPGV", 4) != 0) return bad("bad magic");
    pos = 4;
    uint32_t version = 0, count = 0, reserved = 0;
    u32(&version);
    u32(&count);
    u32(&reserved);
    if (version != 1 || reserved != 0) return bad("bad version");
    for (uint32_t r = 0; r < count; ++r) {
      Record rec;
      uint32_t name_len = 0, ndim = 0;
      if (!u32(&name_len) || name_len == 0 || name_len > 256 || size - pos < name_len)
        return bad("bad record name");
      rec.name.assign(reinterpret_cast<const char*>(data + pos), name_len);
      pos += name_len;
      if (!u32(&rec.dtype) || !u32(&ndim) || ndim > 4) return bad("bad record header");
      if (rec.dtype != kF32 && rec.dtype != kI32 && rec.dtype != kF64) return bad("bad dtype");
      for (uint32_t d = 0; d < ndim; ++d) {
        uint32_t extent = 0;
        if (!u32(&extent) || extent == 0 || extent > (1u << 24)) return bad("bad shape");
        rec.shape.push_back(extent);
      }
      const int64_t elem = rec.dtype == kF64 ? 8 : 4;
      const int64_t numel = rec.numel();
      if (numel > (int64_t(1) << 28) || int64_t(size - pos) < numel * elem)
        return bad("truncated record " + rec.name);
      rec.bytes.assign(data + pos, data + pos + std::size_t(numel * elem));
      pos += std::size_t(numel * elem);
      records.push_back(std::move(rec));
    }
    if (pos != size) return bad("trailing bytes");
    records_ = std::move(records);
    return true;
  }

  bool load(const std::string& path, std::string* error) {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) {
      if (error) *error = "cannot open " + path;
      return false;
    }
    std::vector<uint8_t> bytes;
    uint8_t chunk[1 << 16];
    std::size_t got = 0;
    while ((got = std::fread(chunk, 1, sizeof(chunk), f)) > 0) bytes.insert(bytes.end(), chunk, chunk + got);
    std::fclose(f);
    return parse(bytes.data(), bytes.size(), error);
  }

  const std::vector<Record>& records() const { return records_; }
  const Record* find(const std::string& name) const {
    for (const Record& r : records_)
      if (r.name == name) return &r;
    return nullptr;
  }
  bool has(const std::string& name) const { return find(name) != nullptr; }

  // Typed copies; empty when the record is missing or of another dtype.
  std::vector<float> f32(const std::string& name) const { return typed<float>(name, kF32); }
  std::vector<int32_t> i32(const std::string& name) const { return typed<int32_t>(name, kI32); }
  std::vector<double> f64(const std::string& name) const { return typed<double>(name, kF64); }
  std::vector<int64_t> shape(const std::string& name) const {
    const Record* r = find(name);
    return r ? r->shape : std::vector<int64_t>{};
  }

 private:
  template <typename T>
  std::vector<T> typed(const std::string& name, uint32_t dtype) const {
    const Record* r = find(name);
    if (!r || r->dtype != dtype) return {};
    std::vector<T> out(std::size_t(r->numel()));
    std::memcpy(out.data(), r->bytes.data(), r->bytes.size());  // little-endian host assumed
    return out;
  }
  std::vector<Record> records_;
};

// The weights of a golden case. Small cases are f32 .tpw files opened as they are; the large
// paper-size cases store i8 tensors with per-channel (scale, zero point) whose dequantisation
// scale * (q - zero_point) is exact in float32 (power-of-two scales): they are dequantised
// and rebuilt as an f32 file in memory with WeightWriter, then parsed with from_buffer.
struct GoldenWeights {
  AlignedBuffer buffer;         // backing bytes of a rebuilt file (declared before `file`)
  WeightFile file;              // the f32 file the models load
  uint32_t original_crc = 0;    // CRC32 of the file on disk, as the reader computed it
  bool dequantized = false;
};

inline Status open_golden_weights(const std::string& path, GoldenWeights* out, ErrorDetail* detail) {
  WeightFile disk;
  TP_RETURN_IF_ERROR(WeightFile::open(path.c_str(), &disk, detail));
  out->original_crc = disk.crc32();
  bool any_quantized = false;
  for (const TensorInfo& t : disk.tensors()) any_quantized |= t.dtype != DType::F32;
  if (!any_quantized) {
    out->file = std::move(disk);
    out->dequantized = false;
    return TP_OK;
  }
  WeightWriter writer(disk.kind());
  for (const HParam& h : disk.hparams()) TP_RETURN_IF_ERROR(writer.set_hparam(h.key, h.value, detail));
  std::vector<float> real;
  for (const TensorInfo& t : disk.tensors()) {
    std::vector<int64_t> shape(t.shape, t.shape + t.ndim);
    if (t.dtype == DType::F32) {
      TP_RETURN_IF_ERROR(writer.add_f32(t.name, shape, t.f32(), detail));
      continue;
    }
    if (t.dtype != DType::I8 || t.quant.channels == 0)
      return fail(detail, TP_ERR_BAD_DTYPE, "golden tensor %s: expected f32 or quantized i8", t.name.c_str());
    // channel of a flat index: (index / inner) % channels, inner = product of dims after axis
    int64_t inner = 1;
    for (int d = t.quant.axis + 1; d < t.ndim; ++d) inner *= t.shape[d];
    const int8_t* q = static_cast<const int8_t*>(t.data);
    real.resize(std::size_t(t.numel()));
    for (int64_t i = 0; i < t.numel(); ++i) {
      const int64_t c = (i / inner) % t.quant.channels;
      real[std::size_t(i)] = t.quant.scale[c] * float(int32_t(q[i]) - t.quant.zero_point[c]);
    }
    TP_RETURN_IF_ERROR(writer.add_f32(t.name, shape, real.data(), detail));
  }
  const std::vector<uint8_t> bytes = writer.serialize();
  AlignedBuffer buffer = allocate_aligned(bytes.size());
  if (!buffer) return fail(detail, TP_ERR_OUT_OF_MEMORY, "golden weights: %zu bytes", bytes.size());
  std::memcpy(buffer.get(), bytes.data(), bytes.size());
  WeightFile rebuilt;
  TP_RETURN_IF_ERROR(WeightFile::from_buffer(buffer.get(), bytes.size(), &rebuilt, detail));
  out->file = WeightFile();
  out->buffer = std::move(buffer);
  out->file = std::move(rebuilt);
  out->dequantized = true;
  return TP_OK;
}

// The parity measure: max over entries of |got - want| / max(1, |want|), i.e. an absolute error
// for |want| <= 1 and a relative one above. NaN anywhere gives +inf.
inline double max_scaled_error(const float* got, const float* want, int64_t n, int64_t* worst = nullptr) {
  double err = 0.0;
  int64_t at = -1;
  for (int64_t i = 0; i < n; ++i) {
    const double e = std::isfinite(got[i]) && std::isfinite(want[i])
                         ? std::fabs(double(got[i]) - double(want[i])) / std::max(1.0, std::fabs(double(want[i])))
                         : INFINITY;
    if (e > err || at < 0) {
      err = std::max(err, e);
      at = i;
    }
  }
  if (worst) *worst = at;
  return err;
}

// A gradient against the golden one of parameter `param` ("grad/<param>" in full, or the
// "gradsum/<param>/..." summary of the large tensors). For the trainer's tests (issue 4).
struct GradientCheck {
  bool found = false;      // the file has a gradient for this parameter of this size
  bool summary = false;    // compared through the summary (norm, sum, 512 sampled entries)
  double max_abs = 0.0;    // max |g - ref| over the compared entries
  double ref_norm = 0.0;   // L2 norm of the reference gradient
  double norm_rel = 0.0;   // | |g| - |ref| | / |ref|
  double sum_abs = 0.0;    // |sum g - sum ref|
  int64_t entries = 0;     // entries compared
  // max_abs relative to the tensor's RMS entry: a scale-free measure
  double rms_relative() const {
    const double rms = entries > 0 && ref_norm > 0 ? ref_norm / std::sqrt(double(numel)) : 0.0;
    return rms > 0 ? max_abs / rms : max_abs;
  }
  int64_t numel = 0;
};

inline GradientCheck check_gradient(const GoldenFile& gold, const std::string& param, const float* grad,
                                    int64_t numel) {
  GradientCheck out;
  out.numel = numel;
  double norm = 0.0, sum = 0.0;
  for (int64_t i = 0; i < numel; ++i) {
    norm += double(grad[i]) * grad[i];
    sum += grad[i];
  }
  norm = std::sqrt(norm);
  const std::vector<float> full = gold.f32("grad/" + param);
  if (!full.empty()) {
    if (int64_t(full.size()) != numel) return out;
    double rn = 0.0, rs = 0.0;
    for (int64_t i = 0; i < numel; ++i) {
      out.max_abs = std::max(out.max_abs, std::fabs(double(grad[i]) - full[std::size_t(i)]));
      rn += double(full[std::size_t(i)]) * full[std::size_t(i)];
      rs += full[std::size_t(i)];
    }
    out.found = true;
    out.entries = numel;
    out.ref_norm = std::sqrt(rn);
    out.sum_abs = std::fabs(sum - rs);
  } else {
    const std::vector<double> rn = gold.f64("gradsum/" + param + "/norm");
    const std::vector<double> rs = gold.f64("gradsum/" + param + "/sum");
    const std::vector<int32_t> index = gold.i32("gradsum/" + param + "/index");
    const std::vector<float> value = gold.f32("gradsum/" + param + "/value");
    if (rn.size() != 1 || rs.size() != 1 || index.empty() || index.size() != value.size()) return out;
    for (std::size_t k = 0; k < index.size(); ++k) {
      if (index[k] < 0 || index[k] >= numel) return out;
      out.max_abs = std::max(out.max_abs, std::fabs(double(grad[index[k]]) - value[k]));
    }
    out.found = true;
    out.summary = true;
    out.entries = int64_t(index.size());
    out.ref_norm = rn[0];
    out.sum_abs = std::fabs(sum - rs[0]);
  }
  out.norm_rel = out.ref_norm > 0 ? std::fabs(norm - out.ref_norm) / out.ref_norm : norm;
  return out;
}

}  // namespace golden
}  // namespace tp
