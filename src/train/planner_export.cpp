// .tpw export / import of the trainer's planner parameters (through the core writer/reader and
// the model's spec, so a file the trainer writes is exactly what PlannerGnn::load accepts).
#include "train/planner_train.h"

namespace tp::train {

std::vector<uint8_t> PlannerParams::serialize_tpw() const {
  WeightWriter writer(ModelKind::Planner);
  const ModelSpec spec = config_.spec();
  for (const HParam& h : spec.hparams) writer.set_hparam(h.key, h.value);
  for (const ParamTensor& t : tensors_) writer.add_f32(t.name, t.shape, values_.data() + t.offset);
  return writer.serialize();
}

Status PlannerParams::export_tpw(const std::string& path, ErrorDetail* detail) const {
  const std::vector<uint8_t> bytes = serialize_tpw();
  return write_file_atomically(path, bytes.data(), bytes.size(), detail);
}

Status PlannerParams::load_tpw(const WeightFile& file, ErrorDetail* detail) {
  PlannerConfig cfg;
  TP_RETURN_IF_ERROR(PlannerConfig::from_file(file, &cfg, detail));
  if (planner_input_dim(cfg) != planner_input_dim(config_) || cfg.M != config_.M || cfg.H != config_.H ||
      cfg.R != config_.R || cfg.gru_layers != config_.gru_layers || cfg.aggregation != config_.aggregation)
    return fail(detail, TP_ERR_BAD_SHAPE, "weight file's planner config differs from the trainer's");
  for (const ParamTensor& t : tensors_) {
    const TensorInfo* info = file.find(t.name.c_str());
    if (!info) return fail(detail, TP_ERR_MISSING_TENSOR, "tensor %s missing", t.name.c_str());
    if (info->dtype != DType::F32 || std::size_t(info->numel()) != t.numel())
      return fail(detail, TP_ERR_BAD_SHAPE, "tensor %s: wrong dtype or size", t.name.c_str());
  }
  for (const ParamTensor& t : tensors_) {
    const TensorInfo* info = file.find(t.name.c_str());
    std::copy(info->f32(), info->f32() + t.numel(), values_.data() + t.offset);
  }
  return TP_OK;
}

}  // namespace tp::train
