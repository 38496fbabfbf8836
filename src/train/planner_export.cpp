// .tpw import of the trainer's planner parameters (export: ModelParams, through the core writer).
#include "train/planner_train.h"

namespace tp::train {

Status PlannerParams::load_tpw(const WeightFile& file, ErrorDetail* detail) {
  // a valid planner file holding exactly this trainer's tensors (steps and carry_hidden may differ)
  PlannerConfig cfg;
  TP_RETURN_IF_ERROR(PlannerConfig::from_file(file, &cfg, detail));
  return load_tensors(file, detail);
}

}  // namespace tp::train
