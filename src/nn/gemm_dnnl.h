// Internal: the oneDNN side of GemmContext (src/nn/gemm_dnnl.cpp, built with TOPOPLAN_HAVE_DNNL).
#pragma once

#include <cstdint>

#include "topoplan/nn/gemm.h"

namespace tp::detail {

// Returns null when oneDNN cannot create a CPU engine.
DnnlGemmCache* dnnl_cache_create();
void dnnl_cache_destroy(DnnlGemmCache* cache);
// False when the primitive could not be created or run (the caller falls back to Eigen).
bool dnnl_cache_run(DnnlGemmCache* cache, const GemmArgs& args);
int dnnl_cache_size(const DnnlGemmCache* cache);
int64_t dnnl_cache_misses(const DnnlGemmCache* cache);
// True when oneDNN runs a bf16 matmul on a native kernel here (AMX or AVX512-BF16).
bool dnnl_cache_bf16_native(DnnlGemmCache* cache);

}  // namespace tp::detail
