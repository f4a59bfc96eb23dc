#include "render/mesh_tracer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "meshing/marching_cubes.h"
#include "render/embree_device.h"
#include "src/core/volume.h"
#include "src/core/errors.h"
#include "src/core/random.h"
#include "tests/mesh_fixtures.h"

namespace colonray {
namespace {

using testing::Lumen;

constexpr double kPi = std::numbers::pi;
constexpr double kRadius = 20.0;
constexpr int kSubdivisions = 6;  // 81920 triangles, edges about 0.33 mm

std::vector<glm::dvec3> fibonacci_directions(int n) {
  std::vector<glm::dvec3> dirs;
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n;
    const double r = std::sqrt(1.0 - z * z);
    dirs.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
  return dirs;
}

// Far root of |o + t d - c| = R for o inside the sphere.
double sphere_exit(const glm::dvec3& o, const glm::dvec3& d, const glm::dvec3& c, double r) {
  const glm::dvec3 oc = o - c;
  const double b = glm::dot(oc, d);
  const double disc = b * b - (glm::dot(oc, oc) - r * r);
  return -b + std::sqrt(disc);
}

// Near root for o outside (NaN when the ray misses).
double sphere_entry(const glm::dvec3& o, const glm::dvec3& d, const glm::dvec3& c, double r) {
  const glm::dvec3 oc = o - c;
  const double b = glm::dot(oc, d);
  const double disc = b * b - (glm::dot(oc, oc) - r * r);
  if (disc < 0.0) return std::nan("");
  return -b - std::sqrt(disc);
}

double angle_degrees(const glm::dvec3& a, const glm::dvec3& b) {
  return std::acos(std::clamp(glm::dot(a, b), -1.0, 1.0)) * 180.0 / kPi;
}

std::vector<SurfaceHit> trace(const MeshTracer& tracer, const std::vector<Ray>& rays) {
  std::vector<SurfaceHit> hits(rays.size());
  tracer.intersect(rays, hits);
  return hits;
}

std::vector<std::uint8_t> occlusion(const MeshTracer& tracer, const std::vector<Ray>& rays) {
  std::vector<std::uint8_t> result(rays.size(), 2);
  tracer.occluded(rays, result);
  return result;
}

Ray make_ray(const glm::dvec3& origin, const glm::dvec3& direction, double tnear = 0.0,
             double tfar = std::numeric_limits<double>::infinity()) {
  return Ray{origin, glm::normalize(direction), tnear, tfar};
}

// A unit direction in the hemisphere around n, uniform in solid angle, from a seeded Rng.
glm::dvec3 hemisphere_direction(const glm::dvec3& n, Rng& rng) {
  for (;;) {
    const glm::dvec3 d(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    const double l2 = glm::dot(d, d);
    if (l2 < 1e-6 || l2 > 1.0) continue;
    const glm::dvec3 u = d / std::sqrt(l2);
    return glm::dot(u, n) >= 0.0 ? u : -u;
  }
}

class SphereFromInside : public ::testing::Test {
 protected:
  void SetUp() override {
    mesh_ = testing::make_icosphere(centre_, kRadius, kSubdivisions, Lumen::kInside);
    deviation_ = testing::icosphere_max_deviation(mesh_, centre_, kRadius);
    tracer_ = std::make_unique<MeshTracer>(mesh_);
  }
  const glm::dvec3 centre_{12.0, -140.0, 260.0};
  SurfaceMesh mesh_;
  double deviation_ = 0.0;
  std::unique_ptr<MeshTracer> tracer_;
};

TEST_F(SphereFromInside, DepthFromTheCentreIsWithinThePolygonBound) {
  ASSERT_EQ(tracer_->triangle_count(), 20u * 4096u);
  ASSERT_GT(deviation_, 0.0);
  ASSERT_LT(deviation_, 2e-3) << "fixture coarser than intended";
  std::vector<Ray> rays;
  for (const glm::dvec3& d : fibonacci_directions(4000)) rays.push_back(make_ray(centre_, d));
  const std::vector<SurfaceHit> hits = trace(*tracer_, rays);
  double max_error = 0.0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const Ray& r = rays[i];
    const SurfaceHit& h = hits[i];
    ASSERT_TRUE(h.hit) << "ray " << i << " dir " << r.direction.x << " " << r.direction.y << " "
                       << r.direction.z;
    // The icosphere is inscribed: hits lie between radius R - deviation and R.
    EXPECT_LE(h.t, kRadius + 1e-9) << "ray " << i;
    EXPECT_GE(h.t, kRadius - deviation_ - 1e-9) << "ray " << i;
    max_error = std::max(max_error, std::abs(h.t - kRadius));
    const double radius_at_hit = glm::length(h.position - centre_);
    EXPECT_NEAR(radius_at_hit, h.t, 1e-6) << "ray " << i;  // origin is the centre
    EXPECT_LT(glm::length(h.position - (r.origin + h.t * r.direction)), 1e-5) << "ray " << i;
    // Normals into the lumen: towards the centre, facing the camera inside.
    const glm::dvec3 inward = glm::normalize(centre_ - h.position);
    EXPECT_NEAR(glm::length(h.normal), 1.0, 1e-12);
    EXPECT_NEAR(glm::length(h.geometric_normal), 1.0, 1e-12);
    EXPECT_LT(angle_degrees(h.normal, inward), 0.1) << "ray " << i;
    EXPECT_LT(angle_degrees(h.geometric_normal, inward), 1.0) << "ray " << i;
    EXPECT_LT(glm::dot(h.geometric_normal, r.direction), 0.0) << "ray " << i;
    EXPECT_LT(h.primitive, tracer_->triangle_count());
    EXPECT_GE(h.barycentric.x, 0.0f);
    EXPECT_GE(h.barycentric.y, 0.0f);
    EXPECT_LE(h.barycentric.x + h.barycentric.y, 1.0f + 1e-6f);
    EXPECT_TRUE(h.attributes.valid.empty());
  }
  std::printf("  sphere R %.1f: polygon bound %.3g mm, max |t - R| %.3g mm\n", kRadius, deviation_,
              max_error);
}

TEST_F(SphereFromInside, DepthFromAnOffCentrePointMatchesTheAnalyticSphere) {
  const glm::dvec3 origin = centre_ + glm::dvec3(3.0, -5.0, 2.5);
  std::vector<Ray> rays;
  for (const glm::dvec3& d : fibonacci_directions(3000)) rays.push_back(make_ray(origin, d));
  const std::vector<SurfaceHit> hits = trace(*tracer_, rays);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const Ray& r = rays[i];
    ASSERT_TRUE(hits[i].hit) << "ray " << i;
    const double t_sphere = sphere_exit(r.origin, r.direction, centre_, kRadius);
    const glm::dvec3 n_sphere = glm::normalize(r.origin + t_sphere * r.direction - centre_);
    const double cos_incidence = std::abs(glm::dot(n_sphere, r.direction));
    // The mesh lies within `deviation` inside the sphere: along the ray that is at most
    // deviation / cos(incidence) before the sphere (plus curvature, < 1 %).
    EXPECT_LE(hits[i].t, t_sphere + 1e-9) << "ray " << i;
    EXPECT_GE(hits[i].t, t_sphere - 1.01 * deviation_ / cos_incidence - 1e-9)
        << "ray " << i << " t_sphere " << t_sphere << " cos " << cos_incidence;
  }
}

TEST_F(SphereFromInside, AxisAlignedRaysThroughVerticesHit) {
  // One subdivision puts a vertex on each axis; rays with exactly zero direction
  // components, from the centre and from off-centre origins.
  const glm::dvec3 axes[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  const glm::dvec3 offsets[3] = {{0, 0, 0}, {1.0, -2.0, 3.0}, {-7.25, 4.5, 0.0}};
  std::vector<Ray> rays;
  for (const glm::dvec3& o : offsets) {
    for (const glm::dvec3& a : axes) rays.push_back(Ray{centre_ + o, a, 0.0, 1e30});
  }
  const std::vector<SurfaceHit> hits = trace(*tracer_, rays);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const Ray& r = rays[i];
    ASSERT_TRUE(hits[i].hit) << "axis ray " << i << " from offset " << (i / 6);
    const double t_sphere = sphere_exit(r.origin, r.direction, centre_, kRadius);
    EXPECT_NEAR(hits[i].t, t_sphere, 1.01 * deviation_ / 0.8) << "axis ray " << i;
    // Exactly along the axis: the other two coordinates do not move.
    for (int a = 0; a < 3; ++a) {
      if (r.direction[a] == 0.0) {
        EXPECT_NEAR(hits[i].position[a], r.origin[a], 1e-4) << "axis ray " << i << " coord " << a;
      }
    }
  }
  // From the centre each axis ray meets a vertex exactly at distance R.
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(hits[static_cast<std::size_t>(k)].t, kRadius, 1e-5);
}

TEST_F(SphereFromInside, RaysAimedAtEdgesAndVerticesHit) {
  // The watertightness test. With RTC_SCENE_FLAG_ROBUST no ray slips through a shared
  // edge (without it 5 % do here, LIBS.md measured 3.8 %). Rays aimed exactly at a
  // vertex still miss about 1 % of the time even with ROBUST (17 % without); rays
  // passing 1e-4 mm beside the vertex never do, so a generic camera ray is safe.
  const glm::dvec3 origin = centre_ + glm::dvec3(0.5, 0.25, -0.125);
  std::vector<Ray> at_edges, at_vertices, beside_vertices;
  Rng rng(17);
  for (const auto vh : mesh_.vertices()) {
    const auto& p = mesh_.point(vh);
    const glm::dvec3 q(p[0], p[1], p[2]);
    at_vertices.push_back(make_ray(origin, q - origin));
    const glm::dvec3 jitter(rng.normal(), rng.normal(), rng.normal());
    beside_vertices.push_back(make_ray(origin, q + 1e-4 * glm::normalize(jitter) - origin));
  }
  for (const auto eh : mesh_.edges()) {
    const auto heh = mesh_.halfedge_handle(eh, 0);
    const auto& a = mesh_.point(mesh_.from_vertex_handle(heh));
    const auto& b = mesh_.point(mesh_.to_vertex_handle(heh));
    // A point off the midpoint too, so the edge is not hit at a special place.
    const double w = rng.uniform(0.1, 0.9);
    const glm::dvec3 m = w * glm::dvec3(a[0], a[1], a[2]) + (1.0 - w) * glm::dvec3(b[0], b[1], b[2]);
    at_edges.push_back(make_ray(origin, m - origin));
  }
  auto misses = [&](const std::vector<Ray>& rays) {
    const std::vector<SurfaceHit> hits = trace(*tracer_, rays);
    return std::count_if(hits.begin(), hits.end(), [](const SurfaceHit& h) { return !h.hit; });
  };
  const auto edge_misses = misses(at_edges);
  const auto vertex_misses = misses(at_vertices);
  const auto beside_misses = misses(beside_vertices);
  EXPECT_EQ(edge_misses, 0) << "of " << at_edges.size() << " rays at edges";
  EXPECT_EQ(beside_misses, 0) << "of " << beside_vertices.size() << " rays 1e-4 mm beside vertices";
  EXPECT_LT(static_cast<double>(vertex_misses), 0.015 * static_cast<double>(at_vertices.size()))
      << "of " << at_vertices.size() << " rays exactly at vertices";
  std::printf("  ROBUST: %ld / %zu misses at edges, %ld / %zu exactly at vertices, %ld beside\n",
              static_cast<long>(edge_misses), at_edges.size(), static_cast<long>(vertex_misses),
              at_vertices.size(), static_cast<long>(beside_misses));
}

TEST_F(SphereFromInside, TheIntervalLimitsHits) {
  const glm::dvec3 d = glm::normalize(glm::dvec3(0.3, -0.4, 0.5));
  std::vector<Ray> rays = {
      make_ray(centre_, d, 0.0, kRadius - 0.01),       // stops short of the wall
      make_ray(centre_, d, 0.0, kRadius + 0.01),       // reaches it
      make_ray(centre_, d, kRadius + 0.01, 1e9),       // starts beyond it
      make_ray(centre_, d, 5.0, 4.0),                  // empty interval
  };
  const std::vector<SurfaceHit> hits = trace(*tracer_, rays);
  EXPECT_FALSE(hits[0].hit);
  EXPECT_TRUE(hits[1].hit);
  EXPECT_FALSE(hits[2].hit);
  EXPECT_FALSE(hits[3].hit);
  EXPECT_TRUE(std::isinf(hits[0].t));
  const std::vector<std::uint8_t> occ = occlusion(*tracer_, rays);
  EXPECT_EQ(occ, (std::vector<std::uint8_t>{0, 1, 0, 0}));
}

TEST_F(SphereFromInside, BatchesOfAnySizeGiveTheSameHitsAsSingleRays) {
  Rng rng(7);
  std::vector<Ray> rays;
  for (int i = 0; i < 37; ++i) {
    const glm::dvec3 o = centre_ + glm::dvec3(rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-5, 5));
    rays.push_back(make_ray(o, glm::dvec3(rng.normal(), rng.normal(), rng.normal())));
  }
  rays[5].tnear = 100.0;  // an empty interval among valid rays
  rays[5].tfar = 50.0;
  const std::vector<SurfaceHit> batch = trace(*tracer_, rays);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const std::vector<SurfaceHit> single = trace(*tracer_, {rays[i]});
    EXPECT_EQ(batch[i].hit, single[0].hit) << "ray " << i;
    EXPECT_EQ(batch[i].hit, i != 5) << "ray " << i;
    if (!batch[i].hit) continue;
    EXPECT_EQ(batch[i].primitive, single[0].primitive) << "ray " << i;
    EXPECT_NEAR(batch[i].t, single[0].t, 1e-9) << "ray " << i;
  }
}

