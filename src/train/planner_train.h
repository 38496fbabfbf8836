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
};

// Builds the forward pass on `tape`; params/grad are flat buffers in PlannerParams layout
// (grad may be null). Returns the logits [n x N] (columns >= n are not valid).
Var planner_forward(Tape& tape, const PlannerConfig& config, const std::vector<ParamTensor>& tensors,
                    const float* params, float* grad, const PlannerInput& input);

// Weighted cross-entropy over all nodes (the loss of section 4), divided by `norm`.
Var planner_loss(Tape& tape, Var logits, const PlannerExample& example, float norm);

}  // namespace tp::train
