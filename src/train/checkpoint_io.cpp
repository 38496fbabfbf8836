#include "train/checkpoint_io.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <sys/stat.h>

#include "topoplan/core/crc32.h"
#include "topoplan/core/decimal.h"
#include "topoplan/core/file_io.h"

namespace tp::train {
namespace {

constexpr const char* kChecksumKey = "train.checksum";

// the CRC-32 of a checkpoint as written without its checksum key, as 8 hex digits
std::string checkpoint_checksum(const data::SafeTensorsFile& file) {
  const std::vector<uint8_t> bytes = data::serialize_safetensors(file);
  char text[16];
  std::snprintf(text, sizeof text, "%08x", unsigned(crc32(bytes.data(), bytes.size())));
  return text;
}

bool file_exists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0;
}

}  // namespace

std::string previous_checkpoint_path(const std::string& path) {
  const std::string ext = ".safetensors";
  if (path.size() > ext.size() && path.compare(path.size() - ext.size(), ext.size(), ext) == 0)
    return path.substr(0, path.size() - ext.size()) + ".prev" + ext;
  return path + ".prev";
}

Status read_checkpoint(const std::string& path, data::SafeTensorsFile* out, bool* checked, ErrorDetail* detail) {
  std::vector<uint8_t> bytes;
  TP_RETURN_IF_ERROR(read_file(path, &bytes, detail));  // TP_ERR_IO naming the file
  data::SafeTensorsFile f;
  ErrorDetail inner;
  const Status s = data::parse_safetensors(bytes.data(), bytes.size(), &f, &inner);
  if (s != TP_OK) return fail(detail, s, "checkpoint %s is truncated or damaged: %s", path.c_str(), inner.text);
  const auto it = f.metadata.find(kChecksumKey);
  const bool has_checksum = it != f.metadata.end();
  if (has_checksum) {
    const std::string stored = it->second;
    f.metadata.erase(it);
    const std::string actual = checkpoint_checksum(f);
    if (stored != actual)
      return fail(detail, TP_ERR_BAD_CHECKSUM, "checkpoint %s is damaged: checksum %s recorded, the contents give %s",
                  path.c_str(), stored.c_str(), actual.c_str());
  }
  *out = std::move(f);
  if (checked) *checked = has_checksum;
  return TP_OK;
}

Status write_checkpoint(const std::string& path, data::SafeTensorsFile file, ErrorDetail* detail) {
  file.metadata.erase(kChecksumKey);
  const std::vector<uint8_t> bare = data::serialize_safetensors(file);
  char checksum[16];
  std::snprintf(checksum, sizeof checksum, "%08x", unsigned(crc32(bare.data(), bare.size())));
  file.metadata[kChecksumKey] = checksum;
  // keep the last two: the newest becomes the previous one, unless it is damaged (a run that
  // resumed from the previous one must not lose it to the damaged file); the same state written
  // again (a stop right after a periodic checkpoint) is not made a second one
  data::SafeTensorsFile newest;
  const std::string prev = previous_checkpoint_path(path);
  if (read_checkpoint(path, &newest, nullptr, nullptr) == TP_OK) {
    if (data::serialize_safetensors(newest) == bare) return TP_OK;
    if (std::rename(path.c_str(), prev.c_str()) != 0)
      return fail(detail, TP_ERR_IO, "cannot rename checkpoint %s to %s: %s", path.c_str(), prev.c_str(),
                  std::strerror(errno));
  }
  return data::write_safetensors(path, file, detail);
}

bool checkpoint_exists(const std::string& path) {
  return file_exists(path) || file_exists(previous_checkpoint_path(path));
}

