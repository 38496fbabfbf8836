// .tpw reader and writer; the byte layout is documented in include/topoplan/core/tpw.h. Without a
// file system (platform.h) files load from buffers only: open() and write() are TP_ERR_UNSUPPORTED.
#include "topoplan/core/tpw.h"

#include "topoplan/core/platform.h"

#if TP_HAS_FILES
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#endif

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstring>

#include "topoplan/core/crc32.h"
#if TP_HAS_FILES
#include "topoplan/core/file_io.h"
#endif

namespace tp {
namespace {

constexpr char kMagic[4] = {'T', 'P', 'W', 'F'};
constexpr std::size_t kCrcOffset = 40;

uint16_t rd16(const uint8_t* p) { return uint16_t(p[0] | (p[1] << 8)); }
uint32_t rd32(const uint8_t* p) {
  return uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) | (uint32_t(p[3]) << 24);
}
uint64_t rd64(const uint8_t* p) { return uint64_t(rd32(p)) | (uint64_t(rd32(p + 4)) << 32); }
void wr16(uint8_t* p, uint16_t v) { p[0] = uint8_t(v); p[1] = uint8_t(v >> 8); }
void wr32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = uint8_t(v >> (8 * i));
}
void wr64(uint8_t* p, uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = uint8_t(v >> (8 * i));
}

bool all_zero(const uint8_t* p, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    if (p[i] != 0) return false;
  return true;
}

// Reads a NUL-padded fixed-width string field: at least one NUL, printable ASCII before it,
// only NULs after it.
bool read_fixed_string(const uint8_t* p, std::size_t width, std::string* out) {
  std::size_t len = 0;
  while (len < width && p[len] != 0) {
    if (p[len] < 0x20 || p[len] > 0x7e) return false;
    ++len;
  }
  if (len == 0 || len == width) return false;
  if (!all_zero(p + len, width - len)) return false;
  out->assign(reinterpret_cast<const char*>(p), len);
  return true;
}

bool mul_overflows(uint64_t a, uint64_t b, uint64_t* out) { return __builtin_mul_overflow(a, b, out); }
bool add_overflows(uint64_t a, uint64_t b, uint64_t* out) { return __builtin_add_overflow(a, b, out); }

uint64_t align_up(uint64_t x) { return (x + kTpwAlignment - 1) & ~uint64_t(kTpwAlignment - 1); }

struct Range {
  uint64_t begin, end;
  int owner;
};

