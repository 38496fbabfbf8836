#include "train/planner_quantize.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

#include "topoplan/nav/plan.h"
#include "topoplan/nn/fixed_point.h"
#include "topoplan/nn/qkernels.h"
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
  static void see(ActRange& r, float v) { r.see(double(v)); }
  PlannerCalibration* c_;
};

}  // namespace

Status calibrate_planner(const PlannerGnn& model, const std::vector<PlanGraph>& graphs, PlannerCalibration* out,
                         ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output calibration");
  if (model.quantized()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "calibration needs the float model");
  TP_RETURN_IF_ERROR(planner_int8_supported(model.config(), detail));
  const PlannerConfig& c = model.config();
  PlannerCalibration calib;
  RangeTap tap(&calib);
  std::unique_ptr<PlannerState> state;
  TP_RETURN_IF_ERROR(PlannerState::create(model, ExecOptions{}, &state, detail));
  TP_RETURN_IF_ERROR(state->set_tap(&tap, detail));
  const bool gt = reads_ground_truth_only(c);
  std::vector<float> probs, adj, dist, result;
  for (const PlanGraph& g : graphs) {
    const std::size_t nn = std::size_t(g.graph.n) * g.graph.n;
    probs.assign(nn, 0.0f);
    adj.assign(nn, 0.0f);
    dist.assign(nn, 0.0f);
    result.assign(nn, 0.0f);
    for (int t = 0; t < g.graph.n; ++t) {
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

void planner_act_scales(const PlannerCalibration& calib, float* scale) {
  for (int a = 0; a < kPlannerActCount; ++a) {
    const double m = std::max(-calib.range[a].lo, calib.range[a].hi) * 1.25;
    scale[a] = m > 0.0 ? float(m / 32767.0) : 1.0f / 32767.0f;
  }
}

Status quantize_planner(const WeightFile& file, const PlannerConfig& config, const PlannerCalibration& calib,
                        WeightWriter* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "no output writer");
  TP_RETURN_IF_ERROR(planner_int8_supported(config, detail));
  TP_RETURN_IF_ERROR(validate_tensors(config.spec(), file, detail));
  const ModelSpec spec = planner_int8_spec(config);
  WeightWriter w(ModelKind::Planner);
  for (const HParam& h : spec.hparams) TP_RETURN_IF_ERROR(w.set_hparam(h.key, h.value, detail));
  float act_scale[kPlannerActCount];
  planner_act_scales(calib, act_scale);
  const std::vector<PlannerPairSegment> segments = planner_pair_segments(config);
  std::vector<int8_t> q;
  std::vector<int16_t> q16;
  std::vector<float> scale;
  for (const TensorSpec& t : spec.tensors) {
    if (t.name == kPlannerActScaleTensor) {
      TP_RETURN_IF_ERROR(w.add_f32(t.name, t.shape, act_scale, detail));
      continue;
    }
    if (!t.per_channel) {
      TP_RETURN_IF_ERROR(w.add_f32(t.name, t.shape, file.find(t.name.c_str())->f32(), detail));
      continue;
    }
    // the float matrix and the columns this tensor holds (a pair weight: one input segment)
    std::string source = t.name;
    int64_t col = 0;
    for (const PlannerPairSegment& s : segments) {
      for (const char* base : {"msg_w1.weight", "msg_w2.weight"}) {
        if (t.name == std::string(base) + "." + s.name) {
          source = base;
          col = s.col;
        }
      }
    }
    const TensorInfo& f = *file.find(source.c_str());
    const int64_t rows = f.shape[0], cols = f.numel() / rows;
    // a row far smaller than the matrix's largest (a dead unit) gets a floor scale of 2^-8 of
    // the largest: with a tinier scale its requantization and its bias (in accumulator units,
    // bias / (s_in s_w)) stop being representable; its weights round to a few steps or 0
    float largest = 0.0f;
    for (int64_t k = 0; k < f.numel(); ++k) largest = std::max(largest, std::fabs(f.f32()[k]));
    // int16 (the pair segments and the split layers, qkernels.h): planner_int16_levels of the
    // tensor's inputs; int8 up to 127
    const bool wide = t.dtype == DType::I16, pair = source != t.name;
    const float levels = !wide ? 127.0f : float(planner_int16_levels(int(t.shape[1]), pair));
    const float floor_scale = largest > 0.0f ? largest / levels / 256.0f : 1.0f / levels;
    const void* data = nullptr;
    if (wide) {
      quantize_rows(f.f32(), rows, cols, col, t.shape[1], levels, floor_scale, &q16, &scale);
      data = q16.data();
    } else {
      quantize_rows(f.f32(), rows, cols, col, t.shape[1], levels, floor_scale, &q, &scale);
      data = q.data();
    }
    const std::vector<int32_t> zero(std::size_t(rows), 0);
    TP_RETURN_IF_ERROR(w.add_quantized(t.name, t.dtype, t.shape, data, 0, scale.data(), zero.data(), detail));
  }
  *out = std::move(w);
  return TP_OK;
}

}  // namespace tp::train
