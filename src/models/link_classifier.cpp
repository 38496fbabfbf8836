// LinkClassifier (paper section 3.3): observation encoder + f_link head.
#include "topoplan/models/link_classifier.h"

#include <cmath>
#include <cstring>

#include "models/conv_int8.h"
#include "models/conv_stack.h"
#include "topoplan/models/model_spec.h"

namespace tp {

LinkConfig LinkConfig::paper() { return LinkConfig{}; }

LinkConfig LinkConfig::embedded() {
  LinkConfig c;
  c.K = 64;
  c.link_hidden = 64;
  return c;
}

bool LinkConfig::named(const char* name, LinkConfig* out) { return named_config(name, out); }

int LinkConfig::conv_side() const { return detail::conv_stack_side(image); }

Status LinkConfig::validate(ErrorDetail* detail) const { return check_hparam_ranges(*this, detail); }

namespace {

// The link classifier's tensors in file order, each with the view of `w` it binds: the one list
// behind spec() (validation, init) and LinkWeights::from_tensors.
std::vector<TensorSlot> link_slots(const LinkConfig& c, LinkWeights* w) {
  const int64_t K = c.K, L = c.link_hidden;
  std::vector<TensorSlot> t = detail::conv_stack_slots(
      "encoder.", detail::conv_stack_shape(c.channels, c.image, c.K), w->conv_w, w->conv_b, &w->fc, &w->fc_b);
  t.push_back({"link.0.weight", {L, 2 * K + kRelativePoseDim}, InitKind::Linear, &w->link0});
  t.push_back({"link.0.bias", {L}, InitKind::Bias, &w->link0_b});
  t.push_back({"link.2.weight", {1, L}, InitKind::Linear, &w->link1});
  t.push_back({"link.2.bias", {1}, InitKind::Bias, &w->link1_b});
  return t;
}

}  // namespace

ModelSpec LinkConfig::spec() const {
  LinkWeights unbound;
  return {kKind, hparam_values(*this), slot_specs(link_slots(*this, &unbound))};
}

Status LinkConfig::from_file(const WeightFile& file, LinkConfig* out, ErrorDetail* detail) {
  return config_from_file(file, out, detail);
}

double LinkConfig::encoder_flops() const {
  return detail::conv_stack_flops(detail::conv_stack_shape(channels, image, K));
}

double LinkConfig::link_flops() const {
  return 2.0 * link_hidden * (2.0 * K + kRelativePoseDim) + 2.0 * link_hidden;
}

Status LinkWeights::bind(const LinkConfig& config, const WeightFile& file, LinkWeights* out,
                         ErrorDetail* detail) {
  return bind_weights(config, file, out, detail);
}

LinkWeights LinkWeights::from_tensors(const LinkConfig& config, FunctionRef<MatView(const char*)> matrix) {
  LinkWeights w;
  bind_slots(link_slots(config, &w), matrix);
  return w;
}

void relative_pose(const float pose_i[3], const float pose_j[3], float out[kRelativePoseDim]) {
  // node j's position in node i's frame (x along i's heading) and the heading difference
  const double dx = double(pose_j[0]) - pose_i[0], dy = double(pose_j[1]) - pose_i[1];
  const double c = std::cos(double(pose_i[2])), s = std::sin(double(pose_i[2]));
  const double dth = double(pose_j[2]) - pose_i[2];
  out[0] = float(c * dx + s * dy);
  out[1] = float(-s * dx + c * dy);
  out[2] = float(std::cos(dth));
  out[3] = float(std::sin(dth));
}

Status LinkClassifier::load(const WeightFile& file, std::unique_ptr<LinkClassifier>* out,
                            ErrorDetail* detail) {
  return load_conv_model<LinkClassifier, LinkInt8>(file, "link classifier", out, detail);
}

LinkClassifier::LinkClassifier(const LinkConfig& config, std::shared_ptr<const LinkInt8> tables)
    : config_(config), int8_(std::move(tables)) {}

std::size_t LinkClassifier::workspace_bytes() const {
  if (quantized()) return std::max(link_int8_encode_bytes(config_), link_int8_head_bytes(config_));
  const auto shape = detail::conv_stack_shape(config_.channels, config_.image, config_.K);
  const std::size_t head = (std::size_t(2 * config_.K + kRelativePoseDim) + config_.link_hidden + 1) *
                               sizeof(float) + 3 * Arena::kAlignment;
  return std::max(detail::conv_stack_scratch_bytes(shape), head);
}

Status LinkClassifier::encode(const float* obs, Arena& arena, GemmContext& gemm, float* features,
                              ErrorDetail* detail, ConvTap* tap) const {
  if (obs == nullptr || features == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "null observation or output");
  const std::size_t count = std::size_t(config_.channels) * config_.image * config_.image;
  if (!all_finite(obs, count)) return fail(detail, TP_ERR_NOT_FINITE, "the observation has a non-finite value");
  if (!arena.has_room(workspace_bytes())) {
    return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "the arena has less than the %zu bytes the encoder needs",
                workspace_bytes());
  }
  if (quantized()) {
    if (tap != nullptr) return fail(detail, TP_ERR_INVALID_ARGUMENT, "a calibration tap needs the float model");
    if (!link_int8_encode(*int8_, obs, arena, features))
      return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "the arena is too small for the encoder");
    return TP_OK;
  }
  const auto shape = detail::conv_stack_shape(config_.channels, config_.image, config_.K);
  const detail::ConvStackWeights w{weights_.conv_w, weights_.conv_b, weights_.fc, weights_.fc_b};
  if (!detail::conv_stack_forward(gemm, shape, w, obs, arena, features, tap)) {
    return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "the arena is too small for the encoder");
  }
  return TP_OK;
}

