// The implicit ray path (render/implicit_tracer.h, render/minmax_bricks.h): min/max
// bricks against brute force, depths against analytic planes, spheres and cylinders,
// against a brute-force root of the trilinear interpolant, and against the mesh path.
#include "render/implicit_tracer.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include "render/camera.h"
#include "render/film.h"
#include "render/integrator.h"
#include "render/mesh_tracer.h"
#include "render/minmax_bricks.h"
#include "render/shading.h"
#include "src/core/errors.h"
#include "src/core/random.h"
#include "tests/implicit_fixtures.h"

namespace colonray {
namespace {

using testing::brute_force_crossing;
using testing::make_geometry;
using testing::sample_field;
using testing::voxels_per_mm;

constexpr double kPi = std::numbers::pi;
constexpr float kIso = -650.0f;
constexpr RootMode kAllModes[] = {RootMode::kExact, RootMode::kIsvr, RootMode::kMidpoint,
                                  RootMode::kLinear};

std::string str(const glm::dvec3& v) {
  char buf[128];
  std::snprintf(buf, sizeof buf, "(%.9g, %.9g, %.9g)", v.x, v.y, v.z);
  return buf;
}

std::string str(const Ray& r) { return "ray from " + str(r.origin) + " dir " + str(r.direction); }

double angle_degrees(const glm::dvec3& a, const glm::dvec3& b) {
  return std::acos(std::clamp(glm::dot(a, b), -1.0, 1.0)) * 180.0 / kPi;
}

glm::dvec3 random_unit(Rng& rng) {
  for (;;) {
    const glm::dvec3 d(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    const double l = glm::length(d);
    if (l > 1e-3 && l <= 1.0) return d / l;
  }
}

ImplicitOptions with_mode(RootMode mode) {
  ImplicitOptions o;
  o.mode = mode;
  return o;
}

// A sphere of tissue (a polyp, lumen outside) or of air (lumen inside) as a distance
// field of slope `gradient` HU/mm around the iso-value.
auto sphere_field(const glm::dvec3& c, double radius, bool lumen_inside, double gradient = 100.0) {
  return [=](const glm::dvec3& p) {
    const double d = glm::length(p - c) - radius;
    return kIso + gradient * (lumen_inside ? d : -d);
  };
}

// Far root of |o + t d − c| = R for o inside the sphere.
double sphere_exit(const glm::dvec3& o, const glm::dvec3& d, const glm::dvec3& c, double r) {
  const glm::dvec3 oc = o - c;
  const double b = glm::dot(oc, d);
  return -b + std::sqrt(b * b - (glm::dot(oc, oc) - r * r));
}

// The bound on the distance between the trilinear interpolant's iso-surface and a
// sphere of radius R sampled as a distance field: the interpolation error of f is at
// most (1/8)·Σ h_a²·max|∂²f/∂x_a²| ≤ G·Σ h_a² / (8·r_min) with r_min = R − |h| the
// smallest radius in a cell the surface passes through, and |∇f| = G.
double sphere_sampling_bound(const glm::dvec3& spacing, double radius) {
  return glm::dot(spacing, spacing) / (8.0 * (radius - glm::length(spacing)));
}

std::vector<SurfaceHit> trace_all(const SurfaceTracer& tracer, const std::vector<Ray>& rays) {
  std::vector<SurfaceHit> hits(rays.size());
  tracer.intersect(rays, hits);
  return hits;
}

std::vector<std::uint8_t> occlusion(const SurfaceTracer& tracer, const std::vector<Ray>& rays) {
  std::vector<std::uint8_t> result(rays.size(), 2);
  tracer.occluded(rays, result);
  return result;
}

// ---- min/max bricks ------------------------------------------------------------------

std::shared_ptr<const Volume> random_volume(const glm::ivec3& dims, std::uint64_t seed) {
  auto v = std::make_shared<Volume>(make_geometry(dims, {1.0, 1.0, 1.0}));
  Rng rng(seed);
  for (float& s : v->samples()) s = static_cast<float>(rng.uniform(-1000.0, 1000.0));
  return v;
}

TEST(MinMaxBricks, MatchBruteForceForEveryBrickSize) {
  const auto volume = random_volume({19, 13, 10}, 1);
  for (int B : {1, 3, 8, 32}) {
    const MinMaxBricks bricks(*volume, B);
    const glm::ivec3 cells(18, 12, 9);
    EXPECT_EQ(bricks.cell_dims(), cells);
    EXPECT_EQ(bricks.brick_dims(), (cells + (B - 1)) / B) << "B " << B;
    for (int bz = 0; bz < bricks.brick_dims().z; ++bz) {
      for (int by = 0; by < bricks.brick_dims().y; ++by) {
        for (int bx = 0; bx < bricks.brick_dims().x; ++bx) {
          float lo = std::numeric_limits<float>::infinity(), hi = -lo;
          // Samples touching cells bx·B .. min(bx·B + B, cells) − 1: up to one more.
          for (int k = bz * B; k <= std::min(bz * B + B, cells.z); ++k)
            for (int j = by * B; j <= std::min(by * B + B, cells.y); ++j)
              for (int i = bx * B; i <= std::min(bx * B + B, cells.x); ++i) {
                lo = std::min(lo, volume->at(i, j, k));
                hi = std::max(hi, volume->at(i, j, k));
              }
          ASSERT_EQ(bricks.min(bx, by, bz), lo) << "B " << B << " brick " << bx << "," << by << "," << bz;
          ASSERT_EQ(bricks.max(bx, by, bz), hi) << "B " << B << " brick " << bx << "," << by << "," << bz;
          EXPECT_EQ(bricks.may_contain(bx, by, bz, 0.0f), lo < 0.0f && 0.0f <= hi);
        }
      }
    }
  }
}

TEST(MinMaxBricks, IdenticalForOneAndTwoThreads) {
  const auto volume = random_volume({70, 41, 37}, 2);
  std::unique_ptr<MinMaxBricks> one, two;
  tbb::task_arena(1).execute([&] { one = std::make_unique<MinMaxBricks>(*volume, 4); });
  tbb::task_arena(2).execute([&] { two = std::make_unique<MinMaxBricks>(*volume, 4); });
  ASSERT_EQ(one->brick_count(), two->brick_count());
  for (std::size_t b = 0; b < one->brick_count(); ++b) {
    ASSERT_EQ(one->min(b), two->min(b)) << "brick " << b;
    ASSERT_EQ(one->max(b), two->max(b)) << "brick " << b;
  }
}

TEST(MinMaxBricks, NanSamplesAreIgnoredAndBadInputThrows) {
  auto volume = std::make_shared<Volume>(make_geometry({5, 5, 5}, {1, 1, 1}), -1000.0f);
  volume->at(1, 1, 1) = std::nanf("");
  volume->at(2, 1, 1) = 40.0f;
  const MinMaxBricks bricks(*volume, 8);
  ASSERT_EQ(bricks.brick_count(), 1u);
  EXPECT_EQ(bricks.min(0, 0, 0), -1000.0f);
  EXPECT_EQ(bricks.max(0, 0, 0), 40.0f);
  // All NaN: the empty range, which contains nothing.
  const Volume all_nan(make_geometry({3, 3, 3}, {1, 1, 1}), std::nanf(""));
  const MinMaxBricks empty(all_nan, 8);
  EXPECT_FALSE(empty.may_contain(0, 0, 0, 0.0f));
  EXPECT_FALSE(empty.may_reach_inside(0, 0.0f));
  EXPECT_FALSE(empty.may_reach_outside(0, 0.0f));
  EXPECT_THROW(MinMaxBricks(Volume(make_geometry({4, 1, 4}, {1, 1, 1})), 8), InvalidInput);
  EXPECT_THROW(MinMaxBricks(*volume, 0), InvalidInput);
}

// ---- planes: the trilinear interpolant of a linear field is the field ------------------

struct PlaneCase {
  const char* name;
  VolumeGeometry geometry;
};

std::vector<PlaneCase> plane_geometries() {
  const glm::dmat3 oblique = testing::rotation({1, 2, 3}, 0.6);
  glm::dmat3 reflected = testing::rotation({-1, 1, 0.5}, 1.1);
  reflected[1] = -reflected[1];  // determinant −1
  return {
      {"identity", make_geometry({24, 24, 24}, {1.0, 1.0, 1.0})},
      {"anisotropic", make_geometry({30, 28, 22}, {0.7, 0.7, 1.0}, {-10.0, 5.0, 3.0})},
      {"oblique", make_geometry({24, 24, 24}, {0.8, 1.1, 0.9}, {4.0, -7.0, 2.0}, oblique)},
      {"reflected", make_geometry({24, 24, 24}, {1.0, 1.0, 1.5}, {-3.0, 2.0, 40.0}, reflected)},
      {"far", make_geometry({24, 24, 24}, {0.9, 0.9, 1.2}, {1e5, -1e5, 1e5})},
  };
}

TEST(ImplicitTracer, PlaneDepthIsAnalyticForAnySpacingAndDirectionMatrix) {
  const glm::dvec3 n = glm::normalize(glm::dvec3(0.3, -0.5, 0.8));
  constexpr double kGradient = 500.0;  // HU/mm: float samples then place the plane to ~1e-7 mm
  for (const PlaneCase& pc : plane_geometries()) {
    const VolumeGeometry& g = pc.geometry;
    const glm::dvec3 centre = g.world_from_voxel(glm::dvec3(g.dims - 1) * 0.5);
    const double d = glm::dot(n, centre);
    const auto volume = sample_field(g, [&](const glm::dvec3& p) { return kIso + kGradient * (glm::dot(n, p) - d); });
    // Tangent axes of the plane.
    const glm::dvec3 u = glm::normalize(glm::cross(n, glm::dvec3(1, 0, 0)));
    const glm::dvec3 v = glm::cross(n, u);
    for (RootMode mode : kAllModes) {
      const ImplicitTracer tracer(volume, kIso, with_mode(mode));
      Rng rng(77);
      double max_error_vox = 0.0;
      for (int i = 0; i < 300; ++i) {
        const glm::dvec3 eye = centre - 6.0 * n + rng.uniform(-3, 3) * u + rng.uniform(-3, 3) * v;
        const glm::dvec3 target = centre + rng.uniform(-4, 4) * u + rng.uniform(-4, 4) * v;
        const Ray ray{eye, glm::normalize(target - eye), 0.0, 1e9};
        const SurfaceHit hit = tracer.trace(ray);
        ASSERT_TRUE(hit.hit) << pc.name << " " << root_mode_name(mode) << " " << str(ray);
        const double error_vox = std::abs(hit.t - glm::length(target - eye)) * voxels_per_mm(g, ray.direction);
        max_error_vox = std::max(max_error_vox, error_vox);
        // Midpoint: within half a cell segment (at most half the cell diagonal).
        const double allowed = mode == RootMode::kMidpoint ? 0.5 * std::sqrt(3.0) : 1e-6;
        ASSERT_LE(error_vox, allowed) << pc.name << " " << root_mode_name(mode) << " " << str(ray);
        // Normals into the lumen (f < iso is where n·p < d): −n, both of them.
        ASSERT_LT(angle_degrees(hit.normal, -n), 1e-4) << pc.name << " " << str(ray);
        ASSERT_LT(angle_degrees(hit.geometric_normal, -n), 1e-4) << pc.name << " " << str(ray);
        ASSERT_NEAR(glm::length(hit.position - (ray.origin + hit.t * ray.direction)), 0.0, 1e-9);
        ASSERT_LT(hit.primitive, static_cast<std::uint32_t>((g.dims.x - 1) * (g.dims.y - 1) * (g.dims.z - 1)));
      }
      std::printf("  plane %-11s %-8s max depth error %.3g voxel\n", pc.name,
                  std::string(root_mode_name(mode)).c_str(), max_error_vox);
    }
  }
}

TEST(ImplicitTracer, RaysOnTheGridsFacesAndEdgesAreClippedWithoutNaN) {
  // f linear in y, the surface at y index 6. Rays along +y with exactly zero x and z
  // components lying on the box faces x = 0 and x = n − 1, on its edges (placed in world
  // mm, so a rounding error off them in index space), and 1e-6 voxel outside: on or
  // inside the box they hit at the analytic depth, outside they miss.
  const VolumeGeometry g = make_geometry({9, 12, 7}, {1.0, 0.8, 1.2}, {2.0, -3.0, 5.0});
  const double y_surface = g.world_from_voxel({0, 6, 0}).y;
  const auto volume = sample_field(g, [&](const glm::dvec3& p) { return kIso + 200.0 * (p.y - y_surface); });
  const ImplicitTracer tracer(volume, kIso);
  struct Case {
    glm::dvec3 start_index;
    bool hits;
  };
  const Case cases[] = {
      {{0.0, 1.0, 3.0}, true},   {{8.0, 1.0, 3.0}, true},  {{0.0, 1.0, 0.0}, true},
      {{8.0, 1.0, 6.0}, true},   {{4.0, -3.0, 6.0}, true}, {{0.0, 11.0, 3.0}, false},  // beyond the surface, inside tissue going out
      {{-1e-6, 1.0, 3.0}, false}, {{8.0 + 1e-6, 1.0, 3.0}, false}, {{4.0, 1.0, -1e-6}, false},
  };
  for (const Case& c : cases) {
    const Ray ray{g.world_from_voxel(c.start_index), {0.0, 1.0, 0.0}, 0.0, 1e9};
    const SurfaceHit hit = tracer.trace(ray);
    ASSERT_EQ(hit.hit, c.hits) << "start index " << str(c.start_index);
    std::vector<std::uint8_t> occ(1);
    tracer.occluded({&ray, 1}, occ);
    EXPECT_EQ(occ[0], c.hits ? 1 : 0) << "start index " << str(c.start_index);
    if (!hit.hit) {
      EXPECT_TRUE(std::isinf(hit.t));
      continue;
    }
    EXPECT_NEAR(hit.t, y_surface - ray.origin.y, 1e-9) << "start index " << str(c.start_index);
    EXPECT_NEAR(hit.normal.y, -1.0, 1e-9);
    EXPECT_NEAR(hit.geometric_normal.y, -1.0, 1e-9);
  }
}

TEST(ImplicitTracer, PrimitiveIsTheCellHoldingTheHit) {
  const VolumeGeometry g = make_geometry({20, 17, 15}, {0.7, 0.8, 1.3}, {5, 6, 7});
  const auto volume = sample_field(g, sphere_field(g.world_from_voxel({9.3, 8.1, 7.2}), 6.0, false));
  const ImplicitTracer tracer(volume, kIso);
  Rng rng(5);
  const glm::dvec3 eye = g.world_from_voxel({9.3, 8.1, 0.5});
  int hits = 0;
  for (int i = 0; i < 400; ++i) {
    const Ray ray{eye, glm::normalize(glm::dvec3(rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), 1.0)), 0, 1e9};
    const SurfaceHit hit = tracer.trace(ray);
    if (!hit.hit) continue;
    ++hits;
    const glm::dvec3 index = g.voxel_from_world(hit.position);
    const std::uint32_t cells_x = 19, cells_y = 16;
    const glm::ivec3 cell(static_cast<int>(hit.primitive % cells_x),
                          static_cast<int>((hit.primitive / cells_x) % cells_y),
                          static_cast<int>(hit.primitive / (cells_x * cells_y)));
    for (int a = 0; a < 3; ++a) {
      EXPECT_GE(index[a], cell[a] - 1e-9) << str(ray) << " axis " << a;
      EXPECT_LE(index[a], cell[a] + 1 + 1e-9) << str(ray) << " axis " << a;
    }
  }
  EXPECT_GT(hits, 300);
}

// ---- spheres and cylinders -----------------------------------------------------------

TEST(ImplicitTracer, SphereMatchesTheTrilinearRootAndTheAnalyticSphere) {
  // A polyp (tissue inside) of radius 10 mm in an oblique, anisotropic grid, seen from
  // outside: exact-mode depths within 1e-3 voxel of the brute-force root of the
  // trilinear interpolant, and within the sampling bound of the analytic sphere.
  const glm::dvec3 spacing(0.9, 1.0, 1.2);
  const VolumeGeometry g =
      make_geometry({34, 32, 28}, spacing, {-14.0, -15.0, -16.0}, testing::rotation({0.2, 1, -0.4}, 0.35));
  const glm::dvec3 c = g.world_from_voxel({16.3, 15.6, 13.4});
  constexpr double kRadius = 10.0;
  const auto volume = sample_field(g, sphere_field(c, kRadius, false));
  const ImplicitTracer tracer(volume, kIso);
  const double bound = sphere_sampling_bound(spacing, kRadius);
  Rng rng(11);
  double max_vs_trilinear = 0.0, max_vs_sphere = 0.0, max_normal_deg = 0.0;
  int hits = 0;
  for (int i = 0; i < 400; ++i) {
    // From 14 mm off the centre (inside the grid, in the lumen) at a point within 0.85 R
    // of the centre: a clear hit, no grazing.
    const glm::dvec3 eye = c + 14.0 * random_unit(rng);
    const glm::dvec3 target = c + 0.85 * kRadius * rng.uniform() * random_unit(rng);
    const glm::dvec3 dir = glm::normalize(target - eye);
    const Ray ray{eye, dir, 0.0, 1e9};
    const SurfaceHit hit = tracer.trace(ray);
    ASSERT_TRUE(hit.hit) << str(ray);
    ++hits;
    const auto reference = brute_force_crossing(*volume, kIso, ray, 0.01, 40.0);
    ASSERT_TRUE(reference.has_value()) << str(ray);
    const double vox = voxels_per_mm(g, dir);
    max_vs_trilinear = std::max(max_vs_trilinear, std::abs(hit.t - *reference) * vox);
    EXPECT_LE(std::abs(hit.t - *reference) * vox, 1e-3) << str(ray);
    const double radial = glm::length(hit.position - c) - kRadius;
    max_vs_sphere = std::max(max_vs_sphere, std::abs(radial));
    EXPECT_LE(std::abs(radial), 1.05 * bound + 1e-6) << str(ray) << " bound " << bound;
    // Normals point out of the polyp, into the lumen, close to the radial direction.
    const glm::dvec3 outward = glm::normalize(hit.position - c);
    EXPECT_NEAR(glm::length(hit.normal), 1.0, 1e-12);
    EXPECT_NEAR(glm::length(hit.geometric_normal), 1.0, 1e-12);
    max_normal_deg = std::max(max_normal_deg, angle_degrees(hit.normal, outward));
    EXPECT_LT(angle_degrees(hit.normal, outward), 3.0) << str(ray);
    EXPECT_LT(angle_degrees(hit.geometric_normal, outward), 6.0) << str(ray);
  }
  std::printf("  sphere R 10: %d hits, max |t - trilinear root| %.3g voxel, max radial error %.3g mm "
              "(bound %.3g), max shading-normal angle %.3g deg\n",
              hits, max_vs_trilinear, max_vs_sphere, bound, max_normal_deg);
}

TEST(ImplicitTracer, CylinderFromInsideMatchesTheAnalyticTube) {
  // An air tube of radius 8 mm along an oblique axis (the colon from inside).
  const glm::dvec3 spacing(0.7, 0.7, 1.0);
  const VolumeGeometry g = make_geometry({40, 40, 34}, spacing, {100.0, -50.0, 300.0});
  const glm::dvec3 centre = g.world_from_voxel({19.5, 19.5, 16.5});
  const glm::dvec3 axis = glm::normalize(glm::dvec3(0.1, -0.15, 1.0));
  constexpr double kRadius = 8.0;
  const auto volume = sample_field(g, [&](const glm::dvec3& p) {
    const glm::dvec3 q = p - centre;
    const double r = glm::length(q - glm::dot(q, axis) * axis);
    return kIso + 100.0 * (r - kRadius);
  });
  const ImplicitTracer tracer(volume, kIso);
  // Cylinder curvature is 1/R across the axis and 0 along it: the sphere bound applies.
  const double bound = sphere_sampling_bound(spacing, kRadius);
  Rng rng(3);
  double max_radial = 0.0;
  for (int i = 0; i < 400; ++i) {
    const glm::dvec3 eye = centre + glm::dvec3(rng.uniform(-3, 3), rng.uniform(-3, 3), 0.0);
    // Directions mostly across the tube so that they meet the wall inside the grid.
    glm::dvec3 dir = random_unit(rng);
    dir = glm::normalize(dir - 0.8 * glm::dot(dir, axis) * axis);
    const Ray ray{eye, dir, 0.0, 1e9};
    const SurfaceHit hit = tracer.trace(ray);
    ASSERT_TRUE(hit.hit) << str(ray);
    const glm::dvec3 q = hit.position - centre;
    const glm::dvec3 radial_vec = q - glm::dot(q, axis) * axis;
    const double radial = glm::length(radial_vec) - kRadius;
    max_radial = std::max(max_radial, std::abs(radial));
    EXPECT_LE(std::abs(radial), 1.05 * bound + 1e-6) << str(ray);
    // Into the lumen: towards the axis.
    EXPECT_LT(glm::dot(hit.normal, radial_vec), 0.0) << str(ray);
    EXPECT_LT(glm::dot(hit.geometric_normal, ray.direction), 0.0) << str(ray);
  }
  std::printf("  tube R 8 (0.7 x 0.7 x 1.0 mm): max radial error %.3g mm, bound %.3g\n", max_radial, bound);
}

TEST(ImplicitTracer, ModesRankByAccuracyOnASphere) {
  const VolumeGeometry g = make_geometry({30, 30, 30}, {1.0, 1.0, 1.0});
  const glm::dvec3 c(14.6, 14.2, 15.1);
  const auto volume = sample_field(g, sphere_field(c, 10.0, true));  // lumen inside
  std::vector<Ray> rays;
  Rng rng(8);
  for (int i = 0; i < 2000; ++i) rays.push_back(Ray{c + glm::dvec3(rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-2, 2)), random_unit(rng), 0.0, 1e9});
  const std::vector<SurfaceHit> exact = trace_all(ImplicitTracer(volume, kIso), rays);
  double rms[4] = {};
  for (int m = 0; m < 4; ++m) {
    const std::vector<SurfaceHit> hits = trace_all(ImplicitTracer(volume, kIso, with_mode(kAllModes[m])), rays);
    double sum = 0.0;
    for (std::size_t i = 0; i < rays.size(); ++i) {
      ASSERT_TRUE(exact[i].hit && hits[i].hit) << root_mode_name(kAllModes[m]) << " " << str(rays[i]);
      sum += (hits[i].t - exact[i].t) * (hits[i].t - exact[i].t);
    }
    rms[m] = std::sqrt(sum / static_cast<double>(rays.size()));
  }
  std::printf("  depth RMS vs exact, voxel: isvr %.3g, midpoint %.3g, linear %.3g\n", rms[1], rms[2], rms[3]);
  EXPECT_EQ(rms[0], 0.0);
  EXPECT_LT(rms[1], 1e-4);      // 4 bisections + 4 Illinois steps
  EXPECT_LT(rms[3], 0.02);      // linear in a cell: small curvature error
  EXPECT_GT(rms[2], rms[3]);    // midpoint: up to half a segment
  EXPECT_LT(rms[2], 0.5);
}

// ---- traversal invariants ------------------------------------------------------------

// A noisy field with structure at every scale, so that bricks, cells and modes all matter.
std::shared_ptr<const Volume> noisy_tube_volume() {
  const VolumeGeometry g = make_geometry({45, 41, 37}, {0.7, 0.7, 1.0}, {-20, 10, 500},
                                         testing::rotation({1, 1, 0}, 0.2));
  const glm::dvec3 centre = g.world_from_voxel({22, 20, 18});
  Rng rng(99);
  auto volume = std::const_pointer_cast<Volume>(sample_field(g, [&](const glm::dvec3& p) {
    const glm::dvec3 q = p - centre;
    const double r = std::sqrt(q.x * q.x + q.y * q.y);
    return kIso + 150.0 * (r - 9.0 - 1.5 * std::sin(q.z * 0.8) * std::cos(3.0 * std::atan2(q.y, q.x)));
  }));
  for (float& s : volume->samples()) s += static_cast<float>(40.0 * rng.normal());
  return volume;
}

std::vector<Ray> random_rays(const VolumeGeometry& g, int n, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<Ray> rays;
  for (int i = 0; i < n; ++i) {
    const glm::dvec3 index(rng.uniform(-5, g.dims.x + 5), rng.uniform(-5, g.dims.y + 5),
                           rng.uniform(-5, g.dims.z + 5));
    rays.push_back(Ray{g.world_from_voxel(index), random_unit(rng), rng.uniform() < 0.2 ? rng.uniform(0, 5) : 0.0,
                       rng.uniform() < 0.3 ? rng.uniform(1, 20) : 1e9});
  }
  return rays;
}

TEST(ImplicitTracer, EmptySpaceSkippingAndBrickSizeDoNotChangeHits) {
  const auto volume = noisy_tube_volume();
  const std::vector<Ray> rays = random_rays(volume->geometry(), 3000, 4);
  for (RootMode mode : kAllModes) {
    ImplicitOptions reference_options = with_mode(mode);
    reference_options.empty_space_skipping = false;
    const std::vector<SurfaceHit> reference = trace_all(ImplicitTracer(volume, kIso, reference_options), rays);
    int hits = 0;
    for (int B : {1, 4, 8, 16}) {
      ImplicitOptions o = with_mode(mode);
      o.brick_cells = B;
      const std::vector<SurfaceHit> h = trace_all(ImplicitTracer(volume, kIso, o), rays);
      for (std::size_t i = 0; i < rays.size(); ++i) {
        ASSERT_EQ(h[i].hit, reference[i].hit) << root_mode_name(mode) << " B " << B << " " << str(rays[i]);
        if (!h[i].hit) continue;
        hits += B == 8;
        ASSERT_NEAR(h[i].t, reference[i].t, 1e-9) << root_mode_name(mode) << " B " << B << " " << str(rays[i]);
        ASSERT_EQ(h[i].primitive, reference[i].primitive) << root_mode_name(mode) << " B " << B;
      }
    }
    EXPECT_GT(hits, 500) << root_mode_name(mode);
  }
}

TEST(ImplicitTracer, SkippingVisitsFewerCells) {
  const auto volume = noisy_tube_volume();
  const std::vector<Ray> rays = random_rays(volume->geometry(), 500, 6);
  ImplicitOptions off;
  off.empty_space_skipping = false;
  const ImplicitTracer skipping(volume, kIso), plain(volume, kIso, off);
  ImplicitTraversalStats with, without;
  for (const Ray& r : rays) {
    skipping.trace(r, &with);
    plain.trace(r, &without);
  }
  std::printf("  per ray with / without skipping: bricks %.1f / %.1f, cells %.1f / %.1f, cubics %.1f / %.1f\n",
              with.bricks / 500.0, without.bricks / 500.0, with.cells / 500.0, without.cells / 500.0,
              with.cubics / 500.0, without.cubics / 500.0);
  EXPECT_LT(with.cubics * 4, without.cubics);
  EXPECT_LT(with.cells, without.cells);
  EXPECT_EQ(without.cells, without.cubics);
}

TEST(ImplicitTracer, OcclusionAgreesWithIntersection) {
  const auto volume = noisy_tube_volume();
  const std::vector<Ray> rays = random_rays(volume->geometry(), 3000, 5);
  for (RootMode mode : kAllModes) {
    const ImplicitTracer tracer(volume, kIso, with_mode(mode));
    const std::vector<SurfaceHit> hits = trace_all(tracer, rays);
    const std::vector<std::uint8_t> occ = occlusion(tracer, rays);
    for (std::size_t i = 0; i < rays.size(); ++i) {
      ASSERT_EQ(occ[i], hits[i].hit ? 1 : 0) << root_mode_name(mode) << " " << str(rays[i]);
      if (hits[i].hit) {
        ASSERT_GE(hits[i].t, rays[i].tnear);
        ASSERT_LE(hits[i].t, rays[i].tfar);
      }
    }
  }
}

TEST(ImplicitTracer, BatchesGiveTheSameHitsAsSingleRaysAndIntervalsLimitThem) {
  const auto volume = noisy_tube_volume();
  const ImplicitTracer tracer(volume, kIso);
  std::vector<Ray> rays = random_rays(volume->geometry(), 37, 7);
  rays[5].tnear = 100.0;
  rays[5].tfar = 50.0;  // empty interval
  const std::vector<SurfaceHit> batch = trace_all(tracer, rays);
  EXPECT_FALSE(batch[5].hit);
  int hits = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const SurfaceHit single = tracer.trace(rays[i]);
    ASSERT_EQ(batch[i].hit, single.hit) << str(rays[i]);
    if (!single.hit) {
      EXPECT_TRUE(std::isinf(batch[i].t));
      continue;
    }
    ++hits;
    EXPECT_EQ(batch[i].t, single.t);
    // Cut the interval just before / after the hit.
    Ray shorter = rays[i];
    shorter.tfar = single.t - 1e-6;
    EXPECT_FALSE(tracer.trace(shorter).hit) << str(rays[i]);
    Ray reaching = rays[i];
    reaching.tfar = single.t + 1e-6;
    EXPECT_TRUE(tracer.trace(reaching).hit) << str(rays[i]);
  }
  EXPECT_GT(hits, 5);
  std::vector<SurfaceHit> none;
  tracer.intersect({}, none);
}