Status resume_latest_checkpoint(const std::string& path, const CheckpointLoader& load, std::string* used,
                                std::string* skipped, ErrorDetail* detail) {
  auto attempt = [&](const std::string& p, ErrorDetail* d) -> Status {
    data::SafeTensorsFile f;
    TP_RETURN_IF_ERROR(read_checkpoint(p, &f, nullptr, d));
    return load(f, p, d);
  };
  ErrorDetail newest;
  const Status s = attempt(path, &newest);
  if (s == TP_OK) {
    if (used) *used = path;
    if (skipped) skipped->clear();
    return TP_OK;
  }
  const std::string prev = previous_checkpoint_path(path);
  ErrorDetail older;
  if (s != TP_ERR_STATE_MISMATCH && file_exists(prev) && attempt(prev, &older) == TP_OK) {
    if (used) *used = prev;
    if (skipped) *skipped = newest.text;
    return TP_OK;
  }
  if (detail) *detail = newest;
  return s;
}

Status check_progress(const std::string& path, const CheckpointProgress& p, uint64_t items, uint64_t batch,
                      uint64_t epochs, ErrorDetail* detail) {
  const char* file = path.c_str();
  if (batch == 0) return fail(detail, TP_ERR_INVALID_ARGUMENT, "checkpoint %s: batch 0", file);
  const uint64_t steps_per_epoch = (items + batch - 1) / batch;
  if (p.position > items || (p.position % batch != 0 && p.position != items))
    return fail(detail, TP_ERR_PARSE, "checkpoint %s: train.position %llu is not a batch boundary of %llu items", file,
                (unsigned long long)p.position, (unsigned long long)items);
  const uint64_t into_epoch = (p.position + batch - 1) / batch;
  // epoch ≤ INT32_MAX (get_meta's range) and steps_per_epoch ≤ items: no overflow below
  if (p.epoch > uint64_t(INT32_MAX) || p.step != p.epoch * steps_per_epoch + into_epoch ||
      p.epoch_steps != into_epoch || p.adam_t != p.step)
    return fail(detail, TP_ERR_PARSE,
                "checkpoint %s: train.step %llu, adam_t %llu and epoch_steps %llu disagree with epoch %llu, position "
                "%llu (%llu steps per epoch)",
                file, (unsigned long long)p.step, (unsigned long long)p.adam_t, (unsigned long long)p.epoch_steps,
                (unsigned long long)p.epoch, (unsigned long long)p.position, (unsigned long long)steps_per_epoch);
  if (p.best_epoch > p.epoch)
    return fail(detail, TP_ERR_PARSE, "checkpoint %s: best epoch %llu is after epoch %llu", file,
                (unsigned long long)p.best_epoch, (unsigned long long)p.epoch);
  if (p.epoch > epochs)
    return fail(detail, TP_ERR_STATE_MISMATCH, "checkpoint %s is at epoch %llu, past this run's %llu epochs", file,
                (unsigned long long)p.epoch, (unsigned long long)epochs);
  return TP_OK;
}

Status check_threads(const std::string& path, uint64_t recorded, int threads, ErrorDetail* detail) {
  if (recorded == uint64_t(threads)) return TP_OK;
  return fail(detail, TP_ERR_STATE_MISMATCH,
              "checkpoint %s was written with %llu threads, this run has %d: gradients are summed per thread, so "
              "resume with --threads %llu to repeat the run",
              path.c_str(), (unsigned long long)recorded, threads, (unsigned long long)recorded);
}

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

Status get_meta_text(const data::SafeTensorsFile& f, const std::string& path, const std::string& key,
                     std::string* out, ErrorDetail* detail) {
  const auto it = f.metadata.find(key);
  if (it == f.metadata.end())
    return fail(detail, TP_ERR_PARSE, "checkpoint %s: metadata %s missing", path.c_str(), key.c_str());
  *out = it->second;
  return TP_OK;
}

Status get_meta(const data::SafeTensorsFile& f, const std::string& path, const std::string& key, uint64_t* out,
                ErrorDetail* detail, uint64_t max) {
  std::string text;
  TP_RETURN_IF_ERROR(get_meta_text(f, path, key, &text, detail));
  uint64_t v = 0;
  if (!parse_uint64(text, &v) || v > max)
    return fail(detail, TP_ERR_PARSE, "checkpoint %s: metadata %s = '%s' is not an integer in [0, %llu]", path.c_str(),
                key.c_str(), text.c_str(), (unsigned long long)max);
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
