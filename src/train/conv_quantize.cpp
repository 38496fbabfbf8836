#include "train/conv_quantize.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <string>

#include "models/conv_stack.h"
#include "topoplan/core/arena.h"
#include "topoplan/nn/kernels.h"
#include "train/policy_eval.h"

namespace tp::train {
namespace {

class RangeTap : public ConvTap {
 public:
  explicit RangeTap(ConvCalibration* c) : c_(c) {}
  void values(ConvAct act, const float* data, int64_t n) override {
    ActRange& r = c_->act[int(act)];
    for (int64_t k = 0; k < n; ++k) r.see(double(data[k]));
  }

 private:
  ConvCalibration* c_;
};

// The observation's and the aux input's ranges, per channel / component.
void see_observation(const float* obs, int channels, std::size_t per_channel, ConvCalibration* c) {
  for (int ch = 0; ch < channels; ++ch) {
    const float* plane = obs + std::size_t(ch) * per_channel;
    for (std::size_t k = 0; k < per_channel; ++k) c->input[std::size_t(ch)].see(double(plane[k]));
  }
}

void see_aux(const float* v, int n, ConvCalibration* c) {
  for (int k = 0; k < n; ++k) c->aux[std::size_t(k)].see(double(v[k]));
}

float relu_step(const ActRange& r) { return r.hi > 0.0 ? float(r.hi / 255.0) : 1.0f / 255.0f; }

}  // namespace

std::vector<float> act_steps(const ConvCalibration& calib, int count) {
  std::vector<float> s(static_cast<std::size_t>(count));
  for (int a = 0; a < count; ++a) s[std::size_t(a)] = relu_step(calib.act[a]);
  return s;
}

std::vector<float> input_steps(const ConvCalibration& calib) {
  std::vector<float> s;
  for (const ActRange& r : calib.input) s.push_back(relu_step(r));
  return s;
}

std::vector<float> aux_steps(const ConvCalibration& calib) {
  std::vector<float> s;
  for (const ActRange& r : calib.aux) {
    const double m = std::max(-r.lo, r.hi);
    s.push_back(m > 0.0 ? float(m / 127.0) : 1.0f / 127.0f);
  }
  return s;
}

Status calibrate_link(const LinkClassifier& model, const data::ExplorationHeader& header,
                      const std::vector<data::ExplorationWorld>& worlds, ConvCalibration* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output calibration");
  if (model.quantized()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "calibration needs the float model");
  const LinkConfig& c = model.config();
  if (header.image_width != c.image || header.image_height != c.image || c.channels != 4) {
    return fail(detail, TP_ERR_SIZE_MISMATCH, "the data's %d x %d RGB-D views are not the model's %d x %d x %d",
                header.image_width, header.image_height, c.channels, c.image, c.image);
  }
  ConvCalibration calib;
  calib.input.resize(std::size_t(c.channels));
  calib.aux.resize(kRelativePoseDim);
  RangeTap tap(&calib);
  GemmContext gemm(default_gemm_backend());
  const std::size_t bytes = model.workspace_bytes();
  AlignedBuffer memory = allocate_aligned(bytes);
  Arena arena(memory.get(), bytes);
  const std::size_t per_channel = std::size_t(c.image) * c.image;
  std::vector<float> obs(per_channel * std::size_t(c.channels)), features;
  for (const data::ExplorationWorld& w : worlds) {
    features.assign(std::size_t(w.views()) * c.K, 0.0f);
    for (int v = 0; v < w.views(); ++v) {
      data::unpack_observation(w, header, v, obs.data());
      see_observation(obs.data(), c.channels, per_channel, &calib);
      arena.reset();
      TP_RETURN_IF_ERROR(model.encode(obs.data(), arena, gemm, features.data() + std::size_t(v) * c.K, detail, &tap));
      ++calib.observations;
    }
    for (const data::LinkPair& p : w.pairs) {
      float pose[kRelativePoseDim], probability = 0.0f;
      relative_pose(&w.poses[std::size_t(p.i) * 3], &w.poses[std::size_t(p.j) * 3], pose);
      see_aux(pose, kRelativePoseDim, &calib);
      arena.reset();
      TP_RETURN_IF_ERROR(model.link_probability(features.data() + std::size_t(p.i) * c.K,
                                                features.data() + std::size_t(p.j) * c.K, pose, arena, gemm,
                                                &probability, detail, nullptr, &tap));
      ++calib.pairs;
    }
  }
  *out = std::move(calib);
  return TP_OK;
}

namespace {

class CalibrationHook : public PolicyStepHook {
 public:
  CalibrationHook(const PolicyConfig& c, ConvCalibration* calib) : c_(c), calib_(calib), tap_(calib) {}
  Status before_step(const float* obs, const float* goal, ConvTap** tap, ErrorDetail*) override {
    see_observation(obs, c_.channels, std::size_t(c_.image) * c_.image, calib_);
    see_aux(goal, c_.goal_dim, calib_);
    ++calib_->observations;
    *tap = &tap_;
    return TP_OK;
  }
  void after_step(const PolicyOutput&, Action) override {}