TEST(ImplicitTracer, CameraInsideTissueHitsOnTheWayOut) {
  // Camera at the centre of a polyp: every ray leaves the tissue at R; the normal points
  // into the lumen, i.e. along the ray (the camera sees the back of the surface).
  const VolumeGeometry g = make_geometry({30, 30, 30}, {1.0, 1.0, 1.0});
  const glm::dvec3 c(14.4, 15.2, 14.9);
  const auto volume = sample_field(g, sphere_field(c, 9.0, false));
  const double bound = sphere_sampling_bound(g.spacing, 9.0);
  for (RootMode mode : {RootMode::kExact, RootMode::kIsvr}) {
    const ImplicitTracer tracer(volume, kIso, with_mode(mode));
    Rng rng(12);
    for (int i = 0; i < 300; ++i) {
      const Ray ray{c, random_unit(rng), 0.0, 1e9};
      const SurfaceHit hit = tracer.trace(ray);
      ASSERT_TRUE(hit.hit) << root_mode_name(mode) << " " << str(ray);
      EXPECT_NEAR(hit.t, 9.0, 1.05 * bound + 1e-3) << str(ray);
      EXPECT_GT(glm::dot(hit.normal, ray.direction), 0.9) << str(ray);
      EXPECT_GT(glm::dot(hit.geometric_normal, ray.direction), 0.9) << str(ray);
    }
  }
}

