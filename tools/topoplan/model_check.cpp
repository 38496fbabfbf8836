#include "topoplan/model_check.h"

#include <memory>

#include "topoplan/models/link_classifier.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/policy.h"

namespace tp::cli {

Status check_model_file(const WeightFile& file, ErrorDetail* detail) {
  switch (file.kind()) {
    case ModelKind::Planner: {
      std::unique_ptr<PlannerGnn> m;
      return PlannerGnn::load(file, &m, detail);
    }
    case ModelKind::LinkClassifier: {
      std::unique_ptr<LinkClassifier> m;
      return LinkClassifier::load(file, &m, detail);
    }
    case ModelKind::Policy: {
      std::unique_ptr<Policy> m;
      return Policy::load(file, &m, detail);
    }
  }
  return fail(detail, TP_ERR_WRONG_MODEL_KIND, "unknown model kind");
}

}  // namespace tp::cli
