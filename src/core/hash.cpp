#include "src/core/hash.h"

#include <cstring>

namespace colonray {

namespace {

constexpr std::uint64_t kFnvOffset = 0xcbf29ce484222325ULL;
constexpr std::uint64_t kFnvPrime = 0x100000001b3ULL;

// A full-avalanche finaliser (MurmurHash3's fmix64), so the lanes mix before they combine.
std::uint64_t mix64(std::uint64_t h) {
  h ^= h >> 33;
  h *= 0xff51afd7ed558ccdULL;
  h ^= h >> 33;
  h *= 0xc4ceb9fe1a85ec53ULL;
  h ^= h >> 33;
  return h;
}

}  // namespace

std::uint64_t fnv1a_64(std::string_view text) {
  std::uint64_t h = kFnvOffset;
  for (char c : text) {
    h ^= static_cast<unsigned char>(c);
    h *= kFnvPrime;
  }
  return h;
}

std::uint64_t checksum_64(std::span<const std::byte> bytes) {
  std::uint64_t lane[4] = {kFnvOffset, kFnvOffset ^ 1, kFnvOffset ^ 2, kFnvOffset ^ 3};
  const std::size_t words = bytes.size() / 8;
  const std::size_t blocks = words / 4;
  const std::byte* p = bytes.data();
  for (std::size_t b = 0; b < blocks; ++b, p += 32) {
    for (int k = 0; k < 4; ++k) {
      std::uint64_t w;
      std::memcpy(&w, p + 8 * k, 8);
      lane[k] = (lane[k] ^ w) * kFnvPrime;
    }
  }
  std::uint64_t h = mix64(lane[0]) ^ (mix64(lane[1]) * 3) ^ (mix64(lane[2]) * 5) ^ (mix64(lane[3]) * 7);
  for (const std::byte* end = bytes.data() + bytes.size(); p != end; ++p) {
    h = (h ^ static_cast<std::uint64_t>(*p)) * kFnvPrime;
  }
  return mix64(h ^ static_cast<std::uint64_t>(bytes.size()));
}

}  // namespace colonray