Status parse(const uint8_t* base, std::size_t size, ModelKind* kind, uint16_t* minor, uint32_t* crc,
             std::vector<HParam>* hparams, std::vector<TensorInfo>* tensors, ErrorDetail* detail) {
  // fixed header
  if (size < 4) return fail(detail, TP_ERR_FILE_TRUNCATED, "file is %zu bytes, shorter than the magic", size);
  if (std::memcmp(base, kMagic, 4) != 0) return fail(detail, TP_ERR_BAD_MAGIC, "magic is not \"TPWF\"");
  if (size < kTpwHeaderBytes)
    return fail(detail, TP_ERR_FILE_TRUNCATED, "file is %zu bytes, shorter than the 64-byte header", size);
  const uint16_t major = rd16(base + 4);
  if (major != kTpwVersionMajor)
    return fail(detail, TP_ERR_BAD_VERSION, "format version %u.%u, this reader reads %u.x", major,
                rd16(base + 6), kTpwVersionMajor);
  *minor = rd16(base + 6);
  if (rd32(base + 8) != kTpwHeaderBytes)
    return fail(detail, TP_ERR_BAD_HEADER, "header_bytes is %" PRIu32 ", expected 64", rd32(base + 8));
  const uint32_t kind_raw = rd32(base + 12);
  if (kind_raw < 1 || kind_raw > 3) return fail(detail, TP_ERR_BAD_HEADER, "unknown model kind %" PRIu32, kind_raw);
  const uint32_t hparam_count = rd32(base + 16);
  const uint32_t tensor_count = rd32(base + 20);
  const uint64_t file_bytes = rd64(base + 24);
  const uint64_t data_offset = rd64(base + 32);
  const uint32_t stored_crc = rd32(base + kCrcOffset);
  if (rd32(base + 44) != 0 || !all_zero(base + 48, 16))
    return fail(detail, TP_ERR_BAD_HEADER, "flags or reserved header bytes are not zero");
  if (hparam_count > kTpwMaxHparams)
    return fail(detail, TP_ERR_SIZE_OVERFLOW, "%" PRIu32 " hyper-parameters, at most %zu allowed", hparam_count, kTpwMaxHparams);
  if (tensor_count > kTpwMaxTensors)
    return fail(detail, TP_ERR_SIZE_OVERFLOW, "%" PRIu32 " tensors, at most %zu allowed", tensor_count, kTpwMaxTensors);
  if (file_bytes != size) {
    if (file_bytes > size)
      return fail(detail, TP_ERR_FILE_TRUNCATED, "header says %llu bytes, file has %zu",
                  (unsigned long long)file_bytes, size);
    return fail(detail, TP_ERR_BAD_HEADER, "header says %llu bytes, file has %zu (trailing bytes)",
                (unsigned long long)file_bytes, size);
  }
  const uint64_t tables_end = kTpwHeaderBytes + uint64_t(hparam_count) * kTpwHparamBytes +
                              uint64_t(tensor_count) * kTpwTensorBytes;
  if (tables_end > size)
    return fail(detail, TP_ERR_FILE_TRUNCATED, "tables end at byte %llu, file has %zu",
                (unsigned long long)tables_end, size);
  if (data_offset != align_up(tables_end))
    return fail(detail, TP_ERR_BAD_HEADER, "data_offset %llu, expected %llu",
                (unsigned long long)data_offset, (unsigned long long)align_up(tables_end));
  if (data_offset > size)
    return fail(detail, TP_ERR_FILE_TRUNCATED, "data section starts past the end of the file");

  // checksum over the whole file with the crc field read as zero
  const uint8_t zeros[4] = {0, 0, 0, 0};
  uint32_t c = crc32_update(0, base, kCrcOffset);
  c = crc32_update(c, zeros, 4);
  c = crc32_update(c, base + kCrcOffset + 4, size - kCrcOffset - 4);
  if (c != stored_crc)
    return fail(detail, TP_ERR_BAD_CHECKSUM, "CRC32 is %08" PRIx32 ", header says %08" PRIx32, c, stored_crc);
  *crc = stored_crc;

  // hyper-parameters
  std::vector<HParam> hp(hparam_count);
  for (uint32_t i = 0; i < hparam_count; ++i) {
    const uint8_t* rec = base + kTpwHeaderBytes + std::size_t(i) * kTpwHparamBytes;
    if (!read_fixed_string(rec, 24, &hp[i].key))
      return fail(detail, TP_ERR_BAD_HEADER, "hyper-parameter %" PRIu32 " has an empty, unterminated or non-ASCII key", i);
    hp[i].value = int64_t(rd64(rec + 24));
    for (uint32_t j = 0; j < i; ++j)
      if (hp[j].key == hp[i].key)
        return fail(detail, TP_ERR_BAD_HEADER, "hyper-parameter '%s' appears twice", hp[i].key.c_str());
  }

  // tensor table
  std::vector<TensorInfo> ts(tensor_count);
  std::vector<Range> ranges;
  ranges.reserve(std::size_t(tensor_count) * 2);
  const uint8_t* table = base + kTpwHeaderBytes + std::size_t(hparam_count) * kTpwHparamBytes;
  for (uint32_t i = 0; i < tensor_count; ++i) {
    const uint8_t* rec = table + std::size_t(i) * kTpwTensorBytes;
    TensorInfo& t = ts[i];
    if (!read_fixed_string(rec, 64, &t.name))
      return fail(detail, TP_ERR_BAD_NAME, "tensor %" PRIu32 " has an empty, unterminated or non-ASCII name", i);
    for (uint32_t j = 0; j < i; ++j)
      if (ts[j].name == t.name) return fail(detail, TP_ERR_BAD_NAME, "tensor '%s' appears twice", t.name.c_str());
    const uint32_t dtype = rd32(rec + 64);
    if (dtype_size(DType(dtype)) == 0)
      return fail(detail, TP_ERR_BAD_DTYPE, "tensor '%s' has unknown dtype %" PRIu32, t.name.c_str(), dtype);
    t.dtype = DType(dtype);
    const uint32_t ndim = rd32(rec + 68);
    if (ndim < 1 || ndim > uint32_t(kTpwMaxDims))
      return fail(detail, TP_ERR_BAD_SHAPE, "tensor '%s' has %" PRIu32 " dimensions (1..4 allowed)", t.name.c_str(), ndim);
    t.ndim = int(ndim);
    uint64_t numel = 1;
    for (int d = 0; d < kTpwMaxDims; ++d) {
      const uint32_t dim = rd32(rec + 72 + 4 * d);
      if (d < t.ndim) {
        if (dim == 0) return fail(detail, TP_ERR_BAD_SHAPE, "tensor '%s' has a zero dimension", t.name.c_str());
        if (mul_overflows(numel, dim, &numel))
          return fail(detail, TP_ERR_SIZE_OVERFLOW, "tensor '%s': element count overflows", t.name.c_str());
        t.shape[d] = dim;
      } else if (dim != 0) {
        return fail(detail, TP_ERR_BAD_SHAPE, "tensor '%s': unused dimension %d is %" PRIu32 ", expected 0", t.name.c_str(), d, dim);
      }
    }
    uint64_t expected_bytes = 0;
    if (mul_overflows(numel, dtype_size(t.dtype), &expected_bytes))
      return fail(detail, TP_ERR_SIZE_OVERFLOW, "tensor '%s': byte count overflows", t.name.c_str());
    const uint64_t off = rd64(rec + 88);
    const uint64_t bytes = rd64(rec + 96);
    if (bytes != expected_bytes)
      return fail(detail, TP_ERR_BAD_SHAPE, "tensor '%s': %llu data bytes, shape and dtype need %llu",
                  t.name.c_str(), (unsigned long long)bytes, (unsigned long long)expected_bytes);
    uint64_t end = 0;
    if (add_overflows(off, bytes, &end))
      return fail(detail, TP_ERR_SIZE_OVERFLOW, "tensor '%s': offset + size overflows", t.name.c_str());
    if (off < data_offset || end > size)
      return fail(detail, end > size && off >= data_offset ? TP_ERR_FILE_TRUNCATED : TP_ERR_BAD_OFFSET,
                  "tensor '%s': bytes [%llu, %llu) outside the data section [%llu, %zu)", t.name.c_str(),
                  (unsigned long long)off, (unsigned long long)end, (unsigned long long)data_offset, size);
    if (off % kTpwAlignment != 0)
      return fail(detail, TP_ERR_MISALIGNED, "tensor '%s' at offset %llu, not a multiple of 64", t.name.c_str(),
                  (unsigned long long)off);
    t.data = base + off;
    t.bytes = std::size_t(bytes);
    ranges.push_back(Range{off, end, int(i)});

    const uint64_t qoff = rd64(rec + 104);
    const uint32_t qaxis = rd32(rec + 112);
    const uint32_t qkind = rd32(rec + 116);
    if (rd64(rec + 120) != 0)
      return fail(detail, TP_ERR_BAD_HEADER, "tensor '%s': reserved bytes are not zero", t.name.c_str());
    if (qkind == 0) {
      if (qoff != 0 || qaxis != 0)
        return fail(detail, TP_ERR_BAD_QUANTIZATION, "tensor '%s': quantization fields set without a kind", t.name.c_str());
    } else if (qkind == 1) {
      if (t.dtype == DType::F32)
        return fail(detail, TP_ERR_BAD_QUANTIZATION, "tensor '%s': f32 tensors cannot be quantized", t.name.c_str());
      if (qaxis >= ndim)
        return fail(detail, TP_ERR_BAD_QUANTIZATION, "tensor '%s': quantization axis %" PRIu32 " >= ndim %" PRIu32, t.name.c_str(), qaxis, ndim);
      const uint64_t channels = uint64_t(t.shape[qaxis]);
      const uint64_t qbytes = channels * 8;
      uint64_t qend = 0;
      if (add_overflows(qoff, qbytes, &qend))
        return fail(detail, TP_ERR_SIZE_OVERFLOW, "tensor '%s': quantization block overflows", t.name.c_str());
      if (qoff < data_offset || qend > size)
        return fail(detail, TP_ERR_BAD_OFFSET, "tensor '%s': quantization block outside the data section", t.name.c_str());
      if (qoff % kTpwAlignment != 0)
        return fail(detail, TP_ERR_MISALIGNED, "tensor '%s': quantization block not 64-byte aligned", t.name.c_str());
      t.quant.axis = int(qaxis);
      t.quant.channels = int(channels);
      t.quant.scale = reinterpret_cast<const float*>(base + qoff);
      t.quant.zero_point = reinterpret_cast<const int32_t*>(base + qoff + channels * 4);
      ranges.push_back(Range{qoff, qend, int(i)});
    } else {
      return fail(detail, TP_ERR_BAD_QUANTIZATION, "tensor '%s': unknown quantization kind %" PRIu32, t.name.c_str(), qkind);
    }
  }

  // no two byte ranges may overlap
  std::sort(ranges.begin(), ranges.end(), [](const Range& a, const Range& b) { return a.begin < b.begin; });
  for (std::size_t i = 1; i < ranges.size(); ++i)
    if (ranges[i].begin < ranges[i - 1].end)
      return fail(detail, TP_ERR_OVERLAP, "tensors '%s' and '%s' overlap", ts[ranges[i - 1].owner].name.c_str(),
                  ts[ranges[i].owner].name.c_str());

  // scales are read only once the blocks are known to be in bounds and not shared
  for (const TensorInfo& t : ts)
    for (int ch = 0; ch < t.quant.channels; ++ch) {
      const float s = t.quant.scale[ch];
      if (!(s > 0.0f) || s > 3.0e38f)
        return fail(detail, TP_ERR_BAD_QUANTIZATION, "tensor '%s': scale %d is not a positive finite number",
                    t.name.c_str(), ch);
    }

  *kind = ModelKind(kind_raw);
  *hparams = std::move(hp);
  *tensors = std::move(ts);
  return TP_OK;
}

}  // namespace

