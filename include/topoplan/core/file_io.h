// Whole-file reads and atomic file writes: the one way topoplan replaces a file (weights,
// checkpoints, graph files and sets, manifests, reports, plots).
//
// A write goes to a temporary file of a unique name in the target's directory
// ("<target>.tmp.<pid>.<n>", created exclusively), is flushed to the disk (fsync), renamed over
// the target, and the directory is flushed so that the rename survives a power cut too. A reader
// therefore sees the old file or the new one, never a part of either. On every failure the
// temporary is removed and the old file is left as it was.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "topoplan/core/error.h"

namespace tp {

// A file under construction that replaces `path` only on commit(): the streaming form (a
// graph set written record by record, its header rewritten at the end). One thread at a time.
class AtomicFile {
 public:
  AtomicFile() = default;
  ~AtomicFile();  // abandons an uncommitted file (removes the temporary)
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  // Creates the temporary next to `path`. TP_ERR_INVALID_ARGUMENT when already open or `path`
  // is empty; TP_ERR_IO when `path` is a directory or the temporary cannot be created (missing
  // or unwritable directory). Nothing is created on failure.
  Status open(const std::string& path, ErrorDetail* detail);
  // Appends `size` bytes. On failure the temporary is removed (the file is no longer open).
  Status write(const void* bytes, std::size_t size, ErrorDetail* detail);
  // Overwrites bytes already written, at `offset` (a header whose counts are known at the end).
  // TP_ERR_INVALID_ARGUMENT past the end written so far; an I/O failure removes the temporary.
  Status write_at(uint64_t offset, const void* bytes, std::size_t size, ErrorDetail* detail);
  // fsync, close, rename over the target, fsync of the directory. On failure the temporary is
  // removed and the target is untouched. The file is closed afterwards either way.
  Status commit(ErrorDetail* detail);
  // Closes and removes the temporary; the target is untouched. No-op when not open.
  void abandon();

  bool is_open() const { return fd_ >= 0; }
  uint64_t size() const { return size_; }  // bytes written so far
  const std::string& temp_path() const { return tmp_; }

 private:
  Status write_fully(uint64_t offset, const void* bytes, std::size_t size, ErrorDetail* detail);

  int fd_ = -1;
  std::string path_, tmp_;
  uint64_t size_ = 0;
};

// Writes `size` bytes to `path` atomically (AtomicFile open, write, commit). `bytes` may be
// null when `size` is 0. The errors of AtomicFile; on failure `path` is untouched.
Status write_file_atomically(const std::string& path, const void* bytes, std::size_t size,
                             ErrorDetail* detail);

// Reads a whole file (tools and the offline side; the runtime maps weight files instead).
// TP_ERR_IO naming the path; `out` is only written on success.
Status read_file(const std::string& path, std::vector<uint8_t>* out, ErrorDetail* detail);

}  // namespace tp
