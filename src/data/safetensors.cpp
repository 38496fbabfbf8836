#include "data/safetensors.h"

#include <algorithm>
#include <cstring>

#include <nlohmann/json.hpp>

#include "topoplan/core/decimal.h"
#include "topoplan/core/file_io.h"

namespace tp::data {
namespace {

using json = nlohmann::json;

const char* st_dtype_name(DType d) {
  switch (d) {
    case DType::F32: return "F32";
    case DType::I8: return "I8";
    case DType::I16: return "I16";
    case DType::I32: return "I32";
  }
  return "?";
}

bool st_dtype_parse(const std::string& s, DType* d) {
  if (s == "F32") *d = DType::F32;
  else if (s == "I8") *d = DType::I8;
  else if (s == "I16") *d = DType::I16;
  else if (s == "I32") *d = DType::I32;
  else return false;
  return true;
}

constexpr const char* kKindKey = "topoplan.kind";
constexpr const char* kHparamPrefix = "topoplan.hparam.";

}  // namespace

int64_t SafeTensor::numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

const SafeTensor* SafeTensorsFile::find(const std::string& name) const {
  for (const auto& t : tensors)
    if (t.name == name) return &t;
  return nullptr;
}

Status parse_safetensors(const uint8_t* data, std::size_t size, SafeTensorsFile* out, ErrorDetail* detail) {
  if (size < 8) return fail(detail, TP_ERR_FILE_TRUNCATED, "safetensors file shorter than its 8-byte length");
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | data[i];
  if (n > size - 8) return fail(detail, TP_ERR_FILE_TRUNCATED, "header length %llu exceeds the file", (unsigned long long)n);
  if (n > (100u << 20)) return fail(detail, TP_ERR_SIZE_OVERFLOW, "header length %llu is implausible", (unsigned long long)n);
  json header;
  try {
    header = json::parse(data + 8, data + 8 + n);
  } catch (const std::exception& e) {
    return fail(detail, TP_ERR_PARSE, "safetensors header is not JSON: %s", e.what());
  }
  if (!header.is_object()) return fail(detail, TP_ERR_PARSE, "safetensors header is not a JSON object");
  const uint8_t* body = data + 8 + n;
  const uint64_t body_size = size - 8 - n;
  SafeTensorsFile file;
  struct Span { uint64_t b, e; std::size_t index; };
  std::vector<Span> spans;
  for (auto it = header.begin(); it != header.end(); ++it) {
    if (it.key() == "__metadata__") {
      if (!it.value().is_object()) return fail(detail, TP_ERR_PARSE, "__metadata__ is not an object");
      for (auto m = it.value().begin(); m != it.value().end(); ++m) {
        if (!m.value().is_string()) return fail(detail, TP_ERR_PARSE, "metadata '%s' is not a string", m.key().c_str());
        file.metadata[m.key()] = m.value().get<std::string>();
      }
      continue;
    }
    const json& v = it.value();
    if (!v.is_object() || !v.contains("dtype") || !v.contains("shape") || !v.contains("data_offsets"))
      return fail(detail, TP_ERR_PARSE, "tensor '%s' lacks dtype, shape or data_offsets", it.key().c_str());
    SafeTensor t;
    t.name = it.key();
    if (t.name.empty() || t.name.size() > kTpwMaxName)
      return fail(detail, TP_ERR_BAD_NAME, "tensor name '%s' must be 1..63 characters", t.name.c_str());
    if (!v["dtype"].is_string() || !st_dtype_parse(v["dtype"].get<std::string>(), &t.dtype))
      return fail(detail, TP_ERR_BAD_DTYPE, "tensor '%s': dtype %s not supported (F32, I8, I16, I32)",
                  t.name.c_str(), v["dtype"].dump().c_str());
    if (!v["shape"].is_array() || v["shape"].size() > 8)
      return fail(detail, TP_ERR_BAD_SHAPE, "tensor '%s': bad shape", t.name.c_str());
    uint64_t numel = 1;
    for (const auto& d : v["shape"]) {
      if (!d.is_number_unsigned()) return fail(detail, TP_ERR_BAD_SHAPE, "tensor '%s': bad dimension", t.name.c_str());
      const uint64_t dim = d.get<uint64_t>();
      if (__builtin_mul_overflow(numel, dim, &numel))
        return fail(detail, TP_ERR_SIZE_OVERFLOW, "tensor '%s': size overflows", t.name.c_str());
      t.shape.push_back(int64_t(dim));
    }
    const json& off = v["data_offsets"];
    if (!off.is_array() || off.size() != 2 || !off[0].is_number_unsigned() || !off[1].is_number_unsigned())
      return fail(detail, TP_ERR_PARSE, "tensor '%s': data_offsets must be two integers", t.name.c_str());
    const uint64_t b = off[0].get<uint64_t>(), e = off[1].get<uint64_t>();
    uint64_t expect = 0;
    if (__builtin_mul_overflow(numel, dtype_size(t.dtype), &expect))
      return fail(detail, TP_ERR_SIZE_OVERFLOW, "tensor '%s': size overflows", t.name.c_str());
    if (b > e || e > body_size)
      return fail(detail, TP_ERR_BAD_OFFSET, "tensor '%s': offsets [%llu, %llu) outside the data", t.name.c_str(),
                  (unsigned long long)b, (unsigned long long)e);
    if (e - b != expect)
      return fail(detail, TP_ERR_BAD_SHAPE, "tensor '%s': %llu bytes, shape needs %llu", t.name.c_str(),
                  (unsigned long long)(e - b), (unsigned long long)expect);
    t.bytes.assign(body + b, body + e);
    spans.push_back(Span{b, e, file.tensors.size()});
    file.tensors.push_back(std::move(t));
  }
  std::sort(spans.begin(), spans.end(), [](const Span& x, const Span& y) { return x.b < y.b; });
  for (std::size_t i = 1; i < spans.size(); ++i)
    if (spans[i].b < spans[i - 1].e)
      return fail(detail, TP_ERR_OVERLAP, "tensors '%s' and '%s' overlap", file.tensors[spans[i - 1].index].name.c_str(),
                  file.tensors[spans[i].index].name.c_str());
  // keep file order (by offset) so a round trip is stable
  std::vector<SafeTensor> ordered;
  ordered.reserve(spans.size());
  for (const Span& s : spans) ordered.push_back(std::move(file.tensors[s.index]));
  file.tensors = std::move(ordered);
  *out = std::move(file);
  return TP_OK;
}

Status read_safetensors(const std::string& path, SafeTensorsFile* out, ErrorDetail* detail) {
  std::vector<uint8_t> bytes;
  TP_RETURN_IF_ERROR(read_file(path, &bytes, detail));
  // the parser's messages name the problem; this one names the file too
  ErrorDetail inner;
  const Status s = parse_safetensors(bytes.data(), bytes.size(), out, &inner);
  if (s != TP_OK) return fail(detail, s, "%s: %s", path.c_str(), inner.text);
  return TP_OK;
}

std::vector<uint8_t> serialize_safetensors(const SafeTensorsFile& file) {
  json header = json::object();
  uint64_t cursor = 0;
  for (const auto& t : file.tensors) {
    header[t.name] = {{"dtype", st_dtype_name(t.dtype)}, {"shape", t.shape},
                      {"data_offsets", {cursor, cursor + t.bytes.size()}}};
    cursor += t.bytes.size();
  }
  if (!file.metadata.empty()) header["__metadata__"] = file.metadata;
  std::string text = header.dump();
  // pad the header with spaces so the data starts 8-byte aligned (as the Python package does)
  while ((8 + text.size()) % 8 != 0) text.push_back(' ');
  std::vector<uint8_t> out(8 + text.size() + cursor);
  const uint64_t n = text.size();
  for (int i = 0; i < 8; ++i) out[i] = uint8_t(n >> (8 * i));
  std::memcpy(out.data() + 8, text.data(), text.size());
  uint8_t* p = out.data() + 8 + text.size();
  for (const auto& t : file.tensors) {
    if (!t.bytes.empty()) std::memcpy(p, t.bytes.data(), t.bytes.size());
    p += t.bytes.size();
  }
  return out;
}

Status write_safetensors(const std::string& path, const SafeTensorsFile& file, ErrorDetail* detail) {
  const auto bytes = serialize_safetensors(file);
  return write_file_atomically(path, bytes.data(), bytes.size(), detail);
}

SafeTensorsFile tpw_to_safetensors(const WeightFile& weights, ErrorDetail* detail, Status* status) {
  SafeTensorsFile out;
  *status = TP_OK;
  out.metadata[kKindKey] = model_kind_name(weights.kind());
  for (const auto& h : weights.hparams()) out.metadata[kHparamPrefix + h.key] = std::to_string(h.value);
  for (const auto& t : weights.tensors()) {
    if (t.quant.channels != 0) {
      *status = fail(detail, TP_ERR_UNSUPPORTED,
                     "tensor '%s' is quantized; .safetensors export handles float weights only", t.name.c_str());
      return SafeTensorsFile{};
    }
    SafeTensor s;
    s.name = t.name;
    s.dtype = t.dtype;
    s.shape.assign(t.shape, t.shape + t.ndim);
    const auto* b = static_cast<const uint8_t*>(t.data);
    s.bytes.assign(b, b + t.bytes);
    out.tensors.push_back(std::move(s));
  }
  return out;
}

Status model_kind_from_metadata(const SafeTensorsFile& file, ModelKind* kind, ErrorDetail* detail) {
  const auto it = file.metadata.find(kKindKey);
  if (it == file.metadata.end())
    return fail(detail, TP_ERR_BAD_HYPERPARAMETER, "no '%s' metadata; pass --model and --config", kKindKey);
  if (!parse_model_kind(it->second.c_str(), kind))
    return fail(detail, TP_ERR_BAD_HYPERPARAMETER, "unknown model kind '%s'", it->second.c_str());
  return TP_OK;
}

Status safetensors_to_tpw(const SafeTensorsFile& file, WeightWriter* writer, ErrorDetail* detail) {
  const std::string prefix = kHparamPrefix;
  for (const auto& kv : file.metadata) {
    if (kv.first.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string key = kv.first.substr(prefix.size());
    int64_t v = 0;
    if (!parse_int64(kv.second, &v))
      return fail(detail, TP_ERR_BAD_HYPERPARAMETER, "hyper-parameter '%s' = '%s' is not an integer", key.c_str(),
                  kv.second.c_str());
    TP_RETURN_IF_ERROR(writer->set_hparam(key, v, detail));
  }
  for (const auto& t : file.tensors) {
    if (t.dtype != DType::F32)
      return fail(detail, TP_ERR_BAD_DTYPE, "tensor '%s' is %s; the converter takes float tensors", t.name.c_str(),
                  st_dtype_name(t.dtype));
    if (t.shape.empty()) return fail(detail, TP_ERR_BAD_SHAPE, "tensor '%s' is a scalar", t.name.c_str());
    TP_RETURN_IF_ERROR(writer->add_tensor(t.name, t.dtype, t.shape, t.bytes.data(), detail));
  }
  return TP_OK;
}

}  // namespace tp::data