TEST(MeshTracer, RaysFromOutsideHitOrMissAsTheGeometrySays) {
  const glm::dvec3 c(-30.0, 45.0, 120.0);
  const SurfaceMesh mesh = testing::make_icosphere(c, kRadius, kSubdivisions, Lumen::kInside);
  const double dev = testing::icosphere_max_deviation(mesh, c, kRadius);
  const MeshTracer tracer(mesh);
  const glm::dvec3 eye = c + glm::dvec3(0.0, 0.0, -50.0);
  std::vector<Ray> rays;
  std::vector<double> impact;
  // Rays parallel to +z at impact parameter b from the centre, around the circle.
  for (double b : {0.0, 5.0, 15.0, kRadius - 4.0 * dev, kRadius * (1.0 + 1e-4), 25.0, 40.0}) {
    for (int k = 0; k < 24; ++k) {
      const double a = 2.0 * kPi * k / 24.0 + 0.1;
      rays.push_back(Ray{eye + b * glm::dvec3(std::cos(a), std::sin(a), 0.0), {0.0, 0.0, 1.0}, 0.0, 1e9});
      impact.push_back(b);
    }
  }
  rays.push_back(Ray{eye, {0.0, 0.0, -1.0}, 0.0, 1e9});  // away from the sphere
  impact.push_back(1e9);
  const std::vector<SurfaceHit> hits = trace(tracer, rays);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const double b = impact[i];
    if (b < kRadius - 2.0 * dev) {
      ASSERT_TRUE(hits[i].hit) << "impact parameter " << b;
      const double t_sphere = sphere_entry(rays[i].origin, rays[i].direction, c, kRadius);
      EXPECT_GE(hits[i].t, t_sphere - 1e-9) << "b " << b;
      const double r_hit = glm::length(hits[i].position - c);
      EXPECT_GE(r_hit, kRadius - dev - 1e-9) << "b " << b;
      EXPECT_LE(r_hit, kRadius + 1e-9) << "b " << b;
      // Seen from outside the lumen-inside sphere we look at its back: normals point
      // away from us, towards the centre.
      EXPECT_GT(glm::dot(hits[i].geometric_normal, rays[i].direction), 0.0) << "b " << b;
      EXPECT_LT(glm::dot(hits[i].geometric_normal, hits[i].position - c), 0.0) << "b " << b;
    } else {
      EXPECT_FALSE(hits[i].hit) << "impact parameter " << b << " ray " << i;
    }
  }
  // Head-on: t = 50 - R exactly at the pole? The pole is no vertex; within the bound.
  EXPECT_NEAR(hits[0].t, 50.0 - kRadius, dev + 1e-9);
}