std::size_t dtype_size(DType dtype) {
  switch (dtype) {
    case DType::F32: return 4;
    case DType::I8: return 1;
    case DType::I16: return 2;
    case DType::I32: return 4;
  }
  return 0;
}

const char* dtype_name(DType dtype) {
  switch (dtype) {
    case DType::F32: return "f32";
    case DType::I8: return "i8";
    case DType::I16: return "i16";
    case DType::I32: return "i32";
  }
  return "unknown";
}

const char* model_kind_name(ModelKind kind) {
  switch (kind) {
    case ModelKind::Planner: return "planner";
    case ModelKind::LinkClassifier: return "link";
    case ModelKind::Policy: return "policy";
  }
  return "unknown";
}

bool parse_model_kind(const char* name, ModelKind* kind) {
  if (name == nullptr) return false;
  const std::string s(name);
  if (s == "planner") *kind = ModelKind::Planner;
  else if (s == "link") *kind = ModelKind::LinkClassifier;
  else if (s == "policy") *kind = ModelKind::Policy;
  else return false;
  return true;
}

int64_t TensorInfo::numel() const {
  int64_t n = 1;
  for (int d = 0; d < ndim; ++d) n *= shape[d];
  return n;
}

MatView TensorInfo::matrix() const {
  MatView v;
  v.data = f32();
  if (ndim == 1) {
    v.rows = 1;
    v.cols = int(shape[0]);
  } else {
    v.rows = int(shape[0]);
    v.cols = int(numel() / shape[0]);
  }
  return v;
}

