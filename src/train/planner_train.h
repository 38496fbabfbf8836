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

namespace tp::train {

// A tensor of the planner's spec, placed in the trainer's flat buffer.
struct ParamTensor : TensorSpec {
  std::size_t offset = 0;  // floats into the flat buffer, multiple of 16
  int rows() const { return shape.size() == 2 ? int(shape[0]) : 1; }  // planner tensors: 1-D or 2-D
  int cols() const { return shape.size() == 2 ? int(shape[1]) : int(shape[0]); }
  std::size_t numel() const { return std::size_t(rows()) * cols(); }
};

// The tensors of PlannerConfig::spec(), in file order, laid out in one flat buffer.
std::vector<ParamTensor> planner_tensors(const PlannerConfig& config, std::size_t* total_floats);
// Runtime views over a buffer in that layout.
PlannerWeights planner_views(const PlannerConfig& config, const std::vector<ParamTensor>& tensors,
                             const float* base);

class PlannerParams {
 public:
  explicit PlannerParams(const PlannerConfig& config);
  const PlannerConfig& config() const { return config_; }
  const std::vector<ParamTensor>& tensors() const { return tensors_; }
  FloatVec& values() { return values_; }
  const FloatVec& values() const { return values_; }
  std::size_t size() const { return values_.size(); }
  const ParamTensor* find(const std::string& name) const;

  // The authors' initialisation: orthogonal Linear weights, bias 0.1; GRU input weights Xavier
  // uniform, hidden weights orthogonal per gate, GRU biases 0.
  void init(uint64_t seed);
  // Runtime views over values() (or over another buffer of the same layout).
  PlannerWeights views(const float* base = nullptr) const;
  // .tpw export / import through the core writer and reader.
  Status export_tpw(const std::string& path, ErrorDetail* detail) const;
  std::vector<uint8_t> serialize_tpw() const;
  Status load_tpw(const WeightFile& file, ErrorDetail* detail);

 private:
  PlannerConfig config_;
  std::vector<ParamTensor> tensors_;
  FloatVec values_;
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
