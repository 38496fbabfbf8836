// What the CLI knows of each model kind, all from the models' own tables: loading a parsed
// weight file the way the runtime does, the spec of a named configuration, the hyper-parameters.
#pragma once

#include <string>
#include <vector>

#include "topoplan/core/tpw.h"
#include "topoplan/models/model_spec.h"

namespace tp::cli {

// Checks a parsed weight file against its model kind by loading it the way the runtime does
// (hyper-parameters in range, exactly the expected tensors with the expected shapes).
Status check_model_file(const WeightFile& file, ErrorDetail* detail);

// The spec of a named configuration ("paper", "embedded") of a model kind; false for another name.
bool named_model_spec(ModelKind kind, const std::string& config, ModelSpec* out);

// The hyper-parameter table of a model kind (keys, ranges, meanings), in file order.
std::vector<HParamDef> model_hparams(ModelKind kind);

// Every model kind's tables as Markdown: each hyper-parameter with its range, its value in the
// paper and embedded configurations and its meaning, then each tensor with its shape in both
// (`topoplan inspect --tables`; docs/tpw-format.md holds this text, a test keeps them equal).
std::string model_tables_markdown();

}  // namespace tp::cli
