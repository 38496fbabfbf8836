// The status codes of the C++ runtime are the C API's tp_status (capi/topoplan.h): one status
// type in the whole project, defined once in the one header a C user includes.
#pragma once

#include "topoplan.h"

#include <cstring>

namespace tp {

// The raw value of a C enum object (tp_backend, tp_planner_kind, tp_fallback, tp_status): a C
// caller may store any int in one, and loading an out-of-range value as the C++ enum type is
// undefined behaviour (UBSan: "load of value 7, which is not a valid value for type
// 'tp_backend'"). Every C entry point reads its enum arguments and fields through this, from
// their address, before anything else touches them.
template <typename Enum>
int enum_value(const Enum& e) {
  static_assert(sizeof(Enum) == sizeof(int), "C enums are int-sized here");
  int v;
  std::memcpy(&v, &e, sizeof v);
  return v;
}

}  // namespace tp
