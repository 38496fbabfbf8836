// A whole data set on disk: the same bytes for any thread count, after a stop and a resume,
// and from shards merged; another data set's directory, a bad floor plan and a damaged world file.
#include "sim/exploration_dataset.h"

#include <filesystem>

#include <gtest/gtest.h>

#include "common/temp_files.h"
#include "models/model_test_util.h"
#include "topoplan/core/crc32.h"
#include "topoplan/core/file_io.h"

namespace tp::sim {
namespace {

namespace fs = std::filesystem;

DatasetSpec tiny_spec() {
  DatasetSpec s;
  s.seed = 5;
  s.counts[0] = 3;
  s.counts[1] = 1;
  s.counts[2] = 1;
  s.data.map.capacity = 8;
  s.data.map.steps = 200;
  s.data.image = 16;
  return s;
}

std::vector<uint8_t> bytes_of(const std::string& path) {
  std::vector<uint8_t> b;
  EXPECT_EQ(read_file(path, &b, nullptr), TP_OK) << path;
  return b;
}

// every file of a finished data set, byte for byte (stats.json is the command's)
void expect_same_dataset(const std::string& a, const std::string& b) {
  for (int s = 0; s < kSplitCount; ++s) EXPECT_EQ(bytes_of(split_path(a, s)), bytes_of(split_path(b, s))) << s;
  EXPECT_EQ(bytes_of(a + "/manifest.json"), bytes_of(b + "/manifest.json"));
  EXPECT_FALSE(fs::exists(b + "/worlds"));
}

Status make(const DatasetSpec& spec, const std::string& dir, int threads, GenerateReport* r, int64_t stop = -1,
            ShardSpec shard = ShardSpec()) {
  GenerateOptions o;
  o.threads = threads;
  o.stop_after_worlds = stop;
  ErrorDetail d;
  const Status s = generate_dataset(spec, shard, dir, o, r, &d);
  EXPECT_TRUE(s == TP_OK || d.text[0] != '\0');
  return s;
}

TEST(ExplorationDataset, PlanSplitsBySeedsOfTheWorld) {
  const DatasetSpec spec = tiny_spec();
  const std::vector<PlannedWorld> w = plan_worlds(spec);
  ASSERT_EQ(w.size(), 5u);
  EXPECT_EQ(w[0].split, 0);
  EXPECT_EQ(w[3].split, 1);
  EXPECT_EQ(w[4].split, 2);
  for (std::size_t i = 0; i < w.size(); ++i)
    for (std::size_t j = i + 1; j < w.size(); ++j) EXPECT_NE(w[i].seed, w[j].seed);
  EXPECT_EQ(w[2].seed, Rng(5).split(2).next_u64());
}

TEST(ExplorationDataset, ThreadsResumeAndShardsGiveTheSameBytes) {
  const DatasetSpec spec = tiny_spec();
  const std::string ref = test::fresh_dir("exploration_dataset", "ref");
  GenerateReport r;
  ASSERT_EQ(make(spec, ref, 1, &r), TP_OK);
  EXPECT_TRUE(r.complete);
  EXPECT_EQ(r.generated, 5);
  EXPECT_GT(r.bytes, 0u);
  // split files hold their worlds, in order
  data::ExplorationHeader h;
  std::vector<data::ExplorationWorld> train;
  ASSERT_EQ(data::read_exploration_file(split_path(ref, 0), &h, &train, nullptr), TP_OK);
  ASSERT_EQ(train.size(), 3u);
  EXPECT_EQ(train[2].index, 2u);
  EXPECT_EQ(h, exploration_header(spec.data));
  // a finished run is left as it is
  ASSERT_EQ(make(spec, ref, 2, &r), TP_OK);
  EXPECT_EQ(r.reused, 5);
  EXPECT_EQ(r.generated, 0);

  const std::string two = test::fresh_dir("exploration_dataset", "two_threads");
  ASSERT_EQ(make(spec, two, 2, &r), TP_OK);
  expect_same_dataset(ref, two);

  // stopped after two worlds (as a kill would leave it), then continued
  const std::string resumed = test::fresh_dir("exploration_dataset", "resumed");
  ASSERT_EQ(make(spec, resumed, 1, &r, 2), TP_OK);
  EXPECT_FALSE(r.complete);
  EXPECT_EQ(r.generated, 2);
  EXPECT_FALSE(fs::exists(split_path(resumed, 0)));
  ASSERT_EQ(make(spec, resumed, 2, &r), TP_OK);
  EXPECT_TRUE(r.complete);
  EXPECT_EQ(r.reused, 2);
  EXPECT_EQ(r.generated, 3);
  expect_same_dataset(ref, resumed);

  // shards 0/2 and 1/2, merged
  const std::string s0 = test::fresh_dir("exploration_dataset", "shard0"),
                    s1 = test::fresh_dir("exploration_dataset", "shard1"),
                    merged = test::fresh_dir("exploration_dataset", "merged");
  ASSERT_EQ(make(spec, s0, 1, &r, -1, ShardSpec{0, 2}), TP_OK);
  EXPECT_EQ(r.worlds, 3);
  ASSERT_EQ(make(spec, s1, 1, &r, -1, ShardSpec{1, 2}), TP_OK);
  EXPECT_EQ(r.worlds, 2);
  ErrorDetail d;
  EXPECT_EQ(merge_datasets({s0}, merged, &d), TP_ERR_INVALID_ARGUMENT);  // a shard missing
  EXPECT_EQ(merge_datasets({s0, s0}, merged, &d), TP_ERR_INVALID_ARGUMENT);
  EXPECT_FALSE(fs::exists(merged + "/manifest.json"));
  ASSERT_EQ(merge_datasets({s1, s0}, merged, &d), TP_OK) << d.text;
  expect_same_dataset(ref, merged);
}

// --explorer learned: the policy walks, the manifest names it (and its file's CRC), and what does
// not fit is refused before anything is written.
TEST(ExplorationDataset, LearnedExplorerIsNamedInTheManifest) {
  DatasetSpec spec = tiny_spec();
  spec.data.image = 36;  // the smallest view a policy reads
  PolicyConfig c = PolicyConfig::embedded();
  c.goal_dim = 0;
  c.image = spec.data.image;
  test::WeightImage image;
  ASSERT_TRUE(test::make_weights(c.spec(), 4, 0.05f, &image));
  std::unique_ptr<Policy> policy;
  ErrorDetail d;
  ASSERT_EQ(Policy::load(image.file, &policy, &d), TP_OK) << d.text;
  GenerateOptions o;
  o.threads = 2;
  GenerateReport r;
  const std::string dir = test::fresh_dir("exploration_dataset", "learned");
  spec.explorer = "learned";
  EXPECT_EQ(generate_dataset(spec, ShardSpec(), dir, o, &r, &d), TP_ERR_INVALID_ARGUMENT);  // no policy given
  EXPECT_FALSE(fs::exists(dir + "/manifest.json"));
  spec.explorer = "frontier";
  o.explorer_policy = policy.get();
  EXPECT_EQ(generate_dataset(spec, ShardSpec(), dir, o, &r, &d), TP_ERR_INVALID_ARGUMENT);  // a policy, unused
  spec.explorer = "teleport";
  EXPECT_EQ(validate(spec, &d), TP_ERR_INVALID_ARGUMENT);
  spec.explorer = "learned";
  spec.explorer_weights_crc32 = crc32(image.bytes.get(), image.size);
  spec.data.image = 40;  // the policy reads 36 x 36
  EXPECT_EQ(generate_dataset(spec, ShardSpec(), dir, o, &r, &d), TP_ERR_INVALID_ARGUMENT);
  spec.data.image = 36;
  ASSERT_EQ(generate_dataset(spec, ShardSpec(), dir, o, &r, &d), TP_OK) << d.text;
  EXPECT_TRUE(r.complete);
  const nlohmann::json m = nlohmann::json::parse(bytes_of(dir + "/manifest.json"));
  EXPECT_EQ(m["explorer"], "learned");
  EXPECT_EQ(m["explorer_weights_crc32"].get<uint32_t>(), spec.explorer_weights_crc32);
  // the frontier data set of the same options walks otherwise, and says so
  const std::string ref = test::fresh_dir("exploration_dataset", "learned_ref");
  DatasetSpec frontier = tiny_spec();
  frontier.data.image = 36;
  ASSERT_EQ(make(frontier, ref, 1, &r), TP_OK);
  EXPECT_NE(bytes_of(split_path(ref, 0)), bytes_of(split_path(dir, 0)));
  const nlohmann::json f = nlohmann::json::parse(bytes_of(ref + "/manifest.json"));
  EXPECT_EQ(f["explorer"], "frontier");
  EXPECT_FALSE(f.contains("explorer_weights_crc32"));
  // the same directory with other weights is another data set
  spec.explorer_weights_crc32 ^= 1;
  EXPECT_EQ(generate_dataset(spec, ShardSpec(), dir, o, &r, &d), TP_ERR_STATE_MISMATCH);
}

TEST(ExplorationDataset, RefusesWhatItShouldAndRepairsItsOwnFiles) {
  const DatasetSpec spec = tiny_spec();
  const std::string dir = test::fresh_dir("exploration_dataset", "guard");
  GenerateReport r;
  ASSERT_EQ(make(spec, dir, 2, &r, 3), TP_OK);
  const std::vector<uint8_t> manifest = bytes_of(dir + "/manifest.json");
  // another data set in the same directory: refused, nothing changed
  DatasetSpec other = spec;
  other.seed = 6;
  EXPECT_EQ(make(other, dir, 2, &r), TP_ERR_STATE_MISMATCH);
  EXPECT_EQ(bytes_of(dir + "/manifest.json"), manifest);
  // a non-empty directory that holds no data set
  const std::string foreign = test::fresh_dir("exploration_dataset", "foreign");
  ASSERT_EQ(write_file_atomically(foreign + "/notes.txt", "x", 1, nullptr), TP_OK);
  EXPECT_EQ(make(spec, foreign, 1, &r), TP_ERR_STATE_MISMATCH);
  // a floor plan that does not load: refused before anything is written
  DatasetSpec plans;
  plans.floorplans = {"/nonexistent/plan.png"};
  plans.data = spec.data;
  const std::string none = test::fresh_dir("exploration_dataset", "none") + "/out";
  EXPECT_NE(make(plans, none, 1, &r), TP_OK);
  EXPECT_FALSE(fs::exists(none));
  // a damaged world file (and a killed writer's temporary) are made again: the same bytes
  const std::string world1 = dir + "/worlds/0000001.tpx";
  std::vector<uint8_t> b = bytes_of(world1);
  b[b.size() / 2] ^= 0xff;
  ASSERT_EQ(write_file_atomically(world1, b.data(), b.size(), nullptr), TP_OK);
  ASSERT_EQ(write_file_atomically(dir + "/worlds/0000004.tpx.tmp.1.1", "x", 1, nullptr), TP_OK);
  ASSERT_EQ(make(spec, dir, 2, &r), TP_OK);
  EXPECT_EQ(r.reused, 2);
  EXPECT_EQ(r.generated, 3);
  const std::string ref = test::fresh_dir("exploration_dataset", "guard_ref");
  ASSERT_EQ(make(spec, ref, 2, &r), TP_OK);
  expect_same_dataset(ref, dir);
}

}  // namespace
}  // namespace tp::sim
