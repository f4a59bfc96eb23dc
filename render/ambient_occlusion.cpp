#include "render/ambient_occlusion.h"

#include "src/core/geometry.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include "render/tracer.h"
#include "src/core/check.h"
#include "src/core/scratch_array.h"
#include "src/core/errors.h"
#include "src/core/random.h"

namespace colonray {

namespace {

// Rays a batch: one stack buffer per call, 8 Embree 16-wide packets.
constexpr int kBatch = 128;
// Stream of the per-pixel Cranley–Patterson offsets (any constant apart from sample indices).
constexpr std::uint64_t kRotationStream = 0x5eed0f0ffULL;
constexpr std::uint64_t kSampleStream = 0xa05a3b1eULL;
// Sample indices stay within 32 bits (the Sobol' and Halton index) with 4096 samples on top.
constexpr int kMaxFirstSample = (1 << 30);

double fract(double x) { return x - std::floor(x); }

// Points with at least this many rays trace them in coherent order (ordered_samples).
constexpr int kCoherentMin = 32;
// The grid of [0, 1)² the samples of a point are grouped by: 16 × 16 cells in Z order.
constexpr int kCells = 16;

// Interleaves the low 4 bits of x and y (x in the even bits).
unsigned z_order(unsigned x, unsigned y) {
  unsigned z = 0;
  for (unsigned bit = 0; bit < 4; ++bit) z |= ((x >> bit) & 1u) << (2 * bit) | ((y >> bit) & 1u) << (2 * bit + 1);
  return z;
}


}  // namespace

std::string_view to_string(AoDistribution d) { return d == AoDistribution::kCosine ? "cosine" : "uniform"; }
std::string_view to_string(AoSequence s) {
  switch (s) {
    case AoSequence::kRandom: return "random";
    case AoSequence::kStratified: return "stratified";
    case AoSequence::kSobol: return "sobol";
    case AoSequence::kHalton: return "halton";
  }
  return "?";
}
std::string_view to_string(AoMode m) { return m == AoMode::kBaked ? "baked" : "per_pixel"; }
std::string_view to_string(AoUnit u) { return u == AoUnit::kVoxels ? "voxels" : "mm"; }

glm::dvec2 sobol_2d(std::uint32_t index) {
  // Dimension 1: the van der Corput sequence (bit reversal); dimension 2: generator
  // matrix = Pascal's triangle mod 2 (v_{k+1} = v_k ^ (v_k >> 1)).
  std::uint32_t x = index;
  x = (x << 16) | (x >> 16);
  x = ((x & 0x00ff00ffu) << 8) | ((x & 0xff00ff00u) >> 8);
  x = ((x & 0x0f0f0f0fu) << 4) | ((x & 0xf0f0f0f0u) >> 4);
  x = ((x & 0x33333333u) << 2) | ((x & 0xccccccccu) >> 2);
  x = ((x & 0x55555555u) << 1) | ((x & 0xaaaaaaaau) >> 1);
  std::uint32_t y = 0;
  for (std::uint32_t v = 1u << 31, i = index; i != 0; i >>= 1, v ^= v >> 1) {
    if (i & 1u) y ^= v;
  }
  return {x * 0x1.0p-32, y * 0x1.0p-32};
}

glm::dvec2 halton_2d(std::uint32_t index) {
  auto radical_inverse = [](std::uint32_t i, std::uint32_t base) {
    const double inv = 1.0 / base;
    double f = inv, r = 0.0;
    while (i > 0) {
      r += f * static_cast<double>(i % base);
      i /= base;
      f *= inv;
    }
    return r;
  };
  return {radical_inverse(index, 2), radical_inverse(index, 3)};
}

AoSampler::AoSampler(const AoParams& params, double max_distance_mm)
    : params_(params), max_distance_mm_(max_distance_mm) {
  if (params_.samples < 1 || params_.samples > 4096) {
    throw InvalidInput(concat("ambient occlusion: samples ", params_.samples, " must be in [1, 4096]"));
  }
  if (!(std::isfinite(max_distance_mm_) && max_distance_mm_ > 0.0)) {
    throw InvalidInput(concat("ambient occlusion: max distance ", max_distance_mm_,
                              " mm must be positive and finite"));
  }
  if (!(params_.cone_angle_deg > 0.0 && params_.cone_angle_deg <= 90.0)) {
    throw InvalidInput(concat("ambient occlusion: cone angle ", params_.cone_angle_deg,
                              " degrees must be in (0, 90]"));
  }
  if (!(params_.strength >= 0.0f && params_.strength <= 1.0f)) {
    throw InvalidInput(concat("ambient occlusion: strength ", params_.strength, " must be in [0, 1]"));
  }
  if (params_.first_sample < 0 || params_.first_sample > kMaxFirstSample) {
    throw InvalidInput(concat("ambient occlusion: first sample ", params_.first_sample, " must be in [0, ",
                              kMaxFirstSample, "]"));
  }
  if (params_.first_sample > 0 && params_.sequence == AoSequence::kStratified) {
    throw InvalidInput(concat("ambient occlusion: first sample ", params_.first_sample,
                              " continues a sequence, and a stratified grid depends on the sample count: use "
                              "random, sobol or halton"));
  }
  const double theta = params_.cone_angle_deg * std::numbers::pi / 180.0;
  cos_max_ = params_.cone_angle_deg == 90.0 ? 0.0 : std::cos(theta);
  sin2_max_ = params_.cone_angle_deg == 90.0 ? 1.0 : std::sin(theta) * std::sin(theta);
  strata_x_ = std::max(1, static_cast<int>(std::floor(std::sqrt(static_cast<double>(params_.samples)))));
  strata_y_ = std::max(1, params_.samples / strata_x_);
  // The unrotated points every point of the frame shares, computed once: the sequences'
  // digit loops are otherwise a tenth of a 1024-sample frame.
  if (params_.sequence == AoSequence::kSobol || params_.sequence == AoSequence::kHalton) {
    points_.resize(static_cast<std::size_t>(params_.samples));
    for (int i = 0; i < params_.samples; ++i) points_[static_cast<std::size_t>(i)] = sequence_point(params_.first_sample + i);
  }
}

glm::dvec2 AoSampler::sequence_point(int index) const {
  return params_.sequence == AoSequence::kSobol ? sobol_2d(static_cast<std::uint32_t>(index))
                                                : halton_2d(static_cast<std::uint32_t>(index) + 1u);
}

glm::dvec2 AoSampler::rotation(std::uint64_t key, std::uint64_t b) const {
  if (params_.sequence != AoSequence::kSobol && params_.sequence != AoSequence::kHalton) return glm::dvec2(0.0);
  Rng r(key, b, kRotationStream);
  const double ox = r.uniform();
  return {ox, r.uniform()};
}

glm::dvec2 AoSampler::next_sample(Rng& rng, const glm::dvec2& offset, int index) const {
  if (params_.sequence == AoSequence::kSobol || params_.sequence == AoSequence::kHalton) {
    // The stream is not read: the rotation is the point's only randomness.
    const auto k = static_cast<std::size_t>(index - params_.first_sample);
    const glm::dvec2 p = index >= params_.first_sample && k < points_.size() ? points_[k] : sequence_point(index);
    return {fract(p.x + offset.x), fract(p.y + offset.y)};
  }
  // Random and stratified samples draw two values from the point's stream each, so
  // sample i is at stream position 2i.
  const double j1 = rng.uniform(), j2 = rng.uniform();
  if (params_.sequence == AoSequence::kStratified && index < strata_x_ * strata_y_) {
    return {(index % strata_x_ + j1) / strata_x_, (index / strata_x_ + j2) / strata_y_};
  }
  return {j1, j2};
}

glm::dvec2 AoSampler::sample_2d(std::uint64_t seed, std::uint64_t a, std::uint64_t b, int index) const {
  const std::uint64_t key = hash_combine(seed, a);
  Rng rng(key, b, kSampleStream);
  rng.discard(2 * static_cast<std::uint64_t>(index));
  return next_sample(rng, rotation(key, b), index);
}

glm::dvec3 AoSampler::direction(const glm::dvec2& u, const glm::dvec3& normal) const {
  glm::dvec3 t, b;
  orthonormal_basis(normal, t, b);
  return direction_in(u, t, b, normal);
}

glm::dvec3 AoSampler::direction_in(const glm::dvec2& u, const glm::dvec3& t, const glm::dvec3& b,
                                   const glm::dvec3& normal) const {
  double cos_theta = 0.0;
  if (params_.distribution == AoDistribution::kUniform) {
    cos_theta = 1.0 - u.x * (1.0 - cos_max_);
  } else {
    cos_theta = std::sqrt(std::max(0.0, 1.0 - u.x * sin2_max_));
  }
  const double sin_theta = std::sqrt(std::max(0.0, 1.0 - cos_theta * cos_theta));
  const double phi = 2.0 * std::numbers::pi * u.y;
  return sin_theta * std::cos(phi) * t + sin_theta * std::sin(phi) * b + cos_theta * normal;
}

void AoSampler::ordered_samples(Rng& rng, const glm::dvec2& rotation_offset, std::span<glm::dvec2> out) const {
  const int n = static_cast<int>(out.size());
  const int first = params_.first_sample;
  // The point's stream stands at the first sample's position.
  rng.discard(2 * static_cast<std::uint64_t>(first));
  if (n < kCoherentMin) {
    for (int i = 0; i < n; ++i) out[static_cast<std::size_t>(i)] = next_sample(rng, rotation_offset, first + i);
    return;
  }
  // A stable counting sort by cell: a 16-ray packet then holds directions of a few
  // neighbouring cells of [0, 1)², i.e. one narrow cone, and Embree traverses such a
  // packet's rays together instead of one by one. The factor counts rays, so the order
  // changes no result. The scratch grows once a thread.
  thread_local std::vector<glm::dvec2> raw;
  thread_local std::vector<std::uint8_t> cell;
  raw.resize(out.size());
  cell.resize(out.size());
  std::array<int, kCells * kCells + 1> start{};
  for (int i = 0; i < n; ++i) {
    const glm::dvec2 u = next_sample(rng, rotation_offset, first + i);
    const auto cx = static_cast<unsigned>(std::min(kCells - 1, static_cast<int>(u.x * kCells)));
    const auto cy = static_cast<unsigned>(std::min(kCells - 1, static_cast<int>(u.y * kCells)));
    const auto c = static_cast<std::uint8_t>(z_order(cx, cy));
    raw[static_cast<std::size_t>(i)] = u;
    cell[static_cast<std::size_t>(i)] = c;
    ++start[c + 1u];
  }
  for (std::size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
  for (int i = 0; i < n; ++i) {
    out[static_cast<std::size_t>(start[cell[static_cast<std::size_t>(i)]]++)] = raw[static_cast<std::size_t>(i)];
  }
}

void AoSampler::write_rays(const glm::dvec2* samples, const glm::dvec3& origin, const glm::dvec3& t,
                           const glm::dvec3& b, const glm::dvec3& normal, const glm::dvec3& geometric_normal,
                           int count, Ray* rays) const {
  for (int k = 0; k < count; ++k) {
    glm::dvec3 d = direction_in(samples[k], t, b, normal);
    if (params_.compensate) {
      const double below = glm::dot(d, geometric_normal);
      if (below < 0.0) d -= 2.0 * below * geometric_normal;
    }
    ::new (static_cast<void*>(rays + k)) Ray{origin, d, 0.0, max_distance_mm_};
  }
}

double AoSampler::occlusion_factor(const SurfaceTracer& tracer, const glm::dvec3& position,
                                   const glm::dvec3& normal, const glm::dvec3& geometric_normal,
                                   std::uint64_t seed, std::uint64_t a, std::uint64_t b_key) const {
  const Query query{position, normal, geometric_normal, a, b_key};
  double factor = 0.0;
  occlusion_factors(tracer, std::span<const Query>(&query, 1), seed, std::span<double>(&factor, 1));
  return factor;
}

void AoSampler::occlusion_factors(const SurfaceTracer& tracer, std::span<const Query> queries, std::uint64_t seed,
                                  std::span<double> factors) const {
  CHECK(factors.size() == queries.size(), "occlusion_factors: ", queries.size(), " queries but ", factors.size(),
        " results");
  // A batch holds whole points while they fit (points with few rays share packets) and
  // one point's rays in slices of kBatch otherwise; every ray of a point is counted in
  // its own factor, so the grouping changes no result.
  // Written before read, so left uninitialised (8 KB of rays per call otherwise).
  ScratchArray<Ray, kBatch> rays;
  thread_local std::vector<glm::dvec2> samples;
  samples.resize(static_cast<std::size_t>(params_.samples));
  std::array<std::uint8_t, kBatch> hit;
  std::array<std::size_t, kBatch> owner;
  const double offset = tracer.secondary_ray_offset();
  const int n = params_.samples;
  std::array<int, kBatch> occluded_count;
  std::size_t q = 0;
  while (q < queries.size()) {
    // Rays of as many whole points as fit, or the slices of one large point.
    const std::size_t group_first = q;
    std::size_t used = 0;
    auto flush = [&]() {
      tracer.occluded(std::span<const Ray>(rays.data(), used), std::span<std::uint8_t>(hit.data(), used));
      for (std::size_t k = 0; k < used; ++k) occluded_count[owner[k] - group_first] += hit[k];
      used = 0;
    };
    if (n > kBatch) {
      const Query& query = queries[q];
      glm::dvec3 t, b;
      orthonormal_basis(query.normal, t, b);
      const std::uint64_t key = hash_combine(seed, query.a);
      Rng rng(key, query.b, kSampleStream);
      const glm::dvec2 rotation_offset = rotation(key, query.b);
      const glm::dvec3 origin = query.position + offset * query.geometric_normal;
      occluded_count[0] = 0;
      ordered_samples(rng, rotation_offset, std::span<glm::dvec2>(samples));
      for (int first = 0; first < n; first += kBatch) {
        const int count = std::min(kBatch, n - first);
        write_rays(samples.data() + first, origin, t, b, query.normal, query.geometric_normal, count, rays.data());
        std::fill(owner.begin(), owner.begin() + count, q);
        used = static_cast<std::size_t>(count);
        flush();
      }
      ++q;
    } else {
      std::size_t points = 0;
      while (q < queries.size() && used + static_cast<std::size_t>(n) <= rays.size()) {
        const Query& query = queries[q];
        glm::dvec3 t, b;
        orthonormal_basis(query.normal, t, b);
        const std::uint64_t key = hash_combine(seed, query.a);
        Rng rng(key, query.b, kSampleStream);
        const glm::dvec2 rotation_offset = rotation(key, query.b);
        const glm::dvec3 origin = query.position + offset * query.geometric_normal;
        ordered_samples(rng, rotation_offset, std::span<glm::dvec2>(samples));
        write_rays(samples.data(), origin, t, b, query.normal, query.geometric_normal, n, rays.data() + used);
        std::fill(owner.begin() + static_cast<std::ptrdiff_t>(used), owner.begin() + static_cast<std::ptrdiff_t>(used) + n, q);
        occluded_count[points++] = 0;
        used += static_cast<std::size_t>(n);
        ++q;
      }
      flush();
    }
    for (std::size_t i = group_first; i < q; ++i) {
      factors[i] = 1.0 - static_cast<double>(occluded_count[i - group_first]) / static_cast<double>(n);
    }
  }
}

}  // namespace colonray
