// Trainer checkpoints, the one path every trainer (planner, link classifier) writes and reads
// them through (.safetensors through data/safetensors.h):
//   - the file: write_checkpoint adds a checksum and keeps the last two (the newest and
//     "<stem>.prev.safetensors"), read_checkpoint checks the checksum, resume_latest_checkpoint
//     falls back to the previous one when the newest is missing or damaged;
//   - the pieces: float tensors, a model's parameters under a prefix, and integer / double
//     metadata stored exactly (doubles as their bits), each read back strictly (digits only, in
//     range) with a message that names the file and the entry;
//   - the checks every trainer shares: the progress fields agree with each other and with the
//     run (check_progress), the thread count is the writing run's (check_threads).
// Readers check everything before a trainer copies anything, so a bad file changes no state.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "data/safetensors.h"
#include "train/model_params.h"

namespace tp::train {

void put_floats(data::SafeTensorsFile* file, const std::string& name, const float* p, std::size_t n);
void put_params(data::SafeTensorsFile* file, const std::string& prefix, const ModelParams& params);
void put_meta(data::SafeTensorsFile* file, const std::string& key, uint64_t value);
void put_meta_double(data::SafeTensorsFile* file, const std::string& key, double value);

// The checkpoint kept before `path`: "<stem>.prev.safetensors" for "<stem>.safetensors", else
// "<path>.prev".
std::string previous_checkpoint_path(const std::string& path);

// Reads a checkpoint and checks its checksum (metadata "train.checksum": the CRC-32 of the file
// as written without that key): TP_ERR_BAD_CHECKSUM naming the file when the contents changed;
// the parse errors of read_safetensors, naming the file. A file without the key (written before
// checksums, topoplan <= 0.2.0) is read unchecked and *checked (nullable) is false.
Status read_checkpoint(const std::string& path, data::SafeTensorsFile* out, bool* checked, ErrorDetail* detail);

// Writes `file` as the checkpoint at `path`: adds its checksum, makes the checkpoint at `path`
// the previous one when it reads back intact (a damaged newest never pushes a good previous one
// out), then replaces `path` atomically (core/file_io.h).
Status write_checkpoint(const std::string& path, data::SafeTensorsFile file, ErrorDetail* detail);

// A trainer's checks and load of a checkpoint already read (its checksum checked); `name` names
// it in messages. It must change no state when it fails.
using CheckpointLoader = std::function<Status(const data::SafeTensorsFile& file, const std::string& name,
                                              ErrorDetail* detail)>;

// Resumes from the newest usable checkpoint of a run: `path`, or else the previous one when
// `path` is missing, truncated or damaged (any refusal but TP_ERR_STATE_MISMATCH, which the
// previous one would share). *used (nullable) receives the file resumed from, *skipped
// (nullable) why `path` was not used (empty when it was). When neither can be used: the error
// of `path` (TP_ERR_IO naming it when neither exists), and the loader changed nothing.
Status resume_latest_checkpoint(const std::string& path, const CheckpointLoader& load, std::string* used,
                                std::string* skipped, ErrorDetail* detail);

// True when `path` or its previous checkpoint exists.
bool checkpoint_exists(const std::string& path);

// TP_ERR_PARSE for a missing entry or one that is not a decimal integer in [0, max] (digits
// only: no sign, no space; "checkpoint <path>: metadata <key> = '<text>' ...").
Status get_meta(const data::SafeTensorsFile& file, const std::string& path, const std::string& key, uint64_t* out,
                ErrorDetail* detail, uint64_t max = UINT64_MAX);
Status get_meta_text(const data::SafeTensorsFile& file, const std::string& path, const std::string& key,
                     std::string* out, ErrorDetail* detail);
Status get_meta_double(const data::SafeTensorsFile& file, const std::string& path, const std::string& key,
                       double* out, ErrorDetail* detail);
// TP_ERR_MISSING_TENSOR / TP_ERR_BAD_SHAPE unless `name` is an f32 tensor of n values.
Status check_floats(const data::SafeTensorsFile& file, const std::string& path, const std::string& name,
                    std::size_t n, ErrorDetail* detail);
Status check_params(const data::SafeTensorsFile& file, const std::string& path, const std::string& prefix,
                    const ModelParams& params, ErrorDetail* detail);
// Where a run stands, as a checkpoint records it.
struct CheckpointProgress {
  uint64_t step = 0, epoch = 0, position = 0, adam_t = 0, epoch_steps = 0, best_epoch = 0;
};
// The progress fields agree with each other and with this run (`items` per epoch taken `batch`
// at a time, `epochs` in all): position on a batch boundary within the epoch, step = epoch ×
// steps per epoch + the steps into the epoch, epoch_steps those steps, adam_t = step, best epoch
// ≤ epoch (TP_ERR_PARSE, naming the file and the fields); epoch ≤ epochs (TP_ERR_STATE_MISMATCH).
Status check_progress(const std::string& path, const CheckpointProgress& p, uint64_t items, uint64_t batch,
                      uint64_t epochs, ErrorDetail* detail);
// The thread count must be the writing run's: gradients are summed per thread, so another
// count gives other weights than the uninterrupted run (TP_ERR_STATE_MISMATCH, naming both).
Status check_threads(const std::string& path, uint64_t recorded, int threads, ErrorDetail* detail);

// Copies checked entries.
void copy_floats(const data::SafeTensorsFile& file, const std::string& name, float* out, std::size_t n);
void copy_params(const data::SafeTensorsFile& file, const std::string& prefix, ModelParams* params);

}  // namespace tp::train