TEST(ImplicitTracer, SecondaryRaysFromHitsNeverSelfHit) {
  // Inside a hollow sphere every secondary ray leaving the wall into the lumen must
  // reach the far wall (chord 2R·cos), never its own start.
  const VolumeGeometry g = make_geometry({32, 32, 32}, {0.8, 0.8, 0.8}, {-200, 300, 120});
  const glm::dvec3 c = g.world_from_voxel({15.5, 15.3, 15.8});
  constexpr double kRadius = 10.0;
  const auto volume = sample_field(g, sphere_field(c, kRadius, true));
  const ImplicitTracer tracer(volume, kIso);
  EXPECT_NEAR(tracer.secondary_ray_offset(), 8e-4, 1e-12);
  Rng rng(21);
  const double bound = sphere_sampling_bound(g.spacing, kRadius);
  std::vector<Ray> secondary;
  std::vector<double> cos_n;
  for (int i = 0; i < 300; ++i) {
    const SurfaceHit hit = tracer.trace(Ray{c, random_unit(rng), 0.0, 1e9});
    ASSERT_TRUE(hit.hit);
    const glm::dvec3 origin = hit.position + tracer.secondary_ray_offset() * hit.geometric_normal;
    for (int k = 0; k < 8; ++k) {
      glm::dvec3 d = random_unit(rng);
      if (glm::dot(d, hit.geometric_normal) < 0.0) d = -d;
      secondary.push_back(Ray{origin, d, 0.0, 1e9});
      cos_n.push_back(glm::dot(d, hit.geometric_normal));
    }
  }
  const std::vector<SurfaceHit> far = trace_all(tracer, secondary);
  for (std::size_t i = 0; i < secondary.size(); ++i) {
    ASSERT_TRUE(far[i].hit) << str(secondary[i]);
    if (cos_n[i] < 0.1) continue;  // grazing chords: the bound below does not apply
    EXPECT_GT(far[i].t, 0.5) << "self-hit? " << str(secondary[i]);
    const double t_sphere = sphere_exit(secondary[i].origin, secondary[i].direction, c, kRadius);
    EXPECT_NEAR(far[i].t, t_sphere, 2.2 * bound / cos_n[i] + 1e-3) << str(secondary[i]);
  }
  // Shadow rays towards the centre from outside-offset origins are open.
  std::vector<Ray> towards_centre;
  for (const Ray& r : secondary) towards_centre.push_back(Ray{r.origin, glm::normalize(c - r.origin), 0.0, glm::length(c - r.origin)});
  const std::vector<std::uint8_t> occ = occlusion(tracer, towards_centre);
  EXPECT_EQ(std::count(occ.begin(), occ.end(), 1), 0);
}

