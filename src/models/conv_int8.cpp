// The int8 link classifier and policy (topoplan/models/conv_quant.h): the quantized files' specs,
// the tables derived from them at load, and the integer forward passes.
#include "models/conv_int8.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace tp {

// ---- the files -------------------------------------------------------------------------------

const char* conv_act_name(ConvAct act) {
  switch (act) {
    case ConvAct::Conv1: return "conv1";
    case ConvAct::Conv2: return "conv2";
    case ConvAct::Conv3: return "conv3";
    case ConvAct::Feature: return "feature";
    case ConvAct::LinkHidden: return "link_hidden";
  }
  return "?";
}

int64_t conv_quant_scheme(const WeightFile& file) {
  int64_t v = 0;
  return file.hparam(kConvQuantKey, &v) ? v : 0;
}

namespace {

ModelSpec int8_spec(const ModelSpec& fspec, int channels, int acts, int aux) {
  ModelSpec spec{fspec.kind, fspec.hparams, {}};
  spec.non_finite = TP_ERR_BAD_QUANTIZATION;  // its f32 tensors: biases and steps
  for (const TensorSpec& t : fspec.tensors) {
    const bool matrix = t.init == InitKind::Linear || t.init == InitKind::GruInput || t.init == InitKind::GruHidden;
    spec.tensors.push_back({t.name, t.shape, t.init, matrix ? DType::I8 : DType::F32, matrix});
  }
  spec.tensors.push_back({kConvInputScaleTensor, {channels}, InitKind::Bias, DType::F32, false});
  spec.tensors.push_back({kConvActScaleTensor, {acts}, InitKind::Bias, DType::F32, false});
  if (aux > 0) spec.tensors.push_back({kConvAuxScaleTensor, {aux}, InitKind::Bias, DType::F32, false});
  spec.hparams.push_back({kConvQuantKey, kConvQuantScheme});
  return spec;
}

}  // namespace

ModelSpec link_int8_spec(const LinkConfig& c) {
  return int8_spec(c.spec(), c.channels, kLinkActCount, kRelativePoseDim);
}

ModelSpec policy_int8_spec(const PolicyConfig& c) {
  return int8_spec(c.spec(), c.channels, kPolicyActCount, c.goal_dim);
}

// ---- the tables ------------------------------------------------------------------------------

namespace {

constexpr double kQ12 = 4096.0;
constexpr fixed::QuantOutput kRelu{kConvActZeroPoint, -128, 127};

// `n` positive finite steps from the f32 tensor `name`.
Status read_steps(const WeightFile& file, const char* name, int n, float* out, ErrorDetail* detail) {
  const float* s = file.find(name)->f32();
  for (int k = 0; k < n; ++k) {
    if (!(std::isfinite(s[k]) && s[k] > 0.0f)) {
      return fail(detail, TP_ERR_BAD_QUANTIZATION, "%s[%d]: step %g is not a positive finite number", name, k,
                  double(s[k]));
    }
    out[k] = s[k];
  }
  return TP_OK;
}

// A layer whose per-channel scales are its accumulators' steps (conv_quant.h): requantized by
// scale[o] * out_factor, the input zero points `zero` (in entries) folded into the bias.
Status make_conv_layer(const WeightFile& file, const std::string& weight, const std::string& bias, double out_factor,
                       const std::vector<int32_t>& zero, QuantLayer* out, ErrorDetail* detail) {
  const TensorInfo& w = *file.find(weight.c_str());
  TP_RETURN_IF_ERROR(make_layer(w, file.find(bias.c_str()), 1.0, out_factor, out, detail));
  TP_RETURN_IF_ERROR(fold_input_zero_points(w.name.c_str(), zero.data(), out, detail));
  pack_for_host(out);
  return TP_OK;
}

// The same for the layer <name>.weight / <name>.bias.
Status make_conv_layer(const WeightFile& file, const std::string& name, double out_factor,
                       const std::vector<int32_t>& zero, QuantLayer* out, ErrorDetail* detail) {
  return make_conv_layer(file, name + ".weight", name + ".bias", out_factor, zero, out, detail);
}

std::vector<int32_t> zeros(int relu_columns, int symmetric_columns) {
  std::vector<int32_t> z(std::size_t(relu_columns), kConvActZeroPoint);
  z.resize(std::size_t(relu_columns + symmetric_columns), 0);
  return z;
}

Status make_stack(const WeightFile& file, const std::string& prefix, const detail::ConvStackShape& shape,
                  ConvStackInt8* out, ErrorDetail* detail) {
  out->shape = shape;
  out->input_scale.resize(std::size_t(shape.conv[0].in_c));
  TP_RETURN_IF_ERROR(read_steps(file, kConvInputScaleTensor, shape.conv[0].in_c, out->input_scale.data(), detail));
  TP_RETURN_IF_ERROR(read_steps(file, kConvActScaleTensor, kPolicyActCount, out->act, detail));
  for (int l = 0; l < 3; ++l) {
    const Conv2dShape& c = shape.conv[l];
    TP_RETURN_IF_ERROR(make_conv_layer(file, prefix + "conv" + std::to_string(l + 1), 1.0 / out->act[l],
                                       zeros(c.in_c * c.kernel * c.kernel, 0), &out->conv[l], detail));
  }
  return make_conv_layer(file, prefix + "fc", 1.0 / out->act[int(ConvAct::Feature)], zeros(shape.flat, 0), &out->fc,
                         detail);
}

// The per-channel scales of a float-tail layer: its accumulators' steps.
void acc_steps(const WeightFile& file, const char* name, float* out, int n) {
  const TensorInfo& w = *file.find(name);
  for (int o = 0; o < n; ++o) out[o] = w.quant.scale[o];
}

}  // namespace

