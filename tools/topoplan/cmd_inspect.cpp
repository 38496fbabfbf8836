// topoplan inspect F.tpw [--json]: header, hyper-parameters and tensor table of a weight file.
#include <algorithm>
#include <cstdio>

#include <nlohmann/json.hpp>

#include "topoplan/cli.h"
#include "topoplan/core/tpw.h"
#include "topoplan/model_check.h"
#include "topoplan/models/planner_quant.h"

namespace tp::cli {
namespace {

// The smallest and largest scale and zero point of a quantized tensor.
struct QuantSummary {
  float scale_min = 0, scale_max = 0;
  int32_t zero_min = 0, zero_max = 0;
};
QuantSummary summarize(const QuantParams& q) {
  QuantSummary s{q.scale[0], q.scale[0], q.zero_point[0], q.zero_point[0]};
  for (int c = 1; c < q.channels; ++c) {
    s.scale_min = std::min(s.scale_min, q.scale[c]);
    s.scale_max = std::max(s.scale_max, q.scale[c]);
    s.zero_min = std::min(s.zero_min, q.zero_point[c]);
    s.zero_max = std::max(s.zero_max, q.zero_point[c]);
  }
  return s;
}

// A quantized planner's activation scales (planner_quant.h); null when the file has none.
const TensorInfo* activation_scales(const WeightFile& f) {
  const TensorInfo* t = f.find(kPlannerActScaleTensor);
  return f.kind() == ModelKind::Planner && t != nullptr && t->dtype == DType::F32 && t->numel() == kPlannerActCount
             ? t
             : nullptr;
}

int run_inspect(const std::vector<std::string>& argv) {
  Args args(argv, {"json", "help", "tables"});
  for (const auto& u : args.unknown({"json", "help", "tables"})) return usage_error("inspect", "unknown option --" + u);
  if (!args.ok()) return usage_error("inspect", args.error());
  if (args.has("tables") && args.positionals().empty()) {
    std::printf("%s", model_tables_markdown().c_str());
    return 0;
  }
  if (args.has("help") || args.positionals().size() != 1) {
    std::printf("usage: topoplan inspect F.tpw [--json]\n  prints the header, hyper-parameters and tensor table,\n"
                "  and whether the tensors match the model kind\n"
                "       topoplan inspect --tables\n  prints every model kind's hyper-parameters (ranges, paper and\n"
                "  embedded values) and tensors (shapes) as Markdown, as docs/tpw-format.md lists them\n");
    return args.has("help") ? 0 : 2;
  }
  const std::string& path = args.positionals()[0];
  WeightFile f;
  ErrorDetail d;
  const Status s = WeightFile::open(path.c_str(), &f, &d);
  if (s != TP_OK) return failure("inspect", path + ": " + tp_status_string(s) + ": " + d.text);
  ErrorDetail md;
  const Status model_status = check_model_file(f, &md);
  int64_t params = 0;
  for (const auto& t : f.tensors()) params += t.numel();
  if (args.has("json")) {
    nlohmann::json j;
    j["path"] = path;
    j["format_version"] = std::to_string(kTpwVersionMajor) + "." + std::to_string(f.version_minor());
    j["model_kind"] = model_kind_name(f.kind());
    j["file_bytes"] = f.file_bytes();
    char crc[16];
    std::snprintf(crc, sizeof crc, "%08x", f.crc32());
    j["crc32"] = crc;
    j["parameters"] = params;
    j["hparams"] = nlohmann::json::object();
    for (const auto& h : f.hparams()) j["hparams"][h.key] = h.value;
    j["tensors"] = nlohmann::json::array();
    for (const auto& t : f.tensors()) {
      nlohmann::json tj;
      tj["name"] = t.name;
      tj["dtype"] = dtype_name(t.dtype);
      tj["shape"] = std::vector<int64_t>(t.shape, t.shape + t.ndim);
      tj["offset"] = static_cast<const uint8_t*>(t.data) - f.bytes();
      tj["bytes"] = t.bytes;
      if (t.quant.channels > 0) {
        const QuantSummary q = summarize(t.quant);
        tj["quant_axis"] = t.quant.axis;
        tj["quant"] = {{"axis", t.quant.axis}, {"channels", t.quant.channels}, {"scale_min", q.scale_min},
                       {"scale_max", q.scale_max}, {"zero_point_min", q.zero_min}, {"zero_point_max", q.zero_max}};
      }
      j["tensors"].push_back(tj);
    }
    if (const TensorInfo* a = activation_scales(f)) {
      nlohmann::json acts = nlohmann::json::object();
      for (int k = 0; k < kPlannerActCount; ++k) acts[planner_act_name(PlannerAct(k))] = a->f32()[k];
      j["activation_scales"] = acts;
    }
    j["model_check"] = model_status == TP_OK ? "ok" : std::string(tp_status_string(model_status)) + ": " + md.text;
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("%s: topoplan weights v%u.%u, model %s, %zu bytes, crc32 %08x, %lld parameters\n", path.c_str(),
                kTpwVersionMajor, f.version_minor(), model_kind_name(f.kind()), f.file_bytes(), f.crc32(),
                (long long)params);
    std::printf("hyper-parameters:\n");
    const std::vector<HParamDef> defs = model_hparams(f.kind());
    for (const auto& h : f.hparams()) {
      const char* meaning = f.kind() == ModelKind::Planner && h.key == kPlannerQuantKey
                                ? "quantization scheme: 0 float, 1 int8 weights / int16 activations"
                                : "";
      for (const HParamDef& d : defs) {
        if (h.key == d.key) meaning = d.meaning;
      }
      std::printf("  %-20s %-8lld %s\n", h.key.c_str(), (long long)h.value, meaning);
    }
    std::printf("tensors:\n  %-28s %-5s %-20s %10s %10s\n", "name", "dtype", "shape", "offset", "bytes");
    for (const auto& t : f.tensors()) {
      std::string shape = "[";
      for (int k = 0; k < t.ndim; ++k) shape += (k ? ", " : "") + std::to_string(t.shape[k]);
      shape += "]";
      char quant[128] = "";
      if (t.quant.channels > 0) {
        const QuantSummary q = summarize(t.quant);
        std::snprintf(quant, sizeof quant, "  per-channel axis %d: scale [%.4g, %.4g], zero point [%d, %d]", t.quant.axis,
                      double(q.scale_min), double(q.scale_max), int(q.zero_min), int(q.zero_max));
      }
      std::printf("  %-28s %-5s %-20s %10lld %10zu%s\n", t.name.c_str(), dtype_name(t.dtype), shape.c_str(),
                  (long long)(static_cast<const uint8_t*>(t.data) - f.bytes()), t.bytes, quant);
    }
    if (const TensorInfo* a = activation_scales(f)) {
      std::printf("activation scales (int16, symmetric):\n");
      for (int k = 0; k < kPlannerActCount; ++k)
        std::printf("  %-10s %.6g\n", planner_act_name(PlannerAct(k)), double(a->f32()[k]));
    }
    std::printf("model check: %s%s%s\n", model_status == TP_OK ? "ok" : tp_status_string(model_status),
                model_status == TP_OK ? "" : ": ", model_status == TP_OK ? "" : md.text);
  }
  return model_status == TP_OK ? 0 : 1;
}

Registration reg{"inspect", "print the header and tensor table of a .tpw file", run_inspect};

}  // namespace
}  // namespace tp::cli