WeightFile::~WeightFile() { release(); }

WeightFile::WeightFile(WeightFile&& other) noexcept { *this = std::move(other); }

WeightFile& WeightFile::operator=(WeightFile&& other) noexcept {
  if (this != &other) {
    release();
    base_ = other.base_;
    size_ = other.size_;
    mapping_ = other.mapping_;
    mapping_size_ = other.mapping_size_;
    kind_ = other.kind_;
    version_minor_ = other.version_minor_;
    crc32_ = other.crc32_;
    hparams_ = std::move(other.hparams_);
    tensors_ = std::move(other.tensors_);
    other.base_ = nullptr;
    other.size_ = 0;
    other.mapping_ = nullptr;
    other.mapping_size_ = 0;
  }
  return *this;
}

void WeightFile::release() {
#if TP_HAS_FILES
  if (mapping_ != nullptr) munmap(mapping_, mapping_size_);
#endif
  mapping_ = nullptr;
  mapping_size_ = 0;
  base_ = nullptr;
  size_ = 0;
  hparams_.clear();
  tensors_.clear();
}

Status WeightFile::from_buffer(const void* data, std::size_t size, WeightFile* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "output WeightFile is null");
  if (data == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "buffer is null");
  if (reinterpret_cast<uintptr_t>(data) % kTpwAlignment != 0)
    return fail(detail, TP_ERR_MISALIGNED, "buffer address is not 64-byte aligned");
  WeightFile f;
  const auto* base = static_cast<const uint8_t*>(data);
  TP_RETURN_IF_ERROR(parse(base, size, &f.kind_, &f.version_minor_, &f.crc32_, &f.hparams_, &f.tensors_, detail));
  f.base_ = base;
  f.size_ = size;
  *out = std::move(f);
  return TP_OK;
}