 private:
  const PolicyConfig& c_;
  ConvCalibration* calib_;
  RangeTap tap_;
};

}  // namespace

Status calibrate_policy(const Policy& model, const sim::EnvConfig& env, int episodes, uint64_t seed,
                        ConvCalibration* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output calibration");
  if (model.quantized()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "calibration needs the float model");
  ConvCalibration calib;
  calib.input.resize(std::size_t(model.config().channels));
  calib.aux.resize(std::size_t(model.config().goal_dim));
  CalibrationHook hook(model.config(), &calib);
  PolicyEvaluation unused;
  TP_RETURN_IF_ERROR(
      evaluate_point_goal(&model, EvalAgent::PolicyGreedy, env, episodes, seed, 1, 0.0f, &unused, detail, &hook));
  *out = std::move(calib);
  return TP_OK;
}

namespace {

// Writes the spec's tensors: per-channel matrices quantized with their columns' input steps
// (`column_step(name, k)`), the other f32 tensors copied from `file` or given by `steps`.
Status write_int8(const WeightFile& file, const ModelSpec& spec, ModelKind kind,
                  const std::function<double(const std::string&, int64_t)>& column_step,
                  const std::function<const float*(const std::string&)>& steps, WeightWriter* out,
                  ErrorDetail* detail) {
  WeightWriter w(kind);
  for (const HParam& h : spec.hparams) TP_RETURN_IF_ERROR(w.set_hparam(h.key, h.value, detail));
  std::vector<int8_t> q;
  std::vector<float> scale, scaled;
  for (const TensorSpec& t : spec.tensors) {
    if (const float* s = steps(t.name)) {
      TP_RETURN_IF_ERROR(w.add_f32(t.name, t.shape, s, detail));
      continue;
    }
    const TensorInfo& f = *file.find(t.name.c_str());
    if (!t.per_channel) {
      TP_RETURN_IF_ERROR(w.add_f32(t.name, t.shape, f.f32(), detail));
      continue;
    }
    const int64_t rows = f.shape[0], cols = f.numel() / rows;
    scaled.resize(std::size_t(f.numel()));
    float largest = 0.0f;
    for (int64_t k = 0; k < cols; ++k) {
      const double step = column_step(t.name, k);
      for (int64_t o = 0; o < rows; ++o) {
        const float v = float(double(f.f32()[o * cols + k]) * step);
        scaled[std::size_t(o * cols + k)] = v;
        largest = std::max(largest, std::fabs(v));
      }
    }
    const float floor_scale = largest > 0.0f ? largest / 127.0f / 256.0f : 1.0f / 127.0f;
    quantize_rows(scaled.data(), rows, cols, 0, cols, 127.0f, floor_scale, &q, &scale);
    const std::vector<int32_t> zero(std::size_t(rows), 0);
    TP_RETURN_IF_ERROR(w.add_quantized(t.name, DType::I8, t.shape, q.data(), 0, scale.data(), zero.data(), detail));
  }
  *out = std::move(w);
  return TP_OK;
}

// The calibrated steps a quantized file stores under `name`, or null for a tensor of the model.
const float* step_tensor(const std::string& name, const std::vector<float>& input, const std::vector<float>& act,
                         const std::vector<float>& aux) {
  if (name == kConvInputScaleTensor) return input.data();
  if (name == kConvActScaleTensor) return act.data();
  if (name == kConvAuxScaleTensor) return aux.data();
  return nullptr;
}

constexpr double kState8 = 1.0 / 128.0;  // the GRU state rounded to int8 (qkernels.h q15_to_s8)

// The input step of column k of the conv stack's layer `layer` (1..3 convs, 4 fc).
double stack_step(int layer, int64_t k, const Conv2dShape& conv1, const std::vector<float>& input,
                  const std::vector<float>& act) {
  if (layer == 1) return input[std::size_t(k / (int64_t(conv1.kernel) * conv1.kernel))];
  return act[std::size_t(layer - 2)];
}

// 1..4 for <prefix>conv1..3 / <prefix>fc weights, 0 otherwise
int stack_layer(const std::string& name, const std::string& prefix) {
  for (int l = 1; l <= 3; ++l)
    if (name == prefix + "conv" + std::to_string(l) + ".weight") return l;
  return name == prefix + "fc.weight" ? 4 : 0;
}

}  // namespace

Status quantize_link(const WeightFile& file, const LinkConfig& c, const ConvCalibration& calib, WeightWriter* out,
                     ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output writer");
  TP_RETURN_IF_ERROR(validate_tensors(c.spec(), file, detail));
  if (calib.input.size() != std::size_t(c.channels) || calib.aux.size() != std::size_t(kRelativePoseDim))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "the calibration is not a link classifier's");
  const std::vector<float> input = input_steps(calib), act = act_steps(calib, kLinkActCount), aux = aux_steps(calib);
  const Conv2dShape conv1 = detail::conv_stack_shape(c.channels, c.image, c.K).conv[0];
  auto column = [&](const std::string& name, int64_t k) -> double {
    if (const int l = stack_layer(name, "encoder.")) return stack_step(l, k, conv1, input, act);
    if (name == "link.0.weight")
      return k < 2 * c.K ? act[int(ConvAct::Feature)] : aux[std::size_t(k - 2 * c.K)];
    return act[int(ConvAct::LinkHidden)];  // link.2
  };
  auto steps = [&](const std::string& name) { return step_tensor(name, input, act, aux); };
  WeightWriter w(ModelKind::LinkClassifier);
  TP_RETURN_IF_ERROR(write_int8(file, link_int8_spec(c), ModelKind::LinkClassifier, column, steps, &w, detail));
  *out = std::move(w);
  return TP_OK;
}

