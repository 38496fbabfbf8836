// Helpers shared by the nn tests: random buffers and the list of backends built.
#pragma once

#include <vector>

#include "topoplan/core/rng.h"
#include "topoplan/nn/gemm.h"

namespace tp::test {

inline std::vector<float> random_floats(std::size_t n, uint64_t seed, float lo = -1.0f, float hi = 1.0f) {
  Rng rng(seed);
  std::vector<float> v(n);
  for (float& x : v) x = rng.uniform(lo, hi);
  return v;
}

inline std::vector<GemmBackend> built_backends() {
  std::vector<GemmBackend> b{GemmBackend::Eigen};
  if (gemm_backend_available(GemmBackend::Dnnl)) b.push_back(GemmBackend::Dnnl);
  return b;
}

}  // namespace tp::test
