// .safetensors reading and writing (the format of PyTorch's safetensors package):
//   u64 little-endian header length n, then n bytes of JSON
//   {"<name>": {"dtype": "F32", "shape": [..], "data_offsets": [begin, end]}, ...,
//    "__metadata__": {"key": "value", ...}}
//   then the data bytes (offsets relative to the end of the header).
// Used by the converter (`topoplan convert`) and the trainer's checkpoints. Offline side only.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "topoplan/core/error.h"
#include "topoplan/core/tpw.h"

namespace tp::data {

struct SafeTensor {
  std::string name;
  DType dtype = DType::F32;  // F32, I8, I16, I32 (also I64/U8 are read as unsupported)
  std::vector<int64_t> shape;
  std::vector<uint8_t> bytes;
  int64_t numel() const;
  const float* f32() const { return reinterpret_cast<const float*>(bytes.data()); }
};

struct SafeTensorsFile {
  std::vector<SafeTensor> tensors;              // in file order (sorted by offset)
  std::map<std::string, std::string> metadata;  // "__metadata__"
  const SafeTensor* find(const std::string& name) const;
};

// Parses with full validation (header length, JSON, dtypes, shapes vs byte counts, offsets
// inside the data and covering it without overlap, duplicate names).
Status parse_safetensors(const uint8_t* data, std::size_t size, SafeTensorsFile* out, ErrorDetail* detail);
// The file's bytes through parse_safetensors; every message names the file.
Status read_safetensors(const std::string& path, SafeTensorsFile* out, ErrorDetail* detail);
std::vector<uint8_t> serialize_safetensors(const SafeTensorsFile& file);
// Atomic write (temporary file + rename).
Status write_safetensors(const std::string& path, const SafeTensorsFile& file, ErrorDetail* detail);

// Metadata keys used for topoplan models: "topoplan.kind" = planner|link|policy and
// "topoplan.hparam.<key>" = decimal integer.
SafeTensorsFile tpw_to_safetensors(const WeightFile& weights, ErrorDetail* detail, Status* status);
// Builds a .tpw from float tensors + metadata (kind and hparams from metadata unless given);
// the result is then validated by the caller against the model's spec.
Status safetensors_to_tpw(const SafeTensorsFile& file, WeightWriter* writer, ErrorDetail* detail);
Status model_kind_from_metadata(const SafeTensorsFile& file, ModelKind* kind, ErrorDetail* detail);

}  // namespace tp::data
