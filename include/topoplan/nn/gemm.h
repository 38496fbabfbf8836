// Matrix products behind one interface with two backends:
//   Eigen  - portable, the embedded path, always built;
//   oneDNN - x86 hosts, optional (TOPOPLAN_HAVE_DNNL), picks AVX-512 / AMX at run time.
// Every float matrix product of the runtime goes through gemm() so that both backends are
// exercised by the same tests.
#pragma once

#include <cstdint>

#include "topoplan/core/mat_view.h"

namespace tp {

enum class GemmBackend : int { Eigen = 0, Dnnl = 1 };
const char* gemm_backend_name(GemmBackend backend);
// True if this build has the backend (Eigen always; oneDNN when compiled in).
bool gemm_backend_available(GemmBackend backend);
// The fastest available backend (oneDNN when compiled in, else Eigen).
GemmBackend default_gemm_backend();

// How a per-thread state runs its kernels. threads > 1 lets a state split a forward pass over
// worker threads it owns (created at init, never inside a forward pass).
struct ExecOptions {
  GemmBackend backend = default_gemm_backend();
  int threads = 1;
};

// Row-major C[m x n] = beta * C + A[m x k] * op(B) (+ bias[n] broadcast over rows, if not null).
//   trans_b = true : B is [n x k] (a PyTorch Linear weight), op(B) = B^T
//   trans_b = false: B is [k x n]
// lda, ldb, ldc are row strides in elements. beta is 0 or 1.
struct GemmArgs {
  int m = 0, n = 0, k = 0;
  const float* a = nullptr;
  int lda = 0;
  const float* b = nullptr;
  int ldb = 0;
  bool trans_b = true;
  float* c = nullptr;
  int ldc = 0;
  float beta = 0.0f;
  const float* bias = nullptr;
};
void gemm(GemmBackend backend, const GemmArgs& args);

// y[m x n] = x[m x k] * W^T + b, with W [n x k] in PyTorch layout; b may be null.
void linear(GemmBackend backend, MatView x, MatView weight, const float* bias, MutMatView y);

}  // namespace tp
