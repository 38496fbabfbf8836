// The pieces of a trainer checkpoint (.safetensors through data/safetensors.h): float tensors,
// a model's parameters under a prefix, and integer / double metadata stored exactly (doubles as
// their bits), each read back with a check and a message that names the file and the entry.
// Readers check everything before a trainer copies anything, so a bad file changes no state.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "data/safetensors.h"
#include "train/model_params.h"

namespace tp::train {

void put_floats(data::SafeTensorsFile* file, const std::string& name, const float* p, std::size_t n);
void put_params(data::SafeTensorsFile* file, const std::string& prefix, const ModelParams& params);
void put_meta(data::SafeTensorsFile* file, const std::string& key, uint64_t value);
void put_meta_double(data::SafeTensorsFile* file, const std::string& key, double value);

// TP_ERR_PARSE for a missing or malformed entry ("checkpoint <path>: metadata <key> ...").
Status get_meta(const data::SafeTensorsFile& file, const std::string& path, const std::string& key, uint64_t* out,
                ErrorDetail* detail);
Status get_meta_double(const data::SafeTensorsFile& file, const std::string& path, const std::string& key,
                       double* out, ErrorDetail* detail);
// TP_ERR_MISSING_TENSOR / TP_ERR_BAD_SHAPE unless `name` is an f32 tensor of n values.
Status check_floats(const data::SafeTensorsFile& file, const std::string& path, const std::string& name,
                    std::size_t n, ErrorDetail* detail);
Status check_params(const data::SafeTensorsFile& file, const std::string& path, const std::string& prefix,
                    const ModelParams& params, ErrorDetail* detail);
// Copies checked entries.
void copy_floats(const data::SafeTensorsFile& file, const std::string& name, float* out, std::size_t n);
void copy_params(const data::SafeTensorsFile& file, const std::string& prefix, ModelParams* params);

}  // namespace tp::train