TEST(MeshTracer, GrazingRaysOnASphereAndAPlane) {
  const glm::dvec3 c(250.0, -180.0, 90.0);
  const SurfaceMesh polyp = testing::make_icosphere(c, kRadius, kSubdivisions, Lumen::kOutside);
  const double dev = testing::icosphere_max_deviation(polyp, c, kRadius);
  const MeshTracer sphere(polyp);
  std::vector<Ray> rays;
  std::vector<bool> should_hit;
  for (int k = 0; k < 64; ++k) {
    const double a = 2.0 * kPi * k / 64.0;
    const glm::dvec3 radial(std::cos(a), 0.0, std::sin(a));
    // Travelling along +y, just inside and just outside the silhouette.
    rays.push_back(Ray{c + (kRadius - 3.0 * dev) * radial - glm::dvec3(0, 60, 0), {0, 1, 0}, 0, 1e9});
    should_hit.push_back(true);
    rays.push_back(Ray{c + kRadius * (1.0 + 1e-5) * radial - glm::dvec3(0, 60, 0), {0, 1, 0}, 0, 1e9});
    should_hit.push_back(false);
  }
  const std::vector<SurfaceHit> hits = trace(sphere, rays);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    ASSERT_EQ(hits[i].hit, should_hit[i]) << "grazing ray " << i;
    if (!hits[i].hit) continue;
    const double r_hit = glm::length(hits[i].position - c);
    EXPECT_GE(r_hit, kRadius - dev - 1e-9) << "ray " << i;
    EXPECT_LE(r_hit, kRadius + 1e-9) << "ray " << i;
    // Outside lumen: normals point outward, towards the incoming ray.
    EXPECT_GT(glm::dot(hits[i].geometric_normal, hits[i].position - c), 0.0) << "ray " << i;
  }

  // A plane at z = 250 seen at 0.5° from 1 mm above: t = 1 / sin(0.5°) = 114.6 mm.
  const glm::dvec3 pc(-120.0, 60.0, 250.0);
  const SurfaceMesh plane_mesh = testing::make_plane(pc, {1, 0, 0}, {0, 1, 0}, 200.0, 64);
  const MeshTracer plane(plane_mesh);
  std::vector<Ray> grazing;
  const double angle = 0.5 * kPi / 180.0;
  for (int k = 0; k < 16; ++k) {
    const double az = 2.0 * kPi * k / 16.0;
    grazing.push_back(Ray{pc + glm::dvec3(0, 0, 1.0),
                          {std::cos(angle) * std::cos(az), std::cos(angle) * std::sin(az), -std::sin(angle)},
                          0.0, 1e9});
  }
  const std::vector<SurfaceHit> plane_hits = trace(plane, grazing);
  const double t_expected = 1.0 / std::sin(angle);
  for (std::size_t i = 0; i < grazing.size(); ++i) {
    ASSERT_TRUE(plane_hits[i].hit) << "grazing plane ray " << i;
    EXPECT_NEAR(plane_hits[i].position.z, pc.z, 1e-9) << "ray " << i;
    EXPECT_NEAR(plane_hits[i].t, t_expected, 1e-3) << "ray " << i;
    EXPECT_NEAR(plane_hits[i].normal.z, 1.0, 1e-6);
    EXPECT_NEAR(plane_hits[i].geometric_normal.z, 1.0, 1e-12);
  }
}

