// The C and C++ examples agree with `topoplan plan` on the bundled apartment graph.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <sstream>

#include "cli_helpers.h"

namespace tp::testing {
namespace {

// "path: 0 -> 1 -> 2" -> {0, 1, 2}
std::vector<int> parse_path_line(const std::string& output) {
  std::vector<int> path;
  const auto at = output.find("path:");
  if (at == std::string::npos) return path;
  std::istringstream line(output.substr(at + 5, output.find('\n', at) - at - 5));
  std::string tok;
  while (line >> tok)
    if (tok != "->" && tok.find_first_not_of("0123456789") == std::string::npos) path.push_back(std::stoi(tok));
  return path;
}

std::vector<int> cli_path(const std::string& args) {
  const auto r = run_topoplan("plan --graph " + source_path("examples/graphs/apartment.json") + " " + args + " --json");
  EXPECT_EQ(r.exit_code, 0) << r.errors;
  const auto j = nlohmann::json::parse(r.output);
  return j["path"].get<std::vector<int>>();
}

TEST(Examples, CustomCostPathMatchesTheCommandLine) {
  const std::string graph = source_path("examples/graphs/apartment.json");
  const std::vector<int> expect = cli_path("--source 0 --target 9 --planner custom-cost --lambda 5");
  ASSERT_GE(expect.size(), 3u);
  for (const char* program : {"plan_c", "plan_cpp"}) {
    SCOPED_TRACE(program);
    const auto r = run_program(program, graph + " 0 9");
    EXPECT_EQ(r.exit_code, 0) << r.output << r.errors;
    EXPECT_EQ(parse_path_line(r.output), expect) << r.output;
    EXPECT_NE(r.output.find("reached the target"), std::string::npos);
  }
}

TEST(Examples, NeuralPathMatchesTheCommandLine) {
  const std::string weights = temp_path("examples_planner.tpw");
  ASSERT_EQ(run_topoplan("init --model planner --config embedded --seed 11 -o " + weights).exit_code, 0);
  const std::string graph = source_path("examples/graphs/apartment.json");
  // random weights need not reach the target; both programs must take the same argmax hops
  const auto c = run_program("plan_c", graph + " 3 8 " + weights);
  const auto cpp = run_program("plan_cpp", graph + " 3 8 " + weights);
  ASSERT_TRUE(c.exit_code == 0 || c.exit_code == 1) << c.errors;
  ASSERT_TRUE(cpp.exit_code == 0 || cpp.exit_code == 1) << cpp.errors;
  const auto pc = parse_path_line(c.output);
  ASSERT_FALSE(pc.empty());
  EXPECT_EQ(pc.front(), 3);
  // the examples drive the neural planner with the custom-cost fallback (lambda 5) where its chain loops
  const auto r = run_topoplan("plan --graph " + graph + " --source 3 --target 8 --planner neural --weights " + weights +
                              " --fallback custom-cost --lambda 5 --json");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  const auto j = nlohmann::json::parse(r.output);
  const auto hops = j["next_hop"].get<std::vector<int>>();
  for (std::size_t k = 0; k + 1 < pc.size(); ++k) EXPECT_EQ(hops[std::size_t(pc[k])], pc[k + 1]) << "hop " << k;
  EXPECT_EQ(pc, parse_path_line(cpp.output));
  EXPECT_EQ(pc, j["path"].get<std::vector<int>>());
  std::remove(weights.c_str());
}

TEST(Examples, BadArguments) {
  EXPECT_EQ(run_program("plan_c", "").exit_code, 2);
  EXPECT_EQ(run_program("plan_c", source_path("examples/graphs/apartment.json") + " 0 99").exit_code, 2);
  EXPECT_EQ(run_program("plan_c", "/nonexistent.json 0 1").exit_code, 1);
  EXPECT_EQ(run_program("plan_cpp", "/nonexistent.json 0 1").exit_code, 1);
  EXPECT_EQ(run_program("plan_c", source_path("examples/graphs/apartment.json") + " 0 1 /nonexistent.tpw").exit_code, 1);
}

}  // namespace
}  // namespace tp::testing
