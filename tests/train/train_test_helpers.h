// Shared helpers of the trainer tests: a tiny planner config and small synthetic graph sets.
#pragma once

#include <vector>

#include "topoplan/models/planner_gnn.h"
#include "train/synthetic_graphs.h"

namespace tp::train::testing {

inline PlannerConfig tiny_config() {
  PlannerConfig c;
  c.N = 8;
  c.K = 0;
  c.M = 8;
  c.H = 8;
  c.R = 8;
  c.gru_layers = 2;
  c.steps = 2;
  c.use_visual = false;
  c.input_probabilities = true;
  c.input_adjacency = false;
  return c;
}

inline std::vector<PlanGraph> tiny_graphs(int count, uint64_t seed, int n_min = 4, int n_max = 8) {
  SynthConfig sc;
  sc.n_min = n_min;
  sc.n_max = n_max;
  std::vector<data::Graph> g;
  for (int k = 0; k < count; ++k) g.push_back(generate_graph(sc, seed * 1000 + k));
  return prepare_graphs(std::move(g));
}

}  // namespace tp::train::testing
