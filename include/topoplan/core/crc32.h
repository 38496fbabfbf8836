// CRC-32 (IEEE 802.3 polynomial, reflected, as zlib's crc32()), table-driven, no globals
// beyond a constexpr table.
#pragma once

#include <cstddef>
#include <cstdint>

namespace tp {

// Continues a CRC: crc32_update(0, ...) starts one; feed pieces in order.
uint32_t crc32_update(uint32_t crc, const void* data, std::size_t size);
inline uint32_t crc32(const void* data, std::size_t size) { return crc32_update(0, data, size); }

}  // namespace tp
