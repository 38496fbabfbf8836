// Simulator throughput as `topoplan sim --bench` reports it: render + step of random actions on
// one env (this thread), render only, step only (no render), B batched envs on T threads, and
// apartment generation. Wall-clock rates, and per CPU-second next to them: on a shared machine
// the wall clock also counts time the scheduler gave to other processes.
// (tests/bench/sim_bench.cpp measures the same loops under Google Benchmark.)
#pragma once

#include "sim/env.h"

namespace tp::sim {

struct ThroughputOptions {
  EnvConfig env;             // episodes_per_world 0: one world, render + step only
  int threads = 1;           // 1..64
  int envs = 0;              // batched envs; 0: 8 per thread
  double seconds = 3.0;      // in total, split over the measurements
  bool simd = true, culling = true;
};

struct Throughput {
  int threads = 1, envs = 0, width = 0, height = 0;
  bool simd = false;  // the renderer's AVX2 path was used
  double frames_per_second = 0, frames_per_cpu_second = 0;        // batched
  double single_env_frames_per_second = 0, single_env_frames_per_cpu_second = 0;
  double render_only_frames_per_second = 0, step_only_steps_per_second = 0;
  double faces_drawn_per_frame = 0, generate_apartment_ms = 0;
};

// Errors: TP_ERR_INVALID_ARGUMENT for options out of range, and the environments' own.
Status measure_throughput(const ThroughputOptions& options, Throughput* out, ErrorDetail* detail);

}  // namespace tp::sim