// ---- implicit vs mesh ----------------------------------------------------------------

class NormalShader final : public Shader {
 public:
  glm::vec3 shade(const ShadingPoint& p, const ShadingServices&) const override {
    return glm::vec3(0.5 + 0.5 * p.hit.normal);
  }
};

struct Frame {
  std::vector<float> depth;
  std::vector<glm::dvec3> directions;
};

Frame render_depth(const SurfaceTracer& tracer, const PinholeCamera& camera) {
  Film film(camera.width(), camera.height());
  film.add_aov("depth");
  const NormalShader shader;
  ShadingServices services;
  services.tracer = &tracer;
  render_frame(camera, tracer, shader, services, film, RenderSettings{});
  Frame f;
  f.depth = film.channel(film.find_channel("depth")).data;
  for (int y = 0; y < camera.height(); ++y) {
    for (int x = 0; x < camera.width(); ++x) {
      Ray r;
      camera.generate_ray(x + 0.5, y + 0.5, r);
      f.directions.push_back(r.direction);
    }
  }
  return f;
}

TEST(ImplicitVsMesh, SphereFromInsideAndOutsideAgree) {
  constexpr double kRadius = 10.0;
  const VolumeGeometry g = make_geometry({41, 41, 41}, {1.0, 1.0, 1.0}, {-20, -20, -20});
  const glm::dvec3 c(0.31, -0.27, 0.18);
  for (bool lumen_inside : {false, true}) {
    const auto volume = sample_field(g, sphere_field(c, kRadius, lumen_inside));
    const ImplicitTracer implicit(volume, kIso);
    std::size_t faces = 0, rejected = 0;
    const auto mesh = testing::make_mesh_tracer(*volume, kIso, &faces, &rejected);
    ASSERT_GT(faces, 1000u);
    ASSERT_EQ(rejected, 0u);
    PinholeCameraParams p;
    p.position = lumen_inside ? c + glm::dvec3(1.3, -2.1, 0.7) : c + glm::dvec3(0.4, 0.3, -17.0);
    p.look_at = c;
    p.up = {0, -1, 0};
    p.fov_degrees = 90.0;
    p.width = p.height = 96;
    const PinholeCamera camera(p);
    const Frame a = render_depth(implicit, camera);
    const Frame b = render_depth(*mesh, camera);
    std::size_t both = 0, mismatch = 0;
    double sum2 = 0.0, worst = 0.0;
    for (std::size_t i = 0; i < a.depth.size(); ++i) {
      const bool ha = std::isfinite(a.depth[i]), hb = std::isfinite(b.depth[i]);
      if (ha != hb) {
        ++mismatch;
        // Only at the silhouette: the ray passes within 0.15 voxel of the sphere.
        const glm::dvec3 oc = c - p.position;
        const double impact = glm::length(oc - glm::dot(oc, a.directions[i]) * a.directions[i]);
        EXPECT_LT(std::abs(impact - kRadius), 0.15) << "pixel " << i << " implicit " << ha << " mesh " << hb;
        continue;
      }
      if (!ha) continue;
      ++both;
      const double d = static_cast<double>(a.depth[i]) - b.depth[i];
      sum2 += d * d;
      worst = std::max(worst, std::abs(d));
    }
    const double rms = std::sqrt(sum2 / static_cast<double>(both));
    std::printf("  sphere seen from %s: %zu triangles, %zu pixels both hit, %zu mismatched, depth RMS %.3g "
                "max %.3g voxel\n",
                lumen_inside ? "inside " : "outside", faces, both, mismatch, rms, worst);
    EXPECT_LT(static_cast<double>(mismatch), 0.01 * static_cast<double>(a.depth.size()));
    if (lumen_inside) {
      EXPECT_EQ(mismatch, 0u);
    }
    EXPECT_LT(rms, 0.05);
    EXPECT_GT(both, lumen_inside ? a.depth.size() - 1 : a.depth.size() / 4);
  }
}

