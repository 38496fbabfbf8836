// The .tpw weight file: reader (zero-copy, from a memory buffer or an mmap'ed path) and writer.
//
// Layout, version 1.0. Every integer is little-endian; every offset is absolute from byte 0.
//
//   File header, 64 bytes at offset 0
//     0  char[4]  magic          "TPWF"
//     4  u16      version_major  1   (a reader rejects any other major)
//     6  u16      version_minor  0   (a reader accepts any minor of its major)
//     8  u32      header_bytes   64
//    12  u32      model_kind     1 planner GNN, 2 link classifier, 3 policy
//    16  u32      hparam_count   number of hyper-parameter records (<= 256)
//    20  u32      tensor_count   number of tensor records (<= 4096)
//    24  u64      file_bytes     total size of the file
//    32  u64      data_offset    start of the data section: 64 + 32*hparam_count + 128*tensor_count
//                                rounded up to a multiple of 64
//    40  u32      crc32          CRC-32 (IEEE 802.3, as zlib) of all file_bytes bytes, computed
//                                with these four bytes set to zero
//    44  u32      flags          0
//    48  u8[16]   reserved       zero
//
//   Hyper-parameter table, hparam_count records of 32 bytes at offset 64
//     0  char[24] key            NUL-padded ASCII, at least one NUL, unique, not empty
//    24  i64      value          every model hyper-parameter is an integer (sizes, flags, enums)
//
//   Tensor table, tensor_count records of 128 bytes right after the hyper-parameters
//     0  char[64] name           NUL-padded ASCII, at least one NUL, unique, not empty
//                                (PyTorch names: "gru.weight_ih_l0", gate order r, z, n)
//    64  u32      dtype          1 f32, 2 i8, 3 i16, 4 i32
//    68  u32      ndim           1..4
//    72  u32[4]   shape          the first ndim entries are >= 1, the others 0
//    88  u64      data_offset    multiple of 64, inside the data section
//    96  u64      data_bytes     product(shape) * sizeof(dtype)
//   104  u64      quant_offset   0 = not quantized; else multiple of 64, inside the data section,
//                                pointing at f32 scale[C] followed by i32 zero_point[C],
//                                C = shape[quant_axis]  (real = scale[c] * (q - zero_point[c]))
//   112  u32      quant_axis     channel axis (< ndim) when quant_offset != 0, else 0
//   116  u32      quant_kind     0 none, 1 per-channel affine (i8/i16/i32 only)
//   120  u64      reserved       zero
//
//   Data section from data_offset to file_bytes: tensor data and quantization blocks, each at a
//   multiple of 64, no two of them overlapping, padding bytes zero.
//
// The reader checks all of that (bounds with overflow checks, alignment, overlaps, duplicates)
// and returns a specific tp_status for each way a file can be wrong, in every build type.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "topoplan/core/error.h"
#include "topoplan/core/file_io.h"  // WeightWriter::write, read_file: the one atomic-write path
#include "topoplan/core/mat_view.h"

namespace tp {

enum class DType : uint32_t { F32 = 1, I8 = 2, I16 = 3, I32 = 4 };
std::size_t dtype_size(DType dtype);  // 0 for an unknown value
const char* dtype_name(DType dtype);

enum class ModelKind : uint32_t { Planner = 1, LinkClassifier = 2, Policy = 3 };
const char* model_kind_name(ModelKind kind);  // "planner", "link", "policy"
bool parse_model_kind(const char* name, ModelKind* kind);

constexpr uint16_t kTpwVersionMajor = 1;
constexpr uint16_t kTpwVersionMinor = 0;
constexpr std::size_t kTpwHeaderBytes = 64;
constexpr std::size_t kTpwHparamBytes = 32;
constexpr std::size_t kTpwTensorBytes = 128;
constexpr std::size_t kTpwAlignment = 64;
constexpr std::size_t kTpwMaxHparams = 256;
constexpr std::size_t kTpwMaxTensors = 4096;
constexpr std::size_t kTpwMaxKey = 23;   // characters, NUL excluded
constexpr std::size_t kTpwMaxName = 63;  // characters, NUL excluded
constexpr int kTpwMaxDims = 4;

struct QuantParams {
  int axis = 0;
  int channels = 0;                     // 0 when the tensor is not quantized
  const float* scale = nullptr;         // [channels]
  const int32_t* zero_point = nullptr;  // [channels]
};

struct TensorInfo {
  std::string name;
  DType dtype = DType::F32;
  int ndim = 0;
  int64_t shape[kTpwMaxDims] = {0, 0, 0, 0};
  const void* data = nullptr;  // points into the file's bytes (zero-copy)
  std::size_t bytes = 0;
  QuantParams quant;

