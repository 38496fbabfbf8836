// Strict decimal integers (include/topoplan/core/decimal.h).
#include "topoplan/core/decimal.h"

namespace tp {
namespace {

// the magnitude of a run of digits that is the whole of `s` from `begin`, when it fits in `max`
bool digits_value(const std::string& s, std::size_t begin, uint64_t max, uint64_t* out) {
  if (begin >= s.size()) return false;
  uint64_t v = 0;
  for (std::size_t k = begin; k < s.size(); ++k) {
    const char c = s[k];
    if (c < '0' || c > '9') return false;
    const uint64_t d = uint64_t(c - '0');
    if (v > (max - d) / 10) return false;
    v = v * 10 + d;
  }
  *out = v;
  return true;
}

}  // namespace

bool parse_uint64(const std::string& text, uint64_t* out) {
  uint64_t v = 0;
  if (!digits_value(text, 0, UINT64_MAX, &v)) return false;
  *out = v;
  return true;
}

bool parse_int64(const std::string& text, int64_t* out) {
  const bool negative = !text.empty() && text[0] == '-';
  uint64_t v = 0;
  if (!digits_value(text, negative ? 1 : 0, negative ? uint64_t(INT64_MAX) + 1 : uint64_t(INT64_MAX), &v)) return false;
  *out = negative ? int64_t(0 - v) : int64_t(v);
  return true;
}

}  // namespace tp
