#include "train/checkpoint_io.h"

#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace tp::train {

void put_floats(data::SafeTensorsFile* f, const std::string& name, const float* p, std::size_t n) {
  data::SafeTensor t;
  t.name = name;
  t.dtype = DType::F32;
  t.shape = {int64_t(n)};
  t.bytes.resize(n * sizeof(float));
  if (n) std::memcpy(t.bytes.data(), p, n * sizeof(float));
  f->tensors.push_back(std::move(t));
}

void put_params(data::SafeTensorsFile* f, const std::string& prefix, const ModelParams& params) {
  for (const ParamTensor& t : params.tensors()) {
    put_floats(f, prefix + t.name, params.values().data() + t.offset, t.numel());
    f->tensors.back().shape = t.shape;
  }
}

void put_meta(data::SafeTensorsFile* f, const std::string& key, uint64_t value) {
  f->metadata[key] = std::to_string(value);
}

void put_meta_double(data::SafeTensorsFile* f, const std::string& key, double value) {
  uint64_t u;
  std::memcpy(&u, &value, 8);
  put_meta(f, key, u);
}

Status get_meta(const data::SafeTensorsFile& f, const std::string& path, const std::string& key, uint64_t* out,
                ErrorDetail* detail) {
  const auto it = f.metadata.find(key);
  if (it == f.metadata.end())
    return fail(detail, TP_ERR_PARSE, "checkpoint %s: metadata %s missing", path.c_str(), key.c_str());
  const char* s = it->second.c_str();
  char* end = nullptr;
  errno = 0;
  const unsigned long long v = std::strtoull(s, &end, 10);
  if (it->second.empty() || *end != '\0' || errno != 0 || s[0] == '-')
    return fail(detail, TP_ERR_PARSE, "checkpoint %s: metadata %s = '%s' is not an unsigned integer", path.c_str(),
                key.c_str(), s);
  *out = v;
  return TP_OK;
}

Status get_meta_double(const data::SafeTensorsFile& f, const std::string& path, const std::string& key, double* out,
                       ErrorDetail* detail) {
  uint64_t u = 0;
  TP_RETURN_IF_ERROR(get_meta(f, path, key, &u, detail));
  std::memcpy(out, &u, 8);
  return TP_OK;
}

Status check_floats(const data::SafeTensorsFile& f, const std::string& path, const std::string& name, std::size_t n,
                    ErrorDetail* detail) {
  const data::SafeTensor* t = f.find(name);
  if (t == nullptr) return fail(detail, TP_ERR_MISSING_TENSOR, "checkpoint %s: tensor %s missing", path.c_str(), name.c_str());
  if (t->dtype != DType::F32 || std::size_t(t->numel()) != n)
    return fail(detail, TP_ERR_BAD_SHAPE, "checkpoint %s: tensor %s has %lld values, expected %zu f32", path.c_str(),
                name.c_str(), (long long)t->numel(), n);
  return TP_OK;
}

Status check_params(const data::SafeTensorsFile& f, const std::string& path, const std::string& prefix,
                    const ModelParams& params, ErrorDetail* detail) {
  for (const ParamTensor& t : params.tensors()) TP_RETURN_IF_ERROR(check_floats(f, path, prefix + t.name, t.numel(), detail));
  return TP_OK;
}

void copy_floats(const data::SafeTensorsFile& f, const std::string& name, float* out, std::size_t n) {
  if (n) std::memcpy(out, f.find(name)->f32(), n * sizeof(float));
}

void copy_params(const data::SafeTensorsFile& f, const std::string& prefix, ModelParams* params) {
  for (const ParamTensor& t : params->tensors())
    copy_floats(f, prefix + t.name, params->values().data() + t.offset, t.numel());
}

}  // namespace tp::train
