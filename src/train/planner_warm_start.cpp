#include "train/planner_warm_start.h"

#include "topoplan/models/model_init.h"

#include <algorithm>
#include <string>
#include <vector>

namespace tp::train {

namespace {

bool is_input_hparam(const char* key) {
  const std::string k = key;
  return k == "K" || k == "use_visual" || k == "input_probs" || k == "input_adj" || k == "pair_inputs" ||
         k == "symbolic_inputs" || k == "edge_calibration";
}

}  // namespace

Status warm_start_planner(const WeightFile& file, PlannerParams* params, ErrorDetail* detail) {
  const PlannerConfig& to = params->config();
  PlannerConfig from;
  TP_RETURN_IF_ERROR(PlannerConfig::from_file(file, &from, detail));
  std::vector<std::pair<const char*, int64_t>> want, have;
  PlannerConfig::visit_hparams(to, [&](const HParamDef& h, auto& f) { want.emplace_back(h.key, int64_t(f)); });
  PlannerConfig::visit_hparams(from, [&](const HParamDef& h, auto& f) { have.emplace_back(h.key, int64_t(f)); });
  bool same_inputs = true;
  for (std::size_t k = 0; k < want.size(); ++k) {
    if (want[k].second == have[k].second) continue;
    if (!is_input_hparam(want[k].first))
      return fail(detail, TP_ERR_BAD_HYPERPARAMETER, "%s = %lld, this run has %lld", want[k].first,
                  static_cast<long long>(have[k].second), static_cast<long long>(want[k].second));
    same_inputs = false;
  }
  if (same_inputs) return params->load_tensors(file, detail);
  TP_RETURN_IF_ERROR(validate_tensors(from.spec(), file, detail));

  FloatVec values = params->values();
  const ModelSpec to_spec = to.spec();
  const int Xf = from.input_dim(), Xt = to.input_dim(), R = to.R;
  for (const ParamTensor& t : params->tensors()) {
    float* dst = values.data() + t.offset;
    if (t.name == "msg_w1.pair" || t.name == "msg_w2.pair") {
      // the pair entries both models read; the others (or all, from a model without pair
      // inputs) start at zero, so the run starts as the model it warm-starts from
      std::fill(dst, dst + t.numel(), 0.0f);
      const TensorInfo* info = from.pair_inputs ? file.find(t.name.c_str()) : nullptr;
      if (info == nullptr) continue;
      const float* src = info->f32();
      const int pf = from.pair_dim(), pt = to.pair_dim();
      for (int e = 0; e < int(PlannerConfig::PairInput::Count); ++e) {
        const int cf = from.pair_column(PlannerConfig::PairInput(e)), ct = to.pair_column(PlannerConfig::PairInput(e));
        if (cf < 0 || ct < 0) continue;
        for (int r = 0; r < t.rows(); ++r) dst[std::size_t(r) * pt + ct] = src[std::size_t(r) * pf + cf];
      }
      continue;
    }
    const TensorInfo* info = file.find(t.name.c_str());
    if (info == nullptr) {  // a tensor only `to` has (head.symbolic): zero, ignored at first
      std::fill(dst, dst + t.numel(), 0.0f);
      // the edge calibration at its default, the two directions' mean (the trainer fits it next)
      for (const TensorSpec& spec : to_spec.tensors) {
        if (spec.name != t.name || spec.init != InitKind::EdgeCalibration) continue;
        Rng unused(0);
        std::vector<float> init;
        init_tensor(spec, unused, &init);
        std::copy(init.begin(), init.end(), dst);
      }
      continue;
    }
    const float* src = info->f32();
    if (t.name != "msg_w1.weight" && t.name != "msg_w2.weight") {
      std::copy(src, src + t.numel(), dst);  // validate_tensors: the same shape in both specs
      continue;
    }
    const int rows = t.rows(), cf = 2 * (Xf + R), ct = t.cols();
    std::fill(dst, dst + t.numel(), 0.0f);
    for (int half = 0; half < 2; ++half) {
      const int base_f = half * (Xf + R), base_t = half * (Xt + R);
      auto copy_columns = [&](int col_f, int col_t, int width) {
        for (int r = 0; r < rows; ++r)
          std::copy(src + std::size_t(r) * cf + base_f + col_f, src + std::size_t(r) * cf + base_f + col_f + width,
                    dst + std::size_t(r) * ct + base_t + col_t);
      };
      for (int b = 0; b < int(PlannerConfig::InputBlock::Count); ++b) {
        int of = 0, wf = 0, ot = 0, wt = 0;
        from.input_block(PlannerConfig::InputBlock(b), &of, &wf);
        to.input_block(PlannerConfig::InputBlock(b), &ot, &wt);
        if (wf > 0 && wf == wt) copy_columns(of, ot, wf);
      }
      copy_columns(Xf, Xt, R);
    }
  }
  params->values() = values;
  return TP_OK;
}

}  // namespace tp::train
