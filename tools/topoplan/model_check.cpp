#include "topoplan/model_check.h"

#include <memory>

#include "topoplan/models/link_classifier.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/policy.h"

namespace tp::cli {
namespace {

template <typename Model>
Status check_load(const WeightFile& file, ErrorDetail* detail) {
  std::unique_ptr<Model> model;
  return Model::load(file, &model, detail);
}

template <typename Config>
bool named_spec(const std::string& name, ModelSpec* out) {
  Config c;
  if (!Config::named(name.c_str(), &c)) return false;
  *out = c.spec();
  return true;
}

}  // namespace

Status check_model_file(const WeightFile& file, ErrorDetail* detail) {
  switch (file.kind()) {
    case ModelKind::Planner: return check_load<PlannerGnn>(file, detail);
    case ModelKind::LinkClassifier: return check_load<LinkClassifier>(file, detail);
    case ModelKind::Policy: return check_load<Policy>(file, detail);
  }
  return fail(detail, TP_ERR_WRONG_MODEL_KIND, "unknown model kind");
}

bool named_model_spec(ModelKind kind, const std::string& config, ModelSpec* out) {
  switch (kind) {
    case ModelKind::Planner: return named_spec<PlannerConfig>(config, out);
    case ModelKind::LinkClassifier: return named_spec<LinkConfig>(config, out);
    case ModelKind::Policy: return named_spec<PolicyConfig>(config, out);
  }
  return false;
}

std::vector<HParamDef> model_hparams(ModelKind kind) {
  switch (kind) {
    case ModelKind::Planner: return hparam_defs<PlannerConfig>();
    case ModelKind::LinkClassifier: return hparam_defs<LinkConfig>();
    case ModelKind::Policy: return hparam_defs<PolicyConfig>();
  }
  return {};
}

}  // namespace tp::cli