TEST(MeshTracer, AFarOffsetSceneGivesTheSameDepths) {
  const glm::dvec3 near_centre(5.0, -3.0, 8.0);
  const glm::dvec3 shift(1e5, -1e5, 1e5);
  const SurfaceMesh a = testing::make_icosphere(near_centre, kRadius, 5, Lumen::kInside);
  const SurfaceMesh b = testing::make_icosphere(near_centre + shift, kRadius, 5, Lumen::kInside);
  const MeshTracer ta(a);
  const MeshTracer tb(b);
  EXPECT_NEAR(tb.anchor().x, near_centre.x + shift.x, 1e-6);
  std::vector<Ray> ra, rb;
  const glm::dvec3 o(2.5, 1.0, -4.0);
  for (const glm::dvec3& d : fibonacci_directions(2000)) {
    ra.push_back(make_ray(near_centre + o, d));
    rb.push_back(make_ray(near_centre + shift + o, d));
  }
  const std::vector<SurfaceHit> ha = trace(ta, ra);
  const std::vector<SurfaceHit> hb = trace(tb, rb);
  double max_diff = 0.0;
  for (std::size_t i = 0; i < ra.size(); ++i) {
    ASSERT_TRUE(ha[i].hit && hb[i].hit) << "ray " << i;
    max_diff = std::max(max_diff, std::abs(ha[i].t - hb[i].t));
    EXPECT_NEAR(ha[i].t, hb[i].t, 1e-3) << "ray " << i;
    EXPECT_NEAR(glm::length((hb[i].position - shift) - ha[i].position), 0.0, 1e-3) << "ray " << i;
  }
  std::printf("  scene at 1e5 mm: max depth difference %.3g mm\n", max_diff);
}

TEST(MeshTracer, EmptyMeshMissesEverything) {
  const SurfaceMesh empty;
  const MeshTracer tracer(empty);
  EXPECT_EQ(tracer.triangle_count(), 0u);
  EXPECT_EQ(tracer.extent(), 0.0);
  EXPECT_EQ(tracer.secondary_ray_offset(), kMinSecondaryRayOffsetMm);
  EXPECT_EQ(tracer.name(), "mesh");
  const std::vector<Ray> rays(20, Ray{{0, 0, 0}, {0, 0, 1}, 0.0, 1e9});
  for (const SurfaceHit& h : trace(tracer, rays)) EXPECT_FALSE(h.hit);
  for (std::uint8_t o : occlusion(tracer, rays)) EXPECT_EQ(o, 0);
  std::vector<SurfaceHit> none;
  tracer.intersect({}, none);  // an empty batch is fine too
}

