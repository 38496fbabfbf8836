// Atomic file writes and whole-file reads (include/topoplan/core/file_io.h).
#include "topoplan/core/file_io.h"

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace tp {
namespace {

// the directory that holds `path` ("." for a bare name), for the fsync after the rename
std::string directory_of(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

// Makes the rename durable. A file system or a directory that cannot be opened or synced for a
// reason other than an I/O error (EINVAL: not supported; EACCES: a write-only directory) leaves
// the rename as durable as that file system makes it; only a real I/O error is reported.
Status sync_directory(const std::string& path, ErrorDetail* detail) {
  const std::string dir = directory_of(path);
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return TP_OK;
  const bool ok = ::fsync(fd) == 0 || (errno != EIO && errno != ENOSPC);
  const int e = errno;
  ::close(fd);
  if (!ok)
    return fail(detail, TP_ERR_IO, "'%s' was replaced but its directory could not be synced: %s",
                path.c_str(), std::strerror(e));
  return TP_OK;
}

const char* file_kind(mode_t mode) {
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

// What a write to `path` replaces: `path` itself when it does not exist or is a regular file;
// the end of its chain of links when it is a symbolic link to a regular file. Anything else is
// refused (header: a rename over a device node would replace the node).
Status replace_target(const std::string& path, std::string* target, ErrorDetail* detail) {
  *target = path;
  struct stat st;
  if (::lstat(path.c_str(), &st) != 0) return TP_OK;  // missing (or unreachable: the create reports it)
  if (S_ISLNK(st.st_mode)) {
    char* real = ::realpath(path.c_str(), nullptr);
    if (real == nullptr)
      return fail(detail, TP_ERR_IO, "cannot write '%s': it is a symbolic link that does not lead to a file (%s)",
                  path.c_str(), std::strerror(errno));
    *target = real;
    std::free(real);
    if (::stat(target->c_str(), &st) != 0)
      return fail(detail, TP_ERR_IO, "cannot write '%s': %s", path.c_str(), std::strerror(errno));
  }
  if (S_ISDIR(st.st_mode)) return fail(detail, TP_ERR_IO, "cannot write '%s': it is a directory", path.c_str());
  if (!S_ISREG(st.st_mode))
    return fail(detail, TP_ERR_IO, "cannot write '%s': it is %s (only regular files are replaced)", path.c_str(),
                file_kind(st.st_mode));
  return TP_OK;
}

// "<name>.tmp.<pid>.<n>" (AtomicFile's temporaries): the pid, or -1 for any other name
long temporary_owner(const char* name) {
  const char* tag = std::strstr(name, ".tmp.");
  if (tag == nullptr) return -1;
  for (const char* next; (next = std::strstr(tag + 1, ".tmp.")) != nullptr;) tag = next;
  const char* p = tag + 5;
  char* end = nullptr;
  const long pid = std::strtol(p, &end, 10);
  if (end == p || *end != '.' || pid <= 0) return -1;
  const char* q = end + 1;
  std::strtoull(q, &end, 10);
  if (end == q || *end != '\0') return -1;
  return pid;
}

}  // namespace

AtomicFile::~AtomicFile() { abandon(); }

Status AtomicFile::open(const std::string& path, ErrorDetail* detail) {
  if (is_open()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "'%s': a file is already open", tmp_.c_str());
  if (path.empty()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "empty output path");
  std::string target;
  TP_RETURN_IF_ERROR(replace_target(path, &target, detail));
  // unique within this process (the counter) and among live processes (the pid); O_EXCL skips
  // a leftover of a killed process that had the same pid
  static std::atomic<uint64_t> counter{0};
  const std::string prefix = target + ".tmp." + std::to_string(::getpid()) + ".";
  for (int attempt = 0; attempt < 100; ++attempt) {
    std::string tmp = prefix + std::to_string(counter.fetch_add(1));
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd >= 0) {
      fd_ = fd;
      path_ = std::move(target);
      tmp_ = std::move(tmp);
      size_ = 0;
      return TP_OK;
    }
    if (errno != EEXIST)
      return fail(detail, TP_ERR_IO, "cannot create '%s': %s", tmp.c_str(), std::strerror(errno));
  }
  return fail(detail, TP_ERR_IO, "cannot create a temporary file next to '%s'", path.c_str());
}

Status AtomicFile::write_fully(uint64_t offset, const void* bytes, std::size_t size, ErrorDetail* detail) {
  const auto* p = static_cast<const uint8_t*>(bytes);
  std::size_t done = 0;
  while (done < size) {
    const ssize_t w = ::pwrite(fd_, p + done, size - done, off_t(offset + done));
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      const int e = w < 0 ? errno : EIO;
      const std::string tmp = tmp_;
      abandon();
      return fail(detail, TP_ERR_IO, "cannot write '%s': %s", tmp.c_str(), std::strerror(e));
    }
    done += std::size_t(w);
  }
  return TP_OK;
}

Status AtomicFile::write(const void* bytes, std::size_t size, ErrorDetail* detail) {
  if (!is_open()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "write: no file is open");
  TP_RETURN_IF_ERROR(write_fully(size_, bytes, size, detail));
  size_ += size;
  return TP_OK;
}

Status AtomicFile::write_at(uint64_t offset, const void* bytes, std::size_t size, ErrorDetail* detail) {
  if (!is_open()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "write_at: no file is open");
  if (offset > size_ || size > size_ - offset)
    return fail(detail, TP_ERR_INVALID_ARGUMENT, "'%s': write_at past the %llu bytes written", tmp_.c_str(),
                (unsigned long long)size_);
  return write_fully(offset, bytes, size, detail);
}

Status AtomicFile::commit(ErrorDetail* detail) {
  if (!is_open()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "commit: no file is open");
  // the data on the disk before the name points at it
  if (::fsync(fd_) != 0) {
    const int e = errno;
    const std::string tmp = tmp_;
    abandon();
    return fail(detail, TP_ERR_IO, "cannot flush '%s': %s", tmp.c_str(), std::strerror(e));
  }
  const int close_rc = ::close(fd_);
  const int close_errno = errno;
  fd_ = -1;
  if (close_rc != 0) {
    ::unlink(tmp_.c_str());
    return fail(detail, TP_ERR_IO, "cannot close '%s': %s", tmp_.c_str(), std::strerror(close_errno));
  }
  if (std::rename(tmp_.c_str(), path_.c_str()) != 0) {
    const int e = errno;
    ::unlink(tmp_.c_str());
    return fail(detail, TP_ERR_IO, "cannot rename '%s' to '%s': %s", tmp_.c_str(), path_.c_str(),
                std::strerror(e));
  }
  return sync_directory(path_, detail);
}

void AtomicFile::abandon() {
  if (!is_open()) return;
  ::close(fd_);
  fd_ = -1;
  ::unlink(tmp_.c_str());
}

Status write_file_atomically(const std::string& path, const void* bytes, std::size_t size, ErrorDetail* detail) {
  AtomicFile file;
  TP_RETURN_IF_ERROR(file.open(path, detail));
  TP_RETURN_IF_ERROR(file.write(bytes, size, detail));
  return file.commit(detail);
}

int remove_stale_temporaries(const std::string& dir) {
  DIR* d = ::opendir(dir.c_str());
  if (d == nullptr) return 0;
  int removed = 0;
  while (const dirent* e = ::readdir(d)) {
    const long pid = temporary_owner(e->d_name);
    if (pid <= 0 || pid == long(::getpid())) continue;
    if (::kill(pid_t(pid), 0) == 0 || errno != ESRCH) continue;  // alive, or not ours to judge
    if (::unlink((dir + "/" + e->d_name).c_str()) == 0) ++removed;
  }
  ::closedir(d);
  return removed;
}

Status read_file(const std::string& path, std::vector<uint8_t>* out, ErrorDetail* detail) {
  if (out == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "read_file: out is null");
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return fail(detail, TP_ERR_IO, "cannot open '%s': %s", path.c_str(), std::strerror(errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0) st.st_mode = 0;
  if (S_ISDIR(st.st_mode)) {
    ::close(fd);
    return fail(detail, TP_ERR_IO, "cannot read '%s': it is a directory", path.c_str());
  }
  std::vector<uint8_t> data;
  if (S_ISREG(st.st_mode) && st.st_size > 0) data.reserve(std::size_t(st.st_size));
  uint8_t buf[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int e = errno;
      ::close(fd);
      return fail(detail, TP_ERR_IO, "cannot read '%s': %s", path.c_str(), std::strerror(e));
    }
    if (n == 0) break;
    data.insert(data.end(), buf, buf + n);
  }
  ::close(fd);
  *out = std::move(data);
  return TP_OK;
}

}  // namespace tp

namespace tp {

Status open_for_streaming(const std::string& path, std::FILE** file, uint64_t* size, ErrorDetail* detail) {
  if (file == nullptr || size == nullptr) return fail(detail, TP_ERR_NULL_ARGUMENT, "open_for_streaming: null output");
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) return fail(detail, TP_ERR_IO, "cannot open %s: %s", path.c_str(), std::strerror(errno));
  struct stat st {};
  const bool directory = ::fstat(::fileno(f), &st) == 0 && S_ISDIR(st.st_mode);
  long end = -1;
  if (!directory && std::fseek(f, 0, SEEK_END) == 0) end = std::ftell(f);
  if (directory || end < 0 || std::fseek(f, 0, SEEK_SET) != 0) {
    std::fclose(f);
    return fail(detail, TP_ERR_IO, "%s: %s", path.c_str(), directory ? "is a directory" : "cannot seek");
  }
  *file = f;
  *size = uint64_t(end);
  return TP_OK;
}

}  // namespace tp
