// Ambient occlusion (thesis §5.2.2): the fraction of rays over the hemisphere (or a
// limited dome) of the normal that leave a point without meeting the surface within a
// maximum distance. The ambient term of the lighting is scaled by it (1 = open).
//
// Directions. With θmax the dome's half-angle (90° = hemisphere) and (u1, u2) in [0, 1)²
// one sample of the chosen sequence, φ = 2π·u2 and
//   uniform:  cos θ = 1 − u1·(1 − cos θmax)             (uniform in solid angle)
//   cosine:   sin²θ = u1·sin²θmax                         (density ∝ cos θ)
// around the shading normal N. The Monte Carlo estimate is the plain ratio
// (unoccluded rays) / (rays): with uniform directions it estimates the thesis's
// visibility ratio A_p, with cosine directions the cosine-weighted integral
// (1/π)∫V(ω)(N·ω)dω of its equation.
//
// Rays into the wall. A shading normal interpolated from vertex normals (or a dome
// around it) can send rays below the tangent plane of the geometric normal Ng; such a
// ray meets the wall at once and counts as occluded. With `compensate` (the thesis's
// figure 5.22), a direction d with d·Ng < 0 is mirrored to d − 2(d·Ng)Ng, into the lumen.
//
// Sequences (all per pixel, so an image does not depend on the thread count). Each point
// has its own counter-based stream keyed by (seed, a, b) — pixel x, y or a vertex —, of
// which sample i of random and stratified uses positions 2i and 2i + 1:
//   random      independent uniforms from the stream;
//   stratified  a jittered sx × sy grid, sx = floor(√N), sy = floor(N / sx), the rest
//               of the N samples independent;
//   sobol       the first two dimensions of Sobol' (van der Corput; the Pascal-matrix
//               second dimension), index 0..N−1;
//   halton      radical inverses in bases 2 and 3, index 1..N;
// sobol and halton are rotated per pixel by a random offset modulo 1 (Cranley and
// Patterson 1976), which keeps their low discrepancy and decorrelates neighbouring pixels.
// A point traces samples first_sample .. first_sample + samples − 1 of its sequence, so
// renders of consecutive index ranges with one seed continue one stream: the unoccluded
// rays of the ranges add up to those of one render of the whole range (random, sobol,
// halton; a stratified grid depends on the sample count and cannot be continued).
// The sequences are written out here: each is a few lines, and the shader needs random
// access by sample index from a counter-based seed, which Boost's stateful sobol engine
// does not give.
//
// Rays start at p + offset·Ng (tracer.secondary_ray_offset()), tnear 0, and reach
// max_distance_mm; the N rays of a point go to tracer.occluded in one batch (Embree
// 16-wide packets on the mesh path), with 32 rays or more sorted by their cell of a
// 16 × 16 grid of [0, 1)² in Z order, so each packet holds one narrow cone of directions
// (coherent packets; the order changes no factor).
#pragma once

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>

#include "render/ray.h"
#include "src/core/random.h"

namespace colonray {

class SurfaceTracer;

enum class AoDistribution : std::uint8_t { kUniform, kCosine };
enum class AoSequence : std::uint8_t { kRandom, kStratified, kSobol, kHalton };
enum class AoMode : std::uint8_t { kPerPixel, kBaked };
enum class AoUnit : std::uint8_t { kMm, kVoxels };

std::string_view to_string(AoDistribution d);
std::string_view to_string(AoSequence s);
std::string_view to_string(AoMode m);
std::string_view to_string(AoUnit u);

struct AoParams {
  bool enabled = false;
  AoMode mode = AoMode::kPerPixel;
  int samples = 16;               // rays per point, 1 to 4096
  int first_sample = 0;           // index of the first of them in the point's sequence
  double max_distance = 30.0;     // in `unit`; the thesis's half lumen, 30 mm
  AoUnit unit = AoUnit::kMm;
  AoDistribution distribution = AoDistribution::kUniform;  // the thesis's
  double cone_angle_deg = 90.0;   // dome half-angle, (0, 90]
  bool compensate = false;        // mirror rays that go into the wall
  AoSequence sequence = AoSequence::kRandom;
  float strength = 1.0f;          // applied factor 1 − strength·(1 − ao), [0, 1]
};

// The AO parameters with the distance in mm. Throws InvalidInput if a parameter is out
// of the range above (the message names it), the distance is not positive and finite, or
// a stratified sequence has first_sample > 0.
struct AoSampler {
  AoSampler(const AoParams& params, double max_distance_mm);
  const AoParams& params() const { return params_; }
  double max_distance_mm() const { return max_distance_mm_; }