Status LinkInt8::from_file(const LinkConfig& c, const WeightFile& file, std::shared_ptr<const LinkInt8>* out,
                           ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output tables");
  TP_RETURN_IF_ERROR(validate_tensors(link_int8_spec(c), file, detail));
  auto q = std::make_shared<LinkInt8>();
  TP_RETURN_IF_ERROR(
      make_stack(file, "encoder.", detail::conv_stack_shape(c.channels, c.image, c.K), &q->stack, detail));
  float act[kLinkActCount];
  TP_RETURN_IF_ERROR(read_steps(file, kConvActScaleTensor, kLinkActCount, act, detail));
  q->hidden_scale = act[int(ConvAct::LinkHidden)];
  TP_RETURN_IF_ERROR(read_steps(file, kConvAuxScaleTensor, kRelativePoseDim, q->pose_scale, detail));
  TP_RETURN_IF_ERROR(make_conv_layer(file, "link.0", 1.0 / q->hidden_scale, zeros(2 * c.K, kRelativePoseDim),
                                     &q->link0, detail));
  TP_RETURN_IF_ERROR(make_conv_layer(file, "link.2", 1.0, zeros(c.link_hidden, 0), &q->link1, detail));
  acc_steps(file, "link.2.weight", &q->logit_scale, 1);
  *out = std::move(q);
  return TP_OK;
}

Status PolicyInt8::from_file(const PolicyConfig& c, const WeightFile& file, std::shared_ptr<const PolicyInt8>* out,
                             ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output tables");
  TP_RETURN_IF_ERROR(validate_tensors(policy_int8_spec(c), file, detail));
  auto q = std::make_shared<PolicyInt8>();
  TP_RETURN_IF_ERROR(make_stack(file, "", detail::conv_stack_shape(c.channels, c.image, c.fc), &q->stack, detail));
  q->goal_scale.resize(std::size_t(c.goal_dim));
  if (c.goal_dim > 0)
    TP_RETURN_IF_ERROR(read_steps(file, kConvAuxScaleTensor, c.goal_dim, q->goal_scale.data(), detail));
  // the GRU's products straight to Q3.12 (its input [z, goal], its state rounded to int8); the
  // heads keep their accumulators
  TP_RETURN_IF_ERROR(make_conv_layer(file, "gru.weight_ih_l0", "gru.bias_ih_l0", kQ12, zeros(c.fc, c.goal_dim),
                                     &q->gru_ih, detail));
  TP_RETURN_IF_ERROR(
      make_conv_layer(file, "gru.weight_hh_l0", "gru.bias_hh_l0", kQ12, zeros(0, c.hidden), &q->gru_hh, detail));
  TP_RETURN_IF_ERROR(make_conv_layer(file, "actor", 1.0, zeros(0, c.hidden), &q->actor, detail));
  TP_RETURN_IF_ERROR(make_conv_layer(file, "critic", 1.0, zeros(0, c.hidden), &q->critic, detail));
  acc_steps(file, "actor.weight", q->actor_scale, kNumActions);
  acc_steps(file, "critic.weight", &q->critic_scale, 1);
  *out = std::move(q);
  return TP_OK;
}

// ---- forward ---------------------------------------------------------------------------------

