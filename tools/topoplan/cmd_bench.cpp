// topoplan bench --model planner|link|policy --config paper|embedded --threads T
//                [--backend eigen|dnnl] [--precision fp32|bf16] [--runs R] [--weights F.tpw] [--json]
// Times one forward pass (planner: all N nodes; link: encode one observation + one f_link;
// policy: one step), batch 1, and prints the median and the achieved GFLOP/s. A quantized file
// runs the integer path (which one: `int_path`; TOPOPLAN_INT_PATH forces a slower one); bf16 runs
// the fused GRU step of the planner and the policy with bf16 products (AVX512-BF16).
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

#include <nlohmann/json.hpp>

#include "topoplan/cli.h"
#include "topoplan/core/rng.h"
#include "topoplan/core/tpw.h"
#include "topoplan/models/link_classifier.h"
#include "topoplan/models/model_init.h"
#include "topoplan/models/planner_gnn.h"
#include "topoplan/models/policy.h"
#include "topoplan/nn/qkernels.h"

namespace tp::cli {
namespace {

struct Timing {
  std::vector<double> ms;
  std::vector<double> cpu_ms;  // process CPU time: tells a busy machine from a slow pass
  double flops = 0;
};

double cpu_seconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

// Runs `fn` `runs` times after three warm-up calls; false if a call fails.
template <typename Fn>
bool time_runs(int runs, Fn fn, Timing* t) {
  for (int i = 0; i < 3; ++i)
    if (!fn()) return false;
  Progress progress("bench", runs, "run");
  for (int i = 0; i < runs; ++i) {
    const double start = now_seconds(), cpu = cpu_seconds();
    if (!fn()) return false;
    t->ms.push_back((now_seconds() - start) * 1e3);
    t->cpu_ms.push_back((cpu_seconds() - cpu) * 1e3);
    progress.update(i + 1);
  }
  progress.finish();
  return true;
}

// The named config's weights: random (seeded) in memory, or a file.
struct Weights {
  std::vector<uint8_t> image;
  AlignedBuffer aligned;
  WeightFile file;
};

Status make_weights(const ModelSpec& spec, const std::string& path, Weights* w, ErrorDetail* detail) {
  if (!path.empty()) return WeightFile::open(path.c_str(), &w->file, detail);
  WeightWriter writer(spec.kind);
  TP_RETURN_IF_ERROR(init_weights(spec, 0, &writer, detail));
  w->image = writer.serialize();
  w->aligned = allocate_aligned(w->image.size());
  std::memcpy(w->aligned.get(), w->image.data(), w->image.size());
  return WeightFile::from_buffer(w->aligned.get(), w->image.size(), &w->file, detail);
}

constexpr const char* kBf16NeedsFloat = "--precision bf16 takes a float file (this one is quantized: int8)";

int run_bench(const std::vector<std::string>& argv) {
  Args args(argv, {"json", "help"});
  if (args.has("help")) {
    std::printf(
        "usage: topoplan bench --model planner|link|policy --config paper|embedded [--threads T]\n"
        "                      [--backend eigen|dnnl] [--precision fp32|bf16] [--runs R] [--weights F.tpw]\n"
        "                      [--json]\n"
        "  times one forward pass at batch 1 (planner: a full graph of N nodes; link: one encode\n"
        "  and one f_link; policy: one step) and prints median_ms and gflops. A quantized file\n"
        "  runs the integer path the CPU has (int_path; the environment variable TOPOPLAN_INT_PATH=\n"
        "  reference|avx2|avx512bw|avx512vnni|neon forces another); --precision bf16 runs the\n"
        "  planner's and the policy's fused GRU step with bf16 products (AVX512-BF16 CPUs, dnnl\n"
        "  backend)\n");
    return 0;
  }
  for (const auto& u :
       args.unknown({"model", "config", "threads", "backend", "precision", "runs", "weights", "json", "help"}))
    return usage_error("bench", "unknown option --" + u);
  const std::string model = args.get("model"), config = args.get("config", "paper");
  const std::string backend_name = args.get("backend", gemm_backend_name(default_gemm_backend()));
  const std::string weights_path = args.get("weights");
  const int64_t threads = args.get_int("threads", 1), runs = args.get_int("runs", 30);
  if (!args.ok()) return usage_error("bench", args.error());
  if (threads < 1 || threads > 256) return usage_error("bench", "--threads must be in [1, 256]");
  if (runs < 1 || runs > 100000) return usage_error("bench", "--runs must be in [1, 100000]");
  GemmBackend backend;
  if (backend_name == "eigen") backend = GemmBackend::Eigen;
  else if (backend_name == "dnnl") backend = GemmBackend::Dnnl;
  else return usage_error("bench", "--backend must be eigen or dnnl");
  if (!gemm_backend_available(backend)) return failure("bench", "this build has no " + backend_name + " backend");
  if (model != "planner" && threads != 1) return usage_error("bench", "the " + model + " model runs on one thread");
  const std::string precision_name = args.get("precision", "fp32");
  GemmPrecision precision;
  if (precision_name == "fp32") precision = GemmPrecision::F32;
  else if (precision_name == "bf16") precision = GemmPrecision::Bf16;
  else return usage_error("bench", "--precision must be fp32 or bf16");
  if (precision == GemmPrecision::Bf16) {
    if (model == "link") return usage_error("bench", "--precision bf16 applies to the GRU of the planner and the policy");
    GemmContext probe(backend);
    probe.set_gru_precision(precision);
    if (!probe.gru_bf16_active())
      return failure("bench", "--precision bf16 needs the dnnl backend on a CPU with AVX512-BF16");
  }
  bool quantized = false;

  ErrorDetail detail;
  Weights w;
  Timing t;
  Rng rng(1);
  auto fill = [&](std::vector<float>& v, float lo, float hi) {
    for (float& x : v) x = rng.uniform(lo, hi);
  };
  if (model == "planner") {
    PlannerConfig c;
    if (!PlannerConfig::named(config.c_str(), &c)) return usage_error("bench", "unknown config " + config);
    Status s = make_weights(c.spec(), weights_path, &w, &detail);
    std::unique_ptr<PlannerGnn> net;
    if (s == TP_OK) s = PlannerGnn::load(w.file, &net, &detail);
    std::unique_ptr<PlannerState> state;
    if (s == TP_OK) s = PlannerState::create(*net, {backend, int(threads), precision}, &state, &detail);
    if (s != TP_OK) return failure("bench", std::string(tp_status_string(s)) + ": " + detail.text);
    c = net->config();
    quantized = net->quantized();
    if (quantized && precision == GemmPrecision::Bf16) return usage_error("bench", kBf16NeedsFloat);
    const int n = c.N;
    std::vector<float> features(std::size_t(n) * std::max(c.K, 1)), probs(std::size_t(n) * n), dist(probs.size());
    std::vector<float> out(probs.size());
    fill(features, 0.0f, 1.0f);
    fill(probs, 0.0f, 1.0f);
    fill(dist, 0.0f, 10.0f);
    PlannerInput in;
    in.num_nodes = n;
    in.features = features.data();
    in.probabilities = probs.data();
    in.distances = dist.data();
    in.target = n / 3;
    t.flops = c.flops(n);
    if (!time_runs(int(runs), [&] { return net->forward(in, *state, out.data(), nullptr, &detail) == TP_OK; }, &t))
      return failure("bench", detail.text);
  } else if (model == "link") {
    LinkConfig c;
    if (!LinkConfig::named(config.c_str(), &c)) return usage_error("bench", "unknown config " + config);
    Status s = make_weights(c.spec(), weights_path, &w, &detail);
    std::unique_ptr<LinkClassifier> net;
    if (s == TP_OK) s = LinkClassifier::load(w.file, &net, &detail);
    if (s != TP_OK) return failure("bench", std::string(tp_status_string(s)) + ": " + detail.text);
    c = net->config();
    quantized = net->quantized();
    AlignedBuffer mem = allocate_aligned(net->workspace_bytes());
    Arena arena(mem.get(), net->workspace_bytes());
    GemmContext gemm(backend);
    std::vector<float> obs(std::size_t(c.channels) * c.image * c.image), fi(c.K), fj(c.K, 0.5f);
    fill(obs, 0.0f, 1.0f);
    const float pose[kRelativePoseDim] = {1.0f, 0.5f, 1.0f, 0.0f};
    float p = 0;
    t.flops = c.encoder_flops() + c.link_flops();
    if (!time_runs(int(runs), [&] {
          return net->encode(obs.data(), arena, gemm, fi.data(), &detail) == TP_OK &&
                 net->link_probability(fi.data(), fj.data(), pose, arena, gemm, &p, &detail) == TP_OK;
        }, &t))
      return failure("bench", detail.text);
  } else if (model == "policy") {
    PolicyConfig c;
    if (!PolicyConfig::named(config.c_str(), &c)) return usage_error("bench", "unknown config " + config);
    Status s = make_weights(c.spec(), weights_path, &w, &detail);
    std::unique_ptr<Policy> net;
    if (s == TP_OK) s = Policy::load(w.file, &net, &detail);
    if (s != TP_OK) return failure("bench", std::string(tp_status_string(s)) + ": " + detail.text);
    c = net->config();
    quantized = net->quantized();
    if (quantized && precision == GemmPrecision::Bf16) return usage_error("bench", kBf16NeedsFloat);
    AlignedBuffer mem = allocate_aligned(net->workspace_bytes());
    Arena arena(mem.get(), net->workspace_bytes());
    GemmContext gemm(backend);
    gemm.set_gru_precision(precision);
    std::vector<float> obs(std::size_t(c.channels) * c.image * c.image), hidden(c.hidden, 0.0f), goal(c.goal_dim, 0.5f);
    fill(obs, 0.0f, 1.0f);
    PolicyOutput out;
    t.flops = c.flops();
    if (!time_runs(int(runs), [&] {
          return net->step(obs.data(), goal.data(), hidden.data(), arena, gemm, &out, &detail) == TP_OK;
        }, &t))
      return failure("bench", detail.text);
  } else {
    return usage_error("bench", "--model planner|link|policy is required");
  }

  std::vector<double> sorted = t.ms;
  std::sort(sorted.begin(), sorted.end());
  const double median = median_of(t.ms), cpu_median = median_of(t.cpu_ms);
  const double gflops = t.flops / (median * 1e-3) / 1e9;
  if (args.has("json")) {
    nlohmann::json j;
    j["model"] = model;
    j["config"] = config;
    j["threads"] = threads;
    j["backend"] = backend_name;
    j["precision"] = quantized ? "int8" : precision_name;
    if (quantized) j["int_path"] = fixed::quant_path_name(fixed::QuantPath::Best);
    j["runs"] = runs;
    j["flops"] = t.flops;
    j["median_ms"] = median;
    j["min_ms"] = sorted.front();
    j["median_cpu_ms"] = cpu_median;
    j["gflops"] = gflops;
    std::printf("%s\n", j.dump().c_str());
  } else {
    const std::string precision_text =
        quantized ? std::string("int8 (") + fixed::quant_path_name(fixed::QuantPath::Best) + ")" : precision_name;
    std::printf("%s %s: median %.3f ms (min %.3f, cpu %.3f), %.1f GFLOP/s, %.4g GFLOP per pass, backend %s, %s, "
                "%lld thread%s, %lld runs\n",
                model.c_str(), config.c_str(), median, sorted.front(), cpu_median, gflops, t.flops / 1e9,
                backend_name.c_str(), precision_text.c_str(), (long long)threads, threads == 1 ? "" : "s",
                (long long)runs);
  }
  return 0;
}

Registration reg{"bench", "time a forward pass of a model (median ms, GFLOP/s)", run_bench};

}  // namespace
}  // namespace tp::cli
