// End-to-end: topoplan init / inspect / convert.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>

#include "cli_helpers.h"
#include "data/safetensors.h"
#include "topoplan/core/tpw.h"

namespace tp::testing {
namespace {

using nlohmann::json;

TEST(WeightsCli, InitInspectConvertRoundTrip) {
  for (const char* model : {"planner", "link", "policy"}) {
    SCOPED_TRACE(model);
    const std::string tpw = temp_path(std::string("cli_") + model + ".tpw");
    const std::string st = temp_path(std::string("cli_") + model + ".safetensors");
    const std::string back = temp_path(std::string("cli_") + model + "_back.tpw");
    auto r = run_topoplan(std::string("init --model ") + model + " --config embedded --seed 3 -o " + tpw);
    ASSERT_EQ(r.exit_code, 0) << r.errors;
    r = run_topoplan("inspect --json " + tpw);
    ASSERT_EQ(r.exit_code, 0) << r.errors;
    const json j = json::parse(r.output);
    EXPECT_EQ(j["model_kind"], model);
    EXPECT_EQ(j["model_check"], "ok");
    EXPECT_GT(j["tensors"].size(), 3u);
    r = run_topoplan("convert " + tpw + " " + st);
    ASSERT_EQ(r.exit_code, 0) << r.errors;
    r = run_topoplan("convert " + st + " " + back);
    ASSERT_EQ(r.exit_code, 0) << r.errors;
    // the round trip keeps every tensor bit for bit
    WeightFile a, b;
    ASSERT_EQ(WeightFile::open(tpw.c_str(), &a, nullptr), TP_OK);
    ASSERT_EQ(WeightFile::open(back.c_str(), &b, nullptr), TP_OK);
    EXPECT_EQ(a.kind(), b.kind());
    ASSERT_EQ(a.tensors().size(), b.tensors().size());
    for (const auto& t : a.tensors()) {
      const TensorInfo* u = b.find(t.name.c_str());
      ASSERT_NE(u, nullptr) << t.name;
      ASSERT_EQ(u->bytes, t.bytes);
      EXPECT_EQ(std::memcmp(u->data, t.data, t.bytes), 0) << t.name;
    }
    ASSERT_EQ(a.hparams().size(), b.hparams().size());
    for (const auto& h : a.hparams()) {
      int64_t v = 0;
      EXPECT_TRUE(b.hparam(h.key.c_str(), &v));
      EXPECT_EQ(v, h.value) << h.key;
    }
    // same seed, same bits
    const std::string again = temp_path(std::string("cli_") + model + "_again.tpw");
    ASSERT_EQ(run_topoplan(std::string("init --model ") + model + " --config embedded --seed 3 -o " + again).exit_code, 0);
    std::vector<uint8_t> x, y;
    ASSERT_EQ(read_file(tpw, &x, nullptr), TP_OK);
    ASSERT_EQ(read_file(again, &y, nullptr), TP_OK);
    EXPECT_EQ(x, y);
    for (const auto& p : {tpw, st, back, again}) std::remove(p.c_str());
  }
}

TEST(WeightsCli, ConvertRejectsTensorsThatDoNotMatchTheModel) {
  const std::string tpw = temp_path("cli_reject.tpw");
  const std::string st = temp_path("cli_reject.safetensors");
  ASSERT_EQ(run_topoplan("init --model policy --config embedded --seed 1 -o " + tpw).exit_code, 0);
  ASSERT_EQ(run_topoplan("convert " + tpw + " " + st).exit_code, 0);
  data::SafeTensorsFile f;
  ASSERT_EQ(data::read_safetensors(st, &f, nullptr), TP_OK);
  const std::string out = temp_path("cli_reject_out.tpw");
  struct Case {
    const char* what;
    void (*mutate)(data::SafeTensorsFile&);
    const char* expect_in_error;
  };
  const Case cases[] = {
      {"missing tensor", [](data::SafeTensorsFile& g) { g.tensors.erase(g.tensors.begin()); }, "missing"},
      {"extra tensor",
       [](data::SafeTensorsFile& g) {
         data::SafeTensor t = g.tensors.back();
         t.name = "unexpected.weight";
         g.tensors.push_back(t);
       },
       "not used"},
      {"wrong shape",
       [](data::SafeTensorsFile& g) {
         for (auto& t : g.tensors)
           if (t.shape.size() == 2) {
             std::swap(t.shape[0], t.shape[1]);
             if (t.shape[0] == t.shape[1]) continue;
             break;
           }
       },
       "shape"},
      {"no metadata", [](data::SafeTensorsFile& g) { g.metadata.clear(); }, "--model"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    data::SafeTensorsFile g = f;
    c.mutate(g);
    const std::string bad = temp_path("cli_reject_bad.safetensors");
    ASSERT_EQ(data::write_safetensors(bad, g, nullptr), TP_OK);
    std::remove(out.c_str());
    const auto r = run_topoplan("convert " + bad + " " + out);
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.errors.find(c.expect_in_error), std::string::npos) << r.errors;
    std::ifstream exists(out);
    EXPECT_FALSE(exists.good()) << "a rejected conversion wrote its output";
    std::remove(bad.c_str());
  }
  std::remove(tpw.c_str());
  std::remove(st.c_str());
}

// docs/tpw-format.md lists the models' tables as `topoplan inspect --tables` prints them from the
// code's one table: a change of a hyper-parameter, a range or a tensor fails here until the page
// is regenerated (paste the command's output between the BEGIN and END lines).
TEST(WeightsCli, TheFormatPageListsTheModelTablesOfTheCode) {
  const auto r = run_topoplan("inspect --tables");
  ASSERT_EQ(r.exit_code, 0) << r.errors;
  EXPECT_NE(r.output.find("| `use_visual` | 0 … 1 |"), std::string::npos) << r.output;
  std::ifstream in(source_path("docs/tpw-format.md"));
  const std::string page((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string begin = "<!-- BEGIN topoplan inspect --tables -->\n", end = "<!-- END topoplan inspect --tables -->";
  const std::size_t b = page.find(begin), e = page.find(end);
  ASSERT_NE(b, std::string::npos);
  ASSERT_NE(e, std::string::npos);
  EXPECT_EQ(page.substr(b + begin.size(), e - b - begin.size()), r.output)
      << "docs/tpw-format.md is out of date: run topoplan inspect --tables";
}

TEST(WeightsCli, BadUsageAndCorruptFiles) {
  EXPECT_EQ(run_topoplan("no-such-command").exit_code, 2);
  EXPECT_EQ(run_topoplan("inspect").exit_code, 2);
  EXPECT_EQ(run_topoplan("convert a.txt b.txt").exit_code, 2);
  const std::string junk = temp_path("cli_junk.tpw");
  {
    std::ofstream o(junk);
    o << "this is not a weight file, just some text long enough to pass a 64-byte header check...";
  }
  const auto r = run_topoplan("inspect " + junk);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.errors.find("magic"), std::string::npos) << r.errors;
  EXPECT_EQ(run_topoplan("init --model robot --config embedded -o " + junk).exit_code, 2);
  std::remove(junk.c_str());
}

}  // namespace
}  // namespace tp::testing
