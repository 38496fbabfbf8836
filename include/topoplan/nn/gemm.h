// Matrix products behind one interface with two backends:
//   Eigen  - portable, the embedded path, always built;
//   oneDNN - x86 hosts, optional (TOPOPLAN_HAVE_DNNL), picks AVX-512 / AMX at run time.
// Every float matrix product of the runtime goes through gemm() so that both backends are
// exercised by the same tests.
#pragma once

#include <cstdint>
#include <vector>

#include "topoplan/core/arena.h"

#include "topoplan/core/mat_view.h"

namespace tp {

enum class GemmBackend : int { Eigen = 0, Dnnl = 1 };
const char* gemm_backend_name(GemmBackend backend);
// True if this build has the backend (Eigen always; oneDNN when compiled in).
bool gemm_backend_available(GemmBackend backend);
// The fastest available backend (oneDNN when compiled in, else Eigen).
GemmBackend default_gemm_backend();

// What a product's inputs are rounded to before they are multiplied.
//   F32 : plain float products.
//   Bf16: A and B rounded to bfloat16 (nearest even), products summed in fp32, C stays fp32 — the
//         trainer's mixed precision. The host backend runs it on AMX / AVX512-BF16 when oneDNN
//         finds them; elsewhere (Eigen backend, other CPUs) the context rounds the inputs the same
//         way into its own scratch and multiplies them in fp32 (same inputs, another summation
//         order), so bf16 numerics can be tested on any machine and only the speed differs.
enum class GemmPrecision : int { F32 = 0, Bf16 = 1 };
const char* gemm_precision_name(GemmPrecision precision);
// x rounded to the nearest bfloat16 (ties to even), returned as a float; NaN stays NaN.
float round_to_bf16(float x);

// How a per-thread state runs its kernels. threads > 1 lets a state split a forward pass over
// worker threads it owns (created at init, never inside a forward pass). gru_precision: Bf16 is
// bf16 inference of the fused GRU step (GemmContext::set_gru_precision) where the CPU has it.
struct ExecOptions {
  GemmBackend backend = default_gemm_backend();
  int threads = 1;
  GemmPrecision gru_precision = GemmPrecision::F32;
};

// Row-major C[m x n] = beta * C + op(A) * op(B) (+ bias[n] broadcast over rows, if not null).
//   trans_a = false: A is [m x k];  trans_a = true: A is [k x m], op(A) = A^T
//   trans_b = true : B is [n x k] (a PyTorch Linear weight), op(B) = B^T
//   trans_b = false: B is [k x n]
// lda, ldb, ldc are row strides in elements (of A and B as stored). beta is 0 or 1.
struct GemmArgs {
  int m = 0, n = 0, k = 0;
  const float* a = nullptr;
  int lda = 0;
  bool trans_a = false;
  const float* b = nullptr;
  int ldb = 0;
  bool trans_b = true;
  float* c = nullptr;
  int ldc = 0;
  float beta = 0.0f;
  const float* bias = nullptr;
  // B is a weight that stays unchanged (same pointer, same values) while the context lives: a
  // oneDNN context may keep a copy packed in its preferred layout (the trainer, which updates
  // weights in place, leaves this false).
  bool b_constant = false;
  GemmPrecision precision = GemmPrecision::F32;
};
void gemm(GemmBackend backend, const GemmArgs& args);

// A per-state GEMM executor: the backend plus, for oneDNN, a small cache of matmul primitives
// keyed by shape (and strides, beta, bias). Creating a oneDNN primitive costs far more than
// running a small product, so each shape is created once, on its first use; states warm their
// context up at create time so that forward passes hit the cache and never allocate. The Eigen
// backend keeps nothing. Not thread-safe: one context per thread (worker threads own theirs).
// Calls made through a oneDNN context run single-threaded on the calling thread (the context
// sets the OpenMP thread count to 1 around each product and restores it).
class DnnlGemmCache;
class GemmContext {
 public:
  explicit GemmContext(GemmBackend backend = default_gemm_backend());
  ~GemmContext();
  GemmContext(GemmContext&& other) noexcept;
  GemmContext& operator=(GemmContext&& other) noexcept;
  GemmContext(const GemmContext&) = delete;
  GemmContext& operator=(const GemmContext&) = delete;

