// Ambient occlusion (render/ambient_occlusion.h, render/ao_bake.h) against analytic
// answers on both ray paths.
#include "render/ambient_occlusion.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "render/ao_bake.h"
#include "src/core/random.h"
#include "src/core/errors.h"
#include "tests/lighting_fixtures.h"

namespace colonray {
namespace {

using testing::BothPaths;

const char* path_name(int i) { return i == 0 ? "mesh" : "implicit"; }

AoSampler sampler(int samples, AoDistribution distribution, AoSequence sequence, double distance_mm,
                  double cone = 90.0, bool compensate = false) {
  AoParams p;
  p.enabled = true;
  p.samples = samples;
  p.distribution = distribution;
  p.sequence = sequence;
  p.cone_angle_deg = cone;
  p.compensate = compensate;
  return AoSampler(p, distance_mm);
}

// The AO of the surface point seen straight down from `from`.
double ao_below(const SurfaceTracer& tracer, const AoSampler& s, const glm::dvec3& from, std::uint64_t key) {
  const SurfaceHit hit = testing::trace_one(tracer, from, glm::dvec3(0.0, 0.0, -1.0));
  EXPECT_TRUE(hit.hit);
  return s.occlusion_factor(tracer, hit.position, hit.normal, hit.geometric_normal, 7, key, key * 31 + 3);
}

constexpr AoSequence kSequences[] = {AoSequence::kRandom, AoSequence::kStratified, AoSequence::kSobol,
                                     AoSequence::kHalton};

TEST(AmbientOcclusion, OpenPlaneIsOneForAnySampleCountSequenceAndDistribution) {
  const BothPaths floor = testing::make_floor(20.0, 0.5);
  for (int path = 0; path < 2; ++path) {
    for (int n : {1, 4, 16, 128, 1000}) {
      for (AoSequence seq : kSequences) {
        for (AoDistribution dist : {AoDistribution::kUniform, AoDistribution::kCosine}) {
          const AoSampler s = sampler(n, dist, seq, 30.0);
          for (std::uint64_t key = 0; key < 5; ++key) {
            const glm::dvec3 from(0.7 * static_cast<double>(key) - 1.3, 0.4 * static_cast<double>(key), 2.0);
            EXPECT_EQ(ao_below(floor.path(path), s, from, key), 1.0)
                << path_name(path) << " N=" << n << " " << to_string(seq) << " " << to_string(dist);
          }
        }
      }
    }
  }
}

TEST(AmbientOcclusion, CompensationMirrorsRaysThatWouldGoIntoTheWall) {
  // A shading normal tilted 60° off the plane's geometric normal sends part of the
  // hemisphere into the wall: occluded without compensation, open with it.
  const BothPaths floor = testing::make_floor(20.0, 0.5);
  const glm::dvec3 tilted(std::sin(1.0472), 0.0, std::cos(1.0472));
  for (int path = 0; path < 2; ++path) {
    const SurfaceHit hit = testing::trace_one(floor.path(path), glm::dvec3(0.0, 0.0, 2.0), glm::dvec3(0, 0, -1));
    ASSERT_TRUE(hit.hit);
    const AoSampler plain = sampler(4096, AoDistribution::kUniform, AoSequence::kSobol, 30.0);
    const AoSampler mirrored = sampler(4096, AoDistribution::kUniform, AoSequence::kSobol, 30.0, 90.0, true);
    const double without = plain.occlusion_factor(floor.path(path), hit.position, tilted, hit.geometric_normal, 1, 0, 0);
    const double with = mirrored.occlusion_factor(floor.path(path), hit.position, tilted, hit.geometric_normal, 1, 0, 0);
    // Uniform hemisphere around N tilted by α = 60°: the fraction below the plane is
    // α/π (the lune between two great circles at angle α) = 1/3.
    EXPECT_NEAR(without, 1.0 - 1.0 / 3.0, 0.02) << path_name(path);
    EXPECT_EQ(with, 1.0) << path_name(path);
  }
}

// At the bottom of a hemispherical cup of radius R, a ray at angle θ to the normal meets
// the sphere again after the chord 2R·cos θ at height 2R·cos²θ: inside the cup (height
// <= R) iff θ >= 45°. With max distance > 2R every such ray counts:
//   uniform:  P(cos θ < 1/√2) = 1/√2    → AO = 1 − 1/√2;
//   cosine:   P(cos²θ < 1/2)  = 1/2     → AO = 1/2.
// A dome of half-angle <= 45° never meets the cup: AO = 1.
constexpr double kCupRadius = 10.0;
constexpr double kDiscretisation = 0.01;  // the sampled cup near its rim (0.5 mm voxels)

TEST(AmbientOcclusion, CupBottomMatchesTheAnalyticOcclusionWithin3Sigma) {
  const BothPaths cup = testing::make_cup(kCupRadius, 0.5);
  const double expected[2] = {1.0 - 1.0 / std::sqrt(2.0), 0.5};
  const AoDistribution dists[2] = {AoDistribution::kUniform, AoDistribution::kCosine};
  for (int path = 0; path < 2; ++path) {
    for (int d = 0; d < 2; ++d) {
      const double p = expected[d];
      // One point, many rays.
      const int n = 4096;
      const AoSampler big = sampler(n, dists[d], AoSequence::kRandom, 2.5 * kCupRadius);
      const double sigma = std::sqrt(p * (1.0 - p) / n);
      const double ao = ao_below(cup.path(path), big, glm::dvec3(0.0), 1);
      EXPECT_NEAR(ao, p, 3.0 * sigma + kDiscretisation) << path_name(path) << " " << to_string(dists[d]);
      // N = 32 rays at 200 pixels: the mean within 3σ/√M, the spread binomial.
      const int small_n = 32, m = 200;
      const AoSampler small = sampler(small_n, dists[d], AoSequence::kRandom, 2.5 * kCupRadius);
      const SurfaceHit hit = testing::trace_one(cup.path(path), glm::dvec3(0.0), glm::dvec3(0, 0, -1));
      double sum = 0.0, sum2 = 0.0;
      for (int k = 0; k < m; ++k) {
        const double a = small.occlusion_factor(cup.path(path), hit.position, hit.normal, hit.geometric_normal, 5,
                                                static_cast<std::uint64_t>(k), 0);
        sum += a;
        sum2 += a * a;
      }
      const double mean = sum / m, var = sum2 / m - mean * mean;
      const double sigma_n = std::sqrt(p * (1.0 - p) / small_n);
      EXPECT_NEAR(mean, p, 3.0 * sigma_n / std::sqrt(m) + kDiscretisation) << path_name(path);
      EXPECT_NEAR(var, sigma_n * sigma_n, 0.35 * sigma_n * sigma_n) << path_name(path) << " " << to_string(dists[d]);
    }
  }
}

// Points of a block traced together (their rays sharing packets) give each point's own
// factor exactly, for sample counts below, at and above a batch, and the batch of cup
// bottoms keeps the analytic mean.
TEST(AmbientOcclusion, BatchedPointsEqualOnePointAtATime) {
  const BothPaths cup = testing::make_cup(kCupRadius, 0.5);
  const SurfaceHit hit = testing::trace_one(cup.path(0), glm::dvec3(0.0), glm::dvec3(0, 0, -1));
  ASSERT_TRUE(hit.hit);
  for (const int samples : {1, 4, 5, 128, 200}) {
    const AoSampler s = sampler(samples, AoDistribution::kUniform, AoSequence::kSobol, 2.5 * kCupRadius);
    std::vector<AoSampler::Query> queries;
    for (std::uint64_t k = 0; k < 37; ++k) queries.push_back({hit.position, hit.normal, hit.geometric_normal, k, 3 * k});
    std::vector<double> batched(queries.size());
    s.occlusion_factors(cup.path(0), queries, 9, batched);
    double mean = 0.0;
    for (std::size_t i = 0; i < queries.size(); ++i) {
      const double one = s.occlusion_factor(cup.path(0), hit.position, hit.normal, hit.geometric_normal, 9,
                                            queries[i].a, queries[i].b);
      ASSERT_EQ(batched[i], one) << samples << " samples, point " << i;
      mean += one / static_cast<double>(queries.size());
    }
    if (samples >= 128) {
      EXPECT_NEAR(mean, 1.0 - 1.0 / std::sqrt(2.0), 0.02 + kDiscretisation) << samples;
    }
  }
}

TEST(AmbientOcclusion, DomeOf45DegreesOrLessLeavesTheCupOpen) {
  const BothPaths cup = testing::make_cup(kCupRadius, 0.5);
  for (int path = 0; path < 2; ++path) {
    for (double cone : {10.0, 30.0, 44.0}) {
      const AoSampler s = sampler(256, AoDistribution::kUniform, AoSequence::kStratified, 2.5 * kCupRadius, cone);
      EXPECT_EQ(ao_below(cup.path(path), s, glm::dvec3(0.0), 3), 1.0) << path_name(path) << " cone " << cone;
    }
    // A 60° dome: uniform over the cap, P(θ > 45° | θ < 60°) = (cos45 − cos60)/(1 − cos60).
    const AoSampler s = sampler(4096, AoDistribution::kUniform, AoSequence::kRandom, 2.5 * kCupRadius, 60.0);
    const double p = 1.0 - (std::sqrt(0.5) - 0.5) / 0.5;
    EXPECT_NEAR(ao_below(cup.path(path), s, glm::dvec3(0.0), 3), p, 3.0 * std::sqrt(p * (1 - p) / 4096) + kDiscretisation)
        << path_name(path);
  }
}

TEST(AmbientOcclusion, MaxDistanceBelowTheChordsSeesNothing) {
  // From the cup's bottom the shortest chord into the cup (θ = 90°) is 0; rays at θ
  // hit after 2R·cos θ, so with max distance D only θ > acos(D / 2R) hit — and those with
  // θ >= 45°. For D = R: the occluded rays are θ in [60°, 90°]: uniform P = cos 60° = 1/2.
  const BothPaths cup = testing::make_cup(kCupRadius, 0.5);
  for (int path = 0; path < 2; ++path) {
    const AoSampler s = sampler(4096, AoDistribution::kUniform, AoSequence::kSobol, kCupRadius);
    EXPECT_NEAR(ao_below(cup.path(path), s, glm::dvec3(0.0), 9), 0.5, 0.02) << path_name(path);
  }
}

TEST(AmbientOcclusion, StratifiedAndLowDiscrepancyHaveLessVarianceThanRandom) {
  const BothPaths cup = testing::make_cup(kCupRadius, 0.5);
  const SurfaceHit hit = testing::trace_one(*cup.mesh, glm::dvec3(0.0), glm::dvec3(0, 0, -1));
  ASSERT_TRUE(hit.hit);
  for (int n : {16, 64}) {
    double variance[4] = {};
    for (int q = 0; q < 4; ++q) {
      const AoSampler s = sampler(n, AoDistribution::kUniform, kSequences[q], 2.5 * kCupRadius);
      double sum = 0.0, sum2 = 0.0;
      const int m = 400;
      for (int k = 0; k < m; ++k) {
        const double a = s.occlusion_factor(*cup.mesh, hit.position, hit.normal, hit.geometric_normal, 11,
                                            static_cast<std::uint64_t>(k), 1);
        sum += a;
        sum2 += a * a;
      }
      variance[q] = sum2 / m - (sum / m) * (sum / m);
    }
    for (int q = 1; q < 4; ++q) {
      EXPECT_LT(variance[q], 0.5 * variance[0]) << "N=" << n << " " << to_string(kSequences[q]) << " variance "
                                                << variance[q] << " vs random " << variance[0];
    }
  }
}

TEST(AmbientOcclusion, SequencesStayInTheUnitSquareAndSobolStartsAsKnown) {
  EXPECT_EQ(sobol_2d(0), glm::dvec2(0.0, 0.0));
  EXPECT_EQ(sobol_2d(1), glm::dvec2(0.5, 0.5));
  EXPECT_EQ(sobol_2d(2), glm::dvec2(0.25, 0.75));
  EXPECT_EQ(sobol_2d(3), glm::dvec2(0.75, 0.25));
  EXPECT_EQ(halton_2d(1), glm::dvec2(0.5, 1.0 / 3.0));
  EXPECT_NEAR(halton_2d(5).y, 7.0 / 9.0, 1e-15);
  for (AoSequence seq : kSequences) {
    const AoSampler s = sampler(100, AoDistribution::kCosine, seq, 1.0);
    for (int i = 0; i < 100; ++i) {
      const glm::dvec2 u = s.sample_2d(3, 4, 5, i);
      EXPECT_TRUE(u.x >= 0.0 && u.x < 1.0 && u.y >= 0.0 && u.y < 1.0) << to_string(seq) << " " << i;
      const glm::dvec3 d = s.direction(u, glm::dvec3(0.0, 0.0, 1.0));
      EXPECT_NEAR(glm::length(d), 1.0, 1e-12);
      EXPECT_GE(d.z, 0.0);
    }
  }
}

TEST(AmbientOcclusion, RandomAccessSamplesEqualTheSequentialStream) {
  // sample_2d(i) skips into a point's stream (Rng::discard); occlusion_factor draws it
  // sequentially: the same directions either way.
  Rng a(5, 6, 7), b(5, 6, 7);
  for (int i = 0; i < 10; ++i) b.next_u64();
  a.discard(10);
  EXPECT_EQ(a.next_u64(), b.next_u64());
  const BothPaths cup = testing::make_cup(kCupRadius, 0.5);
  const SurfaceHit hit = testing::trace_one(*cup.mesh, glm::dvec3(0.0), glm::dvec3(0, 0, -1));
  for (AoSequence seq : kSequences) {
    const AoSampler s = sampler(64, AoDistribution::kUniform, seq, 2.5 * kCupRadius);
    const double ao = s.occlusion_factor(*cup.mesh, hit.position, hit.normal, hit.geometric_normal, 3, 4, 5);
    int open = 0;
    for (int i = 0; i < 64; ++i) {
      Ray r;
      r.origin = hit.position + cup.mesh->secondary_ray_offset() * hit.geometric_normal;
      r.direction = s.direction(s.sample_2d(3, 4, 5, i), hit.normal);
      r.tfar = 2.5 * kCupRadius;
      std::uint8_t o = 0;
      cup.mesh->occluded(std::span<const Ray>(&r, 1), std::span<std::uint8_t>(&o, 1));
      open += o == 0;
    }
    EXPECT_EQ(ao, open / 64.0) << to_string(seq);
  }
}

// A stream continued over consecutive index ranges (first_sample) traces the rays of
// one render of the whole range: the occluded rays of the pieces add up to its count, for
// pieces below the coherent-order size, between it and a batch, and above a batch.
TEST(AmbientOcclusion, ContinuedStreamsAddUpToOneLongStream) {
  const BothPaths cup = testing::make_cup(kCupRadius, 0.5);
  std::vector<AoSampler::Query> queries;
  for (std::uint64_t k = 0; k < 12; ++k) {
    const glm::dvec3 from(0.3 * static_cast<double>(k % 4) - 0.45, 0.25 * static_cast<double>(k / 4) - 0.25, 0.0);
    const SurfaceHit hit = testing::trace_one(*cup.mesh, from, glm::dvec3(0, 0, -1));
    ASSERT_TRUE(hit.hit) << k;
    queries.push_back({hit.position, hit.normal, hit.geometric_normal, k, 7 * k + 1});
  }
  auto occluded = [&](AoSequence seq, int first, int count) {
    AoParams p;
    p.enabled = true;
    p.sequence = seq;
    p.first_sample = first;
    p.samples = count;
    const AoSampler s(p, 2.5 * kCupRadius);
    std::vector<double> f(queries.size());
    s.occlusion_factors(*cup.mesh, queries, 11, f);
    std::vector<long> c;
    for (double v : f) c.push_back(std::lround((1.0 - v) * count));
    return c;
  };
  for (AoSequence seq : {AoSequence::kRandom, AoSequence::kSobol, AoSequence::kHalton}) {
    const std::vector<long> whole = occluded(seq, 0, 1000);
    for (const std::vector<int>& cuts : {std::vector<int>{0, 512, 1000}, std::vector<int>{0, 20, 150, 1000},
                                         std::vector<int>{0, 1, 31, 32, 700, 1000}}) {
      std::vector<long> sum(queries.size(), 0);
      for (std::size_t k = 0; k + 1 < cuts.size(); ++k) {
        const std::vector<long> piece = occluded(seq, cuts[k], cuts[k + 1] - cuts[k]);
        for (std::size_t i = 0; i < sum.size(); ++i) sum[i] += piece[i];
      }
      for (std::size_t i = 0; i < sum.size(); ++i) {
        EXPECT_EQ(sum[i], whole[i]) << to_string(seq) << ", " << cuts.size() - 1 << " pieces, point " << i;
      }
    }
  }
}

TEST(AmbientOcclusion, InvalidParametersAreRejected) {
  AoParams p;
  p.samples = 0;
  EXPECT_THROW(AoSampler(p, 1.0), InvalidInput);
  p.samples = 4;
  EXPECT_THROW(AoSampler(p, 0.0), InvalidInput);
  EXPECT_THROW(AoSampler(p, std::nan("")), InvalidInput);
  p.cone_angle_deg = 95.0;
  EXPECT_THROW(AoSampler(p, 1.0), InvalidInput);
  p.cone_angle_deg = 90.0;
  p.first_sample = -1;
  EXPECT_THROW(AoSampler(p, 1.0), InvalidInput);
  // A stratified grid depends on the sample count: it cannot be continued.
  p.first_sample = 16;
  p.sequence = AoSequence::kStratified;
  EXPECT_THROW(AoSampler(p, 1.0), InvalidInput);
  p.sequence = AoSequence::kSobol;
  EXPECT_NO_THROW(AoSampler(p, 1.0));
}

TEST(AmbientOcclusionBake, VerticesOfAnOpenPlaneAreOneAndTheCupBottomIsAnalytic) {
  const BothPaths floor = testing::make_floor(10.0, 1.0);
  {
    MarchingCubesOptions options;
    options.iso = 0.0f;
    SurfaceMesh mesh = to_surface_mesh(marching_cubes(*floor.volume, options));
    bake_vertex_ao(mesh, *floor.mesh, sampler(64, AoDistribution::kUniform, AoSequence::kStratified, 5.0), 1);
    const auto ao = find_vertex_property<float>(mesh, vertex_property::kAmbientOcclusion);
    ASSERT_TRUE(ao.has_value());
    for (auto v : mesh.vertices()) EXPECT_EQ(mesh.property(*ao, v), 1.0f);
  }
  const BothPaths cup = testing::make_cup(kCupRadius, 0.5);
  MarchingCubesOptions options;
  options.iso = 0.0f;
  SurfaceMesh mesh = to_surface_mesh(marching_cubes(*cup.volume, options));
  const int n = 4096;
  bake_vertex_ao(mesh, *cup.mesh, sampler(n, AoDistribution::kCosine, AoSequence::kRandom, 2.5 * kCupRadius), 1);
  const auto ao = find_vertex_property<float>(mesh, vertex_property::kAmbientOcclusion);
  ASSERT_TRUE(ao.has_value());
  // The vertex nearest the bottom (0, 0, -R).
  double best = 1e9;
  float value = -1.0f;
  for (auto v : mesh.vertices()) {
    const auto& p = mesh.point(v);
    const double d = glm::length(glm::dvec3(p[0], p[1], p[2]) - glm::dvec3(0.0, 0.0, -kCupRadius));
    if (d < best) best = d, value = mesh.property(*ao, v);
  }
  ASSERT_LT(best, 0.5);
  EXPECT_NEAR(value, 0.5, 3.0 * std::sqrt(0.25 / n) + kDiscretisation);
  // The baked AO reaches hits through the tracer's attribute binding.
  MeshTracerOptions tracer_options;
  tracer_options.attributes = default_attribute_bindings(AttributeMask{Attribute::kAmbientOcclusion});
  const MeshTracer baked(mesh, tracer_options);
  const SurfaceHit hit = testing::trace_one(baked, glm::dvec3(0.0), glm::dvec3(0, 0, -1));
  ASSERT_TRUE(hit.hit);
  ASSERT_TRUE(hit.attributes.has(Attribute::kAmbientOcclusion));
  EXPECT_NEAR(hit.attributes.get(Attribute::kAmbientOcclusion), 0.5, 0.05);
}

}  // namespace
}  // namespace colonray
