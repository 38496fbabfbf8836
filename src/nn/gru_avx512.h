// Internal: the GRU recurrence step fused with its gates, for AVX-512 hosts (chosen at run time;
// the build itself may target plain AVX2 or less). Used by gru_layer_sequence() through a
// oneDNN GemmContext (the host backend); the Eigen backend stays portable.
//
// Packed W_hh layout: for each block of 16 hidden units q and each input k, the 48 floats
// [W_hr(q, k), W_hz(q, k), W_hn(q, k)] (16 each), so one pass over k yields the r, z and n
// pre-activations of 16 units for up to 6 rows in registers, and the gates run right there.
#pragma once

#include <cstddef>
#include <cstdint>

namespace tp::detail {

// True when this CPU runs the kernel (AVX-512 F/DQ).
bool gru_avx512_supported();
// The kernel handles hidden sizes that are multiples of 16.
inline bool gru_avx512_shape_ok(int hidden) { return hidden > 0 && hidden % 16 == 0; }
inline std::size_t gru_packed_floats(int hidden) { return std::size_t(3) * hidden * hidden; }
// w_hh: PyTorch [3H x H], gates r, z, n.
void gru_pack_hidden(const float* w_hh, int hidden, float* packed);
// h_out[batch x H] = GRU gates from gi [batch x 3H] (W_i x + b_i) and h_prev W_hh^T + b_hh.
// h_out must not alias h_prev; partial: scratch of gru_step_partial_floats(batch) floats.
void gru_step_avx512(const float* packed, const float* bias_hh, const float* gi, const float* h_prev,
                     float* h_out, float* partial, int batch, int hidden);
inline std::size_t gru_step_partial_floats(int batch) { return std::size_t(64) * batch; }

// The whole step of a layer without a separate input projection: W_ih packed the same way
// (gru_pack_input, [3H x in] PyTorch -> 16-unit blocks of [in x 48]); x [batch x in] with row
// stride ldx. Same aliasing rule and partial scratch as gru_step_avx512.
inline std::size_t gru_packed_input_floats(int hidden, int input) { return std::size_t(3) * hidden * input; }
void gru_pack_input(const float* w_ih, int hidden, int input, float* packed);
void gru_layer_step_avx512(const float* packed_ih, const float* bias_ih, const float* packed_hh,
                           const float* bias_hh, const float* x, int ldx, const float* h_prev, float* h_out,
                           float* partial, int batch, int hidden, int input);

// The same layer step with bf16 products (bf16 inference): the weights packed once as bf16 pairs,
// x and h_prev rounded to bf16 (nearest even) as they are read, each pair of products summed in
// fp32 by vdpbf16ps (AVX512-BF16), the gates in fp32 as above. Packed layout of a [3H x in]
// PyTorch weight (in even): for each 16-unit block q and each input pair (2p, 2p + 1), the 96
// values [gate][unit][pair element], w[g H + 16 q + u, 2p + e] at (g * 16 + u) * 2 + e.
bool gru_bf16_supported();  // AVX512-BF16 (with F/BW/VL/DQ)
inline bool gru_bf16_shape_ok(int hidden, int input) {
  return gru_avx512_shape_ok(hidden) && input > 0 && input % 2 == 0;
}
inline std::size_t gru_packed_bf16_values(int hidden, int input) { return std::size_t(3) * hidden * input; }
void gru_pack_bf16(const float* w, int hidden, int input, uint16_t* packed);
void gru_layer_step_bf16_avx512(const uint16_t* packed_ih, const float* bias_ih, const uint16_t* packed_hh,
                                const float* bias_hh, const float* x, int ldx, const float* h_prev, float* h_out,
                                float* partial, int batch, int hidden, int input);

}  // namespace tp::detail