// ---- bad input -----------------------------------------------------------------------

TEST(ImplicitTracer, RejectsBadInputWithNamedMessages) {
  const auto volume = sample_field(make_geometry({4, 4, 4}, {1, 1, 1}), [](const glm::dvec3& p) { return p.x; });
  auto expect_message = [](auto make, const char* word) {
    try {
      make();
      FAIL() << "accepted; expected a message naming " << word;
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(word), std::string::npos) << e.what();
    }
  };
  expect_message([] { ImplicitTracer t(nullptr, kIso); }, "no volume");
  expect_message([&] { ImplicitTracer t(volume, std::nanf("")); }, "iso");
  ImplicitOptions o;
  o.tolerance_vox = 0.0;
  expect_message([&] { ImplicitTracer t(volume, kIso, o); }, "tolerance_vox");
  o = {};
  o.isvr_subdivisions = -1;
  expect_message([&] { ImplicitTracer t(volume, kIso, o); }, "isvr_subdivisions");
  o = {};
  o.regula_falsi_iterations = 1000;
  expect_message([&] { ImplicitTracer t(volume, kIso, o); }, "regula_falsi_iterations");
  o = {};
  o.brick_cells = 0;
  expect_message([&] { ImplicitTracer t(volume, kIso, o); }, "brick_cells");
  const auto flat = std::make_shared<const Volume>(make_geometry({5, 5, 1}, {1, 1, 1}));
  expect_message([&] { ImplicitTracer t(flat, kIso); }, "at least 2");

  const ImplicitTracer tracer(volume, 1.5f);
  EXPECT_EQ(tracer.name(), "implicit");
  EXPECT_THROW(tracer.trace(Ray{{0, 0, std::nan("")}, {0, 0, 1}, 0, 1}), InternalError);
  EXPECT_THROW(tracer.trace(Ray{{0, 0, 0}, {0, 0, 1}, -1.0, 1}), InternalError);
  std::vector<SurfaceHit> hits(2);
  EXPECT_THROW(tracer.intersect(std::vector<Ray>(1), hits), InternalError);
}

}  // namespace
}  // namespace colonray
