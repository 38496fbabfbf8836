// Directory creation for the offline side (the commands' output folders): one function, one
// message format.
#pragma once

#include <string>

#include "topoplan/core/error.h"

namespace tp::data {

// Creates `path` and every missing parent (as `mkdir -p`; new directories get 0777 less the
// umask). TP_OK when `path` already is a directory. TP_ERR_INVALID_ARGUMENT for an empty path;
// TP_ERR_IO naming `path` and the reason (a part of it is a file, permission, read-only file
// system, ...), in which case the parents created before the failure stay.
Status make_directories(const std::string& path, ErrorDetail* detail);

}  // namespace tp::data
