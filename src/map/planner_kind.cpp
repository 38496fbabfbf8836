#include "topoplan/map/planner_kind.h"

#include <cstring>
#include <initializer_list>

namespace tp {

const char* planner_kind_name(PlannerKind kind) {
  switch (kind) {
    case PlannerKind::Neural: return "neural";
    case PlannerKind::Threshold: return "threshold";
    case PlannerKind::CustomCost: return "custom-cost";
    case PlannerKind::BellmanFord: return "bellman-ford";
  }
  return "unknown";
}

bool parse_planner_kind(const char* name, PlannerKind* out) {
  if (name == nullptr || out == nullptr) return false;
  for (PlannerKind k : {PlannerKind::Neural, PlannerKind::Threshold, PlannerKind::CustomCost, PlannerKind::BellmanFord}) {
    if (std::strcmp(name, planner_kind_name(k)) == 0) {
      *out = k;
      return true;
    }
  }
  return false;
}

}  // namespace tp
