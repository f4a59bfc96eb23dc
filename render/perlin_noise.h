// Improved Perlin noise (Perlin 2002, "Improving Noise", SIGGRAPH) in 3D, for the
// realistic candidate visualization of thesis §6.1.1: veins of intensity c = 1 − |p|
// (figure 6.3) from a sum of octaves p (figure 6.2).
//
// The permutation table is Perlin's 256-entry table shuffled by a Fisher–Yates pass with
// colonray's seeded generator, so the same seed gives the same noise everywhere (and
// seed 0 is Perlin's reference table unchanged). Gradients are the 12 cube-edge vectors,
// the fade curve 6t⁵ − 15t⁴ + 10t³, as in the reference implementation. Hand-written
// (about 40 lines) because none of the libraries the project uses ships Perlin noise and
// a reference-exact, seed-controlled version is what the tests need.
#pragma once

#include <array>
#include <cstdint>

#include <glm/glm.hpp>

namespace colonray {

class PerlinNoise {
 public:
  explicit PerlinNoise(std::uint64_t seed = 0);

  // Noise at p (any units; one lattice cell per unit), in [−1, 1] (clamped; the
  // improved noise reaches ±1 only at isolated points). 0 at every lattice point.
  double noise(const glm::dvec3& p) const;

  // Sum of `octaves` noises, octave k at frequency·lacunarity^k with amplitude gain^k,
  // divided by the sum of the amplitudes: in [−1, 1]. Throws InvalidInput unless
  // 1 <= octaves <= 16, frequency > 0, lacunarity >= 1 and 0 < gain <= 1 (all finite).
  double fractal(const glm::dvec3& p, int octaves, double frequency, double lacunarity = 2.0,
                 double gain = 0.5) const;

 private:
  std::array<std::uint8_t, 512> perm_{};
};

// The thesis's vein intensity, c = 1 − |p|, in [0, 1]: 1 on the ridges where p crosses 0.
inline double vein_intensity(double p) {
  const double a = p < 0.0 ? -p : p;
  return a >= 1.0 ? 0.0 : 1.0 - a;
}

}  // namespace colonray
