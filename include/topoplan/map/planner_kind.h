// The planner kinds, one enum for the whole project: the C API's tp_planner_kind has the same
// values (checked at compile time in capi/topoplan.cpp), and every command-line flag and report
// uses the names below.
#pragma once

namespace tp {

enum class PlannerKind : int {
  Neural = 0,       // the planner GNN (include/topoplan/models/planner_gnn.h)
  Threshold = 1,    // Dijkstra on the edges with E >= tau, cost D
  CustomCost = 2,   // Dijkstra on D - lambda log E (eq. 8)
  BellmanFord = 3,  // Bellman-Ford on the same cost (the GNN's inductive bias)
};

// "neural", "threshold", "custom-cost", "bellman-ford".
const char* planner_kind_name(PlannerKind kind);
// The inverse; false (and *out unchanged) for any other name.
bool parse_planner_kind(const char* name, PlannerKind* out);
// True for the three symbolic planners.
inline bool is_symbolic(PlannerKind kind) {
  return kind == PlannerKind::Threshold || kind == PlannerKind::CustomCost || kind == PlannerKind::BellmanFord;
}

}  // namespace tp
