// ModelSpec: the tensor list of a model kind, checked against a weight file; tensor slots.
#include "topoplan/models/model_spec.h"

#include <cinttypes>
#include <cstdint>
#include <cstdio>
#include <cstring>

namespace tp {

int64_t ModelSpec::parameter_count() const {
  int64_t total = 0;
  for (const TensorSpec& t : tensors) {
    int64_t n = 1;
    for (int64_t d : t.shape) n *= d;
    total += n;
  }
  return total;
}

const TensorSpec* ModelSpec::find(const std::string& name) const {
  for (const TensorSpec& t : tensors) {
    if (t.name == name) return &t;
  }
  return nullptr;
}

namespace {

void shape_text(const int64_t* shape, int ndim, char* out, std::size_t size) {
  std::size_t pos = 0;
  pos += std::snprintf(out + pos, size - pos, "[");
  for (int d = 0; d < ndim && pos < size; ++d) {
    pos += std::snprintf(out + pos, size - pos, d == 0 ? "%" PRId64 : ", %" PRId64, shape[d]);
  }
  if (pos < size) std::snprintf(out + pos, size - pos, "]");
}

// NaN or infinity: an exponent field of all ones (a bit test, whatever the floating-point flags)
inline bool non_finite_bits(const float* p) {
  uint32_t bits;
  std::memcpy(&bits, p, sizeof bits);
  return (bits & 0x7f800000u) == 0x7f800000u;
}

}  // namespace

int64_t first_non_finite(const float* p, int64_t n) {
  constexpr int64_t kBlock = 1024;
  for (int64_t start = 0; start < n; start += kBlock) {
    const int64_t end = start + kBlock < n ? start + kBlock : n;
    uint32_t any = 0;
    for (int64_t i = start; i < end; ++i) any |= uint32_t(non_finite_bits(p + i));
    if (any != 0) {
      for (int64_t i = start; i < end; ++i)
        if (non_finite_bits(p + i)) return i;
    }
  }
  return n;
}

Status validate_tensors(const ModelSpec& spec, const WeightFile& file, ErrorDetail* detail) {
  if (file.kind() != spec.kind) {
    return fail(detail, TP_ERR_WRONG_MODEL_KIND, "the file holds a %s model, expected %s",
                model_kind_name(file.kind()), model_kind_name(spec.kind));
  }
  // every tensor of the spec, with its exact shape; the float runtime binds f32 tensors only
  for (const TensorSpec& want : spec.tensors) {
    const TensorInfo* have = file.find(want.name.c_str());
    if (have == nullptr) {
      return fail(detail, TP_ERR_MISSING_TENSOR, "missing tensor %s", want.name.c_str());
    }
    bool same = have->ndim == int(want.shape.size());
    for (int d = 0; same && d < have->ndim; ++d) same = have->shape[d] == want.shape[d];
    if (!same) {
      char a[96], b[96];
      shape_text(have->shape, have->ndim, a, sizeof a);
      shape_text(want.shape.data(), int(want.shape.size()), b, sizeof b);
      return fail(detail, TP_ERR_BAD_SHAPE, "tensor %s has shape %s, the hyper-parameters give %s",
                  want.name.c_str(), a, b);
    }
    if (have->dtype != want.dtype) {
      return fail(detail, TP_ERR_BAD_DTYPE, "tensor %s is %s; the model needs %s", want.name.c_str(),
                  dtype_name(have->dtype), dtype_name(want.dtype));
    }
    // a float weight that is NaN or infinite makes every output it touches NaN: refused here,
    // once, rather than found as a NaN next hop, action or probability at run time
    if (have->dtype == DType::F32) {
      const int64_t n = have->numel();
      const int64_t at = first_non_finite(have->f32(), n);
      if (at < n) {
        return fail(detail, spec.non_finite, "tensor %s: element %" PRId64 " of %" PRId64 " is not finite (%g)",
                    want.name.c_str(), at, n, double(have->f32()[at]));
      }
    }
    // symmetric per-output-channel weights: one scale per row, every zero point 0
    if (want.per_channel) {
      if (have->quant.channels != have->shape[0] || have->quant.axis != 0) {
        return fail(detail, TP_ERR_BAD_QUANTIZATION, "tensor %s needs per-channel parameters along axis 0",
                    want.name.c_str());
      }
      for (int c = 0; c < have->quant.channels; ++c) {
        if (have->quant.zero_point[c] != 0) {
          return fail(detail, TP_ERR_BAD_QUANTIZATION, "tensor %s: zero point %d of channel %d is not 0 (weights are symmetric)",
                      want.name.c_str(), int(have->quant.zero_point[c]), c);
        }
      }
    } else if (have->quant.channels != 0) {
      return fail(detail, TP_ERR_BAD_QUANTIZATION, "tensor %s has quantization parameters; the model reads it as plain %s",
                  want.name.c_str(), dtype_name(want.dtype));
    }
  }
  // nothing else
  for (const TensorInfo& t : file.tensors()) {
    if (spec.find(t.name) == nullptr) {
      return fail(detail, TP_ERR_UNEXPECTED_TENSOR, "tensor %s is not part of a %s model",
                  t.name.c_str(), model_kind_name(spec.kind));
    }
  }
  return TP_OK;
}

Status read_hparam(const WeightFile& file, const char* key, int64_t lo, int64_t hi, int* out,
                   ErrorDetail* detail) {
  int64_t value = 0;
  if (!file.hparam(key, &value)) {
    return fail(detail, TP_ERR_BAD_HYPERPARAMETER, "hyper-parameter %s is missing", key);
  }
  if (value < lo || value > hi) {
    return fail(detail, TP_ERR_BAD_HYPERPARAMETER,
                "hyper-parameter %s = %" PRId64 " is outside [%" PRId64 ", %" PRId64 "]", key, value,
                lo, hi);
  }
  *out = int(value);
  return TP_OK;
}

std::vector<TensorSpec> slot_specs(const std::vector<TensorSlot>& slots) {
  std::vector<TensorSpec> specs;
  specs.reserve(slots.size());
  for (const TensorSlot& s : slots) specs.push_back(s.spec);
  return specs;
}

void bind_slots(const std::vector<TensorSlot>& slots, FunctionRef<MatView(const char* name)> matrix) {
  for (const TensorSlot& s : slots) {
    const MatView m = matrix(s.spec.name.c_str());
    if (s.matrix != nullptr) *s.matrix = m;
    if (s.data != nullptr) *s.data = m.data;
  }
}

}  // namespace tp
