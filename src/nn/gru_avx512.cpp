// The fused GRU recurrence step for AVX-512 hosts (see gru_avx512.h). Compiled for the build's
// baseline; only the functions marked TP_AVX512 use AVX-512, and they run only after the CPU
// check. No Eigen here: Eigen's templates compiled for another ISA would clash with the rest.
#include "nn/gru_avx512.h"

// GCC 12 flags the _mm512_undefined_ps() inside its own intrinsics as maybe-uninitialised
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <cstring>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define TP_HAVE_AVX512_KERNEL 1
#define TP_AVX512 __attribute__((target("avx512f,avx512dq,fma")))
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

// ROWS rows x 16 units: the r, z, n pre-activations in 3 * ROWS registers, then the gates
template <int ROWS>
TP_AVX512 void step_block(const float* packed, const float* bias_hh, const float* gi, const float* h_prev,
                          float* h_out, int H) {
  for (int q = 0; q < H / 16; ++q) {
    const int u0 = q * 16;
    const __m512 br = _mm512_loadu_ps(bias_hh + u0), bz = _mm512_loadu_ps(bias_hh + H + u0),
                 bn = _mm512_loadu_ps(bias_hh + 2 * H + u0);
    __m512 acc[ROWS][3];
    for (int r = 0; r < ROWS; ++r) {
      acc[r][0] = br;
      acc[r][1] = bz;
      acc[r][2] = bn;
    }
    const float* w = packed + std::size_t(q) * H * 48;
    for (int k = 0; k < H; ++k, w += 48) {
      const __m512 w0 = _mm512_loadu_ps(w), w1 = _mm512_loadu_ps(w + 16), w2 = _mm512_loadu_ps(w + 32);
      for (int r = 0; r < ROWS; ++r) {
        const __m512 a = _mm512_set1_ps(h_prev[std::size_t(r) * H + k]);
        acc[r][0] = _mm512_fmadd_ps(a, w0, acc[r][0]);
        acc[r][1] = _mm512_fmadd_ps(a, w1, acc[r][1]);
        acc[r][2] = _mm512_fmadd_ps(a, w2, acc[r][2]);
      }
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
}

}  // namespace

TP_AVX512 void gru_step_avx512(const float* packed, const float* bias_hh, const float* gi, const float* h_prev,
                               float* h_out, int batch, int H) {
  // blocks of 6 rows: 18 accumulators + 3 weight vectors + a broadcast stay in registers
  // (GCC spills with 8 rows)
  int b = 0;
  for (; b + 6 <= batch; b += 6) {
    step_block<6>(packed, bias_hh, gi + std::size_t(b) * 3 * H, h_prev + std::size_t(b) * H,
                  h_out + std::size_t(b) * H, H);
  }
  const float* g = gi + std::size_t(b) * 3 * H;
  const float* hp = h_prev + std::size_t(b) * H;
  float* ho = h_out + std::size_t(b) * H;
  switch (batch - b) {
    case 5: step_block<5>(packed, bias_hh, g, hp, ho, H); break;
    case 4: step_block<4>(packed, bias_hh, g, hp, ho, H); break;
    case 3: step_block<3>(packed, bias_hh, g, hp, ho, H); break;
    case 2: step_block<2>(packed, bias_hh, g, hp, ho, H); break;
    case 1: step_block<1>(packed, bias_hh, g, hp, ho, H); break;
    default: break;
  }
}

#else

bool gru_avx512_supported() { return false; }
void gru_step_avx512(const float*, const float*, const float*, const float*, float*, int, int) {}

#endif

}  // namespace tp::detail
