// Policy: recurrent AtariNet (paper section 4): conv stack, GRU cell, actor and critic heads.
#include "topoplan/models/policy.h"

#include <cmath>
#include <cstring>

#include "models/conv_stack.h"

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

Status PolicyConfig::validate(ErrorDetail* detail) const {
  auto bad = [&](const char* what, int v) {
    return fail(detail, TP_ERR_BAD_HYPERPARAMETER, "policy %s = %d is out of range", what, v);
  };
  if (channels < 1 || channels > 16) return bad("channels", channels);
  if (image < 36 || image > 512) return bad("image", image);
  if (fc < 1 || fc > 65536) return bad("fc", fc);
  if (hidden < 1 || hidden > 65536) return bad("hidden", hidden);
  if (goal_dim < 0 || goal_dim > 64) return bad("goal_dim", goal_dim);
  return TP_OK;
}

ModelSpec PolicyConfig::spec() const {
  ModelSpec s;
  s.kind = ModelKind::Policy;
  s.hparams = {{"channels", channels}, {"image", image}, {"fc", fc}, {"hidden", hidden}, {"goal_dim", goal_dim}};
  const int64_t side = conv_side(), G = hidden;
  s.tensors = {{"conv1.weight", {32, channels, 8, 8}, InitKind::Linear},
               {"conv1.bias", {32}, InitKind::Bias},
               {"conv2.weight", {64, 32, 4, 4}, InitKind::Linear},
               {"conv2.bias", {64}, InitKind::Bias},
               {"conv3.weight", {64, 64, 3, 3}, InitKind::Linear},
               {"conv3.bias", {64}, InitKind::Bias},
               {"fc.weight", {fc, 64 * side * side}, InitKind::Linear},
               {"fc.bias", {fc}, InitKind::Bias},
               {"gru.weight_ih_l0", {3 * G, fc + goal_dim}, InitKind::GruInput},
               {"gru.weight_hh_l0", {3 * G, G}, InitKind::GruHidden},
               {"gru.bias_ih_l0", {3 * G}, InitKind::GruBias},
               {"gru.bias_hh_l0", {3 * G}, InitKind::GruBias},
               {"actor.weight", {kNumActions, G}, InitKind::Linear},
               {"actor.bias", {kNumActions}, InitKind::Bias},
               {"critic.weight", {1, G}, InitKind::Linear},
               {"critic.bias", {1}, InitKind::Bias}};
  return s;
}

Status PolicyConfig::from_file(const WeightFile& file, PolicyConfig* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output config");
  if (file.kind() != ModelKind::Policy) {
    return fail(detail, TP_ERR_WRONG_MODEL_KIND, "the file holds a %s model, not a policy",
                model_kind_name(file.kind()));
  }
  PolicyConfig c;
  TP_RETURN_IF_ERROR(read_hparam(file, "channels", 1, 16, &c.channels, detail));
  TP_RETURN_IF_ERROR(read_hparam(file, "image", 36, 512, &c.image, detail));
  TP_RETURN_IF_ERROR(read_hparam(file, "fc", 1, 65536, &c.fc, detail));
  TP_RETURN_IF_ERROR(read_hparam(file, "hidden", 1, 65536, &c.hidden, detail));
  TP_RETURN_IF_ERROR(read_hparam(file, "goal_dim", 0, 64, &c.goal_dim, detail));
  TP_RETURN_IF_ERROR(c.validate(detail));
  *out = c;
  return TP_OK;
}

double PolicyConfig::flops() const {
  const double G = hidden;
  return detail::conv_stack_flops(detail::conv_stack_shape(channels, image, fc)) +
         2.0 * 3.0 * G * (fc + goal_dim) + 2.0 * 3.0 * G * G + 2.0 * G * (kNumActions + 1);
}

Status PolicyWeights::bind(const PolicyConfig& config, const WeightFile& file, PolicyWeights* out,
                           ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output weights");
  TP_RETURN_IF_ERROR(config.validate(detail));
  TP_RETURN_IF_ERROR(validate_tensors(config.spec(), file, detail));
  auto t = [&](const char* name) { return file.find(name); };
  PolicyWeights w;
  const char* convs[3][2] = {{"conv1.weight", "conv1.bias"}, {"conv2.weight", "conv2.bias"},
                             {"conv3.weight", "conv3.bias"}};
  for (int l = 0; l < 3; ++l) {
    w.conv_w[l] = t(convs[l][0])->f32();
    w.conv_b[l] = t(convs[l][1])->f32();
  }
  w.fc = t("fc.weight")->matrix();
  w.fc_b = t("fc.bias")->f32();
  w.gru.weight_ih = t("gru.weight_ih_l0")->matrix();
  w.gru.weight_hh = t("gru.weight_hh_l0")->matrix();
  w.gru.bias_ih = t("gru.bias_ih_l0")->f32();
  w.gru.bias_hh = t("gru.bias_hh_l0")->f32();
  w.actor = t("actor.weight")->matrix();
  w.actor_b = t("actor.bias")->f32();
  w.critic = t("critic.weight")->matrix();
  w.critic_b = t("critic.bias")->f32();
  *out = w;
  return TP_OK;
}

