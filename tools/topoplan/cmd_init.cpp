// topoplan init --model planner|link|policy --config paper|embedded --seed S -o F.tpw [--json]:
// a weight file with the authors' random initialisation (src/models/model_init.cpp).
#include <cstdio>

#include <nlohmann/json.hpp>

#include "topoplan/cli.h"
#include "topoplan/core/tpw.h"
#include "topoplan/model_check.h"
#include "topoplan/models/model_init.h"

namespace tp::cli {
namespace {

int run_init(const std::vector<std::string>& argv) {
  Args args(argv, {"json", "help"});
  if (args.has("help")) {
    std::printf(
        "usage: topoplan init --model planner|link|policy --config paper|embedded [--seed S] -o F.tpw [--json]\n"
        "  writes randomly initialised weights: orthogonal Linear/conv weights with bias 0.1,\n"
        "  GRU input weights Xavier uniform, hidden weights orthogonal per gate, GRU biases 0\n");
    return 0;
  }
  for (const auto& u : args.unknown({"model", "config", "seed", "output", "json", "help"}))
    return usage_error("init", "unknown option --" + u);
  if (!args.error().empty()) return usage_error("init", args.error());
  const std::string model = args.get("model"), config = args.get("config", "paper"), out = args.get("output");
  const int64_t seed = args.get_int("seed", 0);
  if (!args.ok()) return usage_error("init", args.error());
  if (model.empty()) return usage_error("init", "--model planner|link|policy is required");
  if (out.empty()) return usage_error("init", "-o F.tpw is required");
  if (!args.positionals().empty()) return usage_error("init", "unexpected argument " + args.positionals()[0]);
  if (seed < 0) return usage_error("init", "--seed must be >= 0");
  ModelKind kind;
  ModelSpec spec;
  if (!parse_model_kind(model.c_str(), &kind) || !named_model_spec(kind, config, &spec)) {
    return usage_error("init", "unknown model '" + model + "' or config '" + config +
                                   "' (models: planner, link, policy; configs: paper, embedded)");
  }
  WeightWriter writer(spec.kind);
  ErrorDetail detail;
  Status s = init_weights(spec, uint64_t(seed), &writer, &detail);
  if (s == TP_OK) s = writer.write(out, &detail);
  if (s != TP_OK) return failure("init", out + ": " + tp_status_string(s) + ": " + detail.text);
  if (args.has("json")) {
    nlohmann::json j;
    j["path"] = out;
    j["model"] = model;
    j["config"] = config;
    j["seed"] = seed;
    j["parameters"] = spec.parameter_count();
    j["tensors"] = spec.tensors.size();
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("%s: %s %s, %lld parameters in %zu tensors, seed %lld\n", out.c_str(), model.c_str(),
                config.c_str(), (long long)spec.parameter_count(), spec.tensors.size(), (long long)seed);
  }
  return 0;
}

Registration reg{"init", "write randomly initialised weights for a model", run_init};

}  // namespace
}  // namespace tp::cli
