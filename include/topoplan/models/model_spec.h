// What a model kind expects of a weight file: its hyper-parameters and the exact list of
// tensors (PyTorch names and shapes). One list per model, used by the loader (validation),
// `topoplan init` (random weights), the converter (.safetensors) and the trainer.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "topoplan/core/tpw.h"

namespace tp {

enum class InitKind : int {
  Linear,      // a Linear/conv weight: orthogonal-style scaled uniform in `init` (see model_init)
  Bias,        // a Linear bias (the authors' constant 0.1 for trained models; init uses 0.1)
  GruInput,    // GRU weight_ih: Xavier uniform
  GruHidden,   // GRU weight_hh: orthogonal per gate
  GruBias,     // GRU biases: zero
};

struct TensorSpec {
  std::string name;
  std::vector<int64_t> shape;
  InitKind init = InitKind::Linear;
};

struct ModelSpec {
  ModelKind kind = ModelKind::Planner;
  std::vector<HParam> hparams;
  std::vector<TensorSpec> tensors;

  int64_t parameter_count() const;
  const TensorSpec* find(const std::string& name) const;
};

// Checks that `file` has exactly the tensors of `spec` (names, f32 dtype or a quantized dtype
// where allowed, shapes): TP_ERR_MISSING_TENSOR, TP_ERR_UNEXPECTED_TENSOR, TP_ERR_BAD_SHAPE.
Status validate_tensors(const ModelSpec& spec, const WeightFile& file, ErrorDetail* detail);

// The named configurations every model has: "paper" and "embedded" (Config::paper(),
// Config::embedded()); false for any other name.
template <typename Config>
bool named_config(const char* name, Config* out) {
  if (name == nullptr || out == nullptr) return false;
  const std::string s(name);
  if (s == "paper") *out = Config::paper();
  else if (s == "embedded") *out = Config::embedded();
  else return false;
  return true;
}

// Reads an integer hyper-parameter and checks its range [lo, hi].
Status read_hparam(const WeightFile& file, const char* key, int64_t lo, int64_t hi, int* out,
                   ErrorDetail* detail);

}  // namespace tp
