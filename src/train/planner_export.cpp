// .tpw export / import of the trainer's planner parameters (through the core writer/reader and
// the model's spec, so a file the trainer writes is exactly what PlannerGnn::load accepts).
#include "train/planner_train.h"

namespace tp::train {

std::vector<uint8_t> PlannerParams::serialize_tpw() const {
  WeightWriter writer(ModelKind::Planner);
  for (const HParam& h : hparam_values(config_)) writer.set_hparam(h.key, h.value);
  for (const ParamTensor& t : tensors_) writer.add_f32(t.name, t.shape, values_.data() + t.offset);
  return writer.serialize();
}

Status PlannerParams::export_tpw(const std::string& path, ErrorDetail* detail) const {
  const std::vector<uint8_t> bytes = serialize_tpw();
  return write_file_atomically(path, bytes.data(), bytes.size(), detail);
}

Status PlannerParams::load_tpw(const WeightFile& file, ErrorDetail* detail) {
  // a valid planner file holding exactly this trainer's tensors (steps and carry_hidden may differ)
  PlannerConfig cfg;
  TP_RETURN_IF_ERROR(PlannerConfig::from_file(file, &cfg, detail));
  TP_RETURN_IF_ERROR(validate_tensors(config_.spec(), file, detail));
  for (const ParamTensor& t : tensors_) {
    const TensorInfo* info = file.find(t.name.c_str());
    std::copy(info->f32(), info->f32() + t.numel(), values_.data() + t.offset);
  }
  return TP_OK;
}

}  // namespace tp::train
