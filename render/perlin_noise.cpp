#include "render/perlin_noise.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "src/core/errors.h"
#include "src/core/random.h"

namespace colonray {
namespace {

// Perlin's reference permutation (Improving Noise, 2002).
constexpr std::array<std::uint8_t, 256> kReference = {
    151, 160, 137, 91,  90,  15,  131, 13,  201, 95,  96,  53,  194, 233, 7,   225, 140, 36,  103, 30,
    69,  142, 8,   99,  37,  240, 21,  10,  23,  190, 6,   148, 247, 120, 234, 75,  0,   26,  197, 62,
    94,  252, 219, 203, 117, 35,  11,  32,  57,  177, 33,  88,  237, 149, 56,  87,  174, 20,  125, 136,
    171, 168, 68,  175, 74,  165, 71,  134, 139, 48,  27,  166, 77,  146, 158, 231, 83,  111, 229, 122,
    60,  211, 133, 230, 220, 105, 92,  41,  55,  46,  245, 40,  244, 102, 143, 54,  65,  25,  63,  161,
    1,   216, 80,  73,  209, 76,  132, 187, 208, 89,  18,  169, 200, 196, 135, 130, 116, 188, 159, 86,
    164, 100, 109, 198, 173, 186, 3,   64,  52,  217, 226, 250, 124, 123, 5,   202, 38,  147, 118, 126,
    255, 82,  85,  212, 207, 206, 59,  227, 47,  16,  58,  17,  182, 189, 28,  42,  223, 183, 170, 213,
    119, 248, 152, 2,   44,  154, 163, 70,  221, 153, 101, 155, 167, 43,  172, 9,   129, 22,  39,  253,
    19,  98,  108, 110, 79,  113, 224, 232, 178, 185, 112, 104, 218, 246, 97,  228, 251, 34,  242, 193,
    238, 210, 144, 12,  191, 179, 162, 241, 81,  51,  145, 235, 249, 14,  239, 107, 49,  192, 214, 31,
    181, 199, 106, 157, 184, 84,  204, 176, 115, 121, 50,  45,  127, 4,   150, 254, 138, 236, 205, 93,
    222, 114, 67,  29,  24,  72,  243, 141, 128, 195, 78,  66,  215, 61,  156, 180};

double fade(double t) { return t * t * t * (t * (t * 6.0 - 15.0) + 10.0); }

// Dot product of the distance vector with one of the 12 cube-edge gradients (the
// reference's bit trick: 16 cases, 4 of them repeats).
double grad(int hash, double x, double y, double z) {
  const int h = hash & 15;
  const double u = h < 8 ? x : y;
  const double v = h < 4 ? y : (h == 12 || h == 14 ? x : z);
  return ((h & 1) == 0 ? u : -u) + ((h & 2) == 0 ? v : -v);
}

}  // namespace

PerlinNoise::PerlinNoise(std::uint64_t seed) {
  std::array<std::uint8_t, 256> p = kReference;
  if (seed != 0) {
    Rng rng(seed);
    for (int i = 255; i > 0; --i) {
      const int j = static_cast<int>(rng.next_u64() % static_cast<std::uint64_t>(i + 1));
      std::swap(p[static_cast<std::size_t>(i)], p[static_cast<std::size_t>(j)]);
    }
  }
  for (std::size_t i = 0; i < 512; ++i) perm_[i] = p[i & 255];
}

double PerlinNoise::noise(const glm::dvec3& point) const {
  const double fx = std::floor(point.x), fy = std::floor(point.y), fz = std::floor(point.z);
  // Lattice coordinates wrap at 256 (the table's period); fmod keeps huge inputs finite.
  const int X = static_cast<int>(std::fmod(fx, 256.0) + 256.0) & 255;
  const int Y = static_cast<int>(std::fmod(fy, 256.0) + 256.0) & 255;
  const int Z = static_cast<int>(std::fmod(fz, 256.0) + 256.0) & 255;
  const double x = point.x - fx, y = point.y - fy, z = point.z - fz;
  const double u = fade(x), v = fade(y), w = fade(z);
  const auto P = [this](int i) { return static_cast<int>(perm_[static_cast<std::size_t>(i)]); };
  const int A = P(X) + Y, AA = P(A) + Z, AB = P(A + 1) + Z;
  const int B = P(X + 1) + Y, BA = P(B) + Z, BB = P(B + 1) + Z;
  const auto lerp = [](double t, double a, double b) { return a + t * (b - a); };
  const double n =
      lerp(w,
           lerp(v, lerp(u, grad(P(AA), x, y, z), grad(P(BA), x - 1, y, z)),
                lerp(u, grad(P(AB), x, y - 1, z), grad(P(BB), x - 1, y - 1, z))),
           lerp(v, lerp(u, grad(P(AA + 1), x, y, z - 1), grad(P(BA + 1), x - 1, y, z - 1)),
                lerp(u, grad(P(AB + 1), x, y - 1, z - 1), grad(P(BB + 1), x - 1, y - 1, z - 1))));
  if (!std::isfinite(n)) return 0.0;
  return std::clamp(n, -1.0, 1.0);
}

double PerlinNoise::fractal(const glm::dvec3& p, int octaves, double frequency, double lacunarity,
                            double gain) const {
  if (octaves < 1 || octaves > 16 || !std::isfinite(frequency) || !(frequency > 0.0) ||
      !std::isfinite(lacunarity) || !(lacunarity >= 1.0) || !std::isfinite(gain) || !(gain > 0.0 && gain <= 1.0)) {
    throw InvalidInput(concat("Perlin noise: octaves ", octaves, ", frequency ", frequency, ", lacunarity ",
                              lacunarity, ", gain ", gain,
                              "; expected 1-16 octaves, frequency > 0, lacunarity >= 1, 0 < gain <= 1"));
  }
  double sum = 0.0, norm = 0.0, amplitude = 1.0, f = frequency;
  for (int k = 0; k < octaves; ++k) {
    // Each octave is shifted so lattice points of different octaves do not line up
    // (otherwise every octave is 0 at the origin).
    sum += amplitude * noise(p * f + glm::dvec3(17.31 * k, 5.77 * k, 11.13 * k));
    norm += amplitude;
    amplitude *= gain;
    f *= lacunarity;
  }
  return std::clamp(sum / norm, -1.0, 1.0);
}

}  // namespace colonray