Status LinkClassifier::encode(const float* obs, Arena& arena, GemmBackend backend, float* features,
                              ErrorDetail* detail) const {
  GemmContext gemm(backend);
  return encode(obs, arena, gemm, features, detail);
}

Status LinkClassifier::link_probability(const float* feature_i, const float* feature_j,
                                        const float pose_ij[kRelativePoseDim], Arena& arena,
                                        GemmContext& gemm, float* probability, ErrorDetail* detail,
                                        float* logit, ConvTap* tap) const {
  if (feature_i == nullptr || feature_j == nullptr || pose_ij == nullptr || probability == nullptr) {
    return fail(detail, TP_ERR_NULL_ARGUMENT, "null feature, pose or output");
  }
  const int K = config_.K, L = config_.link_hidden, in = 2 * K + kRelativePoseDim;
  if (!all_finite(feature_i, K) || !all_finite(feature_j, K) || !all_finite(pose_ij, kRelativePoseDim)) {
    return fail(detail, TP_ERR_NOT_FINITE, "a feature or the pose is not finite");
  }
  if (!arena.has_room(workspace_bytes())) {
    return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "the arena has less than the %zu bytes f_link needs",
                workspace_bytes());
  }
  float value = 0.0f;
  if (quantized()) {
    if (tap != nullptr) return fail(detail, TP_ERR_INVALID_ARGUMENT, "a calibration tap needs the float model");
    if (!link_int8_logit(*int8_, feature_i, feature_j, pose_ij, arena, &value))
      return fail(detail, TP_ERR_BUFFER_TOO_SMALL, "the arena is too small for f_link");
  } else {
    const std::size_t mark = arena.used();
    float* z = arena.floats(in);
    float* hidden = arena.floats(L);
    float* out = arena.floats(1);
    // f_link([v_i, v_j, pose_ij]) = sigmoid(W2 ReLU(W1 z + b1) + b2)
    std::memcpy(z, feature_i, sizeof(float) * K);
    std::memcpy(z + K, feature_j, sizeof(float) * K);
    std::memcpy(z + 2 * K, pose_ij, sizeof(float) * kRelativePoseDim);
    linear(gemm, {z, 1, in}, weights_.link0, weights_.link0_b, {hidden, 1, L});
    relu_inplace(hidden, L);
    if (tap != nullptr) tap->values(ConvAct::LinkHidden, hidden, L);
    linear(gemm, {hidden, 1, L}, weights_.link1, weights_.link1_b, {out, 1, 1});
    value = out[0];
    arena.release_to(mark);
  }
  // finite inputs and weights (the loader refuses NaN and infinite ones) give a NaN or infinite
  // logit only when huge weights overflow in a product: an error, not a probability of NaN
  if (!std::isfinite(value))
    return fail(detail, TP_ERR_NOT_FINITE, "f_link's output is not a number: its weights overflow on this input");
  if (logit != nullptr) *logit = value;
  *probability = 1.0f / (1.0f + std::exp(-value));
  return TP_OK;
}

Status LinkClassifier::link_probability(const float* feature_i, const float* feature_j,
                                        const float pose_ij[kRelativePoseDim], Arena& arena,
                                        GemmBackend backend, float* probability, ErrorDetail* detail) const {
  GemmContext gemm(backend);
  return link_probability(feature_i, feature_j, pose_ij, arena, gemm, probability, detail, nullptr);
}

}  // namespace tp