Status WeightFile::open(const char* path, WeightFile* out, ErrorDetail* detail) {
  if (out == nullptr || path == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "path or output is null");
#if !TP_HAS_FILES
  return fail(detail, TP_ERR_UNSUPPORTED, "cannot open '%s': this build has no file system (load from a buffer)", path);
#else
  const int fd = ::open(path, O_RDONLY | O_CLOEXEC);
  if (fd < 0) return fail(detail, TP_ERR_IO, "cannot open '%s': %s", path, std::strerror(errno));
  struct stat st;
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return fail(detail, TP_ERR_IO, "'%s' is not a regular file", path);
  }
  const std::size_t size = std::size_t(st.st_size);
  if (size == 0) {
    ::close(fd);
    return fail(detail, TP_ERR_FILE_TRUNCATED, "'%s' is empty", path);
  }
  void* map = mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);
  if (map == MAP_FAILED) return fail(detail, TP_ERR_IO, "cannot map '%s': %s", path, std::strerror(errno));
  WeightFile f;
  const auto* base = static_cast<const uint8_t*>(map);
  const Status s = parse(base, size, &f.kind_, &f.version_minor_, &f.crc32_, &f.hparams_, &f.tensors_, detail);
  if (s != TP_OK) {
    munmap(map, size);
    return s;
  }
  f.base_ = base;
  f.size_ = size;
  f.mapping_ = map;
  f.mapping_size_ = size;
  *out = std::move(f);
  return TP_OK;
#endif
}

bool WeightFile::hparam(const char* key, int64_t* value) const {
  for (const auto& h : hparams_)
    if (h.key == key) {
      if (value != nullptr) *value = h.value;
      return true;
    }
  return false;
}

