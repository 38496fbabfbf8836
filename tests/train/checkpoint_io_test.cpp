// The one checkpoint path every trainer shares (src/train/checkpoint_io.h): strict in-range
// metadata, the checksum, the last two kept, the progress and thread checks, and the fallback to
// the previous checkpoint; then the link trainer, which reads and writes through it as the
// planner trainer does (tests/train/planner_trainer_test.cpp covers the planner's side).
#include "train/checkpoint_io.h"

#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/temp_files.h"
#include "topoplan/core/file_io.h"

namespace tp::train {
namespace {

data::SafeTensorsFile sample_checkpoint(uint64_t step) {
  data::SafeTensorsFile f;
  const float w[3] = {1.f, 2.f, 3.f};
  put_floats(&f, "w", w, 3);
  put_meta(&f, "train.step", step);
  return f;
}

TEST(CheckpointIo, MetadataIsReadStrictlyAndInRange) {
  data::SafeTensorsFile f;
  const std::string path = "/run/checkpoint.safetensors";
  ErrorDetail d;
  uint64_t v = 77;
  for (const char* bad : {"-5", " 5", "+5", "5 ", "5abc", "", "0x10", "99999999999999999999"}) {
    f.metadata["k"] = bad;
    EXPECT_EQ(get_meta(f, path, "k", &v, &d), TP_ERR_PARSE) << "'" << bad << "'";
    EXPECT_NE(std::strstr(d.text, path.c_str()), nullptr) << d.text;
    EXPECT_NE(std::strstr(d.text, "metadata k"), nullptr) << d.text;
    EXPECT_EQ(v, 77u);
  }
  f.metadata["k"] = "4294967295";
  EXPECT_EQ(get_meta(f, path, "k", &v, &d, uint64_t(INT32_MAX)), TP_ERR_PARSE);
  EXPECT_EQ(v, 77u);
  EXPECT_EQ(get_meta(f, path, "k", &v, &d), TP_OK);
  EXPECT_EQ(v, 4294967295u);
  EXPECT_EQ(get_meta(f, path, "missing", &v, &d), TP_ERR_PARSE);
  EXPECT_NE(std::strstr(d.text, "missing"), nullptr) << d.text;
}

TEST(CheckpointIo, ProgressFieldsMustAgree) {
  // 10 items, batch 4: 3 steps per epoch; epoch 1, position 8 is step 5
  CheckpointProgress good;
  good.step = good.adam_t = 5;
  good.epoch = 1;
  good.position = 8;
  good.epoch_steps = 2;
  ErrorDetail d;
  EXPECT_EQ(check_progress("c", good, 10, 4, 3, &d), TP_OK) << d.text;
  auto with = [&](auto change) {
    CheckpointProgress p = good;
    change(p);
    return check_progress("ckpt.safetensors", p, 10, 4, 3, &d);
  };
  EXPECT_EQ(with([](CheckpointProgress& p) { p.position = 3; }), TP_ERR_PARSE);
  EXPECT_NE(std::strstr(d.text, "ckpt.safetensors"), nullptr) << d.text;
  EXPECT_EQ(with([](CheckpointProgress& p) { p.position = 12; }), TP_ERR_PARSE);
  EXPECT_EQ(with([](CheckpointProgress& p) { p.step = p.adam_t = 999999; }), TP_ERR_PARSE);
  EXPECT_EQ(with([](CheckpointProgress& p) { p.adam_t = 4; }), TP_ERR_PARSE);
  EXPECT_EQ(with([](CheckpointProgress& p) { p.epoch_steps = 0; }), TP_ERR_PARSE);
  EXPECT_EQ(with([](CheckpointProgress& p) { p.best_epoch = 2; }), TP_ERR_PARSE);
  EXPECT_EQ(with([](CheckpointProgress& p) { p.epoch = 4294967295u; }), TP_ERR_PARSE);
  // the end of the last epoch is a valid place; past the run's epochs is another run
  EXPECT_EQ(with([](CheckpointProgress& p) { p.epoch = 3; p.position = 0; p.step = p.adam_t = 9; p.epoch_steps = 0; }),
            TP_OK);
  EXPECT_EQ(with([](CheckpointProgress& p) { p.epoch = 4; p.position = 0; p.step = p.adam_t = 12; p.epoch_steps = 0; }),
            TP_ERR_STATE_MISMATCH);
  EXPECT_EQ(check_threads("c", 2, 2, &d), TP_OK);
  EXPECT_EQ(check_threads("c", 2, 1, &d), TP_ERR_STATE_MISMATCH);
  EXPECT_NE(std::strstr(d.text, "--threads 2"), nullptr) << d.text;
}

TEST(CheckpointIo, ChecksumAndTheLastTwoKept) {
  const std::string dir = test::fresh_dir("checkpoint_io", "two");
  const std::string path = dir + "/checkpoint.safetensors", prev = dir + "/checkpoint.prev.safetensors";
  EXPECT_EQ(previous_checkpoint_path(path), prev);
  EXPECT_EQ(previous_checkpoint_path(dir + "/run.ckpt"), dir + "/run.ckpt.prev");
  EXPECT_FALSE(checkpoint_exists(path));
  ErrorDetail d;
  for (uint64_t step = 1; step <= 3; ++step) ASSERT_EQ(write_checkpoint(path, sample_checkpoint(step), &d), TP_OK);
  EXPECT_TRUE(checkpoint_exists(path));
  data::SafeTensorsFile f;
  bool checked = false;
  ASSERT_EQ(read_checkpoint(path, &f, &checked, &d), TP_OK) << d.text;
  EXPECT_TRUE(checked);
  EXPECT_EQ(f.metadata.at("train.step"), "3");
  EXPECT_EQ(f.metadata.count("train.checksum"), 0u);  // checked and removed
  ASSERT_EQ(read_checkpoint(prev, &f, nullptr, &d), TP_OK);
  EXPECT_EQ(f.metadata.at("train.step"), "2");
  // a flipped byte in the tensor data: refused, naming the file
  std::vector<uint8_t> bytes;
  ASSERT_EQ(read_file(path, &bytes, nullptr), TP_OK);
  bytes[bytes.size() - 2] ^= 0x40;
  ASSERT_EQ(write_file_atomically(path, bytes.data(), bytes.size(), nullptr), TP_OK);
  EXPECT_EQ(read_checkpoint(path, &f, nullptr, &d), TP_ERR_BAD_CHECKSUM);
  EXPECT_NE(std::strstr(d.text, path.c_str()), nullptr) << d.text;
  // a truncated one: refused, naming the file
  ASSERT_EQ(write_file_atomically(dir + "/cut.safetensors", bytes.data(), bytes.size() / 2, nullptr), TP_OK);
  EXPECT_NE(read_checkpoint(dir + "/cut.safetensors", &f, nullptr, &d), TP_OK);
  EXPECT_NE(std::strstr(d.text, "cut.safetensors"), nullptr) << d.text;
  // the damaged newest does not push the good previous out
  ASSERT_EQ(write_checkpoint(path, sample_checkpoint(4), &d), TP_OK);
  ASSERT_EQ(read_checkpoint(prev, &f, nullptr, &d), TP_OK);
  EXPECT_EQ(f.metadata.at("train.step"), "2");
}

TEST(CheckpointIo, ResumeFallsBackToThePreviousUnlessAnotherRun) {
  const std::string dir = test::fresh_dir("checkpoint_io", "fallback");
  const std::string path = dir + "/checkpoint.safetensors";
  ErrorDetail d;
  ASSERT_EQ(write_checkpoint(path, sample_checkpoint(1), &d), TP_OK);
  ASSERT_EQ(write_checkpoint(path, sample_checkpoint(2), &d), TP_OK);
  uint64_t loaded = 0;
  const CheckpointLoader load = [&](const data::SafeTensorsFile& f, const std::string& name, ErrorDetail* e) {
    uint64_t step = 0;
    TP_RETURN_IF_ERROR(get_meta(f, name, "train.step", &step, e));
    loaded = step;
    return TP_OK;
  };
  std::string used, skipped;
  ASSERT_EQ(resume_latest_checkpoint(path, load, &used, &skipped, &d), TP_OK);
  EXPECT_EQ(loaded, 2u);
  EXPECT_EQ(used, path);
  EXPECT_TRUE(skipped.empty());
  std::vector<uint8_t> bytes;
  ASSERT_EQ(read_file(path, &bytes, nullptr), TP_OK);
  ASSERT_EQ(write_file_atomically(path, bytes.data(), bytes.size() - 1, nullptr), TP_OK);
  ASSERT_EQ(resume_latest_checkpoint(path, load, &used, &skipped, &d), TP_OK);
  EXPECT_EQ(loaded, 1u);
  EXPECT_EQ(used, previous_checkpoint_path(path));
  EXPECT_NE(skipped.find(path), std::string::npos) << skipped;
  // another run's checkpoint (the loader's TP_ERR_STATE_MISMATCH) does not fall back
  ASSERT_EQ(write_checkpoint(path, sample_checkpoint(3), &d), TP_OK);
  const CheckpointLoader other_run = [](const data::SafeTensorsFile&, const std::string& name, ErrorDetail* e) {
    return fail(e, TP_ERR_STATE_MISMATCH, "%s: another run", name.c_str());
  };
  loaded = 0;
  EXPECT_EQ(resume_latest_checkpoint(path, other_run, &used, &skipped, &d), TP_ERR_STATE_MISMATCH);
  // neither there: TP_ERR_IO naming the newest
  std::filesystem::remove(path);
  std::filesystem::remove(previous_checkpoint_path(path));
  EXPECT_EQ(resume_latest_checkpoint(path, load, &used, &skipped, &d), TP_ERR_IO);
  EXPECT_NE(std::strstr(d.text, path.c_str()), nullptr) << d.text;
  EXPECT_EQ(loaded, 0u);
}

}  // namespace
}  // namespace tp::train
