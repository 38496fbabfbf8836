// Error detail for the C++ runtime: a status code plus a fixed-size detail message.
// Fixed size so that reporting an error never allocates (the C API copies it into the handle).
#pragma once

#include <cstdarg>
#include <cstddef>

#include "topoplan/core/status.h"

namespace tp {

using Status = tp_status;

// Where a function writes the detail of a failure; callers may pass nullptr.
struct ErrorDetail {
  static constexpr std::size_t kCapacity = 256;
  char text[kCapacity] = {0};
  void clear() { text[0] = '\0'; }
};

// Formats a detail message (printf-style) into `detail` if it is not null and returns `status`,
// so an error path is one line: `return fail(detail, TP_ERR_BAD_SHAPE, "tensor %s ...", name);`
Status fail(ErrorDetail* detail, Status status, const char* format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

}  // namespace tp

// Propagate a non-OK status.
#define TP_RETURN_IF_ERROR(expr)                 \
  do {                                           \
    const ::tp::Status tp_status_tmp_ = (expr);  \
    if (tp_status_tmp_ != TP_OK) return tp_status_tmp_; \
  } while (0)
