#include "train/autograd.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include <Eigen/Core>

namespace tp::train {
namespace {

using Mat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using SMap = Eigen::Map<Mat, 0, Eigen::OuterStride<>>;

SMap V(const TensorRef& t) { return SMap(t.v, t.rows, t.cols, Eigen::OuterStride<>(t.ld)); }
SMap G(const TensorRef& t) { return SMap(t.g, t.rows, t.cols, Eigen::OuterStride<>(t.ld)); }
SMap raw(float* p, int rows, int cols) { return SMap(p, rows, cols, Eigen::OuterStride<>(cols)); }

constexpr std::size_t kMinChunk = std::size_t(1) << 20;  // floats

}  // namespace

// ---- arena ----------------------------------------------------------------------------------

FloatArena::~FloatArena() {
  for (auto& b : blocks_) std::free(b.base);
}

float* FloatArena::alloc(std::size_t count) {
  const std::size_t padded = (count + 15) & ~std::size_t(15);  // keep 64-byte alignment
  if (blocks_.empty() || blocks_.back().used + padded > blocks_.back().size) {
    // warm-up growth: a new chunk, merged at the next reset
    const std::size_t size = std::max(kMinChunk, padded);
    void* p = std::aligned_alloc(64, size * sizeof(float));
    if (!p) std::abort();
    blocks_.push_back(Block{static_cast<float*>(p), size, 0});
    ++growth_events_;
  }
  Block& b = blocks_.back();
  float* out = b.base + b.used;
  b.used += padded;
  total_used_ += padded;
  high_water_ = std::max(high_water_, total_used_);
  return out;
}

float* FloatArena::alloc_zero(std::size_t count) {
  float* p = alloc(count);
  std::memset(p, 0, count * sizeof(float));
  return p;
}

std::size_t FloatArena::capacity_floats() const {
  std::size_t s = 0;
  for (auto& b : blocks_) s += b.size;
  return s;
}

void FloatArena::reset() {
  if (blocks_.size() > 1) {
    // merge into one block big enough for the largest step seen
    const std::size_t size = std::max(capacity_floats(), high_water_);
    for (auto& b : blocks_) std::free(b.base);
    blocks_.clear();
    void* p = std::aligned_alloc(64, ((size + 15) & ~std::size_t(15)) * sizeof(float));
    if (!p) std::abort();
    blocks_.push_back(Block{static_cast<float*>(p), size, 0});
  }
  for (auto& b : blocks_) b.used = 0;
  total_used_ = 0;
}

// ---- tape basics ----------------------------------------------------------------------------

Tape::Tape() {
  tensors_.reserve(4096);
  nodes_.reserve(4096);
}

void Tape::reset() {
  tensors_.clear();
  nodes_.clear();
  ints_.clear();
  arena_.reset();
}

Var Tape::make(int rows, int cols, bool grad) {
  TensorRef t;
  t.rows = rows;
  t.cols = cols;
  t.ld = cols;
  t.v = arena_.alloc(std::size_t(rows) * cols);
  t.g = grad ? arena_.alloc_zero(std::size_t(rows) * cols) : nullptr;
  tensors_.push_back(t);
  return Var{int(tensors_.size()) - 1};
}

Tape::Node& Tape::record(Op op, Var out) {
  nodes_.emplace_back();
  Node& n = nodes_.back();
  n.op = op;
  n.out = out.id;
  return n;
}

Var Tape::constant(const float* data, int rows, int cols, int ld) {
  TensorRef t;
  t.v = const_cast<float*>(data);  // never written: no gradient, no op writes leaves
  t.rows = rows;
  t.cols = cols;
  t.ld = ld < 0 ? cols : ld;
  tensors_.push_back(t);
  return Var{int(tensors_.size()) - 1};
}

Var Tape::param(float* value, float* grad, int rows, int cols, int ld) {
  TensorRef t;
  t.v = value;
  t.g = grad;
  t.rows = rows;
  t.cols = cols;
  t.ld = ld < 0 ? cols : ld;
  tensors_.push_back(t);
  return Var{int(tensors_.size()) - 1};
}

Var Tape::zeros(int rows, int cols) {
  Var z = make(rows, cols, false);
  std::memset(ref(z).v, 0, sizeof(float) * std::size_t(rows) * cols);
  return z;
}

Var Tape::slice_rows(Var x, int r0, int r1) {
  TensorRef p = ref(x);
  assert(0 <= r0 && r0 <= r1 && r1 <= p.rows);
  TensorRef t = p;
  t.v = p.v + std::ptrdiff_t(r0) * p.ld;
  t.g = p.g ? p.g + std::ptrdiff_t(r0) * p.ld : nullptr;
  t.rows = r1 - r0;
  tensors_.push_back(t);
  return Var{int(tensors_.size()) - 1};
}

Var Tape::slice_cols(Var x, int c0, int c1) {
  TensorRef p = ref(x);
  assert(0 <= c0 && c0 <= c1 && c1 <= p.cols);
  TensorRef t = p;
  t.v = p.v + c0;
  t.g = p.g ? p.g + c0 : nullptr;
  t.cols = c1 - c0;
  tensors_.push_back(t);
  return Var{int(tensors_.size()) - 1};
}

Var Tape::reshape(Var x, int rows, int cols) {
  TensorRef t = ref(x);
  assert(t.ld == t.cols && int64_t(rows) * cols == int64_t(t.rows) * t.cols);
  t.rows = rows;
  t.cols = cols;
  t.ld = cols;
  tensors_.push_back(t);
  return Var{int(tensors_.size()) - 1};
}

void Tape::set_matmul(GemmContext* context, GemmPrecision precision) {
  gemm_ = context;
  precision_ = context != nullptr ? precision : GemmPrecision::F32;
}

void Tape::product(float* c, int ldc, const float* a, int lda, bool ta, const float* b, int ldb, bool tb, int m,
                   int n, int k, bool accumulate) {
  GemmArgs g;
  g.m = m;
  g.n = n;
  g.k = k;
  g.a = a;
  g.lda = lda;
  g.trans_a = ta;
  g.b = b;
  g.ldb = ldb;
  g.trans_b = tb;
  g.c = c;
  g.ldc = ldc;
  g.beta = accumulate ? 1.0f : 0.0f;
  g.precision = precision_;
  gemm_->run(g);
}

// ---- forward ops ----------------------------------------------------------------------------

Var Tape::linear(Var x, Var w, Var b) {
  const TensorRef X = ref(x), W = ref(w);
  assert(X.cols == W.cols);
  const bool g = X.g || W.g || (b.valid() && ref(b).g);
  Var y = make(X.rows, W.rows, g);
  const TensorRef Y = ref(y);
  if (gemm_) product(Y.v, Y.ld, X.v, X.ld, false, W.v, W.ld, true, X.rows, W.rows, X.cols, false);
  else V(Y).noalias() = V(X) * V(W).transpose();
  if (b.valid()) V(Y).rowwise() += V(ref(b)).row(0);
  Node& n = record(Op::Linear, y);
  n.in[0] = x.id;
  n.in[1] = w.id;
  n.in[2] = b.id;
  return y;
}

Var Tape::matmul(Var a, Var b) {
  const TensorRef A = ref(a), B = ref(b);
  assert(A.cols == B.rows);
  Var y = make(A.rows, B.cols, A.g || B.g);
  const TensorRef Y = ref(y);
  if (gemm_) product(Y.v, Y.ld, A.v, A.ld, false, B.v, B.ld, false, A.rows, B.cols, A.cols, false);
  else V(Y).noalias() = V(A) * V(B);
  Node& n = record(Op::Matmul, y);
  n.in[0] = a.id;
  n.in[1] = b.id;
  return y;
}

Var Tape::add(Var a, Var b) {
  const TensorRef A = ref(a), B = ref(b);
  assert(A.rows == B.rows && A.cols == B.cols);
  Var y = make(A.rows, A.cols, A.g || B.g);
  V(ref(y)) = V(A) + V(B);
  Node& n = record(Op::Add, y);
  n.in[0] = a.id;
  n.in[1] = b.id;
  return y;
}

Var Tape::mul(Var a, Var b) {
  const TensorRef A = ref(a), B = ref(b);
  assert(A.rows == B.rows && A.cols == B.cols);
  Var y = make(A.rows, A.cols, A.g || B.g);
  V(ref(y)) = V(A).cwiseProduct(V(B));
  Node& n = record(Op::Mul, y);
  n.in[0] = a.id;
  n.in[1] = b.id;
  return y;
}

Var Tape::add_bias(Var x, Var b) {
  const TensorRef X = ref(x), B = ref(b);
  assert(B.rows == 1 && B.cols == X.cols);
  Var y = make(X.rows, X.cols, X.g || B.g);
  V(ref(y)) = V(X);
  V(ref(y)).rowwise() += V(B).row(0);
  Node& n = record(Op::AddBias, y);
  n.in[0] = x.id;
  n.in[1] = b.id;
  return y;
}

Var Tape::scale(Var x, float s) {
  const TensorRef X = ref(x);
  Var y = make(X.rows, X.cols, X.g != nullptr);
  V(ref(y)) = V(X) * s;
  Node& n = record(Op::Scale, y);
  n.in[0] = x.id;
  n.f0 = s;
  return y;
}

Var Tape::concat_cols(Var a, Var b) {
  const TensorRef A = ref(a), B = ref(b);
  assert(A.rows == B.rows);
  Var y = make(A.rows, A.cols + B.cols, A.g || B.g);
  const TensorRef Y = ref(y);
  V(Y).leftCols(A.cols) = V(A);
  V(Y).rightCols(B.cols) = V(B);
  Node& n = record(Op::Concat, y);
  n.in[0] = a.id;
  n.in[1] = b.id;
  return y;
}

Var Tape::stack_rows(const Var* xs, int count) {
  assert(count >= 1);
  int rows = 0;
  bool g = false;
  for (int k = 0; k < count; ++k) {
    assert(ref(xs[k]).cols == ref(xs[0]).cols);
    rows += ref(xs[k]).rows;
    g |= ref(xs[k]).g != nullptr;
  }
  Var y = make(rows, ref(xs[0]).cols, g);
  const TensorRef Y = ref(y);
  Node& n = record(Op::StackRows, y);
  n.i0 = int(ints_.size());
  n.i1 = count;
  for (int k = 0, r = 0; k < count; ++k) {
    const TensorRef X = ref(xs[k]);
    V(Y).middleRows(r, X.rows) = V(X);
    r += X.rows;
    ints_.push_back(xs[k].id);
  }
  return y;
}

Var Tape::gather_rows(Var x, const int* rows, int count) {
  const TensorRef X = ref(x);
  Var y = make(count, X.cols, X.g != nullptr);
  const TensorRef Y = ref(y);
  Node& n = record(Op::GatherRows, y);
  n.in[0] = x.id;
  n.i0 = int(ints_.size());
  n.i1 = count;
  for (int r = 0; r < count; ++r) {
    assert(rows[r] >= 0 && rows[r] < X.rows);
    std::memcpy(Y.row(r), X.row(rows[r]), sizeof(float) * std::size_t(X.cols));
    ints_.push_back(rows[r]);
  }
  return y;
}

Var Tape::relu(Var x) {
  const TensorRef X = ref(x);
  Var y = make(X.rows, X.cols, X.g != nullptr);
  V(ref(y)) = V(X).cwiseMax(0.f);
  record(Op::Relu, y).in[0] = x.id;
  return y;
}

Var Tape::sigmoid(Var x) {
  const TensorRef X = ref(x);
  Var y = make(X.rows, X.cols, X.g != nullptr);
  V(ref(y)) = V(X).array().logistic().matrix();
  record(Op::Sigmoid, y).in[0] = x.id;
  return y;
}

Var Tape::tanh(Var x) {
  const TensorRef X = ref(x);
  Var y = make(X.rows, X.cols, X.g != nullptr);
  V(ref(y)) = V(X).array().tanh().matrix();
  record(Op::Tanh, y).in[0] = x.id;
  return y;
}

Var Tape::gated_pair(Var s1, Var d1, Var s2, Var d2, Var p1, Var p2) {
  const TensorRef S1 = ref(s1), D1 = ref(d1), S2 = ref(s2), D2 = ref(d2);
  const int n = S1.rows, m = S1.cols;
  const bool pairs = p1.id >= 0;
  assert(pairs == (p2.id >= 0));
  const TensorRef P1 = pairs ? ref(p1) : TensorRef{}, P2 = pairs ? ref(p2) : TensorRef{};
  assert(!pairs || (P1.rows == n * n && P1.cols == m && P2.rows == n * n && P2.cols == m));
  const bool g = S1.g || D1.g || S2.g || D2.g || P1.g || P2.g;
  Var y = make(n * n, m, g);
  const TensorRef Y = ref(y);
  // saved gate sigmoid(s2[i] + d2[j] (+ p2)) for backward
  float* gate = g ? arena_.alloc(std::size_t(n) * n * m) : nullptr;
  // one block of all sources i per neighbour j, vectorised logistic
  for (int j = 0; j < n; ++j) {
    SMap out(Y.row(j * n), n, m, Eigen::OuterStride<>(Y.ld));
    if (pairs) {
      const SMap q1(P1.row(j * n), n, m, Eigen::OuterStride<>(P1.ld));
      const SMap q2(P2.row(j * n), n, m, Eigen::OuterStride<>(P2.ld));
      if (gate) {
        SMap gs = raw(gate + std::size_t(j) * n * m, n, m);
        gs = ((V(S2).rowwise() + V(D2).row(j)) + q2).array().logistic().matrix();
        out = (((V(S1).rowwise() + V(D1).row(j)) + q1).array() * gs.array()).matrix();
      } else {
        out = (((V(S1).rowwise() + V(D1).row(j)) + q1).array() *
               ((V(S2).rowwise() + V(D2).row(j)) + q2).array().logistic()).matrix();
      }
    } else if (gate) {
      SMap gs = raw(gate + std::size_t(j) * n * m, n, m);
      gs = (V(S2).rowwise() + V(D2).row(j)).array().logistic().matrix();
      out = ((V(S1).rowwise() + V(D1).row(j)).array() * gs.array()).matrix();
    } else {
      out = ((V(S1).rowwise() + V(D1).row(j)).array() * (V(S2).rowwise() + V(D2).row(j)).array().logistic()).matrix();
    }
  }
  Node& nd = record(Op::GatedPair, y);
  nd.in[0] = s1.id;
  nd.in[1] = d1.id;
  nd.in[2] = s2.id;
  nd.in[3] = d2.id;
  nd.in[4] = pairs ? p1.id : -1;
  nd.in[5] = pairs ? p2.id : -1;
  nd.saved = gate;
  return y;
}

Var Tape::gru(Var x, Var h0, int steps, Var w_ih, Var w_hh, Var b_ih, Var b_hh) {
  const TensorRef X = ref(x), H0 = ref(h0), Wih = ref(w_ih), Whh = ref(w_hh), Bih = ref(b_ih),
                  Bhh = ref(b_hh);
  const int hs = Whh.cols, batch = H0.rows;
  assert(Wih.rows == 3 * hs && Whh.rows == 3 * hs && Wih.cols == X.cols);
  assert(X.rows == steps * batch && H0.cols == hs);
  const bool g = X.g || H0.g || Wih.g || Whh.g || Bih.g || Bhh.g;
  Var y = make(steps * batch, hs, g);
  const TensorRef Y = ref(y);
  // input projections of all steps in one product
  float* gi = arena_.alloc(std::size_t(steps) * batch * 3 * hs);
  SMap GI = raw(gi, steps * batch, 3 * hs);
  if (gemm_) product(gi, 3 * hs, X.v, X.ld, false, Wih.v, Wih.ld, true, steps * batch, 3 * hs, X.cols, false);
  else GI.noalias() = V(X) * V(Wih).transpose();
  GI.rowwise() += V(Bih).row(0);
  float* gh = arena_.alloc(std::size_t(batch) * 3 * hs);
  SMap GH = raw(gh, batch, 3 * hs);
  // saved per step: r, z, n, (W_hn h + b_hn); also the forward's scratch without gradients
  float* saved = arena_.alloc(std::size_t(steps) * batch * 4 * hs);
  for (int t = 0; t < steps; ++t) {
    const float* hp_base = t == 0 ? H0.v : Y.row((t - 1) * batch);
    const int hp_ld = t == 0 ? H0.ld : Y.ld;
    SMap HP(const_cast<float*>(hp_base), batch, hs, Eigen::OuterStride<>(hp_ld));
    if (gemm_) product(gh, 3 * hs, hp_base, hp_ld, false, Whh.v, Whh.ld, true, batch, 3 * hs, hs, false);
    else GH.noalias() = HP * V(Whh).transpose();
    GH.rowwise() += V(Bhh).row(0);
    // gates for the whole batch at once (vectorised logistic / tanh)
    auto GIt = GI.middleRows(t * batch, batch);
    SMap OUT(Y.row(t * batch), batch, hs, Eigen::OuterStride<>(Y.ld));
    SMap SV = raw(saved + std::size_t(t) * batch * 4 * hs, batch, 4 * hs);
    SV.leftCols(hs) = (GIt.leftCols(hs) + GH.leftCols(hs)).array().logistic().matrix();
    SV.middleCols(hs, hs) = (GIt.middleCols(hs, hs) + GH.middleCols(hs, hs)).array().logistic().matrix();
    SV.middleCols(3 * hs, hs) = GH.rightCols(hs);
    SV.middleCols(2 * hs, hs) =
        (GIt.rightCols(hs).array() + SV.leftCols(hs).array() * GH.rightCols(hs).array()).tanh().matrix();
    OUT = ((1.f - SV.middleCols(hs, hs).array()) * SV.middleCols(2 * hs, hs).array() +
           SV.middleCols(hs, hs).array() * HP.array()).matrix();
  }
  Node& nd = record(Op::Gru, y);
  nd.in[0] = x.id;
  nd.in[1] = h0.id;
  nd.in[2] = w_ih.id;
  nd.in[3] = w_hh.id;
  nd.in[4] = b_ih.id;
  nd.in[5] = b_hh.id;
  nd.i0 = steps;
  nd.saved = saved;
  return y;
}

Var Tape::sum_steps(Var x, int steps, float s) {
  const TensorRef X = ref(x);
  assert(X.rows % steps == 0);
  const int batch = X.rows / steps;
  Var y = make(batch, X.cols, X.g != nullptr);
  const TensorRef Y = ref(y);
  V(Y).setZero();
  for (int t = 0; t < steps; ++t) V(Y) += V(X).middleRows(t * batch, batch);
  V(Y) *= s;
  Node& n = record(Op::SumSteps, y);
  n.in[0] = x.id;
  n.i0 = steps;
  n.f0 = s;
  return y;
}

Var Tape::conv2d(Var input, const Conv2dGeom& geom, Var w, Var b) {
  const TensorRef I = ref(input), W = ref(w);
  const int k = geom.kernel, oh = geom.out_h(), ow = geom.out_w();
  const int ckk = geom.in_c * k * k;
  assert(I.rows == geom.in_c && I.cols == geom.in_h * geom.in_w);
  assert(W.rows == geom.out_c && W.cols == ckk);
  const bool g = I.g || W.g || (b.valid() && ref(b).g);
  // im2col [ckk x oh*ow], kept for the weight gradient
  float* col = arena_.alloc(std::size_t(ckk) * oh * ow);
  for (int c = 0; c < geom.in_c; ++c)
    for (int ky = 0; ky < k; ++ky)
      for (int kx = 0; kx < k; ++kx) {
        float* dst = col + (std::size_t(c) * k * k + ky * k + kx) * oh * ow;
        const float* src = I.row(c);
        for (int oy = 0; oy < oh; ++oy)
          for (int ox = 0; ox < ow; ++ox)
            dst[oy * ow + ox] = src[(oy * geom.stride + ky) * geom.in_w + ox * geom.stride + kx];
      }
  Var y = make(geom.out_c, oh * ow, g);
  const TensorRef Y = ref(y);
  V(Y).noalias() = V(W) * raw(col, ckk, oh * ow);
  if (b.valid()) V(Y).colwise() += V(ref(b)).row(0).transpose();
  Node& n = record(Op::Conv2d, y);
  n.in[0] = input.id;
  n.in[1] = w.id;
  n.in[2] = b.id;
  n.saved = col;
  n.geom = geom;
  return y;
}

std::size_t im2col_floats(const Conv2dGeom& geom, int N) {
  return std::size_t(geom.in_c) * geom.kernel * geom.kernel * std::size_t(N) * geom.out_h() * geom.out_w();
}

void im2col_rows(const float* input, std::size_t row_stride, int N, const Conv2dGeom& geom, float* col) {
  const int k = geom.kernel, oh = geom.out_h(), ow = geom.out_w(), ohw = oh * ow, hw = geom.in_h * geom.in_w;
  const std::size_t cols = std::size_t(N) * ohw;
  for (int r = 0; r < N; ++r)
    for (int c = 0; c < geom.in_c; ++c)
      for (int ky = 0; ky < k; ++ky)
        for (int kx = 0; kx < k; ++kx) {
          float* dst = col + (std::size_t(c) * k * k + ky * k + kx) * cols + std::size_t(r) * ohw;
          const float* src = input + std::size_t(r) * row_stride + std::size_t(c) * hw;
          for (int oy = 0; oy < oh; ++oy)
            for (int ox = 0; ox < ow; ++ox)
              dst[oy * ow + ox] = src[(oy * geom.stride + ky) * geom.in_w + ox * geom.stride + kx];
        }
}

Var Tape::conv2d_rows(Var input, const Conv2dGeom& geom, Var w, Var b, const float* im2col) {
  const TensorRef I = ref(input), W = ref(w);
  const int k = geom.kernel, oh = geom.out_h(), ow = geom.out_w(), ohw = oh * ow;
  const int ckk = geom.in_c * k * k, N = I.rows;
  assert(I.cols == geom.in_c * geom.in_h * geom.in_w);
  assert(W.rows == geom.out_c && W.cols == ckk);
  const bool g = I.g || W.g || (b.valid() && ref(b).g);
  // im2col of every image side by side: [ckk x N*ohw], kept for the weight gradient
  const std::size_t cols = std::size_t(N) * ohw;
  float* col = const_cast<float*>(im2col);  // read only, as the tape's own
  if (col == nullptr) {
    col = arena_.alloc(im2col_floats(geom, N));
    im2col_rows(I.v, std::size_t(I.ld), N, geom, col);
  }
  float* tmp = arena_.alloc(std::size_t(geom.out_c) * cols);
  if (gemm_) product(tmp, int(cols), W.v, W.ld, false, col, int(cols), false, geom.out_c, int(cols), ckk, false);
  else raw(tmp, geom.out_c, int(cols)).noalias() = V(W) * raw(col, ckk, int(cols));
  Var y = make(N, geom.out_c * ohw, g);
  const TensorRef Y = ref(y);
  const float* bias = b.valid() ? ref(b).v : nullptr;
  for (int r = 0; r < N; ++r)
    for (int c = 0; c < geom.out_c; ++c) {
      const float* src = tmp + std::size_t(c) * cols + std::size_t(r) * ohw;
      float* dst = Y.row(r) + std::size_t(c) * ohw;
      const float bc = bias ? bias[c] : 0.f;
      for (int p = 0; p < ohw; ++p) dst[p] = src[p] + bc;
    }
  Node& n = record(Op::Conv2dRows, y);
  n.in[0] = input.id;
  n.in[1] = w.id;
  n.in[2] = b.id;
  n.saved = col;
  n.geom = geom;
  return y;
}

Var Tape::softmax_xent(Var logits, int valid_cols, const int* targets, const float* weights,
                       float norm) {
  return softmax_xent_rows(logits, valid_cols, targets, nullptr, weights, norm);
}

Var Tape::softmax_xent_soft(Var logits, int valid_cols, const float* target_dist, const float* weights,
                            float norm) {
  return softmax_xent_rows(logits, valid_cols, nullptr, target_dist, weights, norm);
}

Var Tape::softmax_xent_rows(Var logits, int valid_cols, const int* targets, const float* target_dist,
                            const float* weights, float norm) {
  const TensorRef L = ref(logits);
  assert(valid_cols >= 1 && valid_cols <= L.cols);
  assert((targets != nullptr) != (target_dist != nullptr));
  Var y = make(1, 1, L.g != nullptr);
  float* prob = arena_.alloc(std::size_t(L.rows) * valid_cols);
  double loss = 0.0;
  for (int r = 0; r < L.rows; ++r) {
    const float* l = L.row(r);
    float* p = prob + std::size_t(r) * valid_cols;
    float mx = l[0];
    for (int c = 1; c < valid_cols; ++c) mx = std::max(mx, l[c]);
    double sum = 0.0;
    for (int c = 0; c < valid_cols; ++c) {
      p[c] = std::exp(l[c] - mx);
      sum += p[c];
    }
    const float inv = float(1.0 / sum);
    for (int c = 0; c < valid_cols; ++c) p[c] *= inv;
    const float wr = weights ? weights[r] : 1.f;
    if (wr == 0.f) continue;
    const double lse = std::log(sum) + mx;
    if (targets) {
      loss += double(wr) * (lse - l[targets[r]]);
    } else {
      const float* q = target_dist + std::size_t(r) * valid_cols;
      double row = 0.0;
      for (int c = 0; c < valid_cols; ++c)
        if (q[c] != 0.f) row += double(q[c]) * (lse - l[c]);
      loss += double(wr) * row;
    }
  }
  ref(y).v[0] = float(loss / norm);
  Node& n = record(Op::SoftmaxXent, y);
  n.in[0] = logits.id;
  n.i0 = valid_cols;
  n.f0 = norm;
  n.ip = targets;
  n.fp0 = weights;
  n.fp1 = target_dist;
  n.saved = prob;
  return y;
}

Var Tape::log_softmax(Var logits) {
  const TensorRef L = ref(logits);
  Var y = make(L.rows, L.cols, L.g != nullptr);
  const TensorRef Y = ref(y);
  for (int r = 0; r < L.rows; ++r) {
    const float* l = L.row(r);
    float mx = l[0];
    for (int c = 1; c < L.cols; ++c) mx = std::max(mx, l[c]);
    double sum = 0.0;
    for (int c = 0; c < L.cols; ++c) sum += std::exp(double(l[c] - mx));
    const float lse = float(std::log(sum)) + mx;
    for (int c = 0; c < L.cols; ++c) Y.row(r)[c] = l[c] - lse;
  }
  record(Op::LogSoftmax, y).in[0] = logits.id;
  return y;
}

Var Tape::entropy(Var logits) {
  const TensorRef L = ref(logits);
  Var y = make(L.rows, 1, L.g != nullptr);
  // saved log-probabilities
  float* lp = arena_.alloc(std::size_t(L.rows) * L.cols);
  for (int r = 0; r < L.rows; ++r) {
    const float* l = L.row(r);
    float* o = lp + std::size_t(r) * L.cols;
    float mx = l[0];
    for (int c = 1; c < L.cols; ++c) mx = std::max(mx, l[c]);
    double sum = 0.0;
    for (int c = 0; c < L.cols; ++c) sum += std::exp(double(l[c] - mx));
    const float lse = float(std::log(sum)) + mx;
    double h = 0.0;
    for (int c = 0; c < L.cols; ++c) {
      o[c] = l[c] - lse;
      h -= std::exp(double(o[c])) * o[c];
    }
    ref(y).v[std::size_t(r) * ref(y).ld] = float(h);
  }
  Node& n = record(Op::Entropy, y);
  n.in[0] = logits.id;
  n.saved = lp;
  return y;
}

Var Tape::gather_cols(Var x, const int* cols) {
  const TensorRef X = ref(x);
  Var y = make(X.rows, 1, X.g != nullptr);
  for (int r = 0; r < X.rows; ++r) ref(y).v[r] = X.row(r)[cols[r]];
  Node& n = record(Op::Gather, y);
  n.in[0] = x.id;
  n.ip = cols;
  return y;
}

Var Tape::bce_logits(Var logits, const float* targets, const float* weights, float norm) {
  const TensorRef L = ref(logits);
  assert(L.cols == 1);
  Var y = make(1, 1, L.g != nullptr);
  float* prob = arena_.alloc(std::size_t(L.rows));  // sigmoid(l), for backward
  double loss = 0.0;
  for (int r = 0; r < L.rows; ++r) {
    const float l = L.row(r)[0];
    prob[r] = 1.f / (1.f + std::exp(-l));
    // softplus(l) - t l = max(l, 0) - t l + log(1 + exp(-|l|))
    const double term = double(std::max(l, 0.f)) - double(targets[r]) * l + std::log1p(std::exp(-double(std::fabs(l))));
    loss += (weights ? double(weights[r]) : 1.0) * term;
  }
  ref(y).v[0] = float(loss / norm);
  Node& n = record(Op::BceLogits, y);
  n.in[0] = logits.id;
  n.f0 = norm;
  n.fp0 = targets;
  n.fp1 = weights;
  n.saved = prob;
  return y;
}

Var Tape::ppo_clip(Var logp, const float* old_logp, const float* adv, float clip_eps) {
  const TensorRef P = ref(logp);
  assert(P.cols == 1);
  Var y = make(1, 1, P.g != nullptr);
  double s = 0.0;
  for (int r = 0; r < P.rows; ++r) {
    const float ratio = std::exp(P.row(r)[0] - old_logp[r]);
    const float clipped = std::min(std::max(ratio, 1.f - clip_eps), 1.f + clip_eps);
    s += std::min(ratio * adv[r], clipped * adv[r]);
  }
  ref(y).v[0] = float(-s / P.rows);
  Node& n = record(Op::PpoClip, y);
  n.in[0] = logp.id;
  n.fp0 = old_logp;
  n.fp1 = adv;
  n.f0 = clip_eps;
  return y;
}

Var Tape::value_loss(Var v, const float* returns) {
  const TensorRef P = ref(v);
  assert(P.cols == 1);
  Var y = make(1, 1, P.g != nullptr);
  double s = 0.0;
  for (int r = 0; r < P.rows; ++r) {
    const double d = double(P.row(r)[0]) - returns[r];
    s += d * d;
  }
  ref(y).v[0] = float(0.5 * s / P.rows);
  Node& n = record(Op::ValueLoss, y);
  n.in[0] = v.id;
  n.fp0 = returns;
  return y;
}

Var Tape::sum_all(Var x) {
  const TensorRef X = ref(x);
  Var y = make(1, 1, X.g != nullptr);
  ref(y).v[0] = V(X).sum();
  Node& n = record(Op::SumAll, y);
  n.in[0] = x.id;
  n.f0 = 1.f;
  return y;
}

Var Tape::mean_all(Var x) {
  const TensorRef X = ref(x);
  Var y = make(1, 1, X.g != nullptr);
  const float s = 1.f / float(std::max(1, X.rows * X.cols));
  ref(y).v[0] = V(X).sum() * s;
  Node& n = record(Op::SumAll, y);
  n.in[0] = x.id;
  n.f0 = s;
  return y;
}

// ---- backward -------------------------------------------------------------------------------

void Tape::backward(Var loss) {
  const TensorRef L = ref(loss);
  assert(L.rows == 1 && L.cols == 1);
  if (!L.g) return;
  L.g[0] += 1.f;
  for (std::size_t k = nodes_.size(); k-- > 0;) {
    const Node& n = nodes_[k];
    if (ref(Var{n.out}).g) backward_node(n);
  }
}

void Tape::backward_node(const Node& n) {
  const TensorRef Y = ref(Var{n.out});
  auto in = [&](int i) { return tensors_[std::size_t(n.in[i])]; };
  switch (n.op) {
    case Op::Leaf:
    case Op::View:
      break;
    case Op::Linear: {
      const TensorRef X = in(0), W = in(1);
      if (gemm_) {
        if (X.g) product(X.g, X.ld, Y.g, Y.ld, false, W.v, W.ld, false, X.rows, X.cols, W.rows, true);
        if (W.g) product(W.g, W.ld, Y.g, Y.ld, true, X.v, X.ld, false, W.rows, W.cols, X.rows, true);
      } else {
        if (X.g) G(X).noalias() += G(Y) * V(W);
        if (W.g) G(W).noalias() += G(Y).transpose() * V(X);
      }
      if (n.in[2] >= 0 && in(2).g) G(in(2)).row(0) += G(Y).colwise().sum();
      break;
    }
    case Op::Matmul: {
      const TensorRef A = in(0), B = in(1);
      if (gemm_) {
        if (A.g) product(A.g, A.ld, Y.g, Y.ld, false, B.v, B.ld, true, A.rows, A.cols, B.cols, true);
        if (B.g) product(B.g, B.ld, A.v, A.ld, true, Y.g, Y.ld, false, B.rows, B.cols, A.rows, true);
      } else {
        if (A.g) G(A).noalias() += G(Y) * V(B).transpose();
        if (B.g) G(B).noalias() += V(A).transpose() * G(Y);
      }
      break;
    }
    case Op::Add:
      if (in(0).g) G(in(0)) += G(Y);
      if (in(1).g) G(in(1)) += G(Y);
      break;
    case Op::Mul:
      if (in(0).g) G(in(0)) += G(Y).cwiseProduct(V(in(1)));
      if (in(1).g) G(in(1)) += G(Y).cwiseProduct(V(in(0)));
      break;
    case Op::AddBias:
      if (in(0).g) G(in(0)) += G(Y);
      if (in(1).g) G(in(1)).row(0) += G(Y).colwise().sum();
      break;
    case Op::Scale:
      if (in(0).g) G(in(0)) += G(Y) * n.f0;
      break;
    case Op::Concat: {
      const TensorRef A = in(0), B = in(1);
      if (A.g) G(A) += G(Y).leftCols(A.cols);
      if (B.g) G(B) += G(Y).rightCols(B.cols);
      break;
    }
    case Op::Relu: {
      const TensorRef X = in(0);
      if (X.g) G(X).array() += (V(X).array() > 0.f).select(G(Y).array(), 0.f);
      break;
    }
    case Op::Sigmoid: {
      const TensorRef X = in(0);
      if (X.g) G(X).array() += G(Y).array() * V(Y).array() * (1.f - V(Y).array());
      break;
    }
    case Op::Tanh: {
      const TensorRef X = in(0);
      if (X.g) G(X).array() += G(Y).array() * (1.f - V(Y).array().square());
      break;
    }
    case Op::GatedPair: {
      const TensorRef S1 = in(0), D1 = in(1), S2 = in(2), D2 = in(3);
      const bool pairs = n.in[4] >= 0;
      const TensorRef P1 = pairs ? in(4) : TensorRef{}, P2 = pairs ? in(5) : TensorRef{};
      const int nn = S1.rows, m = S1.cols;
      for (int j = 0; j < nn; ++j)
        for (int i = 0; i < nn; ++i) {
          const int row = j * nn + i;
          const float* gy = Y.grow(row);
          const float* gs = n.saved + (std::size_t(j) * nn + i) * m;
          const float* a1 = S1.row(i);
          const float* b1 = D1.row(j);
          const float* q1 = pairs ? P1.row(row) : nullptr;
          for (int c = 0; c < m; ++c) {
            const float lin = a1[c] + b1[c] + (q1 ? q1[c] : 0.f);
            const float d_lin = gy[c] * gs[c];
            const float d_pre = gy[c] * lin * gs[c] * (1.f - gs[c]);
            if (S1.g) S1.grow(i)[c] += d_lin;
            if (D1.g) D1.grow(j)[c] += d_lin;
            if (S2.g) S2.grow(i)[c] += d_pre;
            if (D2.g) D2.grow(j)[c] += d_pre;
            if (P1.g) P1.grow(row)[c] += d_lin;
            if (P2.g) P2.grow(row)[c] += d_pre;
          }
        }
      break;
    }
    case Op::Gru: {
      const TensorRef X = in(0), H0 = in(1), Wih = in(2), Whh = in(3), Bih = in(4), Bhh = in(5);
      const int steps = n.i0, batch = H0.rows, hs = Whh.cols;
      float* dgi = arena_.alloc(std::size_t(steps) * batch * 3 * hs);
      float* dgh = arena_.alloc(std::size_t(steps) * batch * 3 * hs);
      float* dh = arena_.alloc_zero(std::size_t(batch) * hs);
      float* dhp = arena_.alloc(std::size_t(batch) * hs);
      SMap DH = raw(dh, batch, hs), DHP = raw(dhp, batch, hs);
      for (int t = steps - 1; t >= 0; --t) {
        const float* hp_base = t == 0 ? H0.v : Y.row((t - 1) * batch);
        const int hp_ld = t == 0 ? H0.ld : Y.ld;
        for (int b = 0; b < batch; ++b) {
          float* dhb = dh + std::size_t(b) * hs;
          const float* gy = Y.grow(t * batch + b);
          const float* sv = n.saved + (std::size_t(t) * batch + b) * 4 * hs;
          const float* hp = hp_base + std::ptrdiff_t(b) * hp_ld;
          float* gi = dgi + (std::size_t(t) * batch + b) * 3 * hs;
          float* gh = dgh + (std::size_t(t) * batch + b) * 3 * hs;
          float* dp = dhp + std::size_t(b) * hs;
          for (int c = 0; c < hs; ++c) {
            const float d = dhb[c] + gy[c];
            const float r = sv[c], z = sv[hs + c], nv = sv[2 * hs + c], hn = sv[3 * hs + c];
            const float dn = d * (1.f - z) * (1.f - nv * nv);
            const float dz = d * (hp[c] - nv) * z * (1.f - z);
            const float dr = dn * hn * r * (1.f - r);
            gi[c] = dr;
            gi[hs + c] = dz;
            gi[2 * hs + c] = dn;
            gh[c] = dr;
            gh[hs + c] = dz;
            gh[2 * hs + c] = dn * r;
            dp[c] = d * z;
          }
        }
        SMap DGH_t = raw(dgh + std::size_t(t) * batch * 3 * hs, batch, 3 * hs);
        if (gemm_) product(dhp, hs, dgh + std::size_t(t) * batch * 3 * hs, 3 * hs, false, Whh.v, Whh.ld, false,
                           batch, hs, 3 * hs, true);
        else DHP.noalias() += DGH_t * V(Whh);
        DH = DHP;
      }
      if (H0.g) G(H0) += DH;
      SMap DGI = raw(dgi, steps * batch, 3 * hs), DGH = raw(dgh, steps * batch, 3 * hs);
      const int rows = steps * batch;
      if (gemm_) {
        if (X.g) product(X.g, X.ld, dgi, 3 * hs, false, Wih.v, Wih.ld, false, rows, X.cols, 3 * hs, true);
        if (Wih.g) product(Wih.g, Wih.ld, dgi, 3 * hs, true, X.v, X.ld, false, 3 * hs, X.cols, rows, true);
      } else {
        if (X.g) G(X).noalias() += DGI * V(Wih);
        if (Wih.g) G(Wih).noalias() += DGI.transpose() * V(X);
      }
      if (Bih.g) G(Bih).row(0) += DGI.colwise().sum();
      if (Bhh.g) G(Bhh).row(0) += DGH.colwise().sum();
      if (Whh.g && gemm_) {
        product(Whh.g, Whh.ld, dgh, 3 * hs, true, H0.v, H0.ld, false, 3 * hs, hs, batch, true);
        if (steps > 1)
          product(Whh.g, Whh.ld, dgh + std::size_t(batch) * 3 * hs, 3 * hs, true, Y.v, Y.ld, false, 3 * hs, hs,
                  (steps - 1) * batch, true);
      } else if (Whh.g) {
        G(Whh).noalias() += DGH.topRows(batch).transpose() * V(H0);
        if (steps > 1) {
          SMap YP(Y.v, (steps - 1) * batch, hs, Eigen::OuterStride<>(Y.ld));
          G(Whh).noalias() += DGH.bottomRows((steps - 1) * batch).transpose() * YP;
        }
      }
      break;
    }
    case Op::SumSteps: {
      const TensorRef X = in(0);
      if (!X.g) break;
      const int batch = Y.rows;
      for (int t = 0; t < n.i0; ++t) G(X).middleRows(t * batch, batch) += G(Y) * n.f0;
      break;
    }
    case Op::Conv2d: {
      const TensorRef I = in(0), W = in(1);
      const Conv2dGeom& gm = n.geom;
      const int k = gm.kernel, oh = gm.out_h(), ow = gm.out_w(), ckk = gm.in_c * k * k;
      if (W.g) G(W).noalias() += G(Y) * raw(n.saved, ckk, oh * ow).transpose();
      if (n.in[2] >= 0 && in(2).g) G(in(2)).row(0) += G(Y).rowwise().sum().transpose();
      if (I.g) {
        float* dcol = arena_.alloc(std::size_t(ckk) * oh * ow);
        raw(dcol, ckk, oh * ow).noalias() = V(W).transpose() * G(Y);
        for (int c = 0; c < gm.in_c; ++c)
          for (int ky = 0; ky < k; ++ky)
            for (int kx = 0; kx < k; ++kx) {
              const float* src = dcol + (std::size_t(c) * k * k + ky * k + kx) * oh * ow;
              float* dst = I.grow(c);
              for (int oy = 0; oy < oh; ++oy)
                for (int ox = 0; ox < ow; ++ox)
                  dst[(oy * gm.stride + ky) * gm.in_w + ox * gm.stride + kx] += src[oy * ow + ox];
            }
      }
      break;
    }
    case Op::Conv2dRows: {
      const TensorRef I = in(0), W = in(1);
      const Conv2dGeom& gm = n.geom;
      const int k = gm.kernel, oh = gm.out_h(), ow = gm.out_w(), ohw = oh * ow, ckk = gm.in_c * k * k;
      const int N = I.rows, hw = gm.in_h * gm.in_w;
      const std::size_t cols = std::size_t(N) * ohw;
      // dY rows back to the product's layout [out_c x N*ohw]
      float* dtmp = arena_.alloc(std::size_t(gm.out_c) * cols);
      for (int r = 0; r < N; ++r)
        for (int c = 0; c < gm.out_c; ++c)
          std::memcpy(dtmp + std::size_t(c) * cols + std::size_t(r) * ohw, Y.grow(r) + std::size_t(c) * ohw,
                      sizeof(float) * ohw);
      if (W.g) {
        if (gemm_) product(W.g, W.ld, dtmp, int(cols), false, n.saved, int(cols), true, gm.out_c, ckk, int(cols), true);
        else G(W).noalias() += raw(dtmp, gm.out_c, int(cols)) * raw(n.saved, ckk, int(cols)).transpose();
      }
      if (n.in[2] >= 0 && in(2).g) G(in(2)).row(0) += raw(dtmp, gm.out_c, int(cols)).rowwise().sum().transpose();
      if (I.g) {
        float* dcol = arena_.alloc(std::size_t(ckk) * cols);
        if (gemm_) product(dcol, int(cols), W.v, W.ld, true, dtmp, int(cols), false, ckk, int(cols), gm.out_c, false);
        else raw(dcol, ckk, int(cols)).noalias() = V(W).transpose() * raw(dtmp, gm.out_c, int(cols));
        for (int r = 0; r < N; ++r)
          for (int c = 0; c < gm.in_c; ++c)
            for (int ky = 0; ky < k; ++ky)
              for (int kx = 0; kx < k; ++kx) {
                const float* src = dcol + (std::size_t(c) * k * k + ky * k + kx) * cols + std::size_t(r) * ohw;
                float* dst = I.grow(r) + std::size_t(c) * hw;
                for (int oy = 0; oy < oh; ++oy)
                  for (int ox = 0; ox < ow; ++ox)
                    dst[(oy * gm.stride + ky) * gm.in_w + ox * gm.stride + kx] += src[oy * ow + ox];
              }
      }
      break;
    }
    case Op::SoftmaxXent: {
      const TensorRef L = in(0);
      const float gy = Y.g[0] / n.f0;
      const int vc = n.i0;
      for (int r = 0; r < L.rows; ++r) {
        const float wr = n.fp0 ? n.fp0[r] : 1.f;
        if (wr == 0.f) continue;
        const float* p = n.saved + std::size_t(r) * vc;
        float* g = L.grow(r);
        if (n.ip) {
          for (int c = 0; c < vc; ++c) g[c] += gy * wr * p[c];
          g[n.ip[r]] -= gy * wr;
        } else {
          // d/dl_c of sum_k q_k (lse - l_k) = (sum_k q_k) p_c - q_c
          const float* q = n.fp1 + std::size_t(r) * vc;
          double mass = 0.0;
          for (int c = 0; c < vc; ++c) mass += q[c];
          for (int c = 0; c < vc; ++c) g[c] += gy * wr * (float(mass) * p[c] - q[c]);
        }
      }
      break;
    }
    case Op::LogSoftmax: {
      const TensorRef L = in(0);
      for (int r = 0; r < L.rows; ++r) {
        const float* gy = Y.grow(r);
        const float* ly = Y.row(r);
        double s = 0.0;
        for (int c = 0; c < L.cols; ++c) s += gy[c];
        float* g = L.grow(r);
        for (int c = 0; c < L.cols; ++c) g[c] += gy[c] - std::exp(ly[c]) * float(s);
      }
      break;
    }
    case Op::Entropy: {
      // dH/dl_c = -p_c (log p_c + H)
      const TensorRef L = in(0);
      for (int r = 0; r < L.rows; ++r) {
        const float gy = Y.grow(r)[0];
        const float h = Y.row(r)[0];
        const float* lp = n.saved + std::size_t(r) * L.cols;
        float* g = L.grow(r);
        for (int c = 0; c < L.cols; ++c) g[c] += -gy * std::exp(lp[c]) * (lp[c] + h);
      }
      break;
    }
    case Op::Gather: {
      const TensorRef X = in(0);
      for (int r = 0; r < X.rows; ++r) X.grow(r)[n.ip[r]] += Y.grow(r)[0];
      break;
    }
    case Op::StackRows: {
      for (int k = 0, r = 0; k < n.i1; ++k) {
        const TensorRef X = tensors_[std::size_t(ints_[std::size_t(n.i0 + k)])];
        if (X.g) G(X) += G(Y).middleRows(r, X.rows);
        r += X.rows;
      }
      break;
    }
    case Op::GatherRows: {
      const TensorRef X = in(0);
      for (int r = 0; r < n.i1; ++r) {
        float* g = X.grow(ints_[std::size_t(n.i0 + r)]);
        const float* gy = Y.grow(r);
        for (int c = 0; c < X.cols; ++c) g[c] += gy[c];
      }
      break;
    }
    case Op::BceLogits: {
      const TensorRef L = in(0);
      const float gy = Y.g[0] / n.f0;
      for (int r = 0; r < L.rows; ++r) {
        const float w = n.fp1 ? n.fp1[r] : 1.f;
        L.grow(r)[0] += gy * w * (n.saved[r] - n.fp0[r]);
      }
      break;
    }
    case Op::PpoClip: {
      const TensorRef P = in(0);
      const float gy = Y.g[0] / float(P.rows);
      for (int r = 0; r < P.rows; ++r) {
        const float ratio = std::exp(P.row(r)[0] - n.fp0[r]);
        const float a = n.fp1[r];
        // the unclipped term is active unless the clip bounds it from the pessimistic side
        const bool clipped = (a >= 0.f && ratio > 1.f + n.f0) || (a < 0.f && ratio < 1.f - n.f0);
        if (!clipped) P.grow(r)[0] += -gy * a * ratio;
      }
      break;
    }
    case Op::ValueLoss: {
      const TensorRef P = in(0);
      const float gy = Y.g[0] / float(P.rows);
      for (int r = 0; r < P.rows; ++r) P.grow(r)[0] += gy * (P.row(r)[0] - n.fp0[r]);
      break;
    }
    case Op::SumAll: {
      const TensorRef X = in(0);
      if (X.g) G(X).array() += Y.g[0] * n.f0;
      break;
    }
  }
}

}  // namespace tp::train
