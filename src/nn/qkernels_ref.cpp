#include "topoplan/nn/qkernels.h"

#include <cmath>

namespace tp::fixed {

int32_t linear_accumulator(const QuantLinear& layer, const int8_t* x, int32_t x_zero, int o) {
  // |x - z| <= 255 and |w| <= 128: each product < 2^15, so up to 2^16 inputs fit in int32 exactly
  int32_t acc = layer.bias != nullptr ? layer.bias[o] : 0;
  const int8_t* w = layer.weight + int64_t(o) * layer.in;
  for (int k = 0; k < layer.in; ++k) acc += (int32_t(x[k]) - x_zero) * int32_t(w[k]);
  return acc;
}

int32_t linear_accumulator(const QuantLinear& layer, const int16_t* x, int32_t x_zero, int o) {
  // |x| <= 2^15 and |w| <= 2^7: each product <= 2^22; exact for in <= 256 with |bias| <= 2^29
  int32_t acc = layer.bias != nullptr ? layer.bias[o] : 0;
  const int8_t* w = layer.weight + int64_t(o) * layer.in;
  for (int k = 0; k < layer.in; ++k) acc += (int32_t(x[k]) - x_zero) * int32_t(w[k]);
  return acc;
}

int64_t linear_accumulator(const QuantLinearWide& layer, const int16_t* x, int o) {
  // |x|, |w| <= 2^15: each product <= 2^30; exact for in <= 65536 with |bias| <= 2^46
  int64_t acc = layer.bias != nullptr ? layer.bias[o] : 0;
  const int16_t* w = layer.weight + int64_t(o) * layer.in;
  for (int k = 0; k < layer.in; ++k) acc += int64_t(int32_t(x[k]) * int32_t(w[k]));
  return acc;
}

void linear_s32_wide_ref(const QuantLinearWide& layer, const int16_t* x, int rows, int ldx, int32_t* y, int ldy,
                         bool accumulate) {
  for (int r = 0; r < rows; ++r) {
    for (int o = 0; o < layer.out; ++o) {
      int32_t& out = y[int64_t(r) * ldy + o];
      const int64_t before = accumulate ? out : 0;
      out = saturate_int32(before + requantize_wide(linear_accumulator(layer, x + int64_t(r) * ldx, o), layer.requant[o]));
    }
  }
}

void linear_q12_s16_split_ref(const QuantLinearSplit& layer, const int16_t* x, int rows, int ldx, int16_t* y, int ldy) {
  for (int r = 0; r < rows; ++r) {
    const int16_t* xr = x + int64_t(r) * ldx;
    for (int o = 0; o < layer.out; ++o) {
      int64_t acc = layer.bias != nullptr ? layer.bias[o] : 0;
      const int64_t row = int64_t(o) * layer.in;
      for (int k = 0; k < layer.in; ++k) acc += int64_t(xr[k]) * split_weight(layer, row + k);
      y[int64_t(r) * ldy + o] = saturate_int16(requantize_wide(acc, layer.requant[o]));
    }
  }
}

bool wide_layer_is_narrow(const QuantLinearWide& layer) {
  const int32_t limit = narrow_weight_max(layer.in);
  const int64_t n = int64_t(layer.out) * layer.in;
  for (int64_t k = 0; k < n; ++k)
    if (layer.weight[k] > limit || layer.weight[k] < -limit) return false;
  return true;
}

bool split_layer_is_narrow(const QuantLinearSplit& layer) {
  const int32_t limit = narrow_weight_max(layer.in);
  const int64_t n = int64_t(layer.out) * layer.in;
  for (int64_t k = 0; k < n; ++k) {
    const int32_t w = split_weight(layer, k);
    if (w > limit || w < -limit) return false;
  }
  return true;
}

bool split_sums_fit_int32(const QuantLinearSplit& layer) {
  for (int o = 0; o < layer.out; ++o) {
    int64_t bound = layer.bias != nullptr ? (layer.bias[o] < 0 ? -layer.bias[o] : layer.bias[o]) : 0;
    for (int k = 0; k < layer.in; ++k) {
      const int32_t w = split_weight(layer, int64_t(o) * layer.in + k);
      bound += 32768 * int64_t(w < 0 ? -w : w);
    }
    if (bound > 2147483647) return false;
  }
  return true;
}

void linear_q12_s16_ref(const QuantLinear& layer, const int16_t* x, int rows, int ldx, int16_t* y, int ldy) {
  for (int r = 0; r < rows; ++r) {
    for (int o = 0; o < layer.out; ++o) {
      y[int64_t(r) * ldy + o] = output_q12(linear_accumulator(layer, x + int64_t(r) * ldx, 0, o), layer.requant[o]);
    }
  }
}

void linear_s8_ref(const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero,
                   const QuantOutput& y_format, int8_t* y, int ldy) {
  for (int r = 0; r < rows; ++r) {
    for (int o = 0; o < layer.out; ++o) {
      const int32_t acc = linear_accumulator(layer, x + int64_t(r) * ldx, x_zero, o);
      y[int64_t(r) * ldy + o] = output_s8(acc, layer.requant[o], y_format);
    }
  }
}

void linear_q12_ref(const QuantLinear& layer, const int8_t* x, int rows, int ldx, int32_t x_zero,
                    int16_t* y, int ldy) {
  for (int r = 0; r < rows; ++r) {
    for (int o = 0; o < layer.out; ++o) {
      const int32_t acc = linear_accumulator(layer, x + int64_t(r) * ldx, x_zero, o);
      y[int64_t(r) * ldy + o] = output_q12(acc, layer.requant[o]);
    }
  }
}

void conv2d_s8_ref(const Conv2dShape& shape, const QuantLinear& weights, const int8_t* input,
                   int32_t x_zero, const QuantOutput& y_format, int8_t* output) {
  const int oh = shape.out_h(), ow = shape.out_w(), k = shape.kernel;
  for (int o = 0; o < shape.out_c; ++o) {
    const int8_t* w = weights.weight + int64_t(o) * weights.in;
    for (int oy = 0; oy < oh; ++oy) {
      for (int ox = 0; ox < ow; ++ox) {
        int32_t acc = weights.bias != nullptr ? weights.bias[o] : 0;
        for (int c = 0; c < shape.in_c; ++c) {
          for (int ky = 0; ky < k; ++ky) {
            const int8_t* row = input + (int64_t(c) * shape.in_h + oy * shape.stride + ky) * shape.in_w + ox * shape.stride;
            const int8_t* wrow = w + (int64_t(c) * k + ky) * k;
            for (int kx = 0; kx < k; ++kx) acc += (int32_t(row[kx]) - x_zero) * int32_t(wrow[kx]);
          }
        }
        output[int64_t(o) * oh * ow + oy * ow + ox] = output_s8(acc, weights.requant[o], y_format);
      }
    }
  }
}

namespace {

// One unit's gates and new state (qkernels.h): the pre-activations as int32 Q3.12 units; every
// sum saturates to int16 right before its table.
int16_t gru_unit(int32_t gi_r, int32_t gi_z, int32_t gi_n, int32_t gh_r, int32_t gh_z, int32_t gh_n, int32_t h) {
  const int32_t r = sigmoid_q15(saturate_int16(saturate_int32(int64_t(gi_r) + gh_r)));
  const int32_t z = sigmoid_q15(saturate_int16(saturate_int32(int64_t(gi_z) + gh_z)));
  const int32_t reset = rounding_mul_shift(r, gh_n, 15);  // Q3.12
  const int32_t n = tanh_q15(saturate_int16(saturate_int32(int64_t(gi_n) + reset)));
  return saturate_int16(n + rounding_mul_shift(z, h - n, 15));
}

}  // namespace

void gru_gates_q15_ref(const int16_t* gi, const int16_t* gh, const int16_t* h_prev, int16_t* h_out,
                       int batch, int hidden) {
  for (int b = 0; b < batch; ++b) {
    const int16_t* i3 = gi + int64_t(b) * 3 * hidden;
    const int16_t* h3 = gh + int64_t(b) * 3 * hidden;
    for (int j = 0; j < hidden; ++j) {
      h_out[int64_t(b) * hidden + j] = gru_unit(i3[j], i3[hidden + j], i3[2 * hidden + j], h3[j], h3[hidden + j],
                                                h3[2 * hidden + j], h_prev[int64_t(b) * hidden + j]);
    }
  }
}

void gru_gates_q15_wide_ref(const int32_t* gi, const int32_t* gh, const int16_t* h_prev, int16_t* h_out, int batch,
                            int hidden) {
  for (int b = 0; b < batch; ++b) {
    const int32_t* i3 = gi + int64_t(b) * 3 * hidden;
    const int32_t* h3 = gh + int64_t(b) * 3 * hidden;
    for (int j = 0; j < hidden; ++j) {
      const int32_t r = sigmoid_q15(saturate_int16(saturate_int32(int64_t(i3[j]) + h3[j])));
      const int64_t keep = sigmoid_complement_q31(saturate_int32(int64_t(i3[hidden + j]) + h3[hidden + j]));  // 1 - z
      const int32_t reset = rounding_mul_shift(r, h3[2 * hidden + j], 15);  // Q3.12
      const int32_t n = tanh_q15(saturate_int16(saturate_int32(int64_t(i3[2 * hidden + j]) + reset)));
      const int32_t h = h_prev[int64_t(b) * hidden + j];
      // h' = z h + (1 - z) n = h + (1 - z) (n - h), rounded half up
      const int64_t step = (keep * int64_t(n - h) + (int64_t(1) << 30)) >> 31;
      h_out[int64_t(b) * hidden + j] = saturate_int16(int32_t(h + step));
    }
  }
}

void gated_pair_messages_s16_ref(const int32_t* src1, const int32_t* dst1, const int32_t* src2, const int32_t* dst2,
                                 int rows_i, int rows_j, int m, Requant message, int16_t* out) {
  for (int j = 0; j < rows_j; ++j) {
    for (int i = 0; i < rows_i; ++i) {
      const int32_t* s1 = src1 + int64_t(i) * m;
      const int32_t* s2 = src2 + int64_t(i) * m;
      const int32_t* d1 = dst1 + int64_t(j) * m;
      const int32_t* d2 = dst2 + int64_t(j) * m;
      int16_t* o = out + (int64_t(j) * rows_i + i) * m;
      for (int k = 0; k < m; ++k) {
        const int64_t v = int64_t(s1[k]) + d1[k];
        const int32_t value = int32_t(v > 32767 ? 32767 : v < -32767 ? -32767 : v);
        const int64_t g = int64_t(s2[k]) + d2[k];
        const int32_t gate = sigmoid_q15(int16_t(g > 32767 ? 32767 : g < -32768 ? -32768 : g));
        const int32_t v16 = requantize(value * gate, message);  // |value * gate| < 2^30
        o[k] = int16_t(v16 > 32767 ? 32767 : v16 < -32767 ? -32767 : v16);
      }
    }
  }
}

void q15_to_s8(const int16_t* h, int8_t* out, int64_t n) {
  for (int64_t i = 0; i < n; ++i) out[i] = saturate_int8((int32_t(h[i]) + 128) >> 8);
}

void quantize_s8_ref(const float* x, int64_t n, double inv_scale, double zero, int32_t lo, int32_t hi, int8_t* out) {
  for (int64_t i = 0; i < n; ++i) {
    const double q = std::floor((double(x[i]) * inv_scale + zero) + 0.5);
    out[i] = int8_t(q >= double(lo) ? (q > double(hi) ? hi : int32_t(q)) : lo);
  }
}

int argmax_s8(const int8_t* x, int n) {
  if (n < 1) return -1;
  int best = 0;
  for (int i = 1; i < n; ++i)
    if (x[i] > x[best]) best = i;
  return best;
}

}  // namespace tp::fixed