  GemmBackend backend() const { return backend_; }
  // Number of shapes with a cached primitive (0 for Eigen).
  int cached_shapes() const;
  // Number of primitive creations so far (cache misses); tests use it to prove reuse.
  int64_t misses() const;
  // True when bf16 products run on a native bf16 kernel (oneDNN with AMX or AVX512-BF16);
  // false when they are emulated (rounded inputs, fp32 products).
  bool bf16_native();
  void run(const GemmArgs& args);

  // The host backend on AVX-512 CPUs runs the GRU recurrence as one fused kernel (product with
  // W_hh and gates, src/nn/gru_avx512.cpp) over a packed copy of W_hh, made on the first use of
  // a weight and kept (W_hh must stay unchanged while the context lives). Returns null where that
  // path does not apply (Eigen backend, another CPU, hidden size not a multiple of 16, or
  // set_fused_gru(false)); gru_layer_sequence() then uses gemm() and gru_gates().
  const float* packed_gru_hidden(const float* weight_hh, int hidden);
  // The same for W_ih [3H x input]: with it the input product joins the fused step too (no
  // separate input projection). Null unless fused_gru() and fused_gru_input are on.
  const float* packed_gru_input(const float* weight_ih, int hidden, int input);
  // bf16 inference of the GRU: with Bf16, the fused layer step (input product included) runs its
  // products in bf16 (src/nn/gru_avx512.h: weights packed once as bf16, the inputs rounded to
  // bf16 as they are read, pairs summed in fp32; the gates stay fp32) where fused_gru() holds,
  // the CPU has AVX512-BF16 (gru_bf16_active()) and the shape allows (hidden % 16 == 0, an even
  // input size); elsewhere the GRU stays fp32. Other products keep GemmArgs::precision.
  void set_gru_precision(GemmPrecision precision) { gru_precision_ = precision; }
  GemmPrecision gru_precision() const { return gru_precision_; }
  bool gru_bf16_active() const;
  // The bf16 panels of a layer, W_ih's then W_hh's, made on first use and kept like the fp32
  // ones; null where the bf16 step does not apply.
  const uint16_t* packed_gru_bf16(const float* weight_ih, const float* weight_hh, int hidden, int input);
  void set_fused_gru(bool enabled) { fused_gru_ = enabled; }
  void set_fused_gru_input(bool enabled) { fused_gru_input_ = enabled; }
  bool fused_gru() const;

  // The host backend on AVX-512 CPUs also runs fp32 products itself (src/nn/gemm_avx512.cpp)
  // instead of calling oneDNN, whose primitive execution allocates and frees its argument maps on
  // every call: with it a planner pass or a policy step allocates nothing on the host backend
  // either. It takes every product with A not transposed and more than one row, where B is
  // either not transposed (read in place) or a constant weight (b_constant: its transpose packed
  // once, on first use); the rest still goes to oneDNN. On by default; the trainer turns it off
  // (its products stay on oneDNN). host_gemm() is true when it is on and applies here.
  void set_host_gemm(bool enabled) { host_gemm_ = enabled; }
  bool host_gemm() const;

 private:
  struct PackedWeight {
    const float* source = nullptr;
    int hidden = 0, input = 0;  // GRU: input 0 is a W_hh; GEMM: hidden = n, input = k
    int ldb = 0;                // > 0: a transposed GEMM weight with this row stride; -1: bf16 GRU panels
    AlignedBuffer data;
  };
  const float* packed(const float* source, int hidden, int input);
  const float* packed_gemm(const float* b, int n, int k, int ldb);
  GemmBackend backend_;
  bool fused_gru_ = true;
  bool fused_gru_input_ = true;
  bool host_gemm_ = true;
  GemmPrecision gru_precision_ = GemmPrecision::F32;
  std::vector<PackedWeight> packed_;
  std::vector<float> rounded_a_, rounded_b_;  // bf16 emulation scratch (grown, then reused)
  int bf16_native_ = -1;                      // -1: not probed yet
  DnnlGemmCache* dnnl_ = nullptr;  // owned; defined in gemm_dnnl.cpp
};
inline void gemm(GemmContext& context, const GemmArgs& args) { context.run(args); }

// y[m x n] = x[m x k] * W^T + b, with W [n x k] in PyTorch layout; b may be null.
void linear(GemmBackend backend, MatView x, MatView weight, const float* bias, MutMatView y);
void linear(GemmContext& context, MatView x, MatView weight, const float* bias, MutMatView y);

}  // namespace tp
