// train-planner --symbolic-inputs end to end: a tiny run writes a planner file that holds the
// variant (inspect shows the key and the votes' tensor), eval-planner and plan run it, quantize
// writes its int8 file (which plan runs too), and the flag without edge probabilities is a usage
// error.
// train-planner --detour-temperature: recorded in run.json, refused when negative, and a
// checkpoint of one temperature does not resume a run of another; eval-planner scores several
// files in one run (a row each, frontier.png). train-planner --certain-map-share and
// eval-planner --certain-map: recorded, range-checked, and on the certain map threshold Dijkstra
// is Dijkstra on E* (Acc 1), which it is not on E.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <nlohmann/json.hpp>

#include "cli/cli_helpers.h"

namespace tp::testing {
namespace {

// true when `topoplan inspect --json` output lists a tensor of this name
bool holds_tensor(const nlohmann::json& inspect, const std::string& name) {
  for (const auto& t : inspect["tensors"])
    if (t["name"] == name) return true;
  return false;
}

TEST(PlannerVariantCli, SymbolicInputsTrainEvaluatePlanAndQuantize) {
  const std::string dir = temp_path("symbolic_variant");
  ASSERT_EQ(run_topoplan("gen-graphs --out " + dir + "/g --train 16 --val 3 --test 3 --n-min 6 --n-max 10 --seed 8").exit_code, 0);
  const std::string train = "train-planner --graphs " + dir + "/g --config embedded --width 8 --steps 2 --epochs 1 --batch 4"
                            " --threads 1 --input probs --symbolic-inputs --json --out " + dir + "/run";
  const CommandResult r = run_topoplan(train);
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  EXPECT_NE(r.output.find("\"symbolic_inputs\":true"), std::string::npos) << r.output;
  const std::string model = dir + "/run/best.tpw";

  const CommandResult ins = run_topoplan("inspect " + model + " --json");
  ASSERT_EQ(ins.exit_code, 0) << ins.errors;
  const nlohmann::json ij = nlohmann::json::parse(ins.output);
  EXPECT_EQ(ij["model_check"], "ok");
  EXPECT_EQ(ij["hparams"]["symbolic_inputs"], 1);
  EXPECT_TRUE(holds_tensor(ij, "head.symbolic"));

  const CommandResult ev = run_topoplan("eval-planner --graphs " + dir + "/g --weights " + model +
                                        " --threads 1 --resamples 10 --json");
  ASSERT_EQ(ev.exit_code, 0) << ev.errors;
  EXPECT_NE(ev.output.find("neural"), std::string::npos);
  const CommandResult plan = run_topoplan("plan --graph " + source_path("examples/graphs/apartment.json") +
                                          " --target 3 --planner neural --weights " + model + " --json");
  EXPECT_EQ(plan.exit_code, 0) << plan.errors;

  // --certain-map: calibrated on the maps and their certain versions, evaluated on both
  const CommandResult q = run_topoplan("quantize --weights " + model + " --calib " + dir + "/g --out " + dir + "/q.tpw" +
                                       " --eval " + dir + "/g/test.tpg --certain-map --json");
  ASSERT_EQ(q.exit_code, 0) << q.errors;
  const nlohmann::json qj = nlohmann::json::parse(q.output);
  EXPECT_TRUE(qj["certain_map"].get<bool>());
  EXPECT_EQ(qj["calib_graphs"], 3);
  EXPECT_GT(qj["eval"]["pairs"].get<int64_t>(), 0);
  ASSERT_TRUE(qj.contains("eval_certain_map"));
  EXPECT_EQ(qj["eval_certain_map"]["pairs"], qj["eval"]["pairs"]);
  // on the certain maps threshold-like inputs are exact: the scores differ from those on E
  EXPECT_NE(qj["eval_certain_map"]["float"]["acc"]["mean"], qj["eval"]["float"]["acc"]["mean"]);
  const CommandResult qi = run_topoplan("inspect " + dir + "/q.tpw --json");
  ASSERT_EQ(qi.exit_code, 0) << qi.errors;
  const nlohmann::json qij = nlohmann::json::parse(qi.output);
  EXPECT_TRUE(holds_tensor(qij, "msg_w1.weight.sym_i"));
  const CommandResult qplan = run_topoplan("plan --graph " + source_path("examples/graphs/apartment.json") +
                                           " --target 3 --planner neural --weights " + dir + "/q.tpw --json");
  EXPECT_EQ(qplan.exit_code, 0) << qplan.errors;

  const CommandResult gt = run_topoplan("train-planner --graphs " + dir + "/g --out " + dir + "/gt --input gt --symbolic-inputs");
  EXPECT_EQ(gt.exit_code, 2);
  EXPECT_NE(gt.errors.find("--symbolic-inputs needs --input probs or moddrop"), std::string::npos) << gt.errors;
}

// --edge-calibration: fitted before the first step and reported in run.json, stored in the file
// (inspect), read by eval-planner, plan and the int8 file of quantize; a warm start from a file
// that has one keeps it (no second fit); without edge probabilities it is a usage error
TEST(PlannerVariantCli, EdgeCalibrationFitsTrainsEvaluatesPlansAndQuantizes) {
  const std::string dir = temp_path("edge_calibration");
  ASSERT_EQ(run_topoplan("gen-graphs --out " + dir + "/g --train 16 --val 3 --test 3 --n-min 6 --n-max 10 --seed 10").exit_code, 0);
  const std::string train = "train-planner --graphs " + dir + "/g --config embedded --width 8 --steps 2 --epochs 1 --batch 4"
                            " --threads 1 --input probs --symbolic-inputs --edge-calibration --json";
  const CommandResult r = run_topoplan(train + " --out " + dir + "/run");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  EXPECT_NE(r.errors.find("fitting the edge calibration on 16 graphs"), std::string::npos) << r.errors;
  std::ifstream rj(dir + "/run/run.json");
  const nlohmann::json run = nlohmann::json::parse(rj);
  EXPECT_TRUE(run["edge_calibration"].get<bool>());
  ASSERT_TRUE(run.contains("edge_calibration_fit")) << run.dump();
  EXPECT_GT(run["edge_calibration_fit"]["pairs"].get<int64_t>(), 16 * 15);
  EXPECT_LT(run["edge_calibration_fit"]["loss"].get<double>(), run["edge_calibration_fit"]["loss_default"].get<double>());
  const std::string model = dir + "/run/best.tpw";

  const CommandResult ins = run_topoplan("inspect " + model + " --json");
  ASSERT_EQ(ins.exit_code, 0) << ins.errors;
  const nlohmann::json ij = nlohmann::json::parse(ins.output);
  EXPECT_EQ(ij["model_check"], "ok");
  EXPECT_EQ(ij["hparams"]["edge_calibration"], 1);
  EXPECT_TRUE(holds_tensor(ij, "edge_calibration.weight"));

  // --calibrated-baselines: the sweeps again, on the file's E'
  const CommandResult ev = run_topoplan("eval-planner --graphs " + dir + "/g --weights " + model +
                                        " --threads 1 --resamples 10 --calibrated-baselines --json --out " + dir + "/report");
  ASSERT_EQ(ev.exit_code, 0) << ev.errors;
  const nlohmann::json ej = nlohmann::json::parse(ev.output);
  std::vector<std::string> rows;
  for (const auto& m : ej["methods"]) rows.push_back(m["method"]);
  for (const char* row : {"threshold Dijkstra on E (chosen on val)", "threshold Dijkstra on E' (edge calibration) (chosen on val)",
                          "custom cost D - lambda log E' (edge calibration) (chosen on val)"})
    EXPECT_NE(std::find(rows.begin(), rows.end(), row), rows.end()) << row << " not in " << ev.output;
  EXPECT_TRUE(ej["sweeps"].contains("threshold_calibrated"));
  EXPECT_NE(ej["sweeps"]["threshold_calibrated"], ej["sweeps"]["threshold"]);
  EXPECT_TRUE(std::filesystem::is_regular_file(dir + "/report/frontier.png"));
  const CommandResult none = run_topoplan("eval-planner --graphs " + dir + "/g --calibrated-baselines");
  EXPECT_EQ(none.exit_code, 2) << none.errors;
  const CommandResult q = run_topoplan("quantize --weights " + model + " --calib " + dir + "/g --out " + dir + "/q.tpw" +
                                       " --eval " + dir + "/g/test.tpg --json");
  ASSERT_EQ(q.exit_code, 0) << q.errors;
  const nlohmann::json qj = nlohmann::json::parse(q.output);
  EXPECT_GT(qj["eval"]["next_hop_agreement"].get<double>(), 0.9) << q.output;
  for (const std::string& file : {model, dir + "/q.tpw"}) {
    const CommandResult plan = run_topoplan("plan --graph " + source_path("examples/graphs/apartment.json") +
                                            " --target 3 --planner neural --weights " + file + " --json");
    EXPECT_EQ(plan.exit_code, 0) << file << ": " << plan.errors;
  }

  // from a file with a calibration: kept, not fitted again
  const CommandResult again = run_topoplan(train + " --init " + model + " --out " + dir + "/run2");
  ASSERT_EQ(again.exit_code, 0) << again.errors;
  EXPECT_EQ(again.errors.find("fitting the edge calibration"), std::string::npos) << again.errors;

  // a file without a calibration has no E' to offer
  const CommandResult plain = run_topoplan("eval-planner --graphs " + dir + "/g --weights " + dir + "/run2/best.tpw," +
                                           source_path("weights/planner_gt_embedded.tpw") + " --max-graphs 1 --resamples 0 --threads 1 --calibrated-baselines --json");
  EXPECT_EQ(plain.exit_code, 0) << plain.errors;
  const CommandResult uncalibrated = run_topoplan("eval-planner --graphs " + dir + "/g --weights " +
                                                  source_path("weights/planner_gt_embedded.tpw") + " --calibrated-baselines");
  EXPECT_EQ(uncalibrated.exit_code, 2);
  EXPECT_NE(uncalibrated.errors.find("no --weights file has an edge calibration"), std::string::npos) << uncalibrated.errors;
  const CommandResult gt = run_topoplan("train-planner --graphs " + dir + "/g --out " + dir + "/gt --input gt --edge-calibration");
  EXPECT_EQ(gt.exit_code, 2);
  EXPECT_NE(gt.errors.find("--edge-calibration needs --input probs or moddrop"), std::string::npos) << gt.errors;
}

TEST(PlannerVariantCli, DetourTemperatureIsRecordedCheckedAndKeptAcrossResume) {
  const std::string dir = temp_path("detour_targets");
  ASSERT_EQ(run_topoplan("gen-graphs --out " + dir + "/g --train 16 --val 3 --test 3 --n-min 6 --n-max 10 --seed 9").exit_code, 0);
  const std::string train = "train-planner --graphs " + dir + "/g --config embedded --width 8 --steps 2 --batch 4"
                            " --threads 1 --input probs --json --out " + dir + "/run";
  const CommandResult r = run_topoplan(train + " --epochs 1 --detour-temperature 0.25");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  EXPECT_NE(r.output.find("\"detour_temperature\":0.25"), std::string::npos) << r.output;
  // both files of the run in one evaluation: a row each, named by the file, and the frontier picture
  const CommandResult ev = run_topoplan("eval-planner --graphs " + dir + "/g --weights " + dir + "/run/best.tpw," + dir +
                                        "/run/last.tpw --threads 1 --resamples 10 --pictures 1 --json --out " + dir + "/report");
  ASSERT_EQ(ev.exit_code, 0) << ev.errors;
  const nlohmann::json ej = nlohmann::json::parse(ev.output);
  ASSERT_GE(ej["methods"].size(), 4u);
  EXPECT_EQ(ej["methods"][0]["method"], "neural (E input) best");
  EXPECT_EQ(ej["methods"][1]["method"], "neural (E input) last");
  EXPECT_TRUE(std::filesystem::is_regular_file(dir + "/report/frontier.png"));
  std::ifstream md(dir + "/report/report.md");
  const std::string report((std::istreambuf_iterator<char>(md)), std::istreambuf_iterator<char>());
  EXPECT_NE(report.find("](frontier.png)"), std::string::npos);
  EXPECT_NE(report.find("neural (E input) last"), std::string::npos);
  const CommandResult missing = run_topoplan("eval-planner --graphs " + dir + "/g --weights " + dir + "/run/best.tpw," +
                                             dir + "/run/nothere.tpw --threads 1 --resamples 10");
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.errors.find("nothere.tpw"), std::string::npos) << missing.errors;
  // a second epoch from the checkpoint: another temperature is refused, the same one continues
  const CommandResult other = run_topoplan(train + " --epochs 2 --resume --detour-temperature 0.5");
  EXPECT_NE(other.exit_code, 0);
  EXPECT_NE(other.errors.find("detour temperature"), std::string::npos) << other.errors;
  const CommandResult none = run_topoplan(train + " --epochs 2 --resume");
  EXPECT_NE(none.exit_code, 0);
  const CommandResult same = run_topoplan(train + " --epochs 2 --resume --detour-temperature 0.25");
  EXPECT_EQ(same.exit_code, 0) << same.errors;
  for (const char* bad : {"-1", "nan"}) {
    const CommandResult u = run_topoplan(train + " --epochs 1 --detour-temperature " + std::string(bad));
    EXPECT_EQ(u.exit_code, 2) << bad;
    EXPECT_NE(u.errors.find("--detour-temperature must be 0"), std::string::npos) << u.errors;
  }
}

TEST(PlannerVariantCli, CertainMapShareTrainsAndCertainMapEvaluationPlansOnTheGroundTruth) {
  const std::string dir = temp_path("certain_map");
  ASSERT_EQ(run_topoplan("gen-graphs --out " + dir + "/g --train 16 --val 3 --test 3 --n-min 6 --n-max 10 --seed 10").exit_code, 0);
  const std::string train = "train-planner --graphs " + dir + "/g --config embedded --width 8 --steps 2 --batch 4"
                            " --threads 1 --epochs 1 --json";
  const CommandResult r = run_topoplan(train + " --input probs --certain-map-share 0.5 --out " + dir + "/run");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  EXPECT_NE(r.output.find("\"certain_map_share\":0.5"), std::string::npos) << r.output;
  for (const char* bad : {"1.5", "-0.1", "nan"}) {
    const CommandResult u = run_topoplan(train + " --input probs --out " + dir + "/bad --certain-map-share " + bad);
    EXPECT_EQ(u.exit_code, 2) << bad;
    EXPECT_NE(u.errors.find("--certain-map-share must be in [0, 1]"), std::string::npos) << u.errors;
  }
  const CommandResult gt = run_topoplan(train + " --input gt --out " + dir + "/gt --certain-map-share 0.5");
  EXPECT_EQ(gt.exit_code, 2);
  EXPECT_NE(gt.errors.find("needs --input probs or moddrop"), std::string::npos) << gt.errors;

  // the chosen threshold row's test Acc: below 1 on E, exactly 1 on the certain map
  auto threshold_acc = [&](const nlohmann::json& j) {
    for (const auto& m : j["methods"])
      if (m["method"].get<std::string>().rfind("threshold Dijkstra", 0) == 0) return m["test"]["acc"]["mean"].get<double>();
    return -1.0;
  };
  const std::string eval = "eval-planner --graphs " + dir + "/g --weights " + dir + "/run/best.tpw --threads 1 --resamples 10 --json";
  const CommandResult on_e = run_topoplan(eval);
  ASSERT_EQ(on_e.exit_code, 0) << on_e.errors;
  const nlohmann::json ej = nlohmann::json::parse(on_e.output);
  EXPECT_EQ(ej["certain_map"], false);
  EXPECT_GE(threshold_acc(ej), 0.0);
  EXPECT_LT(threshold_acc(ej), 1.0);
  const CommandResult on_gt = run_topoplan(eval + " --certain-map --out " + dir + "/report");
  ASSERT_EQ(on_gt.exit_code, 0) << on_gt.errors;
  const nlohmann::json cj = nlohmann::json::parse(on_gt.output);
  EXPECT_EQ(cj["certain_map"], true);
  EXPECT_EQ(threshold_acc(cj), 1.0);
  EXPECT_EQ(cj["methods"][0]["method"], "neural (E input)");
  std::ifstream md(dir + "/report/report.md");
  const std::string report((std::istreambuf_iterator<char>(md)), std::istreambuf_iterator<char>());
  EXPECT_NE(report.find("certain map"), std::string::npos);
  // a sweep value that is not a number is a usage error, not a silent 0
  const CommandResult bad = run_topoplan(eval + " --thresholds 0.5,abc");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.errors.find("--thresholds: 'abc' is not a number"), std::string::npos) << bad.errors;
  EXPECT_EQ(run_topoplan(eval + " --lambdas 4,1x").exit_code, 2);
}

}  // namespace
}  // namespace tp::testing
