// topoplan quantize end to end: a small graph set, the shipped float planner, the int8 file it
// writes (loaded by inspect and plan), the accuracy report; the shipped link classifier on a tiny
// gen-data set; an initialised policy in the simulator; and strict usage.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "cli/cli_helpers.h"

namespace tp::testing {
namespace {

const std::string kPlanner = "weights/planner_probs_embedded.tpw";

TEST(QuantizeCli, WritesAnInt8PlannerAndReportsItsAccuracy) {
  if (!std::filesystem::exists(source_path(kPlanner))) GTEST_SKIP() << "no shipped planner";
  const std::string dir = temp_path("quantize_graphs"), out = temp_path("planner.int8.tpw");
  ASSERT_EQ(run_topoplan("gen-graphs --out " + dir + " --train 0 --val 3 --test 3 --n-min 8 --n-max 12 --seed 5").exit_code, 0);
  const CommandResult r = run_topoplan("quantize --weights " + source_path(kPlanner) + " --calib " + dir +
                                       " --out " + out + " --eval " + dir + " --threads 1 --resamples 10 --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["calib_graphs"], 3);
  // int16 weights (int8 recurrent ones) against float32: about half the float file (223 KB of 442 KB)
  EXPECT_LT(j["file_bytes"].get<double>(), j["float_file_bytes"].get<double>() * 0.6);
  ASSERT_EQ(j["activations"].size(), 6u);
  for (const auto& a : j["activations"]) EXPECT_GT(a["scale"].get<double>(), 0.0) << a["name"];
  const auto& e = j["eval"];
  EXPECT_EQ(e["eval_graphs"], 3);
  EXPECT_GT(e["pairs"].get<int>(), 100);
  EXPECT_GE(e["next_hop_agreement"].get<double>(), 0.9);
  EXPECT_LE(e["next_hop_agreement"].get<double>(), 1.0);
  EXPECT_NEAR(e["acc_delta"].get<double>(), e["int8"]["acc"]["mean"].get<double>() - e["float"]["acc"]["mean"].get<double>(), 1e-12);

  // inspect shows the quantization and checks the model; plan runs on it
  const CommandResult ins = run_topoplan("inspect " + out + " --json");
  ASSERT_EQ(ins.exit_code, 0) << ins.errors;
  const nlohmann::json ij = nlohmann::json::parse(ins.output);
  EXPECT_EQ(ij["model_check"], "ok");
  EXPECT_EQ(ij["hparams"]["quant"], 2);
  EXPECT_TRUE(ij.contains("activation_scales"));
  bool per_channel = false, pair_wide = false;
  for (const auto& t : ij["tensors"]) {
    if (t["name"] == "gru.weight_hh_l0") per_channel = t["dtype"] == "i8" && t["quant"]["zero_point_max"] == 0;
    // the pair weights: i16 per input segment, per-channel scales shown
    if (t["name"] == "msg_w1.weight.d_i")
      pair_wide = t["dtype"] == "i16" && t["quant"]["zero_point_max"] == 0 && t["quant"]["scale_min"].get<double>() > 0.0;
  }
  EXPECT_TRUE(per_channel);
  EXPECT_TRUE(pair_wide);
  const CommandResult text = run_topoplan("inspect " + out);
  EXPECT_NE(text.output.find("activation scales"), std::string::npos);
  EXPECT_NE(text.output.find("per-channel axis 0"), std::string::npos);
  const CommandResult plan = run_topoplan("plan --graph " + source_path("examples/graphs/apartment.json") +
                                          " --target 3 --planner neural --weights " + out + " --json");
  EXPECT_EQ(plan.exit_code, 0) << plan.errors;

  // a quantized file is not quantized again
  const CommandResult again = run_topoplan("quantize --weights " + out + " --calib " + dir + " --out " + temp_path("x.tpw"));
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_NE(again.errors.find("already quantized"), std::string::npos);
}

// bench says which path ran: an int8 file the integer path (TOPOPLAN_INT_PATH forces the reference;
// a name it does not know leaves the detected path), a float file fp32 or bf16 (the latter on
// AVX512-BF16 CPUs only, refused with a reason elsewhere)
TEST(QuantizeCli, BenchReportsThePathItRan) {
  if (!std::filesystem::exists(source_path(kPlanner))) GTEST_SKIP() << "no shipped planner";
  const std::string dir = temp_path("bench_path_graphs"), out = temp_path("bench_path.int8.tpw");
  ASSERT_EQ(run_topoplan("gen-graphs --out " + dir + " --train 0 --val 2 --test 0 --n-min 8 --n-max 12 --seed 6").exit_code, 0);
  ASSERT_EQ(run_topoplan("quantize --weights " + source_path(kPlanner) + " --calib " + dir + " --out " + out).exit_code, 0);
  const std::string bench = "bench --model planner --config embedded --runs 2 --json --weights ";
  auto path_of = [&](const char* forced) {
    if (forced != nullptr) setenv("TOPOPLAN_INT_PATH", forced, 1);
    const CommandResult r = run_topoplan(bench + out);
    unsetenv("TOPOPLAN_INT_PATH");
    EXPECT_EQ(r.exit_code, 0) << r.errors;
    const nlohmann::json j = nlohmann::json::parse(r.output);
    EXPECT_EQ(j["precision"], "int8");
    return j["int_path"].get<std::string>();
  };
  const std::string detected = path_of(nullptr);
  EXPECT_TRUE(detected == "avx512vnni" || detected == "avx512bw" || detected == "avx2" || detected == "neondot" ||
              detected == "neon" || detected == "reference")
      << detected;
  EXPECT_EQ(path_of("reference"), "reference");
  EXPECT_EQ(path_of("no-such-path"), detected);

  const CommandResult fp = run_topoplan(bench + source_path(kPlanner));
  ASSERT_EQ(fp.exit_code, 0) << fp.errors;
  EXPECT_EQ(nlohmann::json::parse(fp.output)["precision"], "fp32");
  EXPECT_FALSE(nlohmann::json::parse(fp.output).contains("int_path"));
  const CommandResult bf = run_topoplan(bench + source_path(kPlanner) + " --precision bf16");
  if (bf.exit_code == 0) {
    EXPECT_EQ(nlohmann::json::parse(bf.output)["precision"], "bf16");
  } else {
    EXPECT_EQ(bf.exit_code, 1);
    EXPECT_NE(bf.errors.find("AVX512-BF16"), std::string::npos) << bf.errors;
  }
  EXPECT_EQ(run_topoplan(bench + source_path(kPlanner) + " --precision fp16").exit_code, 2);
  EXPECT_EQ(run_topoplan(bench + out + " --precision bf16").exit_code, bf.exit_code == 0 ? 2 : 1)
      << "bf16 on an int8 file: refused (usage), or first for the CPU";
}

TEST(QuantizeCli, WritesAnInt8LinkClassifierAndReportsItsScores) {
  const std::string link = "weights/link_embedded.tpw";
  if (!std::filesystem::exists(source_path(link))) GTEST_SKIP() << "no shipped link classifier";
  const std::string dir = temp_path("quantize_link_data"), out = temp_path("link.int8.tpw");
  ASSERT_EQ(run_topoplan("gen-data --out " + dir + " --train 0 --val 1 --test 1 --steps 150 --nodes 8 --seed 4").exit_code, 0);
  const CommandResult r = run_topoplan("quantize --weights " + source_path(link) + " --calib " + dir + " --out " + out +
                                       " --eval " + dir + " --threads 1 --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["model"], "link classifier");
  EXPECT_EQ(j["calib_worlds"], 1);
  EXPECT_GT(j["calib_observations"].get<int>(), 8);
  EXPECT_LT(j["file_bytes"].get<double>(), j["float_file_bytes"].get<double>() * 0.3);
  ASSERT_EQ(j["activations"].size(), 5u);
  ASSERT_EQ(j["input_steps"].size(), 4u);
  EXPECT_GT(j["input_steps"][0].get<double>(), 0.0);
  EXPECT_LE(j["input_steps"][0].get<double>(), 1.0 / 255.0 + 1e-9) << "RGB is in [0, 1]";
  EXPECT_GT(j["input_steps"][3].get<double>(), 1.0 / 255.0) << "depth reaches beyond 1 m";
  const auto& e = j["eval"];
  EXPECT_GT(e["float"]["pairs"]["count"].get<int>(), 10);
  EXPECT_LT(std::abs(e["auc_delta"].get<double>()), 0.05);
  // the runtime's commands take it
  const CommandResult ins = run_topoplan("inspect " + out + " --json");
  ASSERT_EQ(ins.exit_code, 0) << ins.errors;
  EXPECT_EQ(nlohmann::json::parse(ins.output)["model_check"], "ok");
  const CommandResult ev = run_topoplan("eval-link --weights " + out + " --data " + dir + " --json");
  EXPECT_EQ(ev.exit_code, 0) << ev.errors;
  const CommandResult again = run_topoplan("quantize --weights " + out + " --calib " + dir + " --out " + temp_path("y.tpw"));
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_NE(again.errors.find("already quantized"), std::string::npos);
  // a link classifier needs a data set to calibrate on
  EXPECT_EQ(run_topoplan("quantize --weights " + source_path(link) + " --out " + temp_path("z.tpw")).exit_code, 2);
}

TEST(QuantizeCli, WritesAnInt8PolicyAndReportsItsAgreement) {
  const std::string fp = temp_path("policy.float.tpw"), out = temp_path("policy.int8.tpw");
  ASSERT_EQ(run_topoplan("init --model policy --config embedded --seed 2 -o " + fp).exit_code, 0);
  const CommandResult r = run_topoplan("quantize --weights " + fp + " --out " + out +
                                       " --calib-episodes 2 --eval-episodes 2 --threads 1 --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["model"], "policy");
  EXPECT_GT(j["calib_observations"].get<int>(), 2);
  ASSERT_EQ(j["activations"].size(), 4u);
  ASSERT_EQ(j["aux_steps"].size(), 3u);
  const auto& e = j["eval"];
  EXPECT_GT(e["steps"].get<int>(), 2);
  EXPECT_GE(e["action_agreement"].get<double>(), 0.5);
  EXPECT_LE(e["action_agreement"].get<double>(), 1.0);
  EXPECT_EQ(e["float"]["episodes"], 2);
  EXPECT_EQ(e["int8"]["episodes"], 2);
  const CommandResult ins = run_topoplan("inspect " + out + " --json");
  ASSERT_EQ(ins.exit_code, 0) << ins.errors;
  EXPECT_EQ(nlohmann::json::parse(ins.output)["hparams"]["quant"], 1);
  // calibration drives point-goal episodes: an explorer (no goal vector) is refused up front, by
  // what it reads, and writes nothing
  const std::string explorer = source_path("weights/explore_embedded.tpw"), never = temp_path("explorer.int8.tpw");
  std::remove(never.c_str());
  const CommandResult ex = run_topoplan("quantize --weights " + explorer + " --out " + never + " --calib-episodes 2");
  EXPECT_EQ(ex.exit_code, 1);
  EXPECT_NE(ex.errors.find("0-float goal"), std::string::npos) << ex.errors;
  EXPECT_FALSE(std::filesystem::exists(never));
}

TEST(QuantizeCli, StrictUsage) {
  EXPECT_EQ(run_topoplan("quantize --weights a.tpw --calib g").exit_code, 2);  // no --out
  EXPECT_EQ(run_topoplan("quantize --weights a.tpw --calib g --out b.tpw --bogus 1").exit_code, 2);
  EXPECT_EQ(run_topoplan("quantize --weights a.tpw --calib g --out b.tpw --threads 0").exit_code, 2);
  EXPECT_EQ(run_topoplan("quantize --weights a.tpw --calib g --out b.tpw --max-calib x").exit_code, 2);
  EXPECT_EQ(run_topoplan("quantize --weights a.tpw --out b.tpw --calib-episodes 0").exit_code, 2);
  EXPECT_EQ(run_topoplan("quantize --weights a.tpw --out b.tpw --eval-seed -1").exit_code, 2);
  // --certain-map is a planner's option: a link classifier or policy file with it is a usage error
  const std::string out = temp_path("quantize_usage") + "/q.tpw";
  for (const char* file : {"weights/link_embedded.tpw", "weights/policy_embedded.tpw"}) {
    const CommandResult c = run_topoplan("quantize --weights " + source_path(file) + " --calib g --certain-map --out " + out);
    EXPECT_EQ(c.exit_code, 2) << file;
    EXPECT_NE(c.errors.find("--certain-map is for a planner"), std::string::npos) << c.errors;
    EXPECT_FALSE(std::filesystem::exists(out));
  }
  const CommandResult missing = run_topoplan("quantize --weights /nonexistent.tpw --calib g --out b.tpw");
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.errors.find("/nonexistent.tpw"), std::string::npos);
  EXPECT_EQ(run_topoplan("quantize --help").exit_code, 0);
}

}  // namespace
}  // namespace tp::testing
