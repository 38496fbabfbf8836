#include "data/directories.h"

#include <filesystem>
#include <system_error>

namespace tp::data {

Status make_directories(const std::string& path, ErrorDetail* detail) {
  namespace fs = std::filesystem;
  if (path.empty()) return fail(detail, TP_ERR_INVALID_ARGUMENT, "empty directory path");
  std::error_code made, probe;
  fs::create_directories(path, made);
  if (fs::is_directory(path, probe)) return TP_OK;
  // say what is wrong with which path: the target a file, or the reason the system gave
  if (fs::exists(path, probe))
    return fail(detail, TP_ERR_IO, "cannot create directory '%s': a file of that name exists", path.c_str());
  return fail(detail, TP_ERR_IO, "cannot create directory '%s': %s", path.c_str(),
              made ? made.message().c_str() : "a part of the path is not a directory");
}

}  // namespace tp::data