const TensorInfo* WeightFile::find(const char* name) const {
  for (const auto& t : tensors_)
    if (t.name == name) return &t;
  return nullptr;
}

// ---- writer ------------------------------------------------------------------------------------

namespace {

bool valid_identifier(const std::string& s, std::size_t max_len) {
  if (s.empty() || s.size() > max_len) return false;
  for (char ch : s)
    if (ch < 0x20 || ch > 0x7e) return false;
  return true;
}

}  // namespace

Status WeightWriter::set_hparam(const std::string& key, int64_t value, ErrorDetail* detail) {
  if (!valid_identifier(key, kTpwMaxKey))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "hyper-parameter key '%s' must be 1..23 printable characters", key.c_str());
  for (auto& h : hparams_)
    if (h.key == key) {
      h.value = value;
      return TP_OK;
    }
  if (hparams_.size() >= kTpwMaxHparams) return fail(detail, TP_ERR_CAPACITY, "too many hyper-parameters");
  hparams_.push_back(HParam{key, value});
  return TP_OK;
}

Status WeightWriter::add_tensor(const std::string& name, DType dtype, const std::vector<int64_t>& shape,
                                const void* data, ErrorDetail* detail) {
  if (!valid_identifier(name, kTpwMaxName))
    return fail(detail, TP_ERR_BAD_NAME, "tensor name '%s' must be 1..63 printable characters", name.c_str());
  for (const auto& t : tensors_)
    if (t.name == name) return fail(detail, TP_ERR_BAD_NAME, "tensor '%s' added twice", name.c_str());
  if (dtype_size(dtype) == 0) return fail(detail, TP_ERR_BAD_DTYPE, "unknown dtype for '%s'", name.c_str());
  if (shape.empty() || shape.size() > std::size_t(kTpwMaxDims))
    return fail(detail, TP_ERR_BAD_SHAPE, "tensor '%s' needs 1..4 dimensions", name.c_str());
  uint64_t numel = 1;
  for (int64_t d : shape) {
    if (d <= 0 || d > int64_t(UINT32_MAX))
      return fail(detail, TP_ERR_BAD_SHAPE, "tensor '%s' has dimension %lld", name.c_str(), (long long)d);
    if (mul_overflows(numel, uint64_t(d), &numel))
      return fail(detail, TP_ERR_SIZE_OVERFLOW, "tensor '%s' is too large", name.c_str());
  }
  if (data == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "tensor '%s' has no data", name.c_str());
  if (tensors_.size() >= kTpwMaxTensors) return fail(detail, TP_ERR_CAPACITY, "too many tensors");
  Pending p;
  p.name = name;
  p.dtype = dtype;
  p.shape = shape;
  const auto* bytes = static_cast<const uint8_t*>(data);
  p.data.assign(bytes, bytes + numel * dtype_size(dtype));
  tensors_.push_back(std::move(p));
  return TP_OK;
}

Status WeightWriter::add_quantized(const std::string& name, DType dtype, const std::vector<int64_t>& shape,
                                   const void* data, int axis, const float* scale, const int32_t* zero_point,
                                   ErrorDetail* detail) {
  if (dtype == DType::F32) return fail(detail, TP_ERR_BAD_QUANTIZATION, "'%s': f32 cannot be quantized", name.c_str());
  if (axis < 0 || std::size_t(axis) >= shape.size())
    return fail(detail, TP_ERR_BAD_QUANTIZATION, "'%s': axis %d out of range", name.c_str(), axis);
  if (scale == nullptr || zero_point == nullptr)
    return fail(detail, TP_ERR_NULL_ARGUMENT, "'%s': quantization parameters are null", name.c_str());
  const int64_t channels = shape[std::size_t(axis)];
  for (int64_t c = 0; c < channels; ++c)
    if (!(scale[c] > 0.0f) || scale[c] > 3.0e38f)
      return fail(detail, TP_ERR_BAD_QUANTIZATION, "'%s': scale %lld must be positive and finite", name.c_str(), (long long)c);
  TP_RETURN_IF_ERROR(add_tensor(name, dtype, shape, data, detail));
  Pending& p = tensors_.back();
  p.quant_axis = axis;
  p.quant.resize(std::size_t(channels) * 8);
  std::memcpy(p.quant.data(), scale, std::size_t(channels) * 4);
  std::memcpy(p.quant.data() + channels * 4, zero_point, std::size_t(channels) * 4);
  return TP_OK;
}

