// topoplan quantize: the integer model of a float planner, link classifier or policy file,
// calibrated on real inputs and written as a quantized .tpw, with an accuracy report of the int8
// file against the float one:
//   planner (src/train/planner_quantize.h): calibrated on graphs; --eval: next-hop agreement and
//     the evaluator's Acc and H-SPL (src/train/planner_eval.h) for both;
//   link classifier (src/train/conv_quantize.h): calibrated on a gen-data split's views and pairs;
//     --eval: eval-link's scores (AUC, ECE, accuracy, retrieval) for both;
//   policy (src/train/conv_quantize.h): calibrated on the float policy's own point-goal
//     episodes; --eval-episodes: greedy action agreement on the float policy's observations, and
//     both policies' success / SPL on test worlds.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "link_report.h"
#include "policy_report.h"
#include "sim/exploration_dataset.h"
#include "train/conv_quantize.h"
#include "train/policy_eval.h"
#include "train/planner_eval.h"
#include "train/planner_graph_set.h"
#include "train/planner_quantize.h"
#include "train/planner_report.h"

namespace {

using namespace tp::train;

constexpr const char* kCmd = "quantize";
constexpr const char* kUsage =
    "usage: topoplan quantize --weights F.tpw --out Q.tpw [--json] [--threads 2], and by the file's model:\n"
    "  planner:  --calib GRAPHS [--calib-split val] [--max-calib G] [--certain-map]\n"
    "            [--eval GRAPHS] [--split test] [--max-graphs G] [--resamples 1000]\n"
    "  link:     --calib DATA [--calib-split val] [--max-calib W] [--eval DATA] [--split test] [--max-worlds W]\n"
    "  policy:   [--calib-episodes 20] [--calib-seed 3000000000] [--eval-episodes 0] [--eval-seed 1000100000]\n"
    "Writes the integer model of a float planner, link classifier or policy file.\n"
    "Planner: per-output-channel symmetric int16 weights (int8 for the GRU's recurrent ones) and int16\n"
    "activation scales calibrated by running the float model on every target of the calibration graphs\n"
    "(GRAPHS: a graph file, or a directory whose <split>.tpg is read); --eval reports next-hop agreement\n"
    "over every (node, target) pair and Acc / H-SPL of both (95 % bootstrap intervals over graphs).\n"
    "--certain-map (a planner that also plans certain maps, train-planner --certain-map-share): the\n"
    "calibration also runs every graph's certain map, e = E* (its activations reach further there), and\n"
    "--eval also reports on the test graphs' certain maps.\n"
    "Link classifier and policy: per-output-channel int8 weights and int8 activations calibrated on real\n"
    "observations: the views and pairs of a gen-data split (DATA/<split>.tpx) for the link classifier, the\n"
    "float policy's own point-goal episodes for the policy (env seeds from --calib-seed). --eval reports\n"
    "eval-link's scores of both link classifiers; --eval-episodes N drives the float policy on N test\n"
    "worlds (env seeds from --eval-seed; the default is train-policy --seed 1's test worlds), steps the\n"
    "int8 policy on the same observations and reports how often both choose the same action, then the\n"
    "success / SPL of each driving on its own.\n";

std::string split_path(const std::string& graphs, const std::string& split) {
  return std::filesystem::is_directory(graphs) ? graphs + "/" + split + ".tpg" : graphs;
}

struct Scored {
  SetScores scores;
  std::vector<GraphPlans> plans;
};

bool score(const tp::PlannerGnn& model, const std::vector<PlanGraph>& graphs, int threads, int resamples, Scored* out,
           std::string* err) {
  tp::PlanOptions options;
  options.planner = tp::PlannerKind::Neural;
  std::vector<GraphScores> per_graph;
  tp::ErrorDetail d;
  if (evaluate_planner_on(&model, graphs, options, threads, &per_graph, &out->plans, &d) != TP_OK) {
    *err = d.text;
    return false;
  }
  out->scores = aggregate_scores(per_graph, resamples);
  return true;
}

// Every option, read and checked once before the file is opened (each model kind reads its own).
struct Options {
  std::string weights, out, calib, calib_split, eval, split;
  int threads = 2, max_calib = -1, max_graphs = -1, max_worlds = -1, resamples = 1000;
  int calib_episodes = 20, eval_episodes = 0;
  int64_t calib_seed = 3000000000ll, eval_seed = int64_t(tp::cli::policy_test_seed(1));
  bool json = false, certain_map = false;
};

int quantize_planner_file(const Options& common, const tp::WeightFile& file) {
  const std::string& weights = common.weights;
  const std::string& out = common.out;
  const int threads = common.threads, max_calib = common.max_calib, max_graphs = common.max_graphs;
  const int resamples = common.resamples;
  const std::string &calib_graphs = common.calib, &eval_graphs = common.eval;
  const std::string &calib_split = common.calib_split, &split = common.split;
  if (calib_graphs.empty()) return tp::cli::usage_error(kCmd, "a planner needs --calib GRAPHS");

  // the float model
  tp::ErrorDetail d;
  std::unique_ptr<tp::PlannerGnn> model;
  if (tp::PlannerGnn::load(file, &model, &d) != TP_OK) return tp::cli::failure(kCmd, weights + ": " + d.text);
  if (model->quantized()) return tp::cli::failure(kCmd, weights + ": already quantized");
  const tp::PlannerConfig& c = model->config();
  const PlannerGraphRequirements needs{true, c.N, c.use_visual ? c.K : -1};

  // calibrate, quantize, write, and load the result as the runtime will
  std::vector<PlanGraph> calib;
  const std::string cpath = split_path(calib_graphs, calib_split);
  if (load_planner_graph_set(cpath, max_calib, needs, &calib, &d) != TP_OK) return tp::cli::failure(kCmd, d.text);
  const std::size_t calib_maps = calib.size();
  if (common.certain_map) {
    std::vector<PlanGraph> certain = calib;
    make_maps_certain(&certain);
    calib.insert(calib.end(), certain.begin(), certain.end());
  }
  PlannerCalibration cal;
  tp::WeightWriter writer(tp::ModelKind::Planner);
  if (calibrate_planner(*model, calib, &cal, &d) != TP_OK || quantize_planner(file, c, cal, &writer, &d) != TP_OK ||
      writer.write(out, &d) != TP_OK)
    return tp::cli::failure(kCmd, d.text);
  tp::WeightFile qfile;
  std::unique_ptr<tp::PlannerGnn> qmodel;
  if (tp::WeightFile::open(out.c_str(), &qfile, &d) != TP_OK || tp::PlannerGnn::load(qfile, &qmodel, &d) != TP_OK)
    return tp::cli::failure(kCmd, out + ": " + d.text);

  float scale[tp::kPlannerActCount];
  planner_act_scales(cal, scale);
  nlohmann::json report = {{"weights", weights},     {"out", out},
                           {"calib", cpath},         {"calib_graphs", calib_maps},
                           {"certain_map", common.certain_map},
                           {"calib_passes", cal.passes}, {"file_bytes", qfile.file_bytes()},
                           {"float_file_bytes", file.file_bytes()}};
  nlohmann::json acts = nlohmann::json::array();
  for (int a = 0; a < tp::kPlannerActCount; ++a)
    acts.push_back({{"name", tp::planner_act_name(tp::PlannerAct(a))},
                    {"lo", cal.range[a].lo}, {"hi", cal.range[a].hi}, {"scale", scale[a]}});
  report["activations"] = acts;

  // the accuracy report
  if (!eval_graphs.empty()) {
    std::vector<PlanGraph> test;
    const std::string epath = split_path(eval_graphs, split);
    if (load_planner_graph_set(epath, max_graphs, needs, &test, &d) != TP_OK) return tp::cli::failure(kCmd, d.text);
    // both models on the same graphs: next-hop agreement, their scores and the differences
    const auto compare = [&](const std::vector<PlanGraph>& graphs, nlohmann::json* out, std::string* err) {
      Scored f, q;
      if (!score(*model, graphs, threads, resamples, &f, err) || !score(*qmodel, graphs, threads, resamples, &q, err))
        return false;
      int64_t pairs = 0;
      const double agreement = next_hop_agreement(f.plans, q.plans, &pairs);
      *out = {{"graphs", epath},
              {"eval_graphs", graphs.size()},
              {"pairs", pairs},
              {"next_hop_agreement", agreement},
              {"float", scores_json(f.scores)},
              {"int8", scores_json(q.scores)},
              {"acc_delta", q.scores.acc.mean - f.scores.acc.mean},
              {"hspl_delta", q.scores.hspl.mean - f.scores.hspl.mean}};
      return true;
    };
    std::string err;
    nlohmann::json e;
    if (!compare(test, &e, &err)) return tp::cli::failure(kCmd, err);
    report["eval"] = e;
    if (common.certain_map) {
      make_maps_certain(&test);
      if (!compare(test, &e, &err)) return tp::cli::failure(kCmd, err);
      report["eval_certain_map"] = e;
    }
  }

  if (common.json) {
    std::printf("%s\n", report.dump().c_str());
    return 0;
  }
  std::printf("%s: int8 planner of %s (%zu bytes, float %zu), calibrated on %zu graphs%s (%lld passes)\n", out.c_str(),
              weights.c_str(), qfile.file_bytes(), file.file_bytes(), calib_maps,
              common.certain_map ? " and their certain maps" : "", (long long)cal.passes);
  std::printf("activations (int16, symmetric):\n  %-10s %12s %12s %12s\n", "name", "lo", "hi", "scale");
  for (const auto& a : acts)
    std::printf("  %-10s %12.5g %12.5g %12.5g\n", a["name"].get<std::string>().c_str(), a["lo"].get<double>(),
                a["hi"].get<double>(), a["scale"].get<double>());
  for (const char* key : {"eval", "eval_certain_map"}) {
    if (!report.contains(key)) continue;
    const auto& e = report[key];
    std::printf("evaluation on %s%s (%zu graphs, %lld (node, target) pairs):\n", e["graphs"].get<std::string>().c_str(),
                std::string(key) == "eval" ? "" : ", certain maps", e["eval_graphs"].get<std::size_t>(),
                (long long)e["pairs"].get<int64_t>());
    std::printf("  next-hop agreement int8 vs float: %.4f\n", e["next_hop_agreement"].get<double>());
    std::printf("  | model | Acc | H-SPL |\n  |---|---|---|\n");
    for (const char* k : {"float", "int8"})
      std::printf("  | %s | %.4f [%.4f, %.4f] | %.4f [%.4f, %.4f] |\n", k, e[k]["acc"]["mean"].get<double>(),
                  e[k]["acc"]["lo"].get<double>(), e[k]["acc"]["hi"].get<double>(), e[k]["hspl"]["mean"].get<double>(),
                  e[k]["hspl"]["lo"].get<double>(), e[k]["hspl"]["hi"].get<double>());
    std::printf("  int8 - float: Acc %+.4f, H-SPL %+.4f\n", e["acc_delta"].get<double>(), e["hspl_delta"].get<double>());
  }
  return 0;
}


nlohmann::json steps_json(const std::vector<float>& steps) {
  nlohmann::json j = nlohmann::json::array();
  for (float s : steps) j.push_back(s);
  return j;
}

// The calibrated activations: name, largest value, step.
nlohmann::json acts_json(const ConvCalibration& cal, int count) {
  const std::vector<float> steps = act_steps(cal, count);
  nlohmann::json acts = nlohmann::json::array();
  for (int a = 0; a < count; ++a)
    acts.push_back(
        {{"name", tp::conv_act_name(tp::ConvAct(a))}, {"hi", cal.act[a].hi}, {"step", steps[std::size_t(a)]}});
  return acts;
}

void print_calibration(const nlohmann::json& report) {
  std::printf("%s: int8 %s of %s (%zu bytes, float %zu), calibrated on %lld observations\n",
              report["out"].get<std::string>().c_str(), report["model"].get<std::string>().c_str(),
              report["weights"].get<std::string>().c_str(), report["file_bytes"].get<std::size_t>(),
              report["float_file_bytes"].get<std::size_t>(), (long long)report["calib_observations"].get<int64_t>());
  std::printf("activations (int8, zero point -128 after ReLU):\n  %-12s %12s %12s\n", "name", "largest", "step");
  for (const auto& a : report["activations"])
    std::printf("  %-12s %12.5g %12.5g\n", a["name"].get<std::string>().c_str(), a["hi"].get<double>(),
                a["step"].get<double>());
  std::printf("observation steps per channel:");
  for (const auto& v : report["input_steps"]) std::printf(" %.5g", v.get<double>());
  std::printf("\n%s steps (symmetric):", report["model"] == "link classifier" ? "pose" : "goal");
  for (const auto& v : report["aux_steps"]) std::printf(" %.5g", v.get<double>());
  std::printf("\n");
}

// Writes the quantized file and loads it back as the runtime does (the same checks).
template <typename Model>
int write_and_reload(const tp::WeightWriter& writer, const std::string& out, tp::WeightFile* qfile,
                     std::unique_ptr<Model>* qmodel) {
  tp::ErrorDetail d;
  if (writer.write(out, &d) != TP_OK) return tp::cli::failure(kCmd, d.text);
  if (tp::WeightFile::open(out.c_str(), qfile, &d) != TP_OK || Model::load(*qfile, qmodel, &d) != TP_OK)
    return tp::cli::failure(kCmd, out + ": " + d.text);
  return 0;
}

int quantize_link_file(const Options& common, const tp::WeightFile& file) {
  const std::string &data = common.calib, &eval = common.eval;
  const int max_calib = common.max_calib, max_worlds = common.max_worlds;
  int calib_split = 1, split = 2;
  if (!tp::sim::parse_split(common.calib_split, &calib_split) || !tp::sim::parse_split(common.split, &split))
    return tp::cli::usage_error(kCmd, "--calib-split and --split: train|val|test");
  if (data.empty()) return tp::cli::usage_error(kCmd, "a link classifier needs --calib DATA (a gen-data directory)");
  tp::ErrorDetail d;
  std::unique_ptr<tp::LinkClassifier> model;
  if (tp::LinkClassifier::load(file, &model, &d) != TP_OK)
    return tp::cli::failure(kCmd, common.weights + ": " + d.text);
  if (model->quantized()) return tp::cli::failure(kCmd, common.weights + ": already quantized");

  const std::string cpath = tp::sim::split_path(data, calib_split);
  tp::data::ExplorationHeader header;
  std::vector<tp::data::ExplorationWorld> worlds;
  if (tp::data::read_exploration_file(cpath, &header, &worlds, &d, max_calib) != TP_OK)
    return tp::cli::failure(kCmd, d.text);
  ConvCalibration cal;
  tp::WeightWriter writer(tp::ModelKind::LinkClassifier);
  if (calibrate_link(*model, header, worlds, &cal, &d) != TP_OK ||
      quantize_link(file, model->config(), cal, &writer, &d) != TP_OK)
    return tp::cli::failure(kCmd, d.text);
  tp::WeightFile qfile;
  std::unique_ptr<tp::LinkClassifier> qmodel;
  if (const int rc = write_and_reload(writer, common.out, &qfile, &qmodel)) return rc;

  nlohmann::json report = {{"model", "link classifier"}, {"weights", common.weights}, {"out", common.out},
                           {"calib", cpath}, {"calib_worlds", worlds.size()},
                           {"calib_observations", cal.observations}, {"calib_pairs", cal.pairs},
                           {"file_bytes", qfile.file_bytes()}, {"float_file_bytes", file.file_bytes()},
                           {"activations", acts_json(cal, tp::kLinkActCount)},
                           {"input_steps", steps_json(input_steps(cal))}, {"aux_steps", steps_json(aux_steps(cal))}};
  tp::train::LinkEvaluation ef, eq;
  if (!eval.empty()) {
    const std::string epath = tp::sim::split_path(eval, split);
    if (tp::cli::evaluate_link_file(common.weights, epath, max_worlds, common.threads, &ef, &d) != TP_OK ||
        tp::cli::evaluate_link_file(common.out, epath, max_worlds, common.threads, &eq, &d) != TP_OK)
      return tp::cli::failure(kCmd, d.text);
    report["eval"] = {{"data", epath},
                      {"float", ef.to_json(false)},
                      {"int8", eq.to_json(false)},
                      {"auc_delta", eq.pairs.auc - ef.pairs.auc},
                      {"ece_delta", eq.pairs.calibration.ece - ef.pairs.calibration.ece},
                      {"accuracy_delta", eq.pairs.accuracy - ef.pairs.accuracy},
                      {"all_pairs_auc_delta", eq.all_pairs.auc - ef.all_pairs.auc},
                      {"retrieval_top1_delta", eq.retrieval_top1 - ef.retrieval_top1}};
  }
  if (common.json) {
    std::printf("%s\n", report.dump().c_str());
    return 0;
  }
  print_calibration(report);
  if (report.contains("eval")) {
    std::printf("evaluation on %s (%lld worlds):\n", report["eval"]["data"].get<std::string>().c_str(),
                (long long)ef.worlds);
    std::printf("  | model | accuracy | AUC | ECE | all pairs AUC | retrieval top-1 |\n  |---|---|---|---|---|---|\n");
    for (const auto* e : {&ef, &eq})
      std::printf("  | %s | %.4f | %.4f | %.4f | %.4f | %.4f |\n", e == &ef ? "float" : "int8", e->pairs.accuracy,
                  e->pairs.auc, e->pairs.calibration.ece, e->all_pairs.auc, e->retrieval_top1);
    std::printf("  int8 - float: AUC %+.4f, ECE %+.4f, accuracy %+.4f\n", eq.pairs.auc - ef.pairs.auc,
                eq.pairs.calibration.ece - ef.pairs.calibration.ece, eq.pairs.accuracy - ef.pairs.accuracy);
  }
  return 0;
}

nlohmann::json point_goal_json(const PolicyEvaluation& e) {
  return {{"episodes", e.episodes}, {"success", e.success}, {"spl", e.spl}, {"mean_steps", e.mean_steps}};
}

int quantize_policy_file(const Options& common, const tp::WeightFile& file) {
  const int calib_episodes = common.calib_episodes, eval_episodes = common.eval_episodes;
  const int64_t calib_seed = common.calib_seed, eval_seed = common.eval_seed;
  tp::ErrorDetail d;
  std::unique_ptr<tp::Policy> model;
  if (tp::Policy::load(file, &model, &d) != TP_OK) return tp::cli::failure(kCmd, common.weights + ": " + d.text);
  if (model->quantized()) return tp::cli::failure(kCmd, common.weights + ": already quantized");
  const tp::sim::EnvConfig env;  // train-policy's point-goal task: goals 1-5 m geodesic, 500 steps
  const tp::PolicyConfig& c = model->config();
  if (c.channels != tp::sim::observation_channels(env) || c.goal_dim != tp::sim::task_goal_dim(env))
    return tp::cli::failure(kCmd, common.weights + ": reads " + std::to_string(c.channels) + " channels and a " +
                                      std::to_string(c.goal_dim) +
                                      "-float goal; quantize calibrates policies on point-goal episodes (4 channels, "
                                      "a 3-float goal), so an explorer or an image-goal policy is not supported");

  ConvCalibration cal;
  tp::WeightWriter writer(tp::ModelKind::Policy);
  if (calibrate_policy(*model, env, calib_episodes, uint64_t(calib_seed), &cal, &d) != TP_OK ||
      quantize_policy(file, model->config(), cal, &writer, &d) != TP_OK)
    return tp::cli::failure(kCmd, d.text);
  tp::WeightFile qfile;
  std::unique_ptr<tp::Policy> qmodel;
  if (const int rc = write_and_reload(writer, common.out, &qfile, &qmodel)) return rc;

  nlohmann::json report = {{"model", "policy"}, {"weights", common.weights}, {"out", common.out},
                           {"calib_episodes", calib_episodes}, {"calib_seed", calib_seed},
                           {"calib_observations", cal.observations}, {"file_bytes", qfile.file_bytes()},
                           {"float_file_bytes", file.file_bytes()},
                           {"activations", acts_json(cal, tp::kPolicyActCount)},
                           {"input_steps", steps_json(input_steps(cal))}, {"aux_steps", steps_json(aux_steps(cal))}};
  if (eval_episodes > 0) {
    PolicyAgreement agree;
    PolicyEvaluation ef, eq;
    if (compare_policies(*model, *qmodel, env, eval_episodes, uint64_t(eval_seed), &agree, &d) != TP_OK ||
        evaluate_point_goal(model.get(), EvalAgent::PolicyGreedy, env, eval_episodes, uint64_t(eval_seed),
                            common.threads, 0.0f, &ef, &d) != TP_OK ||
        evaluate_point_goal(qmodel.get(), EvalAgent::PolicyGreedy, env, eval_episodes, uint64_t(eval_seed),
                            common.threads, 0.0f, &eq, &d) != TP_OK)
      return tp::cli::failure(kCmd, d.text);
    report["eval"] = {{"eval_seed", eval_seed},
                      {"steps", agree.steps},
                      {"action_agreement", agree.action_agreement},
                      {"max_logit_error", agree.max_logit_error},
                      {"mean_logit_error", agree.mean_logit_error},
                      {"float", point_goal_json(ef)},
                      {"int8", point_goal_json(eq)},
                      {"success_delta", eq.success - ef.success},
                      {"spl_delta", eq.spl - ef.spl}};
  }
  if (common.json) {
    std::printf("%s\n", report.dump().c_str());
    return 0;
  }
  print_calibration(report);
  if (report.contains("eval")) {
    const auto& e = report["eval"];
    std::printf("evaluation on %d test worlds (env seeds from %lld):\n", eval_episodes, (long long)eval_seed);
    std::printf("  greedy action agreement on the float policy's %lld observations: %.4f"
                " (logit error mean %.4g, max %.4g)\n",
                (long long)e["steps"].get<int64_t>(), e["action_agreement"].get<double>(),
                e["mean_logit_error"].get<double>(), e["max_logit_error"].get<double>());
    std::printf("  | model | success | SPL |\n  |---|---|---|\n");
    for (const char* k : {"float", "int8"})
      std::printf("  | %s | %.3f | %.3f |\n", k, e[k]["success"].get<double>(), e[k]["spl"].get<double>());
  }
  return 0;
}
int run_quantize(const std::vector<std::string>& argv) {
  tp::cli::Args args(argv, {"json", "certain-map", "help"});
  if (args.has("help")) {
    std::printf("%s", kUsage);
    return 0;
  }
  const auto unknown = args.unknown({"weights", "calib", "calib-split", "max-calib", "certain-map", "out", "eval", "split",
                                     "max-graphs", "max-worlds", "calib-episodes", "calib-seed", "eval-episodes",
                                     "eval-seed", "threads", "resamples", "json", "help"});
  if (!unknown.empty()) return tp::cli::usage_error(kCmd, "unknown option --" + unknown[0]);
  Options o;
  o.weights = args.get("weights");
  o.out = args.get("out");
  o.calib = args.get("calib");
  o.calib_split = args.get("calib-split", "val");
  o.eval = args.get("eval");
  o.split = args.get("split", "test");
  o.threads = args.get_int32("threads", 2);
  o.max_calib = args.get_int32("max-calib", -1);
  o.max_graphs = args.get_int32("max-graphs", -1);
  o.max_worlds = args.get_int32("max-worlds", -1);
  o.resamples = args.get_int32("resamples", 1000);
  o.calib_episodes = args.get_int32("calib-episodes", 20);
  o.eval_episodes = args.get_int32("eval-episodes", 0);
  o.calib_seed = args.get_int("calib-seed", o.calib_seed);
  o.eval_seed = args.get_int("eval-seed", o.eval_seed);
  o.json = args.has("json");
  o.certain_map = args.has("certain-map");
  if (!args.ok()) return tp::cli::usage_error(kCmd, args.error());
  if (o.weights.empty() || o.out.empty()) return tp::cli::usage_error(kCmd, "--weights and --out are required");
  if (o.threads < 1 || o.threads > 64 || o.resamples < 0)
    return tp::cli::usage_error(kCmd, "--threads 1..64, --resamples >= 0");
  if (o.max_calib == 0 || o.max_graphs == 0 || o.max_worlds == 0)
    return tp::cli::usage_error(kCmd, "--max-calib, --max-graphs and --max-worlds must be > 0");
  if (o.calib_episodes < 1 || o.eval_episodes < 0 || o.calib_seed < 0 || o.eval_seed < 0)
    return tp::cli::usage_error(kCmd, "--calib-episodes >= 1, --eval-episodes >= 0, seeds >= 0");
  tp::ErrorDetail d;
  tp::WeightFile file;
  if (tp::WeightFile::open(o.weights.c_str(), &file, &d) != TP_OK)
    return tp::cli::failure(kCmd, o.weights + ": " + d.text);
  if (o.certain_map && file.kind() != tp::ModelKind::Planner)
    return tp::cli::usage_error(kCmd, "--certain-map is for a planner file");
  switch (file.kind()) {
    case tp::ModelKind::Planner: return quantize_planner_file(o, file);
    case tp::ModelKind::LinkClassifier: return quantize_link_file(o, file);
    case tp::ModelKind::Policy: return quantize_policy_file(o, file);
  }
  return tp::cli::failure(kCmd, o.weights + ": not a planner, link classifier or policy file");
}

tp::cli::Registration reg{"quantize",
                          "the integer model of a float planner, link classifier or policy file, with an accuracy report",
                          run_quantize};

}  // namespace
