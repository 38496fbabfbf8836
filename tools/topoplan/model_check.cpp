#include "topoplan/model_check.h"

#include <memory>
#include <string>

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

std::string model_tables_markdown() {
  std::string md;
  auto shape_text = [](const ModelSpec& spec, const std::string& name) {
    const TensorSpec* t = spec.find(name);
    if (t == nullptr) return std::string("—");
    std::string s = "[";
    for (std::size_t k = 0; k < t->shape.size(); ++k) s += (k ? ", " : "") + std::to_string(t->shape[k]);
    return s + "]";
  };
  for (ModelKind kind : {ModelKind::Planner, ModelKind::LinkClassifier, ModelKind::Policy}) {
    ModelSpec paper, embedded;
    named_model_spec(kind, "paper", &paper);
    named_model_spec(kind, "embedded", &embedded);
    auto value = [](const ModelSpec& spec, const HParamDef& d) {
      for (const HParam& h : spec.hparams)
        if (h.key == d.key) return std::to_string(h.value);
      return std::string(d.optional ? "absent" : "—");  // an optional key at its default is not written
    };
    md += "### " + std::string(model_kind_name(kind)) + " (model_kind " + std::to_string(int(kind)) + ")\n\n";
    md += "| key | range | paper | embedded | meaning |\n|---|---|---|---|---|\n";
    for (const HParamDef& d : model_hparams(kind))
      md += "| `" + std::string(d.key) + "` | " + std::to_string(d.lo) + " … " + std::to_string(d.hi) + " | " +
            value(paper, d) + " | " + value(embedded, d) + " | " + d.meaning + " |\n";
    md += "\n| tensor | shape (paper) | shape (embedded) |\n|---|---|---|\n";
    for (const TensorSpec& t : paper.tensors)
      md += "| `" + t.name + "` | " + shape_text(paper, t.name) + " | " + shape_text(embedded, t.name) + " |\n";
    for (const TensorSpec& t : embedded.tensors)
      if (paper.find(t.name) == nullptr) md += "| `" + t.name + "` | — | " + shape_text(embedded, t.name) + " |\n";
    md += "\n";
  }
  return md;
}

}  // namespace tp::cli
