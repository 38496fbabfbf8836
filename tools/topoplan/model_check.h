// Checks a parsed weight file against its model kind by loading it the way the runtime does
// (hyper-parameters in range, exactly the expected tensors with the expected shapes).
#pragma once

#include "topoplan/core/tpw.h"

namespace tp::cli {

Status check_model_file(const WeightFile& file, ErrorDetail* detail);

}  // namespace tp::cli
