// Strict decimal integers, the one parser for integers read from files (checkpoint metadata,
// .safetensors hyper-parameters) and command lines: digits only (a leading '-' in the signed
// form), the whole text, and a value that fits. "-5" is not an unsigned number, "12abc" and ""
// are not numbers, and "99999999999999999999" is refused rather than saturated.
#pragma once

#include <cstdint>
#include <string>

namespace tp {

// True and *out set when `text` is a decimal integer in range; false (out untouched) otherwise.
bool parse_int64(const std::string& text, int64_t* out);
bool parse_uint64(const std::string& text, uint64_t* out);

}  // namespace tp