TEST(MeshTracer, SecondaryRayOffsetFollowsTheFormula) {
  EXPECT_EQ(secondary_ray_offset_for(0.0, 0.0), kMinSecondaryRayOffsetMm);
  // 300 mm colon: 3e-4 + 4 ulp(150) = 3e-4 + 4 · 2^-16.
  EXPECT_NEAR(secondary_ray_offset_for(300.0, 150.0), 3e-4 + 4.0 * std::ldexp(1.0, 7 - 23), 1e-15);
  const SurfaceMesh mesh = testing::make_icosphere({0, 0, 0}, kRadius, 3, Lumen::kInside);
  const MeshTracer tracer(mesh);
  EXPECT_NEAR(tracer.extent(), 2.0 * std::sqrt(3.0) * kRadius, 0.5);
  EXPECT_GE(tracer.secondary_ray_offset(), kMinSecondaryRayOffsetMm);
  EXPECT_LT(tracer.secondary_ray_offset(), 1e-3);
}

// Secondary rays leave hits at position + offset · normal (normal on the viewer's side).
std::vector<Ray> secondary_rays(const MeshTracer& tracer, const std::vector<Ray>& primary,
                                const std::vector<SurfaceHit>& hits, int per_hit, std::uint64_t seed,
                                std::vector<glm::dvec3>* normals_out = nullptr) {
  std::vector<Ray> rays;
  Rng rng(seed);
  for (std::size_t i = 0; i < hits.size(); ++i) {
    if (!hits[i].hit) continue;
    glm::dvec3 n = hits[i].geometric_normal;
    if (glm::dot(n, primary[i].direction) > 0.0) n = -n;
    const glm::dvec3 origin = hits[i].position + tracer.secondary_ray_offset() * n;
    for (int k = 0; k < per_hit; ++k) {
      rays.push_back(Ray{origin, hemisphere_direction(n, rng), 0.0, 1e9});
      if (normals_out) normals_out->push_back(n);
    }
  }
  return rays;
}

TEST(MeshTracer, SecondaryRaysFromAPlaneNeverSelfHit) {
  const glm::dvec3 pc(150.0, -120.0, 250.0);
  const glm::dvec3 u = glm::normalize(glm::dvec3(1, 0.2, 0));
  const glm::dvec3 v = glm::normalize(glm::dvec3(-0.2, 1, 0.1));
  const SurfaceMesh mesh = testing::make_plane(pc, u, v, 150.0, 48);
  const MeshTracer tracer(mesh);
  std::vector<Ray> primary;
  Rng rng(11);
  const glm::dvec3 n = glm::normalize(glm::cross(u, v));
  for (int i = 0; i < 512; ++i) {
    const glm::dvec3 target = pc + rng.uniform(-100, 100) * u + rng.uniform(-100, 100) * v;
    const glm::dvec3 eye = pc + rng.uniform(-50, 50) * u + rng.uniform(-50, 50) * v + 40.0 * n;
    primary.push_back(make_ray(eye, target - eye));
  }
  const std::vector<SurfaceHit> hits = trace(tracer, primary);
  for (const SurfaceHit& h : hits) ASSERT_TRUE(h.hit);
  const std::vector<Ray> rays = secondary_rays(tracer, primary, hits, 16, 12);
  ASSERT_EQ(rays.size(), 512u * 16u);
  const std::vector<std::uint8_t> occ = occlusion(tracer, rays);
  EXPECT_EQ(std::count(occ.begin(), occ.end(), 1), 0) << "self-hits of " << rays.size();
  const std::vector<SurfaceHit> again = trace(tracer, rays);
  EXPECT_EQ(std::count_if(again.begin(), again.end(), [](const SurfaceHit& h) { return h.hit; }), 0);
}

TEST(MeshTracer, SecondaryRaysFromASphereNeverSelfHit) {
  const glm::dvec3 c(-210.0, 95.0, 310.0);
  // Outside (a polyp): no ray leaving the convex surface can come back.
  {
    const SurfaceMesh mesh = testing::make_icosphere(c, kRadius, kSubdivisions, Lumen::kOutside);
    const MeshTracer tracer(mesh);
    std::vector<Ray> primary;
    for (const glm::dvec3& d : fibonacci_directions(600)) {
      primary.push_back(make_ray(c + 60.0 * d, -d + 0.2 * glm::dvec3(d.y, -d.x, 0.0)));
    }
    const std::vector<SurfaceHit> hits = trace(tracer, primary);
    const std::vector<Ray> rays = secondary_rays(tracer, primary, hits, 16, 21);
    ASSERT_GT(rays.size(), 500u * 16u);
    const std::vector<std::uint8_t> occ = occlusion(tracer, rays);
    EXPECT_EQ(std::count(occ.begin(), occ.end(), 1), 0) << "self-hits of " << rays.size();
  }
  // Inside (the colon): every ray crosses the sphere; it must hit the far side, at the
  // chord length 2·R·cos(angle to the normal), not its own triangle.
  {
    const SurfaceMesh mesh = testing::make_icosphere(c, kRadius, kSubdivisions, Lumen::kInside);
    const double dev = testing::icosphere_max_deviation(mesh, c, kRadius);
    const MeshTracer tracer(mesh);
    std::vector<Ray> primary;
    for (const glm::dvec3& d : fibonacci_directions(600)) primary.push_back(make_ray(c + glm::dvec3(1, 2, -3), d));
    const std::vector<SurfaceHit> hits = trace(tracer, primary);
    std::vector<glm::dvec3> normals;
    const std::vector<Ray> rays = secondary_rays(tracer, primary, hits, 16, 22, &normals);
    ASSERT_EQ(rays.size(), 600u * 16u);
    const std::vector<SurfaceHit> far = trace(tracer, rays);
    for (std::size_t i = 0; i < rays.size(); ++i) {
      ASSERT_TRUE(far[i].hit) << "secondary ray " << i;
      const double t_sphere = sphere_exit(rays[i].origin, rays[i].direction, c, kRadius);
      const double cos_n = glm::dot(rays[i].direction, normals[i]);
      if (cos_n < 0.05) continue;  // grazing chords: the bound below does not apply
      EXPECT_GT(far[i].t, 1.0) << "self-hit? secondary ray " << i;
      EXPECT_NEAR(far[i].t, t_sphere, 2.0 * dev / cos_n + 1e-6) << "secondary ray " << i;
    }
  }
}

