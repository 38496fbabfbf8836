// gemm() dispatch and the Eigen backend.
#include "topoplan/nn/gemm.h"

#include <cstring>
#include <utility>

#include "nn/gemm_avx512.h"
#include "nn/gemm_dnnl.h"
#include "nn/gru_avx512.h"

namespace tp {

const char* gemm_backend_name(GemmBackend backend) {
  switch (backend) {
    case GemmBackend::Eigen: return "eigen";
    case GemmBackend::Dnnl: return "dnnl";
  }
  return "unknown";
}

bool gemm_backend_available(GemmBackend backend) {
  if (backend == GemmBackend::Eigen) return true;
#if defined(TOPOPLAN_HAVE_DNNL)
  if (backend == GemmBackend::Dnnl) return true;
#endif
  return false;
}

const char* gemm_precision_name(GemmPrecision precision) {
  switch (precision) {
    case GemmPrecision::F32: return "fp32";
    case GemmPrecision::Bf16: return "bf16";
  }
  return "unknown";
}

float round_to_bf16(float x) {
  uint32_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  if ((bits & 0x7f800000u) == 0x7f800000u && (bits & 0x007fffffu) != 0) {
    bits |= 0x00400000u;  // NaN: keep it a (quiet) NaN after truncation
  } else {
    bits += 0x7fffu + ((bits >> 16) & 1u);  // nearest, ties to even (overflow rounds to inf)
  }
  bits &= 0xffff0000u;
  std::memcpy(&x, &bits, sizeof x);
  return x;
}

GemmBackend default_gemm_backend() {
#if defined(TOPOPLAN_HAVE_DNNL)
  return GemmBackend::Dnnl;
#else
  return GemmBackend::Eigen;
#endif
}

namespace {

using Stride = Eigen::OuterStride<>;
using ConstStrided = Eigen::Map<const RowMatrix, 0, Stride>;
using Strided = Eigen::Map<RowMatrix, 0, Stride>;

// C (+)= a * op(B), a being A or its transpose
template <class A>
void gemm_eigen_a(const GemmArgs& g, const A& a, Strided& c) {
  if (g.trans_b) {
    ConstStrided b(g.b, g.n, g.k, Stride(g.ldb));
    if (g.beta == 0.0f) c.noalias() = a * b.transpose();
    else c.noalias() += a * b.transpose();
  } else {
    ConstStrided b(g.b, g.k, g.n, Stride(g.ldb));
    if (g.beta == 0.0f) c.noalias() = a * b;
    else c.noalias() += a * b;
  }
}

void gemm_eigen(const GemmArgs& g) {
  if (g.m <= 0 || g.n <= 0) return;
  Strided c(g.c, g.m, g.n, Stride(g.ldc));
  if (g.k <= 0) {
    if (g.beta == 0.0f) c.setZero();
  } else if (g.trans_a) {
    ConstStrided a(g.a, g.k, g.m, Stride(g.lda));
    gemm_eigen_a(g, a.transpose(), c);
  } else {
    ConstStrided a(g.a, g.m, g.k, Stride(g.lda));
    gemm_eigen_a(g, a, c);
  }
  if (g.bias != nullptr) c.rowwise() += Eigen::Map<const Eigen::RowVectorXf>(g.bias, g.n);
}

}  // namespace

#if !defined(TOPOPLAN_HAVE_DNNL)
namespace detail {
DnnlGemmCache* dnnl_cache_create() { return nullptr; }
void dnnl_cache_destroy(DnnlGemmCache*) {}
bool dnnl_cache_run(DnnlGemmCache*, const GemmArgs&) { return false; }
int dnnl_cache_size(const DnnlGemmCache*) { return 0; }
int64_t dnnl_cache_misses(const DnnlGemmCache*) { return 0; }
bool dnnl_cache_bf16_native(DnnlGemmCache*) { return false; }
}  // namespace detail
#endif

GemmContext::GemmContext(GemmBackend backend) : backend_(backend) {
  // a build without oneDNN (or a host where it fails) runs the Eigen path
  if (backend_ == GemmBackend::Dnnl) {
    dnnl_ = gemm_backend_available(GemmBackend::Dnnl) ? detail::dnnl_cache_create() : nullptr;
    if (dnnl_ == nullptr) backend_ = GemmBackend::Eigen;
  }
}

GemmContext::~GemmContext() { detail::dnnl_cache_destroy(dnnl_); }

GemmContext::GemmContext(GemmContext&& other) noexcept
    : backend_(other.backend_), fused_gru_(other.fused_gru_), fused_gru_input_(other.fused_gru_input_),
      host_gemm_(other.host_gemm_),
      gru_precision_(other.gru_precision_),
      packed_(std::move(other.packed_)),
      rounded_a_(std::move(other.rounded_a_)),
      rounded_b_(std::move(other.rounded_b_)),
      bf16_native_(other.bf16_native_),
      dnnl_(std::exchange(other.dnnl_, nullptr)) {
  other.backend_ = GemmBackend::Eigen;
}

GemmContext& GemmContext::operator=(GemmContext&& other) noexcept {
  if (this != &other) {
    detail::dnnl_cache_destroy(dnnl_);
    backend_ = other.backend_;
    fused_gru_ = other.fused_gru_;
    fused_gru_input_ = other.fused_gru_input_;
    host_gemm_ = other.host_gemm_;
    gru_precision_ = other.gru_precision_;
    packed_ = std::move(other.packed_);
    rounded_a_ = std::move(other.rounded_a_);
    rounded_b_ = std::move(other.rounded_b_);
    bf16_native_ = other.bf16_native_;
    dnnl_ = std::exchange(other.dnnl_, nullptr);
    other.backend_ = GemmBackend::Eigen;
  }
  return *this;
}

bool GemmContext::fused_gru() const {
  return fused_gru_ && backend_ == GemmBackend::Dnnl && detail::gru_avx512_supported();
}

bool GemmContext::host_gemm() const {
  return host_gemm_ && backend_ == GemmBackend::Dnnl && detail::gemm_avx512_supported();
}

const float* GemmContext::packed_gemm(const float* b, int n, int k, int ldb) {
  for (const PackedWeight& p : packed_) {
    if (p.source == b && p.ldb == ldb && p.hidden == n && p.input == k) return reinterpret_cast<const float*>(p.data.get());
  }
  PackedWeight p;
  p.source = b;
  p.hidden = n;
  p.input = k;
  p.ldb = ldb;
  p.data = allocate_aligned(detail::gemm_packed_floats(n, k) * sizeof(float));
  if (!p.data) return nullptr;
  detail::gemm_pack_transposed(b, n, k, ldb, reinterpret_cast<float*>(p.data.get()));
  packed_.push_back(std::move(p));
  return reinterpret_cast<const float*>(packed_.back().data.get());
}

const float* GemmContext::packed(const float* source, int hidden, int input) {
  for (const PackedWeight& p : packed_) {
    if (p.source == source && p.ldb == 0 && p.hidden == hidden && p.input == input)
      return reinterpret_cast<const float*>(p.data.get());
  }
  PackedWeight p;
  p.source = source;
  p.hidden = hidden;
  p.input = input;
  const std::size_t floats = input == 0 ? detail::gru_packed_floats(hidden) : detail::gru_packed_input_floats(hidden, input);
  p.data = allocate_aligned(floats * sizeof(float));
  if (!p.data) return nullptr;
  float* dst = reinterpret_cast<float*>(p.data.get());
  if (input == 0) detail::gru_pack_hidden(source, hidden, dst);
  else detail::gru_pack_input(source, hidden, input, dst);
  packed_.push_back(std::move(p));
  return reinterpret_cast<const float*>(packed_.back().data.get());
}

const float* GemmContext::packed_gru_hidden(const float* weight_hh, int hidden) {
  if (!fused_gru() || !detail::gru_avx512_shape_ok(hidden) || weight_hh == nullptr) return nullptr;
  return packed(weight_hh, hidden, 0);
}

const float* GemmContext::packed_gru_input(const float* weight_ih, int hidden, int input) {
  if (!fused_gru() || !fused_gru_input_ || !detail::gru_avx512_shape_ok(hidden) || weight_ih == nullptr || input < 1)
    return nullptr;
  return packed(weight_ih, hidden, input);
}

bool GemmContext::gru_bf16_active() const {
  return gru_precision_ == GemmPrecision::Bf16 && fused_gru() && fused_gru_input_ && detail::gru_bf16_supported();
}

const uint16_t* GemmContext::packed_gru_bf16(const float* weight_ih, const float* weight_hh, int hidden, int input) {
  if (!gru_bf16_active() || !detail::gru_bf16_shape_ok(hidden, input) || weight_ih == nullptr || weight_hh == nullptr)
    return nullptr;
  for (const PackedWeight& p : packed_) {
    if (p.source == weight_ih && p.ldb == -1 && p.hidden == hidden && p.input == input)
      return reinterpret_cast<const uint16_t*>(p.data.get());
  }
  PackedWeight p;
  p.source = weight_ih;
  p.hidden = hidden;
  p.input = input;
  p.ldb = -1;
  const std::size_t ih = detail::gru_packed_bf16_values(hidden, input), hh = detail::gru_packed_bf16_values(hidden, hidden);
  p.data = allocate_aligned((ih + hh) * sizeof(uint16_t));
  if (!p.data) return nullptr;
  uint16_t* dst = reinterpret_cast<uint16_t*>(p.data.get());
  detail::gru_pack_bf16(weight_ih, hidden, input, dst);
  detail::gru_pack_bf16(weight_hh, hidden, hidden, dst + ih);
  packed_.push_back(std::move(p));
  return reinterpret_cast<const uint16_t*>(packed_.back().data.get());
}

int GemmContext::cached_shapes() const { return detail::dnnl_cache_size(dnnl_); }
int64_t GemmContext::misses() const { return detail::dnnl_cache_misses(dnnl_); }

namespace {

// A stored rows x cols matrix (row stride ld) rounded to bf16 into dst (contiguous), as floats.
void round_matrix(const float* src, int rows, int cols, int ld, std::vector<float>* dst) {
  dst->resize(std::size_t(rows) * std::size_t(cols));
  for (int r = 0; r < rows; ++r) {
    const float* s = src + std::size_t(r) * std::size_t(ld);
    float* d = dst->data() + std::size_t(r) * std::size_t(cols);
    for (int c = 0; c < cols; ++c) d[c] = round_to_bf16(s[c]);
  }
}

}  // namespace

bool GemmContext::bf16_native() {
  if (bf16_native_ < 0) bf16_native_ = detail::dnnl_cache_bf16_native(dnnl_) ? 1 : 0;
  return bf16_native_ == 1;
}

void GemmContext::run(const GemmArgs& args) {
  // a single row (a GEMV) runs faster through Eigen than through oneDNN's matmul here
  const bool bf16 = args.precision == GemmPrecision::Bf16;
  if (!bf16 && !args.trans_a && args.m > 1 && args.n > 0 && args.k >= 0 && host_gemm()) {
    const float* bk = args.b;
    int ldbk = args.ldb;
    if (args.trans_b) {
      bk = args.b_constant ? packed_gemm(args.b, args.n, args.k, args.ldb) : nullptr;
      ldbk = detail::gemm_packed_ld(args.n);
    }
    if (bk != nullptr) {
      detail::gemm_rows_avx512(args.a, args.lda, bk, ldbk, args.c, args.ldc, args.m, args.n, args.k, args.bias,
                               args.beta != 0.0f);
      return;
    }
  }
  if (dnnl_ != nullptr && args.m > 1 && args.n > 0 && args.k > 0 && (!bf16 || bf16_native())) {
    if (detail::dnnl_cache_run(dnnl_, args)) return;
  }
  if (!bf16 || args.m <= 0 || args.n <= 0 || args.k <= 0) {
    gemm_eigen(args);
    return;
  }
  // emulated bf16: the same rounded inputs, multiplied in fp32
  GemmArgs g = args;
  const int a_rows = g.trans_a ? g.k : g.m, a_cols = g.trans_a ? g.m : g.k;
  const int b_rows = g.trans_b ? g.n : g.k, b_cols = g.trans_b ? g.k : g.n;
  round_matrix(g.a, a_rows, a_cols, g.lda, &rounded_a_);
  round_matrix(g.b, b_rows, b_cols, g.ldb, &rounded_b_);
  g.a = rounded_a_.data();
  g.lda = a_cols;
  g.b = rounded_b_.data();
  g.ldb = b_cols;
  gemm_eigen(g);
}

void gemm(GemmBackend backend, const GemmArgs& args) {
  if (backend == GemmBackend::Eigen) {
    gemm_eigen(args);
    return;
  }
  // one-off call: a throwaway context (primitive created every time; states keep a context)
  GemmContext context(backend);
  context.run(args);
}

void linear(GemmContext& context, MatView x, MatView weight, const float* bias, MutMatView y) {
  GemmArgs g;
  g.m = x.rows;
  g.n = weight.rows;
  g.k = x.cols;
  g.a = x.data;
  g.lda = x.cols;
  g.b = weight.data;
  g.ldb = weight.cols;
  g.trans_b = true;
  g.c = y.data;
  g.ldc = y.cols;
  g.bias = bias;
  context.run(g);
}

void linear(GemmBackend backend, MatView x, MatView weight, const float* bias, MutMatView y) {
  GemmContext context(backend);
  linear(context, x, weight, bias, y);
}

}  // namespace tp