namespace {

std::size_t aligned(std::size_t bytes) {
  return (bytes + Arena::kAlignment - 1) / Arena::kAlignment * Arena::kAlignment;
}

std::size_t plane(const Conv2dShape& c) { return std::size_t(c.out_c) * c.out_h() * c.out_w(); }

// The patch rows of the largest conv: what a host path gathers (conv2d_s8); the reference path,
// all a CPU without one has (Cortex-M), reads the input in place and needs none.
std::size_t conv_scratch_bytes(const detail::ConvStackShape& s) {
  if (fixed::best_quant_path() == fixed::QuantPath::Reference) return 0;
  std::size_t scratch = 0;
  for (const Conv2dShape& c : s.conv) scratch = std::max(scratch, fixed::conv2d_s8_scratch_bytes(c));
  return scratch;
}

std::size_t stack_bytes(const detail::ConvStackShape& s) {
  const std::size_t scratch = conv_scratch_bytes(s);
  const Conv2dShape& c0 = s.conv[0];
  return aligned(std::size_t(c0.in_c) * c0.in_h * c0.in_w) + aligned(plane(s.conv[0])) + aligned(plane(s.conv[1])) +
         aligned(plane(s.conv[2])) + aligned(scratch) + 6 * Arena::kAlignment;
}

int8_t s8(double v, int32_t lo, int32_t hi) {
  const double q = std::floor(v + 0.5);
  return int8_t(q < lo ? lo : q > hi ? hi : q);
}

// obs -> int8 feature [shape.out] (zero point -128); the arena has stack_bytes().
void stack_forward(const ConvStackInt8& q, fixed::QuantPath path, const float* obs, Arena& arena, int8_t* out) {
  const detail::ConvStackShape& s = q.shape;
  const Conv2dShape& c0 = s.conv[0];
  const std::size_t mark = arena.used();
  const std::size_t per_channel = std::size_t(c0.in_h) * c0.in_w;
  int8_t* x = static_cast<int8_t*>(arena.allocate(per_channel * c0.in_c));
  int8_t* planes[3];
  for (int l = 0; l < 3; ++l) planes[l] = static_cast<int8_t*>(arena.allocate(plane(s.conv[l])));
  const std::size_t scratch_bytes = conv_scratch_bytes(s);
  int8_t* scratch = scratch_bytes > 0 ? static_cast<int8_t*>(arena.allocate(scratch_bytes)) : nullptr;
  for (int ch = 0; ch < c0.in_c; ++ch) {
    const double inv = 1.0 / double(q.input_scale[std::size_t(ch)]);
    const float* src = obs + std::size_t(ch) * per_channel;
    int8_t* dst = x + std::size_t(ch) * per_channel;
    fixed::quantize_s8(path, src, int64_t(per_channel), inv, kConvActZeroPoint, -128, 127, dst);
  }
  const int8_t* in = x;
  for (int l = 0; l < 3; ++l) {
    fixed::conv2d_s8(path, s.conv[l], q.conv[l].view(), in, 0, kRelu, planes[l], scratch);
    in = planes[l];
  }
  // the flattened CHW planes are the fc input, as the float stack's
  fixed::linear_s8(path, q.fc.view(), in, 1, s.flat, 0, kRelu, out, s.out);
  arena.release_to(mark);
}

// acc * step for each output of a float-tail layer over int8 x
void accumulators(const QuantLayer& layer, const int8_t* x, const float* step, float* out) {
  const fixed::QuantLinear v = layer.view();
  for (int o = 0; o < layer.out; ++o) out[o] = float(double(fixed::linear_accumulator(v, x, 0, o)) * double(step[o]));
}

}  // namespace

namespace {

// The arena bytes of an encode (the stack and its int8 feature) and of an f_link head pass.
std::size_t encode_bytes(const detail::ConvStackShape& s) {
  return stack_bytes(s) + aligned(std::size_t(s.out)) + Arena::kAlignment;
}
std::size_t head_bytes(int K, int L) {
  return aligned(std::size_t(2 * K + kRelativePoseDim)) + aligned(std::size_t(L)) + 2 * Arena::kAlignment;
}

}  // namespace

std::size_t link_int8_encode_bytes(const LinkConfig& c) {
  return encode_bytes(detail::conv_stack_shape(c.channels, c.image, c.K));
}

std::size_t link_int8_head_bytes(const LinkConfig& c) { return head_bytes(c.K, c.link_hidden); }

std::size_t policy_int8_step_bytes(const PolicyConfig& c) {
  const std::size_t G = std::size_t(c.hidden);
  return stack_bytes(detail::conv_stack_shape(c.channels, c.image, c.fc)) + aligned(std::size_t(c.fc + c.goal_dim)) +
         aligned(2 * G) + aligned(G) + 2 * aligned(4 * 3 * G) + 5 * Arena::kAlignment;
}

