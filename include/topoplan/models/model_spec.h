// What a model kind expects of a weight file, and the loading steps every kind shares.
//
// Each model kind states itself once, in two tables:
//   - its hyper-parameters: Config::visit_hparams (in the model's header) gives each one's .tpw
//     key, the range a file may hold, its meaning and the Config field it sets; from_file,
//     validate() and spec() (hence `topoplan init`, the converter, the trainer's export) read it;
//   - its tensors: a list of TensorSlot in the model's .cpp gives each tensor's PyTorch name,
//     shape and init kind, in file order, with the weight view it binds; spec() (validation,
//     init, the trainer's parameter layout) and Weights::from_tensors (binding) read it.
#pragma once

#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "topoplan/core/function_ref.h"
#include "topoplan/core/tpw.h"

namespace tp {

enum class InitKind : int {
  Linear,      // a Linear/conv weight: orthogonal (a conv weight as [out, in * kh * kw])
  Bias,        // a Linear bias (the authors' constant 0.1 for trained models; init uses 0.1)
  GruInput,    // GRU weight_ih: Xavier uniform
  GruHidden,   // GRU weight_hh: orthogonal per gate
  GruBias,     // GRU biases: zero
  EdgeCalibration,  // the planner's edge calibration (map/edge_calibration.h): 1/2 on a + b, 0 elsewhere
};

struct TensorSpec {
  std::string name;
  std::vector<int64_t> shape;
  InitKind init = InitKind::Linear;
  // what the file must store: f32 (every float model), or for an integer model's weights i8
  // with symmetric per-output-channel parameters (axis 0, one scale per row, zero points 0)
  DType dtype = DType::F32;
  bool per_channel = false;
};

struct ModelSpec {
  ModelKind kind = ModelKind::Planner;
  std::vector<HParam> hparams;
  std::vector<TensorSpec> tensors;
  // validate_tensors' status for a NaN or infinity in an f32 tensor: a float model's weight is
  // TP_ERR_NOT_FINITE; in an integer model the f32 tensors are quantization parameters (biases
  // and activation scales), TP_ERR_BAD_QUANTIZATION
  Status non_finite = TP_ERR_NOT_FINITE;

