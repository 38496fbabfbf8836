// The planner GNN (section 3.1, eqs. 1-5) on the autodiff tape, over the trainer's flat
// parameter buffer. The buffer holds the tensors under the runtime's PyTorch names and layouts
// (include/topoplan/models/planner_gnn.h), so PlannerParams::views() gives tp::PlannerWeights
// over the very memory the optimizer updates: what is trained is what the runtime runs.
#pragma once

#include <string>
#include <vector>

#include "topoplan/core/error.h"
#include "topoplan/core/rng.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/model_spec.h"
#include "topoplan/models/planner_gnn.h"
#include "train/autograd.h"
#include "train/model_params.h"
#include "train/synthetic_graphs.h"

namespace tp::train {

// The tensors of PlannerConfig::spec(), in file order, laid out in one flat buffer.
std::vector<ParamTensor> planner_tensors(const PlannerConfig& config, std::size_t* total_floats);
// Runtime views over a buffer in that layout.
PlannerWeights planner_views(const PlannerConfig& config, const std::vector<ParamTensor>& tensors,
                             const float* base);

// The planner's parameters (model_params.h: init, export_tpw and serialize_tpw included).
class PlannerParams : public ModelParams {
 public:
  explicit PlannerParams(const PlannerConfig& config);
  const PlannerConfig& config() const { return config_; }
  // Runtime views over values() (or over another buffer of the same layout).
  PlannerWeights views(const float* base = nullptr) const;
  // A valid planner file holding exactly this trainer's tensors (steps and carry_hidden may differ).
  Status load_tpw(const WeightFile& file, ErrorDetail* detail);

 private:
  PlannerConfig config_;
};

// One training / evaluation example: a graph and a target. Pointers borrowed.
struct PlannerExample {
  PlannerInput input;             // num_nodes, features, probabilities, adjacency, distances, target
  const int* labels = nullptr;    // n: ground-truth next hop of each node toward the target
  const float* weights = nullptr; // n: per-node loss weights (0 = not trained)
  // n x n target distributions (detour_targets), or null: the one-hot labels (the paper's loss)
  const float* target_dist = nullptr;
};

// Soft targets over the hops that make progress on E* (a training target beyond the paper,
// train-planner --detour-temperature T): for node i, each v with (i, v) in E* and c_v < c_i, and
// the true next hop, gets q_i(v) proportional to exp(-delta_v / (T c_i)), where c is the shortest
// cost to `target` on E* and delta_v = d_iv + c_v - c_i >= 0 the detour of going through v. The
// true next hop has delta 0, so T -> 0 gives the one-hot label; a larger T teaches the planner
// that any real edge toward the target beats a guess that may not exist. Rows of the target and
// of nodes without a path are zeros. out: n x n (truth.n), row i over v. T must be positive.
void detour_targets(const GraphTruth& truth, int target, float temperature, float* out);

// Builds the forward pass on `tape`; params/grad are flat buffers in PlannerParams layout
// (grad may be null). Returns the logits [n x N] (columns >= n are not valid).
Var planner_forward(Tape& tape, const PlannerConfig& config, const std::vector<ParamTensor>& tensors,
                    const float* params, float* grad, const PlannerInput& input);

// Weighted cross-entropy over all nodes (the loss of section 4; soft when the example has
// target_dist), divided by `norm`.
Var planner_loss(Tape& tape, Var logits, const PlannerExample& example, float norm);

}  // namespace tp::train
