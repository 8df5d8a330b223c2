#pragma once
// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78), the checksum of TFRecord framing; and
// TFRecord's "masked" form of it (a CRC stored next to the data it covers would otherwise be easy
// to confuse with a CRC of data that contains CRCs).

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace stal3d {

// `crc` continues an earlier call (0 to start). Uses SSE 4.2's crc32 instruction when the build
// targets it, else crc32c_bytewise.
uint32_t crc32c(const void* data, std::size_t size, uint32_t crc = 0);
// The same by a byte table (the portable path, and the reference for the fast one).
uint32_t crc32c_bytewise(const void* data, std::size_t size, uint32_t crc = 0);
inline uint32_t crc32c(std::string_view bytes) { return crc32c(bytes.data(), bytes.size()); }

inline uint32_t mask_crc32c(uint32_t crc) { return ((crc >> 15) | (crc << 17)) + 0xa282ead8u; }

}  // namespace stal3d