  int64_t parameter_count() const;
  const TensorSpec* find(const std::string& name) const;
};

// Checks that `file` holds a model of spec.kind with exactly the tensors of `spec` (names,
// shapes, and each tensor's dtype: f32 for the float models, which bind nothing else):
// TP_ERR_WRONG_MODEL_KIND, TP_ERR_MISSING_TENSOR, TP_ERR_BAD_SHAPE, TP_ERR_BAD_DTYPE,
// TP_ERR_UNEXPECTED_TENSOR, and TP_ERR_BAD_QUANTIZATION for a per_channel tensor without
// per-channel parameters along axis 0 or with a zero point that is not 0, and for quantization
// parameters on a tensor that should have none; spec.non_finite for a float tensor with a NaN or
// an infinity (named with the element's index).
Status validate_tensors(const ModelSpec& spec, const WeightFile& file, ErrorDetail* detail);

// The index of the first NaN or infinity among n floats, or n when every one is finite (a bit
// test of the exponent, whatever the floating-point flags; each block of 1024 without a branch,
// so that the loop vectorises): the one finiteness check of weights, inputs and outputs.
int64_t first_non_finite(const float* p, int64_t n);
inline bool all_finite(const float* p, std::size_t n) { return first_non_finite(p, int64_t(n)) == int64_t(n); }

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

// ---- hyper-parameters ----------------------------------------------------------------------

// One row of a Config's hyper-parameter table. Every value is an integer in the file: a size,
// a 0/1 flag (a bool field) or an enum's value.
struct HParamDef {
  const char* key;
  int lo, hi;  // the range a file may hold (validate() may add rules across fields)
  const char* meaning;
  // An optional entry (a variant added after files were shipped): a file without it reads as
  // the Config's default, and a file is written with it only when the value differs from that
  // default, so files of the default model stay byte for byte what they were.
  bool optional = false;
};

namespace hparam_field {
inline int get(int v) { return v; }
inline int get(bool v) { return v ? 1 : 0; }
template <typename E, typename = std::enable_if_t<std::is_enum<E>::value>>
int get(E v) { return static_cast<int>(v); }
inline void set(int& field, int v) { field = v; }
inline void set(bool& field, int v) { field = v != 0; }
template <typename E, typename = std::enable_if_t<std::is_enum<E>::value>>
void set(E& field, int v) { field = static_cast<E>(v); }
}  // namespace hparam_field

// The table of a Config type, in file order (for `topoplan inspect` and tests).
template <typename Config>
std::vector<HParamDef> hparam_defs() {
  std::vector<HParamDef> defs;
  Config c;
  Config::visit_hparams(c, [&](const HParamDef& d, const auto&) { defs.push_back(d); });
  return defs;
}

// The header entries of `config`, in file order (an optional one only when it is not the
// default).
template <typename Config>
std::vector<HParam> hparam_values(const Config& config) {
  std::vector<HParam> values;
  std::vector<int> defaults;
  const Config default_config{};
  Config::visit_hparams(default_config, [&](const HParamDef&, const auto& field) { defaults.push_back(hparam_field::get(field)); });
  std::size_t k = 0;
  Config::visit_hparams(config, [&](const HParamDef& d, const auto& field) {
    const int v = hparam_field::get(field);
    if (!d.optional || v != defaults[k]) values.push_back({d.key, v});
    ++k;
  });
  return values;
}

// The value a file without `key` has for it: true and the Config's default when `key` is one of
// its optional hyper-parameters (a file leaves those out at the default), else false.
template <typename Config>
bool optional_hparam_default(const char* key, int64_t* value) {
  bool found = false;
  const Config defaults{};
  Config::visit_hparams(defaults, [&](const HParamDef& d, const auto& field) {
    if (!found && d.optional && std::strcmp(d.key, key) == 0) {
      *value = hparam_field::get(field);
      found = true;
    }
  });
  return found;
}

// Every hyper-parameter of `config` inside its table range, else TP_ERR_BAD_HYPERPARAMETER
// ("<Config::kName> <key> = <value> is out of range").
template <typename Config>
Status check_hparam_ranges(const Config& config, ErrorDetail* detail) {
  Status status = TP_OK;
  Config::visit_hparams(config, [&](const HParamDef& d, const auto& field) {
    const int v = hparam_field::get(field);
    if (status == TP_OK && (v < d.lo || v > d.hi)) {
      status = fail(detail, TP_ERR_BAD_HYPERPARAMETER, "%s %s = %d is out of range", Config::kName, d.key, v);
    }
  });
  return status;
}

// Config::from_file for every model kind: a file of kind Config::kKind, every hyper-parameter
// of the table present and in range (read_hparam), then Config::validate().
template <typename Config>
Status config_from_file(const WeightFile& file, Config* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output config");
  if (file.kind() != Config::kKind) {
    return fail(detail, TP_ERR_WRONG_MODEL_KIND, "the file holds a %s model, not a %s",
                model_kind_name(file.kind()), Config::kName);
  }
  Config c;
  Status status = TP_OK;
  Config::visit_hparams(c, [&](const HParamDef& d, auto& field) {
    int v = 0;
    int64_t present = 0;
    if (d.optional && !file.hparam(d.key, &present)) return;  // absent: the default
    if (status == TP_OK) status = read_hparam(file, d.key, d.lo, d.hi, &v, detail);
    if (status == TP_OK) hparam_field::set(field, v);
  });
  TP_RETURN_IF_ERROR(status);
  TP_RETURN_IF_ERROR(c.validate(detail));
  *out = c;
  return TP_OK;
}

// ---- tensors -------------------------------------------------------------------------------

// A tensor of a model and the view of its weights struct that it binds: a matrix view, or a
// plain pointer (biases, conv kernels).
struct TensorSlot {
  TensorSlot(std::string name, std::vector<int64_t> shape, InitKind init, MatView* view)
      : spec{std::move(name), std::move(shape), init}, matrix(view) {}
  TensorSlot(std::string name, std::vector<int64_t> shape, InitKind init, const float** view)
      : spec{std::move(name), std::move(shape), init}, data(view) {}
  TensorSpec spec;
  MatView* matrix = nullptr;
  const float** data = nullptr;
};

std::vector<TensorSpec> slot_specs(const std::vector<TensorSlot>& slots);
// Points every slot's view at `matrix(name)` (1-D tensors as one row, as TensorInfo::matrix()).
void bind_slots(const std::vector<TensorSlot>& slots, FunctionRef<MatView(const char* name)> matrix);

// Weights::bind for every model kind: a valid config, the file's tensors exactly those of its
// spec (validate_tensors), then Weights::from_tensors over the file's data (not copied).
template <typename Config, typename Weights>
Status bind_weights(const Config& config, const WeightFile& file, Weights* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output weights");
  TP_RETURN_IF_ERROR(config.validate(detail));
  TP_RETURN_IF_ERROR(validate_tensors(config.spec(), file, detail));
  *out = Weights::from_tensors(config, [&](const char* name) { return file.find(name)->matrix(); });
  return TP_OK;
}

// Model::load for every model kind: the config from the file's hyper-parameters, the weights
// bound to its tensors (the file must outlive the model).
template <typename Model>
Status load_model(const WeightFile& file, std::unique_ptr<Model>* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output model");
  typename Model::Config config;
  TP_RETURN_IF_ERROR(Model::Config::from_file(file, &config, detail));
  typename Model::Weights weights;
  TP_RETURN_IF_ERROR(Model::Weights::bind(config, file, &weights, detail));
  out->reset(new Model(config, weights));
  return TP_OK;
}

}  // namespace tp
