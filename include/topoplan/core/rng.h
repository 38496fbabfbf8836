// The one random number generator of topoplan: SplitMix64-seeded xoshiro256**.
// Bit-identical on every platform (no std::distribution, whose output is implementation-defined).
#pragma once

#include <cstdint>

namespace tp {

class Rng {
 public:
  explicit Rng(uint64_t seed = 0) { reseed(seed); }
  void reseed(uint64_t seed);

  uint64_t next_u64();
  // Uniform in [0, 1) with 24 random bits (float) or 53 (double).
  float uniform() { return float(next_u64() >> 40) * (1.0f / 16777216.0f); }
  double uniform_double() { return double(next_u64() >> 11) * (1.0 / 9007199254740992.0); }
  float uniform(float lo, float hi) { return lo + (hi - lo) * uniform(); }
  // Uniform integer in [0, n), n > 0, without modulo bias (Lemire).
  uint32_t below(uint32_t n);
  // Standard normal (Box-Muller on doubles, one value per call; deterministic).
  float normal();
  bool bernoulli(float p) { return uniform() < p; }
  // An independent stream derived from this one (for per-thread / per-environment RNGs).
  Rng split(uint64_t stream_id) const;

  // Full state, for checkpoints.
  void get_state(uint64_t out[4]) const;
  void set_state(const uint64_t in[4]);

 private:
  uint64_t s_[4];
};

}  // namespace tp
