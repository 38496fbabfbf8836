// Policy: recurrent AtariNet (paper section 4): conv stack, GRU cell, actor and critic heads.
#include "topoplan/models/policy.h"

#include <cmath>
#include <cstring>

#include "models/conv_int8.h"
#include "models/conv_stack.h"
#include "topoplan/models/model_spec.h"

namespace tp {

PolicyConfig PolicyConfig::paper() { return PolicyConfig{}; }

PolicyConfig PolicyConfig::embedded() {
  PolicyConfig c;
  c.fc = 256;
  c.hidden = 256;
  return c;
}

bool PolicyConfig::named(const char* name, PolicyConfig* out) { return named_config(name, out); }

int PolicyConfig::conv_side() const { return detail::conv_stack_side(image); }

Status PolicyConfig::validate(ErrorDetail* detail) const { return check_hparam_ranges(*this, detail); }

namespace {

// The policy's tensors in file order, each with the view of `w` it binds: the one list behind
// spec() (validation, init) and PolicyWeights::from_tensors.
std::vector<TensorSlot> policy_slots(const PolicyConfig& c, PolicyWeights* w) {
  const int64_t F = c.fc, G = c.hidden;
  std::vector<TensorSlot> t = detail::conv_stack_slots(
      "", detail::conv_stack_shape(c.channels, c.image, c.fc), w->conv_w, w->conv_b, &w->fc, &w->fc_b);
  t.push_back({"gru.weight_ih_l0", {3 * G, F + c.goal_dim}, InitKind::GruInput, &w->gru.weight_ih});
  t.push_back({"gru.weight_hh_l0", {3 * G, G}, InitKind::GruHidden, &w->gru.weight_hh});
  t.push_back({"gru.bias_ih_l0", {3 * G}, InitKind::GruBias, &w->gru.bias_ih});
  t.push_back({"gru.bias_hh_l0", {3 * G}, InitKind::GruBias, &w->gru.bias_hh});
  t.push_back({"actor.weight", {kNumActions, G}, InitKind::Linear, &w->actor});
  t.push_back({"actor.bias", {kNumActions}, InitKind::Bias, &w->actor_b});
  t.push_back({"critic.weight", {1, G}, InitKind::Linear, &w->critic});
  t.push_back({"critic.bias", {1}, InitKind::Bias, &w->critic_b});
  return t;
}

}  // namespace

ModelSpec PolicyConfig::spec() const {
  PolicyWeights unbound;
  return {kKind, hparam_values(*this), slot_specs(policy_slots(*this, &unbound))};
}

Status PolicyConfig::from_file(const WeightFile& file, PolicyConfig* out, ErrorDetail* detail) {
  return config_from_file(file, out, detail);
}

double PolicyConfig::flops() const {
  const double G = hidden;
  return detail::conv_stack_flops(detail::conv_stack_shape(channels, image, fc)) +
         2.0 * 3.0 * G * (fc + goal_dim) + 2.0 * 3.0 * G * G + 2.0 * G * (kNumActions + 1);
}

Status PolicyWeights::bind(const PolicyConfig& config, const WeightFile& file, PolicyWeights* out,
                           ErrorDetail* detail) {
  return bind_weights(config, file, out, detail);
}

PolicyWeights PolicyWeights::from_tensors(const PolicyConfig& config, FunctionRef<MatView(const char*)> matrix) {
  PolicyWeights w;
  bind_slots(policy_slots(config, &w), matrix);
  return w;
}

Status Policy::load(const WeightFile& file, std::unique_ptr<Policy>* out, ErrorDetail* detail) {
  return load_conv_model<Policy, PolicyInt8>(file, "policy", out, detail);
}

Policy::Policy(const PolicyConfig& config, std::shared_ptr<const PolicyInt8> tables)
    : config_(config), int8_(std::move(tables)) {}

namespace {

std::size_t round_bytes(std::size_t floats) {
  return (floats * sizeof(float) + Arena::kAlignment - 1) / Arena::kAlignment * Arena::kAlignment;
}

}  // namespace

std::size_t Policy::workspace_bytes() const {
  if (quantized()) return policy_int8_step_bytes(config_);
  const auto shape = detail::conv_stack_shape(config_.channels, config_.image, config_.fc);
  const int G = config_.hidden;
  // [z, goal] stays alive while the conv stack runs, then the GRU cell's scratch
  return round_bytes(std::size_t(config_.fc + config_.goal_dim)) + round_bytes(std::size_t(G)) +
         std::max(detail::conv_stack_scratch_bytes(shape),
                  gru_sequence_scratch_floats(G, 1, 1) * sizeof(float) + 2 * Arena::kAlignment) +
         2 * Arena::kAlignment;
}

Status Policy::step(const float* obs, const float* goal, float* hidden, Arena& arena, GemmContext& gemm,
                    PolicyOutput* out, ErrorDetail* detail, ConvTap* tap) const {
  const PolicyConfig& c = config_;
  if (obs == nullptr || hidden == nullptr || out == nullptr) {
    return fail(detail, TP_ERR_NULL_ARGUMENT, "null observation, hidden state or output");
  }
  if (c.goal_dim > 0 && goal == nullptr) {
    return fail(detail, TP_ERR_NULL_ARGUMENT, "the policy takes a %d-dim goal, got null", c.goal_dim);
  }
  const std::size_t count = std::size_t(c.channels) * c.image * c.image;
  if (!all_finite(obs, count)) return fail(detail, TP_ERR_NOT_FINITE, "the observation has a non-finite value");
  if (c.goal_dim > 0 && !all_finite(goal, std::size_t(c.goal_dim))) {
    return fail(detail, TP_ERR_NOT_FINITE, "the goal is not finite");
  }
  if (!all_finite(hidden, std::size_t(c.hidden))) return fail(detail, TP_ERR_NOT_FINITE, "the hidden state is not finite");
  const std::size_t need = workspace_bytes();
  if (!arena.has_room(need)) {
    return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "the arena has less than the %zu bytes a policy step needs", need);
  }
  if (quantized()) {
    if (tap != nullptr) return fail(detail, TP_ERR_INVALID_ARGUMENT, "a calibration tap needs the float model");
    if (!policy_int8_step(*int8_, c, obs, goal, hidden, arena, out))
      return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "the arena is too small for the policy");
    return TP_OK;
  }
  const std::size_t mark = arena.used();
  const int F = c.fc, G = c.hidden;
  float* in = arena.floats(std::size_t(F + c.goal_dim));
  float* h = arena.floats(std::size_t(G));
  // z = ReLU(fc(conv stack(obs))), then the GRU over [z, goal]
  const auto shape = detail::conv_stack_shape(c.channels, c.image, F);
  const detail::ConvStackWeights w{weights_.conv_w, weights_.conv_b, weights_.fc, weights_.fc_b};
  if (!detail::conv_stack_forward(gemm, shape, w, obs, arena, in, tap)) {
    arena.release_to(mark);
    return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "the arena is too small for the policy");
  }
  if (c.goal_dim > 0) std::memcpy(in + F, goal, sizeof(float) * c.goal_dim);
  std::memcpy(h, hidden, sizeof(float) * G);
  gru_cell(gemm, weights_.gru, {in, 1, F + c.goal_dim}, {h, 1, G}, arena);
  linear(gemm, {h, 1, G}, weights_.actor, weights_.actor_b, {out->logits, 1, kNumActions});
  linear(gemm, {h, 1, G}, weights_.critic, weights_.critic_b, {&out->value, 1, 1});
  // finite inputs and weights (the loader refuses NaN and infinite ones) can still overflow in
  // a product when the weights are huge: then the caller's hidden state is left as it was
  if (!all_finite(out->logits, std::size_t(kNumActions)) || !all_finite(&out->value, 1) || !all_finite(h, std::size_t(G))) {
    arena.release_to(mark);
    return fail(detail, TP_ERR_NOT_FINITE, "the policy's output is not a number: its weights overflow on this input");
  }
  std::memcpy(hidden, h, sizeof(float) * G);
  arena.release_to(mark);
  return TP_OK;
}

Status Policy::step(const float* obs, const float* goal, float* hidden, Arena& arena, GemmBackend backend,
                    PolicyOutput* out, ErrorDetail* detail) const {
  GemmContext gemm(backend);
  return step(obs, goal, hidden, arena, gemm, out, detail);
}

}  // namespace tp
