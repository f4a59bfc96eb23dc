// Non-cryptographic hashes for cache keys and cache-file checksums.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

namespace colonray {

// 64-bit FNV-1a of `text` (names cache files after their keys).
std::uint64_t fnv1a_64(std::string_view text);

// 64-bit checksum of `bytes`: four interleaved FNV-1a-style lanes over little-endian
// 64-bit words, then the tail bytes and the length. Detects truncation and corruption
// of a cache file (a flipped bit changes it); not a defence against tampering.
// About 4 GB/s on one core.
std::uint64_t checksum_64(std::span<const std::byte> bytes);

}  // namespace colonray
