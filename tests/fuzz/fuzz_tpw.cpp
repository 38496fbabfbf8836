// libFuzzer target: a .tpw weight file from a caller's buffer through the C API, as a robot loads
// a file it did not write: tp_model_load_buffer, then for a small model that loads a state and
// one call (a plan on a small map, an encode and a link probability, a
// policy step). The input's CRC and
// file_bytes fields are fixed up first so that mutations reach the parsers behind them (the
// checksum's own refusals are tested in tests/core/tpw_test.cpp). Seeds: weights/*.tpw and
// tests/data/golden/*.tpw (tools/fuzz.sh).
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "topoplan.h"
#include "topoplan/core/crc32.h"

namespace {

int64_t hparam(const tp_model* m, const char* key, int64_t fallback) {
  int64_t v = fallback;
  return tp_model_hparam(m, key, &v) == TP_OK ? v : fallback;
}

// The multiply-adds of one planner pass, roughly: N^2 neighbour messages through the GRU stack at
// every step. A pass of the embedded planner (about 1e8) takes seconds under ASan and coverage
// instrumentation; the smaller planners of the seeds (N 12) run the same code paths.
double planner_pass_work(const tp_model* m) {
  const double n = double(hparam(m, "N", 1)), h = double(hparam(m, "H", 1)), msg = double(hparam(m, "M", 1));
  return n * n * double(hparam(m, "steps", 1)) * double(hparam(m, "gru_layers", 1)) * h * (h + msg);
}
constexpr double kMaxPlannerWork = 2e7;

void run_planner(const tp_model* model, tp_state* state) {
  const int n = int(hparam(model, "N", 1));
  const int k = hparam(model, "use_visual", 0) ? int(hparam(model, "K", 0)) : 0;
  tp_map* map = nullptr;
  if (tp_map_create(n, k, 1.0f, &map) != TP_OK) return;
  std::vector<float> feature(std::size_t(k), 0.25f);
  for (int i = 0; i < n && i < 6; ++i) {
    if (k > 0) feature[std::size_t(i) % feature.size()] = 1.0f;
    tp_map_insert(map, float(i), float(i % 2), 0.f, k ? feature.data() : nullptr, nullptr, nullptr, nullptr);
    if (i > 0) tp_map_set_edge(map, i - 1, i, 0.9f, 1);
  }
  tp_plan_request r = tp_plan_request_default();
  r.target_node = tp_map_size(map) - 1;
  r.fallback = TP_FALLBACK_CUSTOM_COST;
  tp_waypoint w;
  if (plan_next_waypoint(map, state, &r, &w) == TP_OK && (w.next_node < 0 || w.next_node >= tp_map_size(map))) std::abort();
  tp_map_free(map);
}

void run_link(const tp_model* model, tp_state* state) {
  const int64_t c = hparam(model, "channels", 1), s = hparam(model, "image", 1), k = hparam(model, "K", 1);
  std::vector<float> obs(static_cast<std::size_t>(c * s * s), 0.5f), f(static_cast<std::size_t>(k)),
      g(static_cast<std::size_t>(k));
  const float pi[3] = {0.f, 0.f, 0.f}, pj[3] = {1.f, 0.5f, 0.3f};
  float p = -1.f;
  if (tp_link_encode(state, obs.data(), f.data()) != TP_OK) return;
  if (tp_link_encode(state, obs.data(), g.data()) != TP_OK) return;
  if (tp_link_probability(state, f.data(), pi, g.data(), pj, &p) == TP_OK && !(p >= 0.f && p <= 1.f)) std::abort();
}

void run_policy(const tp_model* model, tp_state* state) {
  const int64_t c = hparam(model, "channels", 1), s = hparam(model, "image", 1), gd = hparam(model, "goal_dim", 0);
  std::vector<float> obs(static_cast<std::size_t>(c * s * s), 0.5f), goal(static_cast<std::size_t>(gd) + 1, 0.5f);
  tp_action a;
  float logits[4], value;
  for (int step = 0; step < 2; ++step)
    if (tp_policy_step(state, obs.data(), gd ? goal.data() : nullptr, &a, logits, &value) != TP_OK) return;
  if (int(a) < 0 || int(a) > 3) std::abort();
  // a step that succeeds reports finite numbers (non-finite weights are refused at load, an
  // overflow is TP_ERR_NOT_FINITE)
  for (float l : logits)
    if (!std::isfinite(l)) std::abort();
  if (!std::isfinite(value)) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // a 64-byte aligned copy, as tp_model_load_buffer requires, with CRC and size fixed up
  const std::size_t padded = (size + 63) & ~std::size_t(63);
  uint8_t* buf = static_cast<uint8_t*>(std::aligned_alloc(64, padded ? padded : 64));
  if (size) std::memcpy(buf, data, size);
  if (size >= 64) {
    const uint64_t n = size;
    for (int b = 0; b < 8; ++b) buf[24 + b] = uint8_t(n >> (8 * b));
    std::memset(buf + 40, 0, 4);
    const uint32_t crc = tp::crc32(buf, size);
    for (int b = 0; b < 4; ++b) buf[40 + b] = uint8_t(crc >> (8 * b));
  }
  tp_model* model = nullptr;
  char detail[256];
  if (tp_model_load_buffer(buf, size, &model, detail, sizeof detail) == TP_OK) {
    // calls on small models only (files up to 1 MB, the largest input libFuzzer makes by
    // default; planners up to kMaxPlannerWork): a paper-size or embedded planner's pass under
    // coverage instrumentation and ASan takes seconds, which would turn fuzzing time into matrix
    // products; the larger seeds still exercise the loader and the model checks
    tp_state* state = nullptr;
    const bool small = size <= (1u << 20) && tp_model_state_bytes(model) < (64u << 20) &&
                       (tp_model_get_kind(model) != TP_MODEL_PLANNER || planner_pass_work(model) <= kMaxPlannerWork);
    if (small && tp_state_create(model, TP_BACKEND_EIGEN, 1, &state) == TP_OK) {
      switch (tp_model_get_kind(model)) {
        case TP_MODEL_PLANNER: run_planner(model, state); break;
        case TP_MODEL_LINK: run_link(model, state); break;
        case TP_MODEL_POLICY: run_policy(model, state); break;
      }
      tp_state_free(state);
    }
    tp_model_free(model);
  } else if (model != nullptr) {
    std::abort();  // a failed load writes NULL
  }
  std::free(buf);
  return 0;
}
