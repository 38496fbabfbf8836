// topoplan convert IN OUT: .tpw <-> .safetensors (float weights, PyTorch names and GRU layout).
// Either direction validates names and shapes against the model kind before writing.
#include <cstdio>
#include <cstring>

#include "data/safetensors.h"
#include "topoplan/cli.h"
#include "topoplan/core/arena.h"
#include "topoplan/core/file_io.h"
#include "topoplan/core/tpw.h"
#include "topoplan/model_check.h"

namespace tp::cli {
namespace {

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Parses serialized .tpw bytes and runs the model check on them.
Status check_tpw_bytes(const std::vector<uint8_t>& bytes, ErrorDetail* detail) {
  AlignedBuffer buf = allocate_aligned(bytes.size());
  if (!buf) return fail(detail, TP_ERR_OUT_OF_MEMORY, "cannot allocate %zu bytes", bytes.size());
  std::memcpy(buf.get(), bytes.data(), bytes.size());
  WeightFile f;
  TP_RETURN_IF_ERROR(WeightFile::from_buffer(buf.get(), bytes.size(), &f, detail));
  return check_model_file(f, detail);
}

int run_convert(const std::vector<std::string>& argv) {
  Args args(argv, {"help", "no-check"});
  for (const auto& u : args.unknown({"help", "no-check", "model", "config"})) return usage_error("convert", "unknown option --" + u);
  if (!args.ok()) return usage_error("convert", args.error());
  if (args.has("help") || args.positionals().size() != 2) {
    std::printf(
        "usage: topoplan convert IN OUT [--model planner|link|policy --config paper|embedded] [--no-check]\n"
        "  IN.tpw -> OUT.safetensors, or IN.safetensors -> OUT.tpw (by extension).\n"
        "  Tensor names and layouts are PyTorch's (GRU weight_ih_l0 is [3H, in], gates r, z, n).\n"
        "  A .safetensors input carries its model kind and hyper-parameters in __metadata__\n"
        "  (topoplan.kind, topoplan.hparam.<key>); files written by topoplan always do. For\n"
        "  files from elsewhere, --model and --config give the kind and the hyper-parameters\n"
        "  of a named configuration (metadata entries still override them).\n"
        "  Output is written only if the tensors match the model kind exactly.\n");
    return args.has("help") ? 0 : 2;
  }
  const std::string in = args.positionals()[0], out = args.positionals()[1];
  ErrorDetail d;
  if (ends_with(in, ".tpw") && ends_with(out, ".safetensors")) {
    WeightFile f;
    Status s = WeightFile::open(in.c_str(), &f, &d);
    if (s != TP_OK) return failure("convert", in + ": " + tp_status_string(s) + ": " + d.text);
    if (!args.has("no-check") && (s = check_model_file(f, &d)) != TP_OK)
      return failure("convert", in + ": " + tp_status_string(s) + ": " + d.text);
    data::SafeTensorsFile st = data::tpw_to_safetensors(f, &d, &s);
    if (s != TP_OK) return failure("convert", in + ": " + d.text);
    if ((s = data::write_safetensors(out, st, &d)) != TP_OK) return failure("convert", d.text);
    std::printf("wrote %s (%zu tensors, model %s)\n", out.c_str(), st.tensors.size(), model_kind_name(f.kind()));
    return 0;
  }
  if (ends_with(in, ".safetensors") && ends_with(out, ".tpw")) {
    data::SafeTensorsFile st;
    Status s = data::read_safetensors(in, &st, &d);
    if (s != TP_OK) return failure("convert", in + ": " + tp_status_string(s) + ": " + d.text);
    ModelKind kind;
    if (args.has("model")) {
      if (!parse_model_kind(args.get("model").c_str(), &kind))
        return usage_error("convert", "--model must be planner, link or policy");
    } else if ((s = data::model_kind_from_metadata(st, &kind, &d)) != TP_OK) {
      return failure("convert", in + ": " + d.text);
    }
    WeightWriter w(kind);
    if (args.has("config")) {
      ModelSpec spec;
      if (!named_model_spec(kind, args.get("config"), &spec)) return usage_error("convert", "--config must be paper or embedded");
      for (const auto& h : spec.hparams) w.set_hparam(h.key, h.value);
    }
    if ((s = data::safetensors_to_tpw(st, &w, &d)) != TP_OK)
      return failure("convert", in + ": " + tp_status_string(s) + ": " + d.text);
    const std::vector<uint8_t> bytes = w.serialize();
    if (!args.has("no-check") && (s = check_tpw_bytes(bytes, &d)) != TP_OK)
      return failure("convert", in + ": " + tp_status_string(s) + ": " + d.text);
    if ((s = write_file_atomically(out, bytes.data(), bytes.size(), &d)) != TP_OK) return failure("convert", d.text);
    std::printf("wrote %s (%zu tensors, model %s)\n", out.c_str(), st.tensors.size(), model_kind_name(kind));
    return 0;
  }
  return usage_error("convert", "convert IN.tpw OUT.safetensors or IN.safetensors OUT.tpw");
}

Registration reg{"convert", "convert weights between .tpw and .safetensors", run_convert};

}  // namespace
}  // namespace tp::cli