  int64_t numel() const;
  // A float tensor seen as a matrix: 2-D as is, 1-D as one row, higher ranks as
  // shape[0] x (product of the rest). Only valid for F32.
  MatView matrix() const;
  const float* f32() const { return static_cast<const float*>(data); }
};

struct HParam {
  std::string key;
  int64_t value = 0;
};

// A parsed, validated weight file. Move-only; owns the mapping when opened from a path, and
// borrows the caller's bytes when made from a buffer (they must outlive the WeightFile).
class WeightFile {
 public:
  WeightFile() = default;
  ~WeightFile();
  WeightFile(WeightFile&& other) noexcept;
  WeightFile& operator=(WeightFile&& other) noexcept;
  WeightFile(const WeightFile&) = delete;
  WeightFile& operator=(const WeightFile&) = delete;

  // Parses `size` bytes at `data` without copying. `data` should be 64-byte aligned so that
  // tensors are; a misaligned buffer is rejected with TP_ERR_MISALIGNED. On failure `out` is
  // left untouched.
  static Status from_buffer(const void* data, std::size_t size, WeightFile* out, ErrorDetail* detail);
  // Maps the file read-only and parses it; on failure `out` is left untouched.
  static Status open(const char* path, WeightFile* out, ErrorDetail* detail);

  ModelKind kind() const { return kind_; }
  uint16_t version_minor() const { return version_minor_; }
  uint32_t crc32() const { return crc32_; }
  std::size_t file_bytes() const { return size_; }
  const uint8_t* bytes() const { return base_; }
  const std::vector<HParam>& hparams() const { return hparams_; }
  const std::vector<TensorInfo>& tensors() const { return tensors_; }

  // Looks up a hyper-parameter; returns false if absent.
  bool hparam(const char* key, int64_t* value) const;
  // Looks up a tensor by name; nullptr if absent.
  const TensorInfo* find(const char* name) const;

 private:
  void release();
  const uint8_t* base_ = nullptr;
  std::size_t size_ = 0;
  void* mapping_ = nullptr;  // non-null when this object owns an mmap
  std::size_t mapping_size_ = 0;
  ModelKind kind_ = ModelKind::Planner;
  uint16_t version_minor_ = 0;
  uint32_t crc32_ = 0;
  std::vector<HParam> hparams_;
  std::vector<TensorInfo> tensors_;
};

// Builds a .tpw file in memory. Tensors are copied in at add time.
class WeightWriter {
 public:
  explicit WeightWriter(ModelKind kind) : kind_(kind) {}

  Status set_hparam(const std::string& key, int64_t value, ErrorDetail* detail = nullptr);
  Status add_tensor(const std::string& name, DType dtype, const std::vector<int64_t>& shape,
                    const void* data, ErrorDetail* detail = nullptr);
  Status add_f32(const std::string& name, const std::vector<int64_t>& shape, const float* data,
                 ErrorDetail* detail = nullptr) {
    return add_tensor(name, DType::F32, shape, data, detail);
  }
  // Quantized tensor with per-channel affine parameters along `axis`.
  Status add_quantized(const std::string& name, DType dtype, const std::vector<int64_t>& shape,
                       const void* data, int axis, const float* scale, const int32_t* zero_point,
                       ErrorDetail* detail = nullptr);

  // The complete file, CRC filled in.
  std::vector<uint8_t> serialize() const;
  // Writes atomically (write_file_atomically: temporary, fsync, rename, directory fsync).
  Status write(const std::string& path, ErrorDetail* detail = nullptr) const;

 private:
  struct Pending {
    std::string name;
    DType dtype;
    std::vector<int64_t> shape;
    std::vector<uint8_t> data;
    int quant_axis = -1;
    std::vector<uint8_t> quant;  // scale[C] then zero_point[C]
  };
  ModelKind kind_;
  std::vector<HParam> hparams_;
  std::vector<Pending> tensors_;
};

}  // namespace tp