Status quantize_policy(const WeightFile& file, const PolicyConfig& c, const ConvCalibration& calib, WeightWriter* out,
                       ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output writer");
  TP_RETURN_IF_ERROR(validate_tensors(c.spec(), file, detail));
  if (calib.input.size() != std::size_t(c.channels) || calib.aux.size() != std::size_t(c.goal_dim))
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "the calibration is not this policy's");
  const std::vector<float> input = input_steps(calib), act = act_steps(calib, kPolicyActCount), aux = aux_steps(calib);
  const Conv2dShape conv1 = detail::conv_stack_shape(c.channels, c.image, c.fc).conv[0];
  auto column = [&](const std::string& name, int64_t k) -> double {
    if (const int l = stack_layer(name, "")) return stack_step(l, k, conv1, input, act);
    if (name == "gru.weight_ih_l0") return k < c.fc ? act[int(ConvAct::Feature)] : aux[std::size_t(k - c.fc)];
    return kState8;  // gru.weight_hh_l0, actor, critic
  };
  auto steps = [&](const std::string& name) { return step_tensor(name, input, act, aux); };
  WeightWriter w(ModelKind::Policy);
  TP_RETURN_IF_ERROR(write_int8(file, policy_int8_spec(c), ModelKind::Policy, column, steps, &w, detail));
  *out = std::move(w);
  return TP_OK;
}

namespace {

class AgreementHook : public PolicyStepHook {
 public:
  AgreementHook(const Policy& other, PolicyAgreement* out)
      : other_(other), out_(out), memory_(allocate_aligned(other.workspace_bytes())),
        arena_(memory_.get(), other.workspace_bytes()), gemm_(default_gemm_backend()),
        hidden_(std::size_t(other.config().hidden), 0.0f) {}
  void episode_start(int) override { std::fill(hidden_.begin(), hidden_.end(), 0.0f); }
  Status before_step(const float* obs, const float* goal, ConvTap** tap, ErrorDetail* detail) override {
    *tap = nullptr;
    arena_.reset();
    return other_.step(obs, goal, hidden_.data(), arena_, gemm_, &mine_, detail);
  }
  void after_step(const PolicyOutput& reference, Action action) override {
    ++out_->steps;
    if (greedy_action(mine_) == action) out_->action_agreement += 1.0;
    for (int a = 0; a < kNumActions; ++a) {
      const double e = std::fabs(double(mine_.logits[a]) - double(reference.logits[a]));
      out_->max_logit_error = std::max(out_->max_logit_error, e);
      out_->mean_logit_error += e / kNumActions;
    }
  }

 private:
  const Policy& other_;
  PolicyAgreement* out_;
  AlignedBuffer memory_;
  Arena arena_;
  GemmContext gemm_;
  std::vector<float> hidden_;
  PolicyOutput mine_{};
};

}  // namespace

Status compare_policies(const Policy& reference, const Policy& other, const sim::EnvConfig& env, int episodes,
                        uint64_t seed, PolicyAgreement* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output agreement");
  const PolicyConfig &a = reference.config(), &b = other.config();
  if (a.channels != b.channels || a.image != b.image || a.goal_dim != b.goal_dim)
    return fail(detail, TP_ERR_SIZE_MISMATCH, "the two policies read different observations or goals");
  PolicyAgreement r;
  AgreementHook hook(other, &r);
  PolicyEvaluation unused;
  TP_RETURN_IF_ERROR(
      evaluate_point_goal(&reference, EvalAgent::PolicyGreedy, env, episodes, seed, 1, 0.0f, &unused, detail, &hook));
  if (r.steps > 0) {
    r.action_agreement /= double(r.steps);
    r.mean_logit_error /= double(r.steps);
  }
  *out = r;
  return TP_OK;
}

}  // namespace tp::train
