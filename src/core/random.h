// Counter-based random numbers: the value depends only on (seed, stream, index), never
// on which thread asks or in what order, so images and phantoms are identical for any
// thread count (DESIGN.md, "Randomness is seeded and per pixel").
#pragma once

#include <cmath>
#include <cstdint>

namespace colonray {

// SplitMix64 finaliser (Steele, Lea, Flood 2014): a bijective 64-bit mixer.
constexpr std::uint64_t mix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

constexpr std::uint64_t hash_combine(std::uint64_t a, std::uint64_t b) {
  return mix64(a ^ (mix64(b) + 0x9e3779b97f4a7c15ULL + (a << 6) + (a >> 2)));
}

// A small sequential generator seeded from a hash; cheap to create per pixel or voxel.
class Rng {
 public:
  constexpr explicit Rng(std::uint64_t seed) : state_(mix64(seed)) {}
  constexpr Rng(std::uint64_t seed, std::uint64_t stream, std::uint64_t index)
      : state_(hash_combine(hash_combine(mix64(seed), stream), index)) {}

  constexpr std::uint64_t next_u64() {
    state_ += 0x9e3779b97f4a7c15ULL;
    std::uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  // Skips n values of next_u64() in O(1) (the state is a Weyl sequence), so a stream
  // can be entered at any index.
  constexpr void discard(std::uint64_t n) { state_ += n * 0x9e3779b97f4a7c15ULL; }
  // Uniform in [0, 1).
  double uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }
  // Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Standard normal deviate (Box–Muller; one of the pair is discarded for simplicity).
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1]
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  std::uint64_t state_;
};

}  // namespace colonray