TEST(MeshTracer, CoherentOcclusionGivesTheSameResults) {
  // Rays from points inside a sphere, some ending before the wall and some beyond it,
  // some empty: occluded_coherent (Embree's coherent hint) must answer as occluded.
  const glm::dvec3 c(-30.0, 45.0, 120.0);
  const SurfaceMesh mesh = testing::make_icosphere(c, kRadius, kSubdivisions, Lumen::kInside);
  const MeshTracer tracer(mesh);
  Rng rng(31);
  std::vector<Ray> rays;
  for (const glm::dvec3& d : fibonacci_directions(997)) {
    const glm::dvec3 origin = c + glm::dvec3(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3));
    const double tfar = rng.uniform(-1.0, 2.0 * kRadius);  // negative: empty interval
    rays.push_back(make_ray(origin, d, 0.0, tfar));
  }
  const std::vector<std::uint8_t> plain = occlusion(tracer, rays);
  std::vector<std::uint8_t> coherent(rays.size(), 2);
  tracer.occluded_coherent(rays, coherent);
  EXPECT_EQ(coherent, plain);
  const auto blocked = std::count(plain.begin(), plain.end(), 1);
  EXPECT_GT(blocked, 100) << "rays reaching the wall";
  EXPECT_LT(blocked, static_cast<long>(rays.size()) - 100) << "rays ending before it";
}

TEST(MeshTracer, OcclusionRaysThroughAThinClosedPlateAreBlocked) {
  const glm::dvec3 lo(80.0, -60.0, 200.0);
  const glm::dvec3 hi(120.0, -20.0, 200.5);  // 0.5 mm thick
  const SurfaceMesh mesh = testing::make_box(lo, hi);
  const MeshTracer tracer(mesh);
  Rng rng(5);
  std::vector<Ray> through, beside, short_of;
  for (int i = 0; i < 256; ++i) {
    const glm::dvec3 target(rng.uniform(lo.x + 1, hi.x - 1), rng.uniform(lo.y + 1, hi.y - 1),
                            200.25);
    const glm::dvec3 from = target + glm::dvec3(rng.uniform(-10, 10), rng.uniform(-10, 10), 30.0);
    const glm::dvec3 d = glm::normalize(target - from);
    const double to_target = glm::length(target - from);
    through.push_back(Ray{from, d, 0.0, 2.0 * to_target});          // crosses both faces
    short_of.push_back(Ray{from, d, 0.0, (from.z - hi.z) / -d.z - 0.1});  // stops above it
    beside.push_back(Ray{from + glm::dvec3(60.0, 0, 0), d, 0.0, 2.0 * to_target});
  }
  auto count = [](const std::vector<std::uint8_t>& v) { return std::count(v.begin(), v.end(), 1); };
  EXPECT_EQ(count(occlusion(tracer, through)), 256);
  EXPECT_EQ(count(occlusion(tracer, short_of)), 0);
  EXPECT_EQ(count(occlusion(tracer, beside)), 0);

  // From hits on the bottom face, offset along its (downward) normal, back up through
  // the plate: the offset is far smaller than the thickness, so the plate blocks them;
  // away from the plate nothing does.
  std::vector<Ray> up;
  for (int i = 0; i < 256; ++i) {
    up.push_back(Ray{{rng.uniform(lo.x + 1, hi.x - 1), rng.uniform(lo.y + 1, hi.y - 1), 180.0},
                     {0, 0, 1}, 0.0, 1e9});
  }
  const std::vector<SurfaceHit> bottom = trace(tracer, up);
  std::vector<Ray> back_up, away;
  for (std::size_t i = 0; i < up.size(); ++i) {
    ASSERT_TRUE(bottom[i].hit);
    ASSERT_NEAR(bottom[i].position.z, lo.z, 1e-9);
    ASSERT_NEAR(bottom[i].geometric_normal.z, -1.0, 1e-12);
    const glm::dvec3 o = bottom[i].position + tracer.secondary_ray_offset() * bottom[i].geometric_normal;
    const glm::dvec3 tilt(rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), 1.0);
    back_up.push_back(Ray{o, glm::normalize(tilt), 0.0, 50.0});
    away.push_back(Ray{o, glm::normalize(glm::dvec3(tilt.x, tilt.y, -1.0)), 0.0, 50.0});
  }
  EXPECT_EQ(count(occlusion(tracer, back_up)), 256);
  EXPECT_EQ(count(occlusion(tracer, away)), 0);
}

