#include "train/model_params.h"

#include <algorithm>

#include "topoplan/core/file_io.h"
#include "topoplan/models/model_init.h"

namespace tp::train {
namespace {

std::size_t round16(std::size_t x) { return (x + 15) & ~std::size_t(15); }

}  // namespace

int ParamTensor::rows() const { return shape.size() >= 2 ? int(shape[0]) : 1; }

int ParamTensor::cols() const {
  if (shape.empty()) return 1;
  if (shape.size() == 1) return int(shape[0]);
  int64_t c = 1;
  for (std::size_t d = 1; d < shape.size(); ++d) c *= shape[d];
  return int(c);
}

std::vector<ParamTensor> param_layout(const ModelSpec& spec, std::size_t* total) {
  std::vector<ParamTensor> tensors;
  std::size_t offset = 0;
  for (const TensorSpec& s : spec.tensors) {
    ParamTensor t;
    static_cast<TensorSpec&>(t) = s;
    t.offset = offset;
    offset += round16(t.numel());
    tensors.push_back(std::move(t));
  }
  if (total) *total = offset;
  return tensors;
}

ModelParams::ModelParams(ModelSpec spec) : spec_(std::move(spec)) {
  std::size_t total = 0;
  tensors_ = param_layout(spec_, &total);
  values_.assign(total, 0.f);
}

const ParamTensor* ModelParams::find(const std::string& name) const {
  for (const ParamTensor& t : tensors_)
    if (t.name == name) return &t;
  return nullptr;
}

MatView ModelParams::view(const char* name, const float* base) const {
  const ParamTensor* t = find(name);
  if (t == nullptr) return MatView{};
  return MatView{(base ? base : values_.data()) + t->offset, t->rows(), t->cols()};
}

void ModelParams::init(uint64_t seed) {
  Rng rng(seed);
  std::fill(values_.begin(), values_.end(), 0.f);
  std::vector<float> buf;
  for (const ParamTensor& t : tensors_) {
    init_tensor(t, rng, &buf);
    std::copy(buf.begin(), buf.end(), values_.begin() + std::ptrdiff_t(t.offset));
  }
}

std::vector<uint8_t> ModelParams::serialize_tpw() const {
  WeightWriter writer(spec_.kind);
  for (const HParam& h : spec_.hparams) writer.set_hparam(h.key, h.value);
  for (const ParamTensor& t : tensors_) writer.add_f32(t.name, t.shape, values_.data() + t.offset);
  return writer.serialize();
}

Status ModelParams::export_tpw(const std::string& path, ErrorDetail* detail) const {
  const std::vector<uint8_t> bytes = serialize_tpw();
  return write_file_atomically(path, bytes.data(), bytes.size(), detail);
}

Status ModelParams::load_tensors(const WeightFile& file, ErrorDetail* detail) {
  TP_RETURN_IF_ERROR(validate_tensors(spec_, file, detail));
  for (const ParamTensor& t : tensors_) {
    const TensorInfo* info = file.find(t.name.c_str());
    std::copy(info->f32(), info->f32() + t.numel(), values_.data() + t.offset);
  }
  return TP_OK;
}

bool select_best(const ModelParams& params, bool validated, double score, int epoch, ModelParams* best,
                 double* best_score, int* best_epoch) {
  if (validated && !(score > *best_score)) return false;
  best->values() = params.values();
  *best_epoch = epoch;
  if (!validated) return false;
  *best_score = score;
  return true;
}

}  // namespace tp::train
