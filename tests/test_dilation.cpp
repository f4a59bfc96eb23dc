#include "features/dilation.h"

#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "meshing/marching_cubes.h"
#include "src/core/errors.h"
#include "tests/dilated_surface.h"
#include "src/core/parallel.h"
#include "src/core/random.h"

namespace colonray {
namespace {

constexpr float kIso = -650.0f;

double profile(double d, double sigma) { return std::exp(-d * d / (2.0 * sigma * sigma)); }

// The samples the per-seed box reaches along an axis of spacing s: those within half its
// edge, written out independently of splat_reach.
int box_reach(const GaussianSplatParams& p, double s) {
  int r = 0;
  while ((r + 1) * s <= 0.5 * p.box_mm + 1e-9) ++r;
  return r;
}

// The 1D kernel sum Σ_{d=-r..r} exp(-(d s)² / 2σ²) along an axis of spacing s.
double kernel_sum(const GaussianSplatParams& p, double spacing) {
  const int r = box_reach(p, spacing);
  double s = 0.0;
  for (int d = -r; d <= r; ++d) s += profile(d * spacing, p.sigma_mm);
  return s;
}

TEST(Dilation, SplatValueIsTheTruncatedGaussian) {
  const GaussianSplatParams p;  // a 7.03 mm box, σ 1.80 mm, 450 HU
  const double t = kThesisSpacingMm.x;  // the thesis's voxel: 9 x 9 x 9 voxels, σ 2.3 voxels
  EXPECT_DOUBLE_EQ(splat_value(p, glm::dvec3(0.0)), 450.0);
  EXPECT_NEAR(splat_value(p, t * glm::dvec3(1, -2, 3)), 450.0 * std::exp(-14.0 / (2.0 * 2.3 * 2.3)), 1e-9);
  EXPECT_NEAR(splat_value(p, t * glm::dvec3(4, 4, 4)), 450.0 * std::exp(-48.0 / (2.0 * 2.3 * 2.3)), 1e-9);
  EXPECT_EQ(splat_value(p, t * glm::dvec3(5, 0, 0)), 0.0);
  EXPECT_EQ(splat_value(p, glm::dvec3(0.0, 0.0, 3.6)), 0.0) << "half the box is 3.52 mm";
  // The thesis's "normalised kernel times 1000" would put 1000 / S³ = 6 HU at the centre.
  EXPECT_NEAR(1000.0 / std::pow(kernel_sum(p, t), 3), 6.06, 0.01);
}

TEST(Dilation, SplatBoxIsTheSameMillimetresOnEveryAxis) {
  const GaussianSplatParams p;
  // The thesis's 9 samples at its 0.78 mm; on other grids the samples within 3.52 mm.
  EXPECT_EQ(splat_reach(p, glm::dvec3(kThesisSpacingMm.x)), glm::ivec3(4));
  EXPECT_EQ(splat_reach(p, {0.7, 0.7, 1.0}), glm::ivec3(5, 5, 3));
  EXPECT_EQ(splat_reach(p, {0.6, 0.9, 2.5}), glm::ivec3(5, 3, 1));
  for (const double s : {0.3, 0.5, 0.6, 0.7, 0.78125, 0.9, 1.25, 2.5, 4.0}) {
    const int r = splat_reach(p, glm::dvec3(s)).x;
    EXPECT_EQ(r, box_reach(p, s)) << s << " mm";
    EXPECT_LE(r * s, 0.5 * p.box_mm + 1e-9) << s << " mm";
    EXPECT_GT((r + 1) * s, 0.5 * p.box_mm) << s << " mm";
  }
  // One seed on an anisotropic grid adds the same field in mm on every axis: the value at
  // 2.5 mm along x (a sample of 0.5 mm) equals the value at 2.5 mm along z (one slice).
  VolumeGeometry g;
  g.dims = {21, 21, 9};
  g.spacing = {0.5, 0.5, 2.5};
  Volume v(g, 0.0f);
  add_gaussians(v, std::vector<std::size_t>{v.index(10, 10, 4)}, p);
  EXPECT_NEAR(v.at(15, 10, 4), v.at(10, 10, 5), 1e-4);
  EXPECT_NEAR(v.at(10, 15, 4), v.at(10, 10, 3), 1e-4);
  EXPECT_NEAR(v.at(10, 10, 5), 450.0 * profile(2.5, p.sigma_mm), 1e-3);
  EXPECT_EQ(v.at(10, 10, 6), 0.0f) << "5 mm is outside the box";
  EXPECT_GT(v.at(17, 10, 4), 0.0f) << "3.5 mm is inside the 3.52 mm half box";
  EXPECT_EQ(v.at(18, 10, 4), 0.0f) << "4 mm is outside";
}

TEST(Dilation, AddGaussiansAddsOneKernelPerSeed) {
  VolumeGeometry g;
  g.dims = {21, 23, 25};
  g.spacing = {0.7, 0.7, 1.0};
  Volume v(g, 0.0f);
  GaussianSplatParams p;
  p.peak_hu = 100.0;
  const std::vector<std::size_t> seed{v.index(10, 11, 12)};
  const double max_raise = add_gaussians(v, seed, p);
  EXPECT_NEAR(max_raise, 100.0, 1e-4);
  double total = 0.0;
  for (int k = 0; k < 25; ++k)
    for (int j = 0; j < 23; ++j)
      for (int i = 0; i < 21; ++i) {
        total += v.at(i, j, k);
        ASSERT_NEAR(v.at(i, j, k), splat_value(p, glm::dvec3(i - 10, j - 11, k - 12) * g.spacing), 1e-4)
            << "voxel (" << i << ", " << j << ", " << k << ")";
      }
  EXPECT_NEAR(total, 100.0 * kernel_sum(p, 0.7) * kernel_sum(p, 0.7) * kernel_sum(p, 1.0), 1e-2);

  // A second seed adds linearly, also where the kernel is clipped by the grid's face.
  Volume w(g, 0.0f);
  const std::vector<std::size_t> two{w.index(0, 11, 12), w.index(10, 11, 12)};
  add_gaussians(w, two, p);
  for (int i = 0; i < 21; ++i) {
    EXPECT_NEAR(w.at(i, 11, 12), splat_value(p, {0.7 * i, 0.0, 0.0}) + splat_value(p, {0.7 * (i - 10), 0.0, 0.0}), 1e-4)
        << i;
  }
}

TEST(Dilation, AddGaussiansRejectsBadSeedsAndParameters) {
  VolumeGeometry g;
  g.dims = {8, 8, 8};
  Volume v(g, 0.0f);
  const std::vector<std::size_t> unsorted{5, 3};
  EXPECT_THROW(add_gaussians(v, unsorted, {}), InvalidInput);
  const std::vector<std::size_t> repeated{3, 3};
  EXPECT_THROW(add_gaussians(v, repeated, {}), InvalidInput);
  const std::vector<std::size_t> outside{512};
  EXPECT_THROW(add_gaussians(v, outside, {}), InvalidInput);
  GaussianSplatParams p;
  p.box_mm = 0.0;
  EXPECT_THROW(add_gaussians(v, {}, p), InvalidInput);
  p.box_mm = 31.5;  // 31 samples of 1 mm: the most
  EXPECT_NO_THROW(add_gaussians(v, {}, p));
  p.box_mm = 32.0;  // 33 samples
  EXPECT_THROW(add_gaussians(v, {}, p), InvalidInput);
  p.box_mm = 7.0;
  p.sigma_mm = -1.0;
  EXPECT_THROW(add_gaussians(v, {}, p), InvalidInput);
  p.sigma_mm = 60.0;
  EXPECT_THROW(add_gaussians(v, {}, p), InvalidInput);
  p.sigma_mm = 1.8;
  p.peak_hu = std::numeric_limits<double>::infinity();
  EXPECT_THROW(add_gaussians(v, {}, p), InvalidInput);
}

// A planar wall: a linear HU ramp of `gradient` HU/mm across z with the −650 HU surface at
// z = surface_mm (between samples), air below, and a contrast layer of 200 HU planted on
// the plane k = layer_k inside the wall.
struct PlanarWall {
  Volume volume;
  double surface_mm;
  double gradient;
  int layer_k;
  double original(int k) const {
    return k == layer_k ? 200.0 : -650.0 + gradient * (k * volume.geometry().spacing.z - surface_mm);
  }
};

PlanarWall planar_wall() {
  PlanarWall w;
  w.surface_mm = 12.3;
  w.gradient = 100.0;
  w.layer_k = 15;
  VolumeGeometry g;
  g.dims = {40, 40, 30};
  g.spacing = {0.7, 0.7, 1.0};
  w.volume = Volume(g, 0.0f);
  for (int k = 0; k < 30; ++k)
    for (int j = 0; j < 40; ++j)
      for (int i = 0; i < 40; ++i) w.volume.at(i, j, k) = static_cast<float>(w.original(k));
  return w;
}

WallMasks planar_masks(const Volume& v) {
  WallMaskParams p;
  p.metric = WallMetric::kVoxelSteps;  // the planes above the air are layers 1..6
  p.layers = 6;
  p.exclude_border_air = false;
  return layered_wall_masks(v, p);
}

// The iso-surface of the dilated ramp along one interior column: the samples are
// original(k) + peak · Sx · Sy · g(k - layer_k) (a full plane of seeds; Sx, Sy the kernel's
// in-plane sums), linear in between.
double expected_dilated_surface_mm(const PlanarWall& w, const GaussianSplatParams& p) {
  const glm::dvec3 sp = w.volume.geometry().spacing;
  const double s2 = kernel_sum(p, sp.x) * kernel_sum(p, sp.y);
  const int r = box_reach(p, sp.z);
  auto dilated = [&](int k) {
    const int d = k - w.layer_k;
    return w.original(k) + (std::abs(d) <= r ? p.peak_hu * s2 * profile(d * sp.z, p.sigma_mm) : 0.0);
  };
  for (int k = 1; k < w.volume.dims().z; ++k) {
    if (dilated(k) >= kIso) {
      const double v0 = dilated(k - 1), v1 = dilated(k);
      return (k - 1 + (kIso - v0) / (v1 - v0)) * w.volume.geometry().spacing.z;
    }
  }
  ADD_FAILURE() << "no surface";
  return 0.0;
}

// Checks the displacement of every vertex at least `margin` voxels from the x and y faces
// (the kernel is clipped near them) against `expected`; returns how many were checked.
std::size_t expect_interior_displacement(const DilatedSurface& surface, int margin, double expected, double tolerance,
                                         const std::string& what) {
  const auto handle = find_vertex_property<float>(surface.mesh, vertex_property::kDisplacement);
  EXPECT_TRUE(handle.has_value());
  if (!handle) return 0;
  std::size_t checked = 0;
  for (const auto vh : surface.mesh.vertices()) {
    const auto& pt = surface.mesh.point(vh);
    const double i = pt[0] / 0.7, j = pt[1] / 0.7;
    if (i < margin || i > 39 - margin || j < margin || j > 39 - margin) continue;
    ++checked;
    EXPECT_NEAR(surface.mesh.property(*handle, vh), expected, tolerance) << what << ", vertex at " << pt[0] << ", " << pt[1];
    if (std::abs(surface.mesh.property(*handle, vh) - expected) > tolerance) break;
  }
  return checked;
}

void expect_planar_displacement(const GaussianSplatParams& splat, bool filter_wall) {
  const PlanarWall w = planar_wall();
  const WallMasks m = planar_masks(w.volume);
  ASSERT_EQ(m.layer[m.index(5, 5, w.layer_k)], 3) << "the planted plane is the third layer";
  DilationParams p;
  p.filter_wall = filter_wall;
  p.threshold_hu = 100.0f;
  p.amplitude = DilationAmplitude::kPerSeed;
  p.splat = splat;
  DilationReport report;
  const Volume dilated = dilate_lesions(w.volume, m, p, &report);
  EXPECT_EQ(report.wall_voxels, 6u * 40u * 40u);
  EXPECT_EQ(report.seed_voxels, 40u * 40u) << "only the planted plane is over 100 HU";
  const double s2 = kernel_sum(splat, 0.7) * kernel_sum(splat, 0.7);
  EXPECT_NEAR(report.max_raise_hu, splat.peak_hu * s2, 1e-3 * splat.peak_hu * s2);

  const double z_new = expected_dilated_surface_mm(w, splat);
  const double expected = w.surface_mm - z_new;
  const DilatedSurface surface = extract_dilated_surface(w.volume, dilated, kIso);
  EXPECT_EQ(surface.build.rejected_faces, 0u);
  EXPECT_EQ(surface.displacement.unresolved, 0u);
  const auto handle = find_vertex_property<float>(surface.mesh, vertex_property::kDisplacement);
  ASSERT_TRUE(handle.has_value());
  std::size_t checked = 0;
  for (const auto vh : surface.mesh.vertices()) {
    const auto& pt = surface.mesh.point(vh);
    const double i = pt[0] / 0.7, j = pt[1] / 0.7;
    if (i < 8 || i > 31 || j < 8 || j > 31) continue;  // the kernel is clipped near the faces
    ++checked;
    ASSERT_NEAR(pt[2], z_new, 1e-6) << "vertex at " << pt[0] << ", " << pt[1];
    ASSERT_NEAR(surface.mesh.property(*handle, vh), expected, 1e-3)
        << "peak " << splat.peak_hu << " HU, σ " << splat.sigma_mm << " mm, surface at "
        << w.surface_mm << " mm moved to " << z_new << " mm";
  }
  EXPECT_GT(checked, 400u);
  EXPECT_NEAR(surface.displacement.max_mm, expected, 0.2);
}

TEST(Dilation, PlanarWallIsDisplacedAsTheGaussianPredicts) {
  // A gentle splat: the surface moves inside the kernel's reach (0.64 mm).
  GaussianSplatParams gentle;
  gentle.peak_hu = 10.0;
  expect_planar_displacement(gentle, false);
  // The thesis's 450 HU: a plane of seeds saturates the box and the surface jumps to its
  // edge, 3 slices of 1 mm beyond the plane (half the 7.03 mm box; 1.27 mm here).
  expect_planar_displacement(GaussianSplatParams{}, false);
  // The masked mean keeps the planted plane at 200 HU (it is a layer of its own).
  expect_planar_displacement(gentle, true);
}

// The contrast-weighted default: a plane of seeds with excess E over the threshold adds
// gain · E · g(d) / Σ_z g along z (the in-plane sums cancel in the normalisation), g the
// Gaussian of σ mm sampled at the z spacing. The surface follows E and stays inside the
// kernel's 3σ reach.
double expected_contrast_surface_mm(const PlanarWall& w, const ContrastSplatParams& c, double excess) {
  const double dz = w.volume.geometry().spacing.z;
  const int r = static_cast<int>(std::ceil(c.reach_sigmas * c.sigma_mm / dz));
  double sum = 0.0;
  for (int d = -r; d <= r; ++d) sum += std::exp(-(d * dz) * (d * dz) / (2.0 * c.sigma_mm * c.sigma_mm));
  auto dilated = [&](int k) {
    const int d = k - w.layer_k;
    const double add =
        std::abs(d) <= r ? c.gain * excess * std::exp(-(d * dz) * (d * dz) / (2.0 * c.sigma_mm * c.sigma_mm)) / sum
                         : 0.0;
    return w.original(k) + add;
  };
  for (int k = 1; k < w.volume.dims().z; ++k) {
    if (dilated(k) >= kIso) {
      const double v0 = dilated(k - 1), v1 = dilated(k);
      return (k - 1 + (kIso - v0) / (v1 - v0)) * dz;
    }
  }
  ADD_FAILURE() << "no surface";
  return 0.0;
}

TEST(Dilation, ContrastWeightedDisplacementFollowsTheAmountOfContrast) {
  double previous = 0.0;
  for (const float plane_hu : {150.0f, 250.0f, 400.0f}) {
    PlanarWall w = planar_wall();
    for (int j = 0; j < 40; ++j)
      for (int i = 0; i < 40; ++i) w.volume.at(i, j, w.layer_k) = plane_hu;
    const WallMasks m = planar_masks(w.volume);
    DilationParams p;  // the defaults: contrast-weighted, σ 1.8 mm, reach 3σ
    p.filter_wall = false;
    DilationReport report;
    const Volume dilated = dilate_lesions(w.volume, m, p, &report);
    ASSERT_EQ(report.seed_voxels, 40u * 40u);
    const double excess = plane_hu - 100.0;
    const double z_new = expected_contrast_surface_mm(w, p.contrast, excess);
    const double expected = w.surface_mm - z_new;
    const DilatedSurface surface = extract_dilated_surface(w.volume, dilated, kIso);
    EXPECT_GT(expect_interior_displacement(surface, 9, expected, 2e-3, concat(plane_hu, " HU plane")), 300u);
    // More contrast, more displacement; never as far as the kernel's reach (the surface
    // stays inside it) for these amounts.
    EXPECT_GT(expected, previous + 0.2) << plane_hu << " HU plane";
    const double reach_mm = p.contrast.reach_sigmas * p.contrast.sigma_mm;
    EXPECT_LT(w.layer_k * 1.0 - z_new, reach_mm - 1.0) << plane_hu << " HU plane";
    previous = expected;
  }
  // The sheet formula: gain · E · h / (√(2π) σ), here the 1 mm plane of 300 HU excess
  // against the sampled sum gain · E / Σ_z g (within 1 %: the sum is a Riemann sum).
  const ContrastSplatParams c;
  double sum = 0.0;
  for (int d = -8; d <= 8; ++d) sum += std::exp(-(d * d) / (2.0 * c.sigma_mm * c.sigma_mm));
  EXPECT_NEAR(contrast_splat_centre_hu(c, 300.0, 1.0), c.gain * 300.0 / sum, 0.01 * c.gain * 300.0 / sum);
}

TEST(Dilation, AnUndilatedSurfaceHasNoDisplacement) {
  const PlanarWall w = planar_wall();
  const DilatedSurface s = extract_dilated_surface(w.volume, w.volume, kIso);
  EXPECT_GT(s.displacement.vertices, 1000u);
  EXPECT_EQ(s.displacement.displaced, 0u);
  EXPECT_LT(s.displacement.max_mm, 1e-3);
}

TEST(Dilation, DisplacementOfASphereGrownByAKnownRadius) {
  // An air sphere whose wall is a linear ramp in the distance from the centre; adding a
  // constant raise of 100 HU everywhere moves the −650 surface inwards by 100 / gradient.
  VolumeGeometry g;
  g.dims = {48, 48, 40};
  g.spacing = {0.7, 0.7, 1.0};
  Volume original(g, 0.0f), raised(g, 0.0f);
  const glm::dvec3 c = glm::dvec3(g.dims - 1) * g.spacing * 0.5;
  const double radius = 10.0, gradient = 80.0;
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i) {
        const double d = glm::length(glm::dvec3(i, j, k) * g.spacing - c);
        const double v = std::clamp(-650.0 + gradient * (d - radius), -1000.0, 100.0);
        original.at(i, j, k) = static_cast<float>(v);
        raised.at(i, j, k) = static_cast<float>(v + 100.0);
      }
  const DilatedSurface s = extract_dilated_surface(original, raised, kIso);
  const auto handle = find_vertex_property<float>(s.mesh, vertex_property::kDisplacement);
  ASSERT_TRUE(handle);
  for (const auto vh : s.mesh.vertices()) {
    // Trilinear interpolation of the ramp is exact only along the grid; allow 0.05 mm.
    ASSERT_NEAR(s.mesh.property(*handle, vh), 100.0 / gradient, 0.05);
  }
  EXPECT_EQ(s.displacement.displaced, s.displacement.vertices);
}

TEST(Dilation, DilateLesionsIsTheSameOnOneThreadAndOnAll) {
  VolumeGeometry g;
  g.dims = {30, 30, 24};
  g.spacing = {0.7, 0.7, 1.0};
  Volume v(g, -1000.0f);
  for (int k = 8; k < 24; ++k)
    for (int j = 0; j < 30; ++j)
      for (int i = 0; i < 30; ++i) {
        Rng rng(7, 0, v.index(i, j, k));
        v.at(i, j, k) = static_cast<float>(40.0 + 60.0 * rng.normal());
      }
  const WallMasks m = planar_masks(v);
  DilationParams p;
  p.filter_wall = false;
  Volume one;
  DilationReport r1, r2;
  {
    const ThreadLimit limit(1);
    one = dilate_lesions(v, m, p, &r1);
  }
  const Volume all = dilate_lesions(v, m, p, &r2);
  EXPECT_GT(r1.seed_voxels, 100u);
  EXPECT_EQ(r1.seed_voxels, r2.seed_voxels);
  for (std::size_t i = 0; i < v.size(); ++i) ASSERT_EQ(one.samples()[i], all.samples()[i]) << i;
}

TEST(Dilation, RejectsMismatchedInputs) {
  const PlanarWall w = planar_wall();
  const WallMasks m = planar_masks(w.volume);
  VolumeGeometry g = w.volume.geometry();
  g.dims.z = 31;
  const Volume other(g, 0.0f);
  EXPECT_THROW(dilate_lesions(other, m), InvalidInput);
  DilationParams p;
  p.threshold_hu = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(dilate_lesions(w.volume, m, p), InvalidInput);
  EXPECT_THROW(extract_dilated_surface(w.volume, other, kIso), InvalidInput);
  SurfaceMesh mesh;
  EXPECT_THROW(compute_displacement(w.volume, mesh, std::numeric_limits<float>::quiet_NaN()),
               InvalidInput);
  DisplacementParams d;
  d.max_distance_mm = -1.0;
  EXPECT_THROW(compute_displacement(w.volume, mesh, kIso, d), InvalidInput);
  // dilation_seeds: filtered values must be one per wall voxel.
  const std::vector<float> short_list(3, 500.0f);
  EXPECT_THROW(dilation_seeds(w.volume, m, short_list, 100.0f), InvalidInput);
  EXPECT_THROW(dilation_seeds(other, m, {}, 100.0f), InvalidInput);
}

TEST(Dilation, SeedsAreTheWallVoxelsOverTheThresholdAndDisplacementAtMatchesTheVertices) {
  const PlanarWall w = planar_wall();
  const WallMasks m = planar_masks(w.volume);
  std::size_t wall = 0;
  const std::vector<std::size_t> raw = dilation_seeds(w.volume, m, {}, 100.0f, &wall);
  EXPECT_EQ(wall, m.wall_voxels());
  std::vector<std::size_t> expected;
  for (std::size_t i = 0; i < w.volume.size(); ++i) {
    if (m.layer[i] != 0 && w.volume.samples()[i] > 100.0f) expected.push_back(i);
  }
  EXPECT_EQ(raw, expected);
  EXPECT_EQ(raw.size(), 40u * 40u) << "the 200 HU plane at k = 15 lies in the wall";
  // With filtered values: the k-th value belongs to the k-th wall voxel.
  const std::vector<float> filtered = masked_wall_filter_values(w.volume, m, {});
  const std::vector<std::size_t> seeds = dilation_seeds(w.volume, m, filtered, 100.0f);
  std::vector<std::size_t> expected_filtered;
  std::size_t k = 0;
  for (std::size_t i = 0; i < w.volume.size(); ++i) {
    if (m.layer[i] == 0) continue;
    if (filtered[k++] > 100.0f) expected_filtered.push_back(i);
  }
  EXPECT_EQ(seeds, expected_filtered);
  // displacement_at is the per-vertex displacement.
  const Volume dilated = dilate_lesions(w.volume, m);
  const DilatedSurface s = extract_dilated_surface(w.volume, dilated, kIso);
  const auto h = find_vertex_property<float>(s.mesh, vertex_property::kDisplacement);
  ASSERT_TRUE(h);
  std::size_t checked = 0;
  for (const auto vh : s.mesh.vertices()) {
    const auto& p = s.mesh.point(vh);
    const auto& n = s.mesh.normal(vh);
    const double d = displacement_at(w.volume, glm::dvec3(p[0], p[1], p[2]), glm::dvec3(n[0], n[1], n[2]), kIso, {});
    ASSERT_FLOAT_EQ(static_cast<float>(d), s.mesh.property(*h, vh));
    ++checked;
  }
  EXPECT_GT(checked, 100u);
  EXPECT_EQ(displacement_at(w.volume, glm::dvec3(0.0), glm::dvec3(0.0), kIso, {}), 0.0) << "zero normal";
}

}  // namespace
}  // namespace colonray
