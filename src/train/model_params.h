// A model's parameters as the trainer holds them: the tensors of the model's spec
// (Config::spec(), the one tensor table of each model kind) under the runtime's PyTorch names
// and layouts, in one flat 64-byte aligned buffer that the optimizer updates and the runtime's
// Weights views read (Weights::from_tensors over it): what is trained is what the runtime runs.
// Initialisation, .tpw export and import go through the core writer / reader, so a file the
// trainer writes is exactly what the model's load() accepts.
#pragma once

#include <string>
#include <vector>

#include "topoplan/core/error.h"
#include "topoplan/core/mat_view.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/model_spec.h"
#include "train/autograd.h"

namespace tp::train {

// A tensor of a spec, placed in the flat buffer. A tensor of rank r is a rows x cols matrix with
// rows = shape[0] (1 for a vector) and cols the product of the other dimensions (a conv weight
// [out, in, kh, kw] is [out x in*kh*kw], as the kernels read it).
struct ParamTensor : TensorSpec {
  std::size_t offset = 0;  // floats into the flat buffer, multiple of 16
  int rows() const;
  int cols() const;
  std::size_t numel() const { return std::size_t(rows()) * cols(); }
};

// The tensors of `spec`, in file order, laid out in one flat buffer of *total_floats floats.
std::vector<ParamTensor> param_layout(const ModelSpec& spec, std::size_t* total_floats);

class ModelParams {
 public:
  explicit ModelParams(ModelSpec spec);
  const ModelSpec& spec() const { return spec_; }
  const std::vector<ParamTensor>& tensors() const { return tensors_; }
  FloatVec& values() { return values_; }
  const FloatVec& values() const { return values_; }
  std::size_t size() const { return values_.size(); }
  const ParamTensor* find(const std::string& name) const;
  // The runtime's view of tensor `name` over `base` (values() when null): {null} when unknown.
  MatView view(const char* name, const float* base = nullptr) const;

  // The models' initialiser (model_init.h) in spec order from one stream: `topoplan init --seed`.
  void init(uint64_t seed);
  // .tpw of the spec's kind and hyper-parameters with these values (through WeightWriter).
  std::vector<uint8_t> serialize_tpw() const;
  Status export_tpw(const std::string& path, ErrorDetail* detail) const;
  // Copies the tensors of a file that holds exactly the spec's tensors (validate_tensors); the
  // file's hyper-parameters are the caller's to check. Nothing changes on error.
  Status load_tensors(const WeightFile& file, ErrorDetail* detail);

 private:
  ModelSpec spec_;
  std::vector<ParamTensor> tensors_;
  FloatVec values_;
};

// Model selection at the end of an epoch, for every trainer: with a validation score, `best`
// takes `params` when the score beats *best_score (and *best_score, *best_epoch follow); without
// one, `best` is always the latest weights. True when `params` was kept as a new best by score.
bool select_best(const ModelParams& params, bool validated, double score, int epoch, ModelParams* best,
                 double* best_score, int* best_epoch);

}  // namespace tp::train
