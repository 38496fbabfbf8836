// Float kernels: activations, softmax, the gated pair message of eq. (1), GRU, conv2d.
// Element-wise work goes through Eigen arrays so that it is vectorised (Eigen's float logistic
// and tanh are rational approximations within a few ulps).
#include "topoplan/nn/kernels.h"

#include "nn/gru_avx512.h"

#include <algorithm>
#include <cstring>

namespace tp {

namespace {

using Arr = Eigen::Map<Eigen::ArrayXf>;
using ConstArr = Eigen::Map<const Eigen::ArrayXf>;

// Releases the arena to its mark when a kernel returns.
class ArenaScope {
 public:
  explicit ArenaScope(Arena& arena) : arena_(arena), mark_(arena.used()) {}
  ~ArenaScope() { arena_.release_to(mark_); }

 private:
  Arena& arena_;
  std::size_t mark_;
};

}  // namespace

void relu_inplace(float* x, int64_t n) {
  if (n <= 0) return;
  Arr a(x, n);
  a = a.max(0.0f);
}

void sigmoid_inplace(float* x, int64_t n) {
  if (n <= 0) return;
  Arr a(x, n);
  a = a.logistic();
}

void tanh_inplace(float* x, int64_t n) {
  if (n <= 0) return;
  Arr a(x, n);
  a = a.tanh();
}

void softmax_rows(MutMatView x, int valid_cols) {
  const int valid = std::max(0, std::min(valid_cols, x.cols));
  for (int r = 0; r < x.rows; ++r) {
    float* row = x.row(r);
    if (valid > 0) {
      Arr a(row, valid);
      const float peak = a.maxCoeff();
      a = (a - peak).exp();
      a *= 1.0f / a.sum();
    }
    if (valid < x.cols) std::memset(row + valid, 0, sizeof(float) * std::size_t(x.cols - valid));
  }
}

void gated_pair_messages(MatView src1, MatView dst1, MatView src2, MatView dst2, MutMatView out,
                         const float* pair1, const float* pair2) {
  const int rows_i = src1.rows, rows_j = dst1.rows, m = src1.cols;
  for (int j = 0; j < rows_j; ++j) {
    ConstArr d1(dst1.row(j), m), d2(dst2.row(j), m);
    for (int i = 0; i < rows_i; ++i) {
      ConstArr s1(src1.row(i), m), s2(src2.row(i), m);
      const std::size_t row = std::size_t(j) * rows_i + i;
      Arr o(out.row(int(row)), m);
      // eq. (1): W1[n_i, n_j] * sigma(W2[n_i, n_j]) with W[n_i, n_j] = Wa n_i + Wb n_j
      if (pair1 == nullptr) {
        o = (s1 + d1) * (s2 + d2).logistic();
      } else {
        o = (s1 + d1 + ConstArr(pair1 + row * m, m)) * (s2 + d2 + ConstArr(pair2 + row * m, m)).logistic();
      }
    }
  }
}

// GCC 12 reports the chunk buffers as maybe-uninitialised in Eigen's tail loops; they are
// always written before they are read
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
void gru_gates(const float* gi, const float* gh, const float* h_prev, float* h_out, int batch,
               int hidden) {
  // chunks with stack temporaries: each transcendental evaluated once, nothing allocated
  constexpr int kChunk = 64;
  alignas(64) float rb[kChunk], zb[kChunk], nb[kChunk];
  const int H = hidden;
  for (int b = 0; b < batch; ++b) {
    const float* xi = gi + std::size_t(b) * 3 * H;
    const float* hh = gh + std::size_t(b) * 3 * H;
    const float* hp = h_prev + std::size_t(b) * H;
    float* ho = h_out + std::size_t(b) * H;
    for (int c = 0; c < H; c += kChunk) {
      const int len = std::min(kChunk, H - c);
      // PyTorch: r, z gates; the reset gate scales W_hn h + b_hn; h' = (1 - z) n + z h
      Arr r(rb, len), z(zb, len), n(nb, len);
      r = (ConstArr(xi + c, len) + ConstArr(hh + c, len)).logistic();
      z = (ConstArr(xi + H + c, len) + ConstArr(hh + H + c, len)).logistic();
      n = (ConstArr(xi + 2 * H + c, len) + r * ConstArr(hh + 2 * H + c, len)).tanh();
      Arr(ho + c, len) = n + z * (ConstArr(hp + c, len) - n);
    }
  }
}

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

std::size_t gru_sequence_scratch_floats(int hidden, int steps, int batch, int proj_chunk) {
  const int projected = proj_chunk > 0 ? std::min(proj_chunk, steps) : steps;
  // gi for the projected steps + gh for one step, each rounded to the arena alignment
  const std::size_t align = Arena::kAlignment / sizeof(float);
  auto round = [&](std::size_t n) { return (n + align - 1) / align * align; };
  return round(std::size_t(3) * hidden * projected * batch) + round(std::size_t(3) * hidden * batch) +
         round(detail::gru_step_partial_floats(batch));
}

void gru_layer_sequence(GemmContext& context, const GruLayerWeights& w, MatView x, int steps,
                        int batch, MutMatView h, MutMatView y, Arena& arena, int proj_chunk) {
  const int H = w.hidden(), in = w.input();
  if (steps <= 0 || batch <= 0) return;
  ArenaScope scope(arena);
  const int chunk = proj_chunk > 0 ? std::min(proj_chunk, steps) : steps;
  float* gi = arena.floats(std::size_t(3) * H * chunk * batch);
  float* gh = arena.floats(std::size_t(3) * H * batch);
  float* partial = arena.floats(detail::gru_step_partial_floats(batch));
  if (gi == nullptr || gh == nullptr || partial == nullptr) return;

  GemmArgs proj;  // gi = x W_ih^T + b_ih for `chunk` steps at a time
  proj.n = 3 * H;
  proj.k = in;
  proj.lda = x.cols;
  proj.b = w.weight_ih.data;
  proj.ldb = in;
  proj.c = gi;
  proj.ldc = 3 * H;
  proj.bias = w.bias_ih;

  GemmArgs rec;  // gh = h W_hh^T + b_hh
  rec.m = batch;
  rec.n = 3 * H;
  rec.k = H;
  rec.b = w.weight_hh.data;
  rec.ldb = H;
  rec.c = gh;
  rec.ldc = 3 * H;
  rec.bias = w.bias_hh;

  // the fused AVX-512 step of the host backend (product with W_hh and gates in one pass), with
  // bf16 products where the context asks for them and the CPU has them
  const uint16_t* packed16 = context.packed_gru_bf16(w.weight_ih.data, w.weight_hh.data, H, in);
  const float* packed = packed16 == nullptr ? context.packed_gru_hidden(w.weight_hh.data, H) : nullptr;
  const float* packed_in = packed != nullptr ? context.packed_gru_input(w.weight_ih.data, H, in) : nullptr;
  const float* h_prev = h.data;
  if (packed_in != nullptr || packed16 != nullptr) {
    // the whole step fused, input product included: no projection pass. An output that
    // overwrites the input goes through gh first (the kernel reads x_s for every unit block).
    const bool alias = y.data != nullptr && y.data == x.data;
    for (int s = 0; s < steps; ++s) {
      float* h_out = alias ? gh : y.data != nullptr ? y.row(s * batch) : (h_prev == h.data ? gh : h.data);
      if (packed16 != nullptr) {
        detail::gru_layer_step_bf16_avx512(packed16, w.bias_ih, packed16 + detail::gru_packed_bf16_values(H, in),
                                           w.bias_hh, x.row(s * batch), x.cols, h_prev, h_out, partial, batch, H, in);
      } else {
        detail::gru_layer_step_avx512(packed_in, w.bias_ih, packed, w.bias_hh, x.row(s * batch), x.cols, h_prev,
                                      h_out, partial, batch, H, in);
      }
      if (alias) {
        std::memcpy(y.row(s * batch), h_out, sizeof(float) * std::size_t(batch) * H);
        h_prev = y.row(s * batch);
      } else {
        h_prev = h_out;
      }
    }
    if (h_prev != h.data) std::memcpy(h.data, h_prev, sizeof(float) * std::size_t(batch) * H);
    return;
  }
  for (int s = 0; s < steps; ++s) {
    const int slot = s % chunk;
    if (slot == 0) {
      const int count = std::min(chunk, steps - s);
      proj.m = count * batch;
      proj.a = x.row(s * batch);
      context.run(proj);
    }
    const float* gi_step = gi + std::size_t(slot) * batch * 3 * H;
    if (packed != nullptr) {
      // the fused kernel must not write its input: without y, alternate between h and gh
      float* h_out = y.data != nullptr ? y.row(s * batch) : (h_prev == h.data ? gh : h.data);
      detail::gru_step_avx512(packed, w.bias_hh, gi_step, h_prev, h_out, partial, batch, H);
      h_prev = h_out;
      continue;
    }
    rec.a = h_prev;
    rec.lda = H;
    context.run(rec);
    float* h_out = y.data != nullptr ? y.row(s * batch) : h.data;
    gru_gates(gi_step, gh, h_prev, h_out, batch, H);
    h_prev = h_out;
  }
  if (h_prev != h.data) std::memcpy(h.data, h_prev, sizeof(float) * std::size_t(batch) * H);
}

void gru_layer_sequence(GemmBackend backend, const GruLayerWeights& w, MatView x, int steps,
                        int batch, MutMatView h, MutMatView y, Arena& arena) {
  GemmContext context(backend);
  gru_layer_sequence(context, w, x, steps, batch, h, y, arena, 0);
}

void gru_cell(GemmContext& context, const GruLayerWeights& w, MatView x, MutMatView h, Arena& arena) {
  gru_layer_sequence(context, w, x, 1, x.rows, h, MutMatView{}, arena, 0);
}

void gru_cell(GemmBackend backend, const GruLayerWeights& w, MatView x, MutMatView h, Arena& arena) {
  GemmContext context(backend);
  gru_cell(context, w, x, h, arena);
}

std::size_t conv2d_scratch_floats(const Conv2dShape& s) {
  return std::size_t(s.in_c) * s.kernel * s.kernel * s.out_h() * s.out_w();
}

void conv2d(GemmContext& context, const Conv2dShape& s, const float* input, const float* weight,
            const float* bias, float* output, Arena& arena) {
  const int oh = s.out_h(), ow = s.out_w(), kk = s.kernel;
  if (oh <= 0 || ow <= 0 || s.out_c <= 0 || s.in_c <= 0) return;
  ArenaScope scope(arena);
  const int depth = s.in_c * kk * kk, pixels = oh * ow;
  float* col = arena.floats(std::size_t(depth) * pixels);
  if (col == nullptr) return;
  // im2col: row (c, ky, kx), column (oy, ox), matching PyTorch's weight [out, in, kh, kw]
  for (int c = 0; c < s.in_c; ++c) {
    const float* plane = input + std::size_t(c) * s.in_h * s.in_w;
    for (int ky = 0; ky < kk; ++ky) {
      for (int kx = 0; kx < kk; ++kx) {
        float* dst = col + std::size_t((c * kk + ky) * kk + kx) * pixels;
        for (int oy = 0; oy < oh; ++oy) {
          const float* src = plane + std::size_t(oy * s.stride + ky) * s.in_w + kx;
          if (s.stride == 1) {
            std::memcpy(dst + oy * ow, src, sizeof(float) * ow);
          } else {
            for (int ox = 0; ox < ow; ++ox) dst[oy * ow + ox] = src[ox * s.stride];
          }
        }
      }
    }
  }
  GemmArgs g;
  g.m = s.out_c;
  g.n = pixels;
  g.k = depth;
  g.a = weight;
  g.lda = depth;
  g.b = col;
  g.ldb = pixels;
  g.trans_b = false;
  g.c = output;
  g.ldc = pixels;
  context.run(g);
  if (bias != nullptr) {
    for (int o = 0; o < s.out_c; ++o) {
      Arr(output + std::size_t(o) * pixels, pixels) += bias[o];
    }
  }
}

void conv2d(GemmBackend backend, const Conv2dShape& shape, const float* input, const float* weight,
            const float* bias, float* output, Arena& arena) {
  GemmContext context(backend);
  conv2d(context, shape, input, weight, bias, output, arena);
}

}  // namespace tp
