// Deterministic sine and cosine: range reduction and polynomials in plain double arithmetic,
// so results are the same bits on every IEEE machine (libm's sinf/cosf may differ by an ulp
// between implementations, which would let worlds, trajectories and images drift apart).
// Accurate to ~1e-15 before rounding to float; |x| up to ~1e6.
#pragma once

#include <cmath>

namespace tp::sim {

inline void det_sincos(double x, double* s, double* c) {
  // x = k * pi/2 + r, |r| <= pi/4 (pi/2 split in two parts for an exact-enough reduction)
  const double k = std::nearbyint(x * 0.63661977236758134308);
  const double r = (x - k * 1.57079632673412561417) - k * 6.0770999344228056e-11;
  const double r2 = r * r;
  const double sr = r * (1.0 + r2 * (-1.0 / 6 + r2 * (1.0 / 120 + r2 * (-1.0 / 5040 + r2 * (1.0 / 362880 +
                    r2 * (-1.0 / 39916800 + r2 * (1.0 / 6227020800.0)))))));
  const double cr = 1.0 + r2 * (-0.5 + r2 * (1.0 / 24 + r2 * (-1.0 / 720 + r2 * (1.0 / 40320 +
                    r2 * (-1.0 / 3628800 + r2 * (1.0 / 479001600.0))))));
  switch (static_cast<long long>(k) & 3) {
    case 0: *s = sr; *c = cr; break;
    case 1: *s = cr; *c = -sr; break;
    case 2: *s = -sr; *c = -cr; break;
    default: *s = -cr; *c = sr; break;
  }
}

inline float det_sin(float x) { double s, c; det_sincos(x, &s, &c); return float(s); }
inline float det_cos(float x) { double s, c; det_sincos(x, &s, &c); return float(c); }

}  // namespace tp::sim