std::vector<uint8_t> WeightWriter::serialize() const {
  const uint64_t tables_end = kTpwHeaderBytes + hparams_.size() * kTpwHparamBytes + tensors_.size() * kTpwTensorBytes;
  const uint64_t data_offset = align_up(tables_end);
  // lay out the data section: each tensor, then its quantization block
  std::vector<uint64_t> offsets(tensors_.size()), qoffsets(tensors_.size(), 0);
  uint64_t cursor = data_offset;
  for (std::size_t i = 0; i < tensors_.size(); ++i) {
    offsets[i] = cursor;
    cursor = align_up(cursor + tensors_[i].data.size());
    if (tensors_[i].quant_axis >= 0) {
      qoffsets[i] = cursor;
      cursor = align_up(cursor + tensors_[i].quant.size());
    }
  }
  std::vector<uint8_t> out(cursor, 0);
  uint8_t* b = out.data();
  std::memcpy(b, kMagic, 4);
  wr16(b + 4, kTpwVersionMajor);
  wr16(b + 6, kTpwVersionMinor);
  wr32(b + 8, kTpwHeaderBytes);
  wr32(b + 12, uint32_t(kind_));
  wr32(b + 16, uint32_t(hparams_.size()));
  wr32(b + 20, uint32_t(tensors_.size()));
  wr64(b + 24, out.size());
  wr64(b + 32, data_offset);
  for (std::size_t i = 0; i < hparams_.size(); ++i) {
    uint8_t* rec = b + kTpwHeaderBytes + i * kTpwHparamBytes;
    std::memcpy(rec, hparams_[i].key.data(), hparams_[i].key.size());
    wr64(rec + 24, uint64_t(hparams_[i].value));
  }
  uint8_t* table = b + kTpwHeaderBytes + hparams_.size() * kTpwHparamBytes;
  for (std::size_t i = 0; i < tensors_.size(); ++i) {
    const Pending& t = tensors_[i];
    uint8_t* rec = table + i * kTpwTensorBytes;
    std::memcpy(rec, t.name.data(), t.name.size());
    wr32(rec + 64, uint32_t(t.dtype));
    wr32(rec + 68, uint32_t(t.shape.size()));
    for (std::size_t d = 0; d < t.shape.size(); ++d) wr32(rec + 72 + 4 * d, uint32_t(t.shape[d]));
    wr64(rec + 88, offsets[i]);
    wr64(rec + 96, t.data.size());
    std::memcpy(b + offsets[i], t.data.data(), t.data.size());
    if (t.quant_axis >= 0) {
      wr64(rec + 104, qoffsets[i]);
      wr32(rec + 112, uint32_t(t.quant_axis));
      wr32(rec + 116, 1);
      std::memcpy(b + qoffsets[i], t.quant.data(), t.quant.size());
    }
  }
  wr32(b + kCrcOffset, crc32(out.data(), out.size()));
  return out;
}

Status WeightWriter::write(const std::string& path, ErrorDetail* detail) const {
#if TP_HAS_FILES
  const std::vector<uint8_t> bytes = serialize();
  return write_file_atomically(path, bytes.data(), bytes.size(), detail);
#else
  return fail(detail, TP_ERR_UNSUPPORTED, "cannot write '%s': this build has no file system", path.c_str());
#endif
}

}  // namespace tp