TEST(MeshTracer, InterpolatesFloatAttributesAndTakesTheNearestLabel) {
  const glm::dvec3 pc(30.0, 40.0, -50.0);
  SurfaceMesh mesh = testing::make_plane(pc, {1, 0, 0}, {0, 1, 0}, 20.0, 10);
  const auto si = ensure_vertex_property<float>(mesh, vertex_property::kShapeIndex);
  const auto label = ensure_vertex_property<int>(mesh, vertex_property::kContrast);
  const auto wt = ensure_vertex_property<float>(mesh, "my_thickness");
  // A linear field is reproduced exactly by barycentric interpolation; labels by x cell.
  auto field = [&](const glm::dvec3& p) { return 0.5 + 0.01 * (p.x - pc.x) - 0.02 * (p.y - pc.y); };
  for (const auto vh : mesh.vertices()) {
    const auto& p = mesh.point(vh);
    const glm::dvec3 q(p[0], p[1], p[2]);
    mesh.property(si, vh) = static_cast<float>(field(q));
    mesh.property(wt, vh) = 2.5f;
    mesh.property(label, vh) = vh.idx() + 1;
  }
  MeshTracerOptions options;
  options.attributes = default_attribute_bindings(AttributeMask{Attribute::kShapeIndex, Attribute::kContrast});
  options.attributes.push_back({Attribute::kWallThickness, "my_thickness"});
  const MeshTracer tracer(mesh, options);
  Rng rng(3);
  std::vector<Ray> rays;
  for (int i = 0; i < 200; ++i) {
    rays.push_back(Ray{pc + glm::dvec3(rng.uniform(-19, 19), rng.uniform(-19, 19), 10.0), {0, 0, -1}, 0, 1e9});
  }
  const std::vector<SurfaceHit> hits = trace(tracer, rays);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const SurfaceHit& h = hits[i];
    ASSERT_TRUE(h.hit);
    ASSERT_TRUE(h.attributes.has(Attribute::kShapeIndex));
    ASSERT_TRUE(h.attributes.has(Attribute::kContrast));
    ASSERT_TRUE(h.attributes.has(Attribute::kWallThickness));
    EXPECT_FALSE(h.attributes.has(Attribute::kCurvedness));
    EXPECT_NEAR(h.attributes.get(Attribute::kShapeIndex), field(h.position), 1e-6)
        << "at " << h.position.x << ", " << h.position.y;
    EXPECT_FLOAT_EQ(h.attributes.get(Attribute::kWallThickness), 2.5f);
    // The primitive is the OpenMesh face, the barycentrics its corners in add_face order.
    const auto fh = mesh.face_handle(static_cast<int>(h.primitive));
    const auto h0 = mesh.halfedge_handle(fh);
    const auto h1 = mesh.next_halfedge_handle(h0);
    const auto h2 = mesh.next_halfedge_handle(h1);
    auto corner = [&](OpenMesh::HalfedgeHandle heh) {
      const auto& q = mesh.point(mesh.to_vertex_handle(heh));
      return glm::dvec3(q[0], q[1], q[2]);
    };
    const double bu = h.barycentric.x, bv = h.barycentric.y;
    const glm::dvec3 from_corners = (1.0 - bu - bv) * corner(h0) + bu * corner(h1) + bv * corner(h2);
    EXPECT_LT(glm::length(from_corners - h.position), 1e-9) << "ray " << i;
    // Nearest vertex on the grid (4 mm spacing): round the local coordinates.
    const int ix = static_cast<int>(std::lround((h.position.x - pc.x + 20.0) / 4.0));
    const int iy = static_cast<int>(std::lround((h.position.y - pc.y + 20.0) / 4.0));
    EXPECT_EQ(h.attributes.get(Attribute::kContrast), static_cast<float>(iy * 11 + ix + 1))
        << "at " << h.position.x << ", " << h.position.y;
  }
}

// Marching cubes of a tissue ball (radius 6 mm, anisotropic voxels) in air.
IsoSurface ball_iso_surface() {
  VolumeGeometry g;
  g.dims = {26, 24, 20};
  g.spacing = {0.7, 0.8, 1.0};
  g.origin = {100.0, -50.0, 200.0};
  Volume v(g, -1000.0f);
  const glm::dvec3 centre = g.world_from_voxel(glm::dvec3(12.5, 11.5, 9.5));
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i) {
        const double r = glm::length(g.world_from_voxel(glm::dvec3(i, j, k)) - centre);
        v.at(i, j, k) = static_cast<float>(std::clamp(-650.0 + 200.0 * (6.0 - r), -1000.0, 100.0));
      }
  MarchingCubesOptions options;
  options.iso = -650.0f;
  return marching_cubes(v, options);
}

TEST(MeshBvh, BuiltFromMarchingCubesGivesTheHitsOfTheOpenMeshSurface) {
  const IsoSurface iso = ball_iso_surface();
  ASSERT_GT(iso.triangle_count(), 500u);
  const MeshTracer from_mesh(to_surface_mesh(iso));
  const MeshTracer from_iso(std::make_shared<const MeshBvh>(iso, EmbreeSceneOptions{}), nullptr, {});
  EXPECT_EQ(from_iso.triangle_count(), iso.triangle_count());
  EXPECT_EQ(from_iso.vertex_count(), iso.vertex_count());
  EXPECT_EQ(from_iso.anchor(), from_mesh.anchor());
  EXPECT_EQ(from_iso.secondary_ray_offset(), from_mesh.secondary_ray_offset());
  // Rays from around the ball towards random points near its centre: every field of
  // every hit record must be identical, the primitive ids included.
  const glm::dvec3 centre = from_mesh.anchor();
  Rng rng(11);
  std::vector<Ray> rays;
  for (int i = 0; i < 400; ++i) {
    const glm::dvec3 o = centre + glm::dvec3(rng.uniform(-15, 15), rng.uniform(-15, 15), rng.uniform(-15, 15));
    const glm::dvec3 target = centre + glm::dvec3(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3));
    rays.push_back(Ray{o, glm::normalize(target - o), 0.0, 1e9});
  }
  const std::vector<SurfaceHit> a = trace(from_mesh, rays);
  const std::vector<SurfaceHit> b = trace(from_iso, rays);
  int hits = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    ASSERT_EQ(a[i].hit, b[i].hit) << "ray " << i;
    if (!a[i].hit) continue;
    ++hits;
    EXPECT_EQ(a[i].primitive, b[i].primitive) << "ray " << i;
    EXPECT_EQ(a[i].t, b[i].t) << "ray " << i;
    EXPECT_EQ(a[i].position, b[i].position) << "ray " << i;
    EXPECT_EQ(a[i].normal, b[i].normal) << "ray " << i;
    EXPECT_EQ(a[i].geometric_normal, b[i].geometric_normal) << "ray " << i;
  }
  EXPECT_GT(hits, 300) << "rays from outside aimed at the ball's core must mostly hit it";
}