Status Policy::load(const WeightFile& file, std::unique_ptr<Policy>* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output model");
  PolicyConfig config;
  TP_RETURN_IF_ERROR(PolicyConfig::from_file(file, &config, detail));
  PolicyWeights weights;
  TP_RETURN_IF_ERROR(PolicyWeights::bind(config, file, &weights, detail));
  out->reset(new Policy(config, weights));
  return TP_OK;
}

namespace {

std::size_t round_bytes(std::size_t floats) {
  return (floats * sizeof(float) + Arena::kAlignment - 1) / Arena::kAlignment * Arena::kAlignment;
}

bool finite(const float* p, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(p[i])) return false;
  }
  return true;
}

}  // namespace

std::size_t Policy::workspace_bytes() const {
  const auto shape = detail::conv_stack_shape(config_.channels, config_.image, config_.fc);
  const int G = config_.hidden;
  // [z, goal] stays alive while the conv stack runs, then the GRU cell's scratch
  return round_bytes(std::size_t(config_.fc + config_.goal_dim)) + round_bytes(std::size_t(G)) +
         std::max(detail::conv_stack_scratch_bytes(shape),
                  gru_sequence_scratch_floats(G, 1, 1) * sizeof(float) + 2 * Arena::kAlignment) +
         2 * Arena::kAlignment;
}

Status Policy::step(const float* obs, const float* goal, float* hidden, Arena& arena, GemmContext& gemm,
                    PolicyOutput* out, ErrorDetail* detail) const {
  const PolicyConfig& c = config_;
  if (obs == nullptr || hidden == nullptr || out == nullptr) {
    return fail(detail, TP_ERR_NULL_ARGUMENT, "null observation, hidden state or output");
  }
  if (c.goal_dim > 0 && goal == nullptr) {
    return fail(detail, TP_ERR_NULL_ARGUMENT, "the policy takes a %d-dim goal, got null", c.goal_dim);
  }
  const std::size_t count = std::size_t(c.channels) * c.image * c.image;
  if (!finite(obs, count)) return fail(detail, TP_ERR_NOT_FINITE, "the observation has a non-finite value");
  if (c.goal_dim > 0 && !finite(goal, std::size_t(c.goal_dim))) {
    return fail(detail, TP_ERR_NOT_FINITE, "the goal is not finite");
  }
  if (!finite(hidden, std::size_t(c.hidden))) return fail(detail, TP_ERR_NOT_FINITE, "the hidden state is not finite");
  const std::size_t need = workspace_bytes();
  if (arena.counting() || arena.capacity() < arena.used() || arena.capacity() - arena.used() < need) {
    return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "the arena has less than the %zu bytes a policy step needs", need);
  }
  const std::size_t mark = arena.used();
  const int F = c.fc, G = c.hidden;
  float* in = arena.floats(std::size_t(F + c.goal_dim));
  float* h = arena.floats(std::size_t(G));
  // z = ReLU(fc(conv stack(obs))), then the GRU over [z, goal]
  const auto shape = detail::conv_stack_shape(c.channels, c.image, F);
  const detail::ConvStackWeights w{weights_.conv_w, weights_.conv_b, weights_.fc, weights_.fc_b};
  if (!detail::conv_stack_forward(gemm, shape, w, obs, arena, in)) {
    arena.release_to(mark);
    return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "the arena is too small for the policy");
  }
  if (c.goal_dim > 0) std::memcpy(in + F, goal, sizeof(float) * c.goal_dim);
  std::memcpy(h, hidden, sizeof(float) * G);
  gru_cell(gemm, weights_.gru, {in, 1, F + c.goal_dim}, {h, 1, G}, arena);
  linear(gemm, {h, 1, G}, weights_.actor, weights_.actor_b, {out->logits, 1, kNumActions});
  linear(gemm, {h, 1, G}, weights_.critic, weights_.critic_b, {&out->value, 1, 1});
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