  // The sample's point in [0, 1)² of the sequence, for pixel/vertex key (a, b).
  glm::dvec2 sample_2d(std::uint64_t seed, std::uint64_t a, std::uint64_t b, int index) const;
  // The unit direction of sample (u1, u2) around unit `normal`, before compensation.
  glm::dvec3 direction(const glm::dvec2& u, const glm::dvec3& normal) const;
  // The same in the orthonormal frame (t, b, normal).
  glm::dvec3 direction_in(const glm::dvec2& u, const glm::dvec3& t, const glm::dvec3& b,
                          const glm::dvec3& normal) const;

  // The unoccluded fraction in [0, 1] at `position` with unit shading normal `normal`
  // and unit geometric normal `geometric_normal` (both on the side the rays go to),
  // sampled with key (seed, a, b). Thread-safe (see occlusion_factors).
  double occlusion_factor(const SurfaceTracer& tracer, const glm::dvec3& position,
                          const glm::dvec3& normal, const glm::dvec3& geometric_normal,
                          std::uint64_t seed, std::uint64_t a, std::uint64_t b) const;

  // One point of occlusion_factors(): the arguments of occlusion_factor().
  struct Query {
    glm::dvec3 position{0.0};
    glm::dvec3 normal{0.0};
    glm::dvec3 geometric_normal{0.0};
    std::uint64_t a = 0, b = 0;
  };
  // occlusion_factor() of every query, equal to it query by query, with the rays of
  // several points sent to the tracer together so a point with fewer rays than a packet
  // (4 or 8) does not trace mostly empty packets. Thread-safe; its sample scratch grows
  // once a thread.
  void occlusion_factors(const SurfaceTracer& tracer, std::span<const Query> queries, std::uint64_t seed,
                         std::span<double> factors) const;

  // 1 − strength·(1 − ao).
  double applied(double ao) const { return 1.0 - static_cast<double>(params_.strength) * (1.0 - ao); }

 private:
  // The samples of one point (out.size() of them from first_sample on; `rng` at the start
  // of the point's stream) in the order they are traced: with 32 or more, grouped by cells of [0, 1)² so packets are coherent.
  void ordered_samples(Rng& rng, const glm::dvec2& rotation_offset, std::span<glm::dvec2> out) const;
  // Writes the rays of `count` samples of one point.
  void write_rays(const glm::dvec2* samples, const glm::dvec3& origin, const glm::dvec3& t, const glm::dvec3& b,
                  const glm::dvec3& normal, const glm::dvec3& geometric_normal, int count, Ray* rays) const;
  // The per-point Cranley–Patterson offset (0 for random and stratified).
  glm::dvec2 rotation(std::uint64_t key, std::uint64_t b) const;
  // Sample `index` (first_sample included) of a point whose stream `rng` stands at
  // position 2·index (random and stratified; sobol and halton do not read it).
  glm::dvec2 next_sample(Rng& rng, const glm::dvec2& offset, int index) const;
  // Element `index` of the sobol or halton sequence, unrotated.
  glm::dvec2 sequence_point(int index) const;

  AoParams params_;
  double max_distance_mm_ = 0.0;
  double cos_max_ = 0.0;   // cos θmax
  double sin2_max_ = 1.0;  // sin²θmax
  int strata_x_ = 1, strata_y_ = 1;
  std::vector<glm::dvec2> points_;  // sobol, halton: sequence_point(first_sample + i), i < samples
};

// Points of the sequences, exposed for tests: element `index` of the 2D Sobol' (0, 2)
// sequence and of the Halton (2, 3) sequence, in [0, 1)².
glm::dvec2 sobol_2d(std::uint32_t index);
glm::dvec2 halton_2d(std::uint32_t index);

}  // namespace colonray
