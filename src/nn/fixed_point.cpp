#include "topoplan/nn/fixed_point.h"

#include <cmath>

#include "nn/fixed_point_tables.h"

namespace tp::fixed {
namespace {

// index = (x + 32768) >> 7 in 0..511, fraction = the low 7 bits; entry 512 is x = 8 (never an
// input, only the right end of the last interval)
inline int16_t interpolate(const int16_t* table, int16_t x) {
  const int32_t u = int32_t(x) + 32768;
  const int32_t i = u >> 7;
  const int32_t frac = u & 127;
  const int32_t a = table[i], b = table[i + 1];
  return int16_t(a + (((b - a) * frac + 64) >> 7));
}

}  // namespace

bool make_requant(double real, Requant* out) {
  if (!(real >= std::ldexp(1.0, -32) && real < std::ldexp(1.0, 15))) return false;
  int exponent = 0;
  const double mantissa = std::frexp(real, &exponent);  // real = mantissa * 2^exponent, [0.5, 1)
  int64_t m = std::llround(mantissa * double(int64_t(1) << 31));
  if (m == (int64_t(1) << 31)) {  // rounded up to the next power of two
    m >>= 1;
    ++exponent;
  }
  if (exponent < -31 || exponent > 15) return false;
  out->multiplier = int32_t(m);
  out->shift = exponent;
  return true;
}

double requant_value(Requant r) { return std::ldexp(double(r.multiplier), r.shift - 31); }

int16_t sigmoid_q15(int16_t x_q12) { return interpolate(kSigmoidTable, x_q12); }
int16_t tanh_q15(int16_t x_q12) { return interpolate(kTanhTable, x_q12); }

int32_t sigmoid_complement_q31(int32_t x_q12) {
  // index = (x + 8) * 32 in 0..1023, fraction = the low 7 bits of x + 8 in Q3.12 units; beyond
  // the ends the end values
  const int64_t u = int64_t(x_q12) + 32768;
  if (u <= 0) return kSigmoidComplementTable[0];
  if (u >= int64_t(1024) << 7) return kSigmoidComplementTable[1024];
  const int32_t i = int32_t(u >> 7), frac = int32_t(u & 127);
  const int64_t a = kSigmoidComplementTable[i], b = kSigmoidComplementTable[i + 1];
  return int32_t(a + (((b - a) * frac + 64) >> 7));
}

int8_t quantize_int8(float real, float scale, int32_t zero_point) {
  const double q = std::floor(double(real) / double(scale) + 0.5) + zero_point;
  if (!(q > -128.0)) return -128;  // and NaN (calibrated inputs are finite)
  return q >= 127.0 ? int8_t(127) : int8_t(q);
}

int16_t quantize_q12(float real) {
  const double q = std::floor(double(real) * 4096.0 + 0.5);
  if (!(q > -32768.0)) return -32768;  // and NaN
  return q >= 32767.0 ? int16_t(32767) : int16_t(q);
}

}  // namespace tp::fixed
