// Helpers of the model tests: random weight files for a spec, kept in aligned memory.
#pragma once

#include <cstring>
#include <string>
#include <vector>

#include "topoplan/core/arena.h"
#include "topoplan/core/rng.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/model_spec.h"

namespace tp::test {

// A .tpw image in 64-byte aligned memory and the WeightFile parsed from it.
struct WeightImage {
  AlignedBuffer bytes;
  std::size_t size = 0;
  WeightFile file;
};

// Every tensor uniform in [-scale, scale] (biases too), hyper-parameters from the spec.
inline bool make_weights(const ModelSpec& spec, uint64_t seed, float scale, WeightImage* out,
                         const std::vector<std::string>& skip = {}) {
  WeightWriter writer(spec.kind);
  for (const HParam& p : spec.hparams) {
    if (writer.set_hparam(p.key, p.value) != TP_OK) return false;
  }
  Rng rng(seed);
  for (const TensorSpec& t : spec.tensors) {
    bool skipped = false;
    for (const auto& s : skip) skipped |= s == t.name;
    if (skipped) continue;
    int64_t n = 1;
    for (int64_t d : t.shape) n *= d;
    std::vector<float> v(static_cast<std::size_t>(n));
    for (float& x : v) x = rng.uniform(-scale, scale);
    if (writer.add_f32(t.name, t.shape, v.data()) != TP_OK) return false;
  }
  std::vector<uint8_t> image = writer.serialize();
  out->bytes = allocate_aligned(image.size());
  out->size = image.size();
  std::memcpy(out->bytes.get(), image.data(), image.size());
  return WeightFile::from_buffer(out->bytes.get(), out->size, &out->file, nullptr) == TP_OK;
}

// Writes one float of a loaded image's tensor in place (the file is zero-copy, so a model loaded
// afterwards reads the new value; the CRC is not recomputed: it was checked at parse time).
inline void poke_f32(WeightImage* w, const char* tensor, int64_t index, float value) {
  const TensorInfo* t = w->file.find(tensor);
  std::memcpy(static_cast<float*>(const_cast<void*>(t->data)) + index, &value, sizeof value);
}

// Every float weight set to +-1e30 in turn: finite weights whose products overflow to infinities
// of both signs, so a network pass meets inf - inf and gives NaN.
inline void make_huge(WeightImage* w) {
  for (const TensorInfo& t : w->file.tensors()) {
    if (t.dtype != DType::F32) continue;
    for (int64_t i = 0; i < t.numel(); ++i) poke_f32(w, t.name.c_str(), i, i % 2 == 0 ? 1e30f : -1e30f);
  }
}

}  // namespace tp::test