bool link_int8_encode(const LinkInt8& q, const float* obs, Arena& arena, float* features) {
  const int K = q.stack.shape.out;
  const std::size_t mark = arena.used();
  if (!arena.has_room(encode_bytes(q.stack.shape))) return false;
  int8_t* v = static_cast<int8_t*>(arena.allocate(std::size_t(K)));
  stack_forward(q.stack, q.path, obs, arena, v);
  const float step = q.stack.act[int(ConvAct::Feature)];
  for (int k = 0; k < K; ++k) features[k] = step * float(int32_t(v[k]) - kConvActZeroPoint);
  arena.release_to(mark);
  return true;
}

bool link_int8_logit(const LinkInt8& q, const float* feature_i, const float* feature_j,
                     const float pose_ij[kRelativePoseDim], Arena& arena, float* logit) {
  const int K = q.stack.shape.out, L = q.link0.out;
  const std::size_t mark = arena.used();
  if (!arena.has_room(head_bytes(K, L))) return false;
  int8_t* z = static_cast<int8_t*>(arena.allocate(std::size_t(2 * K + kRelativePoseDim)));
  int8_t* hidden = static_cast<int8_t*>(arena.allocate(std::size_t(L)));
  // the features back to their int8 steps (exact for features link_int8_encode gave), the pose
  // symmetric
  const double inv = 1.0 / double(q.stack.act[int(ConvAct::Feature)]);
  fixed::quantize_s8(q.path, feature_i, K, inv, kConvActZeroPoint, -128, 127, z);
  fixed::quantize_s8(q.path, feature_j, K, inv, kConvActZeroPoint, -128, 127, z + K);
  for (int k = 0; k < kRelativePoseDim; ++k) z[2 * K + k] = s8(double(pose_ij[k]) / double(q.pose_scale[k]), -127, 127);
  fixed::linear_s8(q.path, q.link0.view(), z, 1, 2 * K + kRelativePoseDim, 0, kRelu, hidden, L);
  accumulators(q.link1, hidden, &q.logit_scale, logit);
  arena.release_to(mark);
  return true;
}

bool policy_int8_step(const PolicyInt8& q, const PolicyConfig& c, const float* obs, const float* goal, float* hidden,
                      Arena& arena, PolicyOutput* out) {
  const int F = c.fc, G = c.hidden;
  const std::size_t mark = arena.used();
  if (!arena.has_room(policy_int8_step_bytes(c))) return false;
  int8_t* in = static_cast<int8_t*>(arena.allocate(std::size_t(F + c.goal_dim)));
  int16_t* h = static_cast<int16_t*>(arena.allocate(2 * std::size_t(G)));
  int8_t* h8 = static_cast<int8_t*>(arena.allocate(std::size_t(G)));
  int32_t* gi = static_cast<int32_t*>(arena.allocate(4 * 3 * std::size_t(G)));
  int32_t* gh = static_cast<int32_t*>(arena.allocate(4 * 3 * std::size_t(G)));
  stack_forward(q.stack, q.path, obs, arena, in);
  for (int k = 0; k < c.goal_dim; ++k)
    in[F + k] = s8(double(goal[k]) / double(q.goal_scale[std::size_t(k)]), -127, 127);
  for (int k = 0; k < G; ++k) {
    const double v = std::floor(double(hidden[k]) * 32768.0 + 0.5);
    h[k] = int16_t(v > 32767.0 ? 32767 : v < -32768.0 ? -32768 : v);
  }
  // h' = GRU([z, goal], h) in fixed point (qkernels.h), the heads on the new state
  fixed::q15_to_s8(h, h8, G);
  fixed::linear_q12_s32(q.path, q.gru_ih.view(), in, 1, F + c.goal_dim, 0, gi, 3 * G);
  fixed::linear_q12_s32(q.path, q.gru_hh.view(), h8, 1, G, 0, gh, 3 * G);
  fixed::gru_gates_q15_wide_ref(gi, gh, h, h, 1, G);
  fixed::q15_to_s8(h, h8, G);
  accumulators(q.actor, h8, q.actor_scale, out->logits);
  accumulators(q.critic, h8, &q.critic_scale, &out->value);
  for (int k = 0; k < G; ++k) hidden[k] = float(h[k]) / 32768.0f;
  arena.release_to(mark);
  return true;
}

}  // namespace tp