TEST(MeshBvh, TracersWithDifferentAttributesShareOneBvh) {
  const IsoSurface iso = ball_iso_surface();
  SurfaceMesh mesh = to_surface_mesh(iso);
  const auto si = ensure_vertex_property<float>(mesh, vertex_property::kShapeIndex);
  for (const auto vh : mesh.vertices()) mesh.property(si, vh) = 0.25f;
  const auto bvh = std::make_shared<const MeshBvh>(iso, EmbreeSceneOptions{});
  const MeshTracer plain(bvh, nullptr, {});
  const MeshTracer with_si(bvh, &mesh, default_attribute_bindings(AttributeMask{Attribute::kShapeIndex}));
  EXPECT_EQ(plain.bvh(), with_si.bvh());
  const std::vector<Ray> rays = {Ray{bvh->anchor() + glm::dvec3(0, 0, -20), {0, 0, 1}, 0.0, 1e9}};
  const SurfaceHit h = trace(with_si, rays)[0];
  ASSERT_TRUE(h.hit);
  EXPECT_FLOAT_EQ(h.attributes.get(Attribute::kShapeIndex), 0.25f);
  EXPECT_FALSE(trace(plain, rays)[0].attributes.has(Attribute::kShapeIndex));
  // A mesh of another surface cannot lend its properties to this BVH.
  const SurfaceMesh other = testing::make_plane({0, 0, 0}, {1, 0, 0}, {0, 1, 0}, 5.0, 2);
  EXPECT_THROW(MeshTracer(bvh, &other, default_attribute_bindings(AttributeMask{Attribute::kShapeIndex})),
               InvalidInput);
  EXPECT_THROW(MeshTracer(nullptr, nullptr, {}), InvalidInput);
}

TEST(MeshTracer, RejectsMissingOrMistypedPropertiesAndDeletedFaces) {
  SurfaceMesh mesh = testing::make_plane({0, 0, 0}, {1, 0, 0}, {0, 1, 0}, 10.0, 2);
  ensure_vertex_property<float>(mesh, vertex_property::kContrast);  // should be int
  MeshTracerOptions options;
  options.attributes = {{Attribute::kCurvedness, vertex_property::kCurvedness}};
  try {
    MeshTracer t(mesh, options);
    FAIL() << "missing property accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("curvedness"), std::string::npos) << e.what();
  }
  options.attributes = {{Attribute::kContrast, vertex_property::kContrast}};
  try {
    MeshTracer t(mesh, options);
    FAIL() << "float contrast accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("int"), std::string::npos) << e.what();
  }
  options.attributes = {{Attribute::kDisplacement, "d"}, {Attribute::kDisplacement, "d"}};
  ensure_vertex_property<float>(mesh, "d");
  EXPECT_THROW((MeshTracer{mesh, options}), InvalidInput);

  mesh.request_face_status();
  mesh.request_edge_status();
  mesh.request_halfedge_status();
  mesh.request_vertex_status();
  mesh.delete_face(*mesh.faces().begin(), false);
  EXPECT_THROW(MeshTracer{mesh}, InvalidInput);
}

TEST(EmbreeDevice, TurnsEmbreeErrorsIntoExceptionsWithEmbreesMessage) {
  const EmbreeDevice device;
  device.check("nothing");  // no error pending: no throw
  // Provoke an error through the raw handle, as a future call site might.
  RTCGeometry g = rtcNewGeometry(device.handle(), static_cast<RTCGeometryType>(99));
  EXPECT_EQ(g, nullptr);
  try {
    device.check("rtcNewGeometry(99)");
    FAIL() << "Embree error not reported";
  } catch (const EmbreeError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("rtcNewGeometry(99)"), std::string::npos) << what;
    EXPECT_NE(what.find("invalid geometry type"), std::string::npos) << what;
  }
  device.check("after the error was taken");  // cleared
  EXPECT_THROW(EmbreeDevice("threads=abc"), EmbreeError);
}

TEST(EmbreeScene, RejectsBadIndicesAndNonFiniteVertices) {
  auto device = std::make_shared<const EmbreeDevice>();
  EmbreeScene scene(device, {});
  const std::vector<glm::vec3> v = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const std::vector<std::array<std::uint32_t, 3>> bad = {{0, 1, 3}};
  EXPECT_THROW(scene.add_triangle_mesh(v, bad), InvalidInput);
  const std::vector<glm::vec3> nan_v = {{0, 0, 0}, {1, std::nanf(""), 0}, {0, 1, 0}};
  const std::vector<std::array<std::uint32_t, 3>> good = {{0, 1, 2}};
  EXPECT_THROW(scene.add_triangle_mesh(nan_v, good), InvalidInput);
  EXPECT_NE(scene.add_triangle_mesh(v, good), RTC_INVALID_GEOMETRY_ID);
  scene.commit();
  EXPECT_EQ(scene.triangle_count(), 1u);
  EXPECT_THROW(scene.add_triangle_mesh(v, good), InternalError);
}

}  // namespace
}  // namespace colonray
