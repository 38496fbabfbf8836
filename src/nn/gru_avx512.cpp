// The fused GRU recurrence step for AVX-512 hosts (see gru_avx512.h). Compiled for the build's
// baseline; only the functions marked TP_AVX512 use AVX-512, and they run only after the CPU
// check. No Eigen here: Eigen's templates compiled for another ISA would clash with the rest.
#include "nn/gru_avx512.h"

// GCC 12 flags the _mm512_undefined_ps() inside its own intrinsics as maybe-uninitialised
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <cstring>

#include "topoplan/nn/gemm.h"

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define TP_HAVE_AVX512_KERNEL 1
#define TP_AVX512 __attribute__((target("avx512f,avx512dq,fma")))
#define TP_AVX512BF16 __attribute__((target("avx512f,avx512dq,avx512bw,avx512vl,avx512bf16,fma")))
#endif

namespace tp::detail {

void gru_pack_hidden(const float* w_hh, int H, float* packed) {
  for (int q = 0; q < H / 16; ++q) {
    for (int k = 0; k < H; ++k) {
      float* dst = packed + (std::size_t(q) * H + k) * 48;
      for (int g = 0; g < 3; ++g) {
        for (int u = 0; u < 16; ++u) dst[g * 16 + u] = w_hh[(std::size_t(g) * H + q * 16 + u) * H + k];
      }
    }
  }
}

void gru_pack_input(const float* w_ih, int H, int in, float* packed) {
  for (int q = 0; q < H / 16; ++q) {
    for (int k = 0; k < in; ++k) {
      float* dst = packed + (std::size_t(q) * in + k) * 48;
      for (int g = 0; g < 3; ++g) {
        for (int u = 0; u < 16; ++u) dst[g * 16 + u] = w_ih[(std::size_t(g) * H + q * 16 + u) * in + k];
      }
    }
  }
}

void gru_pack_bf16(const float* w, int H, int in, uint16_t* packed) {
  const int pairs = in / 2;
  for (int q = 0; q < H / 16; ++q) {
    for (int p = 0; p < pairs; ++p) {
      uint16_t* dst = packed + (std::size_t(q) * pairs + p) * 96;
      for (int g = 0; g < 3; ++g) {
        for (int u = 0; u < 16; ++u) {
          for (int e = 0; e < 2; ++e) {
            const float v = round_to_bf16(w[(std::size_t(g) * H + q * 16 + u) * in + 2 * p + e]);
            uint32_t bits;
            std::memcpy(&bits, &v, sizeof bits);
            dst[(g * 16 + u) * 2 + e] = uint16_t(bits >> 16);
          }
        }
      }
    }
  }
}

#if defined(TP_HAVE_AVX512_KERNEL)

bool gru_avx512_supported() {
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq");
}

namespace {

// exp with Cody-Waite range reduction and a degree-7 Taylor polynomial (|r| <= ln2 / 2)
TP_AVX512 inline __m512 exp16(__m512 x) {
  x = _mm512_min_ps(_mm512_max_ps(x, _mm512_set1_ps(-88.0f)), _mm512_set1_ps(88.0f));
  const __m512 k = _mm512_roundscale_ps(_mm512_mul_ps(x, _mm512_set1_ps(1.44269504088896341f)),
                                        _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m512 r = _mm512_fnmadd_ps(k, _mm512_set1_ps(0.693359375f), x);
  r = _mm512_fnmadd_ps(k, _mm512_set1_ps(-2.12194440e-4f), r);
  __m512 p = _mm512_set1_ps(1.0f / 5040.0f);
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 720.0f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 120.0f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 24.0f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 6.0f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(0.5f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f));
  return _mm512_scalef_ps(p, k);
}

// 1 / d with one Newton step on the 14-bit estimate
TP_AVX512 inline __m512 reciprocal16(__m512 d) {
  const __m512 e = _mm512_rcp14_ps(d);
  return _mm512_mul_ps(e, _mm512_fnmadd_ps(d, e, _mm512_set1_ps(2.0f)));
}

TP_AVX512 inline __m512 sigmoid16(__m512 x) {
  const __m512 one = _mm512_set1_ps(1.0f);
  return reciprocal16(_mm512_add_ps(one, exp16(_mm512_sub_ps(_mm512_setzero_ps(), x))));
}

// tanh(x) = 1 - 2 / (1 + exp(2x)): absolute error ~1e-7 near 0, exact limits at +-inf
TP_AVX512 inline __m512 tanh16(__m512 x) {
  const __m512 one = _mm512_set1_ps(1.0f);
  const __m512 e = exp16(_mm512_add_ps(x, x));
  return _mm512_fnmadd_ps(_mm512_set1_ps(2.0f), reciprocal16(_mm512_add_ps(one, e)), one);
}

constexpr int kMaxRows = 6;  // 18 accumulators + 3 weight vectors + a broadcast in registers
constexpr int kDepth = 128;  // inputs per pass: a 16-unit panel slice (24 KB) stays in L1

// ROWS rows x 16 units over inputs [k0, k1): the r, z, n pre-activations in 3 * ROWS registers,
// started from the bias (k0 == 0) or the partial sums; at the end of the inputs, the gates
template <int ROWS>
TP_AVX512 void step_block(const float* panel, const float* bias_hh, const float* gi, const float* h_prev,
                          float* h_out, float* partial, int H, int u0, int k0, int k1) {
  __m512 acc[ROWS][3];
  for (int r = 0; r < ROWS; ++r) {
    for (int g = 0; g < 3; ++g) {
      acc[r][g] = k0 == 0 ? _mm512_loadu_ps(bias_hh + g * H + u0) : _mm512_loadu_ps(partial + r * 48 + g * 16);
    }
  }
  const float* w = panel + std::size_t(k0) * 48;
  for (int k = k0; k < k1; ++k, w += 48) {
    const __m512 w0 = _mm512_loadu_ps(w), w1 = _mm512_loadu_ps(w + 16), w2 = _mm512_loadu_ps(w + 32);
    for (int r = 0; r < ROWS; ++r) {
      const __m512 a = _mm512_set1_ps(h_prev[std::size_t(r) * H + k]);
      acc[r][0] = _mm512_fmadd_ps(a, w0, acc[r][0]);
      acc[r][1] = _mm512_fmadd_ps(a, w1, acc[r][1]);
      acc[r][2] = _mm512_fmadd_ps(a, w2, acc[r][2]);
    }
  }
  if (k1 < H) {
    for (int r = 0; r < ROWS; ++r)
      for (int g = 0; g < 3; ++g) _mm512_storeu_ps(partial + r * 48 + g * 16, acc[r][g]);
    return;
  }
  for (int r = 0; r < ROWS; ++r) {
    const float* x = gi + std::size_t(r) * 3 * H;
    // PyTorch: r, z gates; the reset gate scales W_hn h + b_hn; h' = n + z (h - n)
    const __m512 rg = sigmoid16(_mm512_add_ps(_mm512_loadu_ps(x + u0), acc[r][0]));
    const __m512 zg = sigmoid16(_mm512_add_ps(_mm512_loadu_ps(x + H + u0), acc[r][1]));
    const __m512 ng = tanh16(_mm512_fmadd_ps(rg, acc[r][2], _mm512_loadu_ps(x + 2 * H + u0)));
    const __m512 hp = _mm512_loadu_ps(h_prev + std::size_t(r) * H + u0);
    _mm512_storeu_ps(h_out + std::size_t(r) * H + u0, _mm512_fmadd_ps(zg, _mm512_sub_ps(hp, ng), ng));
  }
}

using BlockFn = void (*)(const float*, const float*, const float*, const float*, float*, float*, int, int, int, int);

// The whole layer step: r and z accumulate the input and the hidden products together, the
// candidate keeps W_in x and W_hn h apart (the reset gate scales the latter only). Inputs
// [0, in) come from x, [in, in + H) from h_prev; passes of kDepth inputs keep a panel slice in L1.
// Three accumulators per row: the third holds W_in x during the input part and W_hn h during
// the hidden part (W_in x waits in `partial` meanwhile), so 8 rows fit in the registers.
// partial per row: r, z, W_in x, W_hn h (16 floats each). A pass is layer_start, the products of
// its inputs (fp32: fma_rows; bf16: dpbf16_rows), layer_park where it crosses `in`, layer_end.
template <int ROWS>
TP_AVX512 inline void layer_start(__m512 (&acc)[ROWS][3], const float* bih, const float* bhh, const float* partial,
                                  int H, int in, int u0, int k0) {
  if (k0 == 0) {
    const __m512 r0 = _mm512_add_ps(_mm512_loadu_ps(bih + u0), _mm512_loadu_ps(bhh + u0));
    const __m512 z0 = _mm512_add_ps(_mm512_loadu_ps(bih + H + u0), _mm512_loadu_ps(bhh + H + u0));
    const __m512 n0 = _mm512_loadu_ps(bih + 2 * H + u0);
    for (int r = 0; r < ROWS; ++r) {
      acc[r][0] = r0;
      acc[r][1] = z0;
      acc[r][2] = n0;
    }
    return;
  }
  // the third: W_in x so far, W_hn h so far, or W_hn h starting (k0 == in) from its bias
  const __m512 hn0 = _mm512_loadu_ps(bhh + 2 * H + u0);
  for (int r = 0; r < ROWS; ++r) {
    acc[r][0] = _mm512_loadu_ps(partial + r * 64);
    acc[r][1] = _mm512_loadu_ps(partial + r * 64 + 16);
    acc[r][2] = k0 < in ? _mm512_loadu_ps(partial + r * 64 + 32) : k0 == in ? hn0 : _mm512_loadu_ps(partial + r * 64 + 48);
  }
}

// the input part is complete: park W_in x, start W_hn h from its bias
template <int ROWS>
TP_AVX512 inline void layer_park(__m512 (&acc)[ROWS][3], const float* bhh, float* partial, int H, int u0) {
  const __m512 hn0 = _mm512_loadu_ps(bhh + 2 * H + u0);
  for (int r = 0; r < ROWS; ++r) {
    _mm512_storeu_ps(partial + r * 64 + 32, acc[r][2]);
    acc[r][2] = hn0;
  }
}

// the pass's sums to `partial`, or at the end of the inputs the gates to h_out
template <int ROWS>
TP_AVX512 inline void layer_end(__m512 (&acc)[ROWS][3], const float* h_prev, float* h_out, float* partial, int H,
                                int in, int u0, int k1) {
  if (k1 < in + H) {
    const int third = k1 <= in ? 32 : 48;
    for (int r = 0; r < ROWS; ++r) {
      _mm512_storeu_ps(partial + r * 64, acc[r][0]);
      _mm512_storeu_ps(partial + r * 64 + 16, acc[r][1]);
      _mm512_storeu_ps(partial + r * 64 + third, acc[r][2]);
    }
    return;
  }
  for (int r = 0; r < ROWS; ++r) {
    const __m512 rg = sigmoid16(acc[r][0]);
    const __m512 zg = sigmoid16(acc[r][1]);
    const __m512 ng = tanh16(_mm512_fmadd_ps(rg, acc[r][2], _mm512_loadu_ps(partial + r * 64 + 32)));
    const __m512 hp = _mm512_loadu_ps(h_prev + std::size_t(r) * H + u0);
    _mm512_storeu_ps(h_out + std::size_t(r) * H + u0, _mm512_fmadd_ps(zg, _mm512_sub_ps(hp, ng), ng));
  }
}

// acc[r][g] += sum_k src[r * ld + k] * w[k * 48 + 16 g ...] over `count` inputs (the fp32 panel)
template <int ROWS>
TP_AVX512 inline void fma_rows(const float* w, const float* src, std::size_t ld, int count, __m512 (&acc)[ROWS][3]) {
  for (int k = 0; k < count; ++k, w += 48) {
    const __m512 w0 = _mm512_loadu_ps(w), w1 = _mm512_loadu_ps(w + 16), w2 = _mm512_loadu_ps(w + 32);
    for (int r = 0; r < ROWS; ++r) {
      const __m512 a = _mm512_set1_ps(src[std::size_t(r) * ld + k]);
      acc[r][0] = _mm512_fmadd_ps(a, w0, acc[r][0]);
      acc[r][1] = _mm512_fmadd_ps(a, w1, acc[r][1]);
      acc[r][2] = _mm512_fmadd_ps(a, w2, acc[r][2]);
    }
  }
}

template <int ROWS>
TP_AVX512 void layer_block(const float* pih, const float* phh, const float* bih, const float* bhh,
                           const float* x, int ldx, const float* h_prev, float* h_out, float* partial,
                           int H, int in, int u0, int k0, int k1) {
  __m512 acc[ROWS][3];
  layer_start<ROWS>(acc, bih, bhh, partial, H, in, u0, k0);
  const int kx = k1 < in ? k1 : in;
  if (k0 < kx) fma_rows<ROWS>(pih + std::size_t(k0) * 48, x + k0, std::size_t(ldx), kx - k0, acc);
  if (k0 < in && in < k1) layer_park<ROWS>(acc, bhh, partial, H, u0);
  const int kh0 = k0 > in ? k0 : in;
  if (kh0 < k1) fma_rows<ROWS>(phh + std::size_t(kh0 - in) * 48, h_prev + (kh0 - in), std::size_t(H), k1 - kh0, acc);
  layer_end<ROWS>(acc, h_prev, h_out, partial, H, in, u0, k1);
}

using LayerFn = void (*)(const float*, const float*, const float*, const float*, const float*, int, const float*,
                         float*, float*, int, int, int, int, int);

// `count` (even, <= kDepth) floats of each of ROWS rows rounded to bf16 pairs (nearest even),
// one uint32 per pair: pairs[r * kDepth / 2 + p] holds elements 2p (low half) and 2p + 1
template <int ROWS>
TP_AVX512BF16 inline void rows_to_bf16(const float* src, std::size_t ld, int count, uint32_t* pairs) {
  for (int r = 0; r < ROWS; ++r) {
    const float* row = src + std::size_t(r) * ld;
    uint32_t* out = pairs + r * (kDepth / 2);
    for (int k = 0; k < count; k += 32) {
      const int left = count - k;
      const __mmask16 lo = left >= 16 ? __mmask16(0xffff) : __mmask16((1u << left) - 1u);
      const __mmask16 hi = left >= 32 ? __mmask16(0xffff) : left > 16 ? __mmask16((1u << (left - 16)) - 1u) : 0;
      const __m512bh v = _mm512_cvtne2ps_pbh(_mm512_maskz_loadu_ps(hi, row + k + 16), _mm512_maskz_loadu_ps(lo, row + k));
      _mm512_mask_storeu_epi32(out + k / 2, __mmask16((1u << ((left >= 32 ? 32 : left) / 2)) - 1u), (__m512i)v);
    }
  }
}

// fma_rows with bf16 products: `count` (even) inputs of each row rounded to bf16 pairs, then one
// vdpbf16ps per gate, row and input pair against the bf16 panel (96 values per pair)
template <int ROWS>
TP_AVX512BF16 inline void dpbf16_rows(const uint16_t* w, const float* src, std::size_t ld, int count,
                                      __m512 (&acc)[ROWS][3]) {
  alignas(64) uint32_t a[ROWS * (kDepth / 2)];
  rows_to_bf16<ROWS>(src, ld, count, a);
  for (int p = 0; p < count / 2; ++p, w += 96) {
    const __m512bh w0 = (__m512bh)_mm512_loadu_si512(w), w1 = (__m512bh)_mm512_loadu_si512(w + 32);
    const __m512bh w2 = (__m512bh)_mm512_loadu_si512(w + 64);
    for (int r = 0; r < ROWS; ++r) {
      const __m512bh v = (__m512bh)_mm512_set1_epi32(int(a[r * (kDepth / 2) + p]));
      acc[r][0] = _mm512_dpbf16_ps(acc[r][0], v, w0);
      acc[r][1] = _mm512_dpbf16_ps(acc[r][1], v, w1);
      acc[r][2] = _mm512_dpbf16_ps(acc[r][2], v, w2);
    }
  }
}

// layer_block with bf16 products: the same accumulators and gates; [k0, k1) has even bounds and
// the input/hidden boundary `in` is even too, so no pair straddles it
template <int ROWS>
TP_AVX512BF16 void layer_block_bf16(const uint16_t* pih, const uint16_t* phh, const float* bih, const float* bhh,
                                    const float* x, int ldx, const float* h_prev, float* h_out, float* partial,
                                    int H, int in, int u0, int k0, int k1) {
  __m512 acc[ROWS][3];
  layer_start<ROWS>(acc, bih, bhh, partial, H, in, u0, k0);
  const int kx = k1 < in ? k1 : in;
  if (k0 < kx) dpbf16_rows<ROWS>(pih + std::size_t(k0 / 2) * 96, x + k0, std::size_t(ldx), kx - k0, acc);
  if (k0 < in && in < k1) layer_park<ROWS>(acc, bhh, partial, H, u0);
  const int kh0 = k0 > in ? k0 : in;
  if (kh0 < k1)
    dpbf16_rows<ROWS>(phh + std::size_t((kh0 - in) / 2) * 96, h_prev + (kh0 - in), std::size_t(H), k1 - kh0, acc);
  layer_end<ROWS>(acc, h_prev, h_out, partial, H, in, u0, k1);
}

using LayerBf16Fn = void (*)(const uint16_t*, const uint16_t*, const float*, const float*, const float*, int,
                             const float*, float*, float*, int, int, int, int, int);
constexpr int kMaxLayerRows = 8;  // 24 accumulators + 3 weight vectors + a broadcast

}  // namespace

TP_AVX512 void gru_layer_step_avx512(const float* packed_ih, const float* bias_ih, const float* packed_hh,
                                     const float* bias_hh, const float* x, int ldx, const float* h_prev,
                                     float* h_out, float* partial, int batch, int H, int in) {
  static constexpr LayerFn kBlocks[kMaxLayerRows + 1] = {nullptr, layer_block<1>, layer_block<2>,
                                                         layer_block<3>, layer_block<4>, layer_block<5>,
                                                         layer_block<6>, layer_block<7>, layer_block<8>};
  const int blocks = (batch + kMaxLayerRows - 1) / kMaxLayerRows;
  if (blocks == 0) return;
  const int base = batch / blocks, extra = batch % blocks;
  for (int q = 0; q < H / 16; ++q) {
    const float* pih = packed_ih + std::size_t(q) * in * 48;
    const float* phh = packed_hh + std::size_t(q) * H * 48;
    for (int k0 = 0; k0 < in + H; k0 += kDepth) {
      const int k1 = k0 + kDepth < in + H ? k0 + kDepth : in + H;
      int row = 0;
      for (int b = 0; b < blocks; ++b) {
        const int rows = base + (b < extra ? 1 : 0);
        kBlocks[rows](pih, phh, bias_ih, bias_hh, x + std::size_t(row) * ldx, ldx, h_prev + std::size_t(row) * H,
                      h_out + std::size_t(row) * H, partial + std::size_t(row) * 64, H, in, q * 16, k0, k1);
        row += rows;
      }
    }
  }
}

bool gru_bf16_supported() {
  static const bool yes = gru_avx512_supported() && __builtin_cpu_supports("avx512bw") &&
                          __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bf16");
  return yes;
}

TP_AVX512BF16 void gru_layer_step_bf16_avx512(const uint16_t* packed_ih, const float* bias_ih,
                                              const uint16_t* packed_hh, const float* bias_hh, const float* x,
                                              int ldx, const float* h_prev, float* h_out, float* partial, int batch,
                                              int H, int in) {
  static constexpr LayerBf16Fn kBlocks[kMaxLayerRows + 1] = {
      nullptr,             layer_block_bf16<1>, layer_block_bf16<2>, layer_block_bf16<3>, layer_block_bf16<4>,
      layer_block_bf16<5>, layer_block_bf16<6>, layer_block_bf16<7>, layer_block_bf16<8>};
  const int blocks = (batch + kMaxLayerRows - 1) / kMaxLayerRows;
  if (blocks == 0) return;
  const int base = batch / blocks, extra = batch % blocks;
  for (int q = 0; q < H / 16; ++q) {
    const uint16_t* pih = packed_ih + std::size_t(q) * in * 48;  // (in / 2) pairs x 96 values
    const uint16_t* phh = packed_hh + std::size_t(q) * H * 48;
    for (int k0 = 0; k0 < in + H; k0 += kDepth) {
      const int k1 = k0 + kDepth < in + H ? k0 + kDepth : in + H;  // even bounds: in and kDepth are even
      int row = 0;
      for (int b = 0; b < blocks; ++b) {
        const int rows = base + (b < extra ? 1 : 0);
        kBlocks[rows](pih, phh, bias_ih, bias_hh, x + std::size_t(row) * ldx, ldx, h_prev + std::size_t(row) * H,
                      h_out + std::size_t(row) * H, partial + std::size_t(row) * 64, H, in, q * 16, k0, k1);
        row += rows;
      }
    }
  }
}

TP_AVX512 void gru_step_avx512(const float* packed, const float* bias_hh, const float* gi, const float* h_prev,
                               float* h_out, float* partial, int batch, int H) {
  static constexpr BlockFn kBlocks[kMaxRows + 1] = {nullptr,         step_block<1>, step_block<2>, step_block<3>,
                                                    step_block<4>, step_block<5>, step_block<6>};
  // rows split into near-equal blocks of at most 6 (32 rows: 6, 6, 5, 5, 5, 5)
  const int blocks = (batch + kMaxRows - 1) / kMaxRows;
  if (blocks == 0) return;
  const int base = batch / blocks, extra = batch % blocks;
  for (int q = 0; q < H / 16; ++q) {
    const float* panel = packed + std::size_t(q) * H * 48;
    for (int k0 = 0; k0 < H; k0 += kDepth) {
      const int k1 = k0 + kDepth < H ? k0 + kDepth : H;
      int row = 0;
      for (int b = 0; b < blocks; ++b) {
        const int rows = base + (b < extra ? 1 : 0);
        kBlocks[rows](panel, bias_hh, gi + std::size_t(row) * 3 * H, h_prev + std::size_t(row) * H,
                      h_out + std::size_t(row) * H, partial + std::size_t(row) * 48, H, q * 16, k0, k1);
        row += rows;
      }
    }
  }
}

#else

bool gru_avx512_supported() { return false; }
bool gru_bf16_supported() { return false; }
void gru_layer_step_bf16_avx512(const uint16_t*, const float*, const uint16_t*, const float*, const float*, int,
                                const float*, float*, float*, int, int, int) {}
void gru_step_avx512(const float*, const float*, const float*, const float*, float*, float*, int, int) {}
void gru_layer_step_avx512(const float*, const float*, const float*, const float*, const float*, int, const float*,
                           float*, float*, int, int, int) {}

#endif

}  // namespace tp::detail
