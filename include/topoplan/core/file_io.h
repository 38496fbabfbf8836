// Whole-file reads and atomic file writes: the one way topoplan replaces a file (weights,
// checkpoints, graph files and sets, manifests, reports, plots).
//
// A write goes to a temporary file of a unique name in the target's directory
// ("<target>.tmp.<pid>.<n>", created exclusively), is flushed to the disk (fsync), renamed over
// the target, and the directory is flushed so that the rename survives a power cut too. A reader
// therefore sees the old file or the new one, never a part of either. On every failure the
// temporary is removed and the old file is left as it was.
//
// What may be replaced: a regular file, or a name that does not exist yet. A target that exists
// but is not a regular file (a directory, a device such as /dev/full, a FIFO, a socket) is
// refused with TP_ERR_IO before anything is created: a rename would replace the device node
// itself. A symbolic link is followed deliberately: the file it points to (through any chain of
// links) is replaced, in that file's directory, and the link stays a link; a link whose chain
// ends at a missing file or at something that is not a regular file is refused.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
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

  // Creates the temporary next to `path` (next to the file a link at `path` points to).
  // TP_ERR_INVALID_ARGUMENT when already open or `path` is empty; TP_ERR_IO when `path` exists
  // and is not a regular file (or a link to one), or the temporary cannot be created (missing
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
  const std::string& target_path() const { return path_; }  // what commit() replaces (links resolved)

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

// Removes the temporaries that writers killed before commit() left in `dir`: entries named
// "<name>.tmp.<pid>.<n>" whose process <pid> no longer runs (a live writer's are kept). Returns
// how many were removed; a directory that cannot be read removes none. For a program that owns
// its output directory (the trainer's run directory) at start-up.
int remove_stale_temporaries(const std::string& dir);

// Reads a whole file (tools and the offline side; the runtime maps weight files instead).
// TP_ERR_IO naming the path; `out` is only written on success.
Status read_file(const std::string& path, std::vector<uint8_t>* out, ErrorDetail* detail);

// Opens a file to stream from (the record readers of graph sets and exploration sets): *file at
// offset 0 and its size in bytes. TP_ERR_IO naming the path (a directory, no seek); on failure
// nothing stays open and the outputs are untouched.
Status open_for_streaming(const std::string& path, std::FILE** file, uint64_t* size, ErrorDetail* detail);

}  // namespace tp
