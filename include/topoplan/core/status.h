// The status codes of the C++ runtime are the C API's tp_status (capi/topoplan.h): one status
// type in the whole project, defined once in the one header a C user includes.
#pragma once

#include "topoplan.h"
