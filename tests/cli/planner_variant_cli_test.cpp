// train-planner --symbolic-inputs end to end: a tiny run writes a planner file that holds the
// variant (inspect shows the key and the votes' tensor), eval-planner and plan run it, quantize
// refuses it (no integer forward), and the flag without edge probabilities is a usage error.
#include <gtest/gtest.h>

#include <string>

#include <nlohmann/json.hpp>

#include "cli/cli_helpers.h"

namespace tp::testing {
namespace {

TEST(PlannerVariantCli, SymbolicInputsTrainEvaluatePlanAndRefuseQuantization) {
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
  bool votes = false;
  for (const auto& t : ij["tensors"]) votes = votes || t["name"] == "head.symbolic";
  EXPECT_TRUE(votes);

  const CommandResult ev = run_topoplan("eval-planner --graphs " + dir + "/g --weights " + model +
                                        " --threads 1 --resamples 10 --json");
  ASSERT_EQ(ev.exit_code, 0) << ev.errors;
  EXPECT_NE(ev.output.find("neural"), std::string::npos);
  const CommandResult plan = run_topoplan("plan --graph " + source_path("examples/graphs/apartment.json") +
                                          " --target 3 --planner neural --weights " + model + " --json");
  EXPECT_EQ(plan.exit_code, 0) << plan.errors;

  const CommandResult q = run_topoplan("quantize --weights " + model + " --calib " + dir + "/g --out " + dir + "/q.tpw");
  EXPECT_EQ(q.exit_code, 1);
  EXPECT_NE(q.errors.find("symbolic"), std::string::npos) << q.errors;

  const CommandResult gt = run_topoplan("train-planner --graphs " + dir + "/g --out " + dir + "/gt --input gt --symbolic-inputs");
  EXPECT_EQ(gt.exit_code, 2);
  EXPECT_NE(gt.errors.find("--symbolic-inputs needs --input probs or moddrop"), std::string::npos) << gt.errors;
}

}  // namespace
}  // namespace tp::testing
