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

}  // namespace tp::test
