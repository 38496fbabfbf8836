#include "train/planner_quantize.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include "topoplan/nav/plan.h"
#include "topoplan/nn/fixed_point.h"
#include "train/planner_eval.h"

namespace tp::train {
namespace {

// Records min and max of every value it is shown.
class RangeTap : public PlannerTap {
 public:
  explicit RangeTap(PlannerCalibration* c) : c_(c) {}
  void values(PlannerAct act, const float* data, int rows, int cols, int ld) override {
    ActRange& r = c_->range[int(act)];
    for (int i = 0; i < rows; ++i) {
      for (int k = 0; k < cols; ++k) see(r, data[std::size_t(i) * ld + k]);
    }
  }
  void pair_sums(const float* src, int rows_i, const float* dst, int rows_j, int cols) override {
    ActRange& r = c_->range[int(PlannerAct::PairGate)];
    for (int i = 0; i < rows_i; ++i) {
      for (int j = 0; j < rows_j; ++j) {
        for (int k = 0; k < cols; ++k) see(r, src[std::size_t(i) * cols + k] + dst[std::size_t(j) * cols + k]);
      }
    }
  }

 private:
  static void see(ActRange& r, float v) {
    r.lo = std::min(r.lo, double(v));
    r.hi = std::max(r.hi, double(v));
  }
  PlannerCalibration* c_;
};

}  // namespace

Status calibrate_planner(const PlannerGnn& model, const std::vector<PlanGraph>& graphs, PlannerCalibration* out,
                         ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output calibration");
  if (model.quantized()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "calibration needs the float model");
  const PlannerConfig& c = model.config();
  PlannerCalibration calib;
  RangeTap tap(&calib);
  std::unique_ptr<PlannerState> state;
  TP_RETURN_IF_ERROR(PlannerState::create(model, ExecOptions{}, &state, detail));
  TP_RETURN_IF_ERROR(state->set_tap(&tap, detail));
  const bool gt = reads_ground_truth_only(c);
  std::vector<float> probs, adj, dist, result;
  for (const PlanGraph& g : graphs) {
    const int n = g.graph.n;
    const std::size_t nn = std::size_t(n) * n;
    probs.assign(nn, 0.0f);
    adj.assign(nn, 0.0f);
    dist.assign(nn, 0.0f);
    result.assign(nn, 0.0f);
    for (int t = 0; t < n; ++t) {
      PlannerInput in;
      TP_RETURN_IF_ERROR(pack_planner_input(c, plan_graph_view(g), t, gt, probs.data(), adj.data(), dist.data(), &in,
                                            detail));
      TP_RETURN_IF_ERROR(model.forward(in, *state, result.data(), nullptr, detail));
      ++calib.passes;
    }
  }
  *out = calib;
  return TP_OK;
}

void planner_act_formats(const PlannerCalibration& calib, float* scale, int32_t* zero_point) {
  for (int a = 0; a < kPlannerActCount; ++a) {
    const ActRange& r = calib.range[a];
    const double lo = std::min(r.lo, 0.0), hi = std::max(r.hi, 0.0);
    if (planner_act_is_int16(PlannerAct(a))) {
      const double m = std::max(-lo, hi) * 1.25;
      scale[a] = m > 0.0 ? float(m / 32767.0) : 1.0f / 32767.0f;
      zero_point[a] = 0;
    } else {
      const double s = hi > lo ? (hi - lo) / 255.0 : 1.0 / 255.0;
      scale[a] = float(s);
      zero_point[a] = int32_t(std::max(-128.0, std::min(127.0, std::round(-128.0 - lo / double(scale[a])))));
    }
  }
}

Status quantize_planner(const WeightFile& file, const PlannerConfig& config, const PlannerCalibration& calib,
                        WeightWriter* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output writer");
  TP_RETURN_IF_ERROR(validate_tensors(config.spec(), file, detail));
  const ModelSpec spec = planner_int8_spec(config);
  WeightWriter w(ModelKind::Planner);
  for (const HParam& h : spec.hparams) TP_RETURN_IF_ERROR(w.set_hparam(h.key, h.value, detail));
  float act_scale[kPlannerActCount];
  int32_t act_zero[kPlannerActCount];
  planner_act_formats(calib, act_scale, act_zero);
  std::vector<int8_t> q;
  std::vector<float> scale;
  std::vector<int32_t> zero;
  for (const TensorSpec& t : spec.tensors) {
    if (t.name == kPlannerActScaleTensor) {
      TP_RETURN_IF_ERROR(w.add_f32(t.name, t.shape, act_scale, detail));
      continue;
    }
    if (t.name == kPlannerActZeroTensor) {
      TP_RETURN_IF_ERROR(w.add_tensor(t.name, DType::I32, t.shape, act_zero, detail));
      continue;
    }
    const TensorInfo& f = *file.find(t.name.c_str());
    if (!t.per_channel) {
      TP_RETURN_IF_ERROR(w.add_f32(t.name, t.shape, f.f32(), detail));
      continue;
    }
    // symmetric per output row: scale = max |w| / 127, q = round(w / scale)
    const int64_t rows = t.shape[0], cols = f.numel() / rows;
    q.resize(std::size_t(rows * cols));
    scale.resize(std::size_t(rows));
    zero.assign(std::size_t(rows), 0);
    // a row far smaller than the tensor's largest (a dead unit) gets a floor scale of 2^-16 of
    // the largest, so that its requantization stays representable; its weights round to ~0
    float tensor_max = 0.0f;
    for (int64_t k = 0; k < rows * cols; ++k) tensor_max = std::max(tensor_max, std::fabs(f.f32()[k]));
    const float floor_scale = tensor_max > 0.0f ? tensor_max / 127.0f / 65536.0f : 1.0f / 127.0f;
    for (int64_t o = 0; o < rows; ++o) {
      const float* row = f.f32() + o * cols;
      float m = 0.0f;
      for (int64_t k = 0; k < cols; ++k) m = std::max(m, std::fabs(row[k]));
      const float s = std::max(m / 127.0f, floor_scale);
      scale[std::size_t(o)] = s;
      for (int64_t k = 0; k < cols; ++k) q[std::size_t(o * cols + k)] = fixed::quantize_int8(row[k], s, 0);
    }
    TP_RETURN_IF_ERROR(w.add_quantized(t.name, DType::I8, t.shape, q.data(), 0, scale.data(), zero.data(), detail));
  }
  *out = std::move(w);
  return TP_OK;
}

}  // namespace tp::train
