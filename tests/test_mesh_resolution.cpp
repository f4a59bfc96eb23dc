// The mesh path's resolution knobs on an analytic sphere: marching cubes on every
// step-th sample (surface.step) and quadric decimation (surface.decimate).
#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <string>

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

#include "meshing/marching_cubes.h"
#include "meshing/mesh_resolution.h"
#include "meshing/mesh_topology.h"
#include "meshing/surface_mesh.h"
#include "src/core/errors.h"
#include "src/core/progress.h"

namespace colonray {
namespace {

constexpr double kPi = std::numbers::pi;
const glm::dvec3 kCentre(0.3, -0.2, 0.1);  // off the grid's symmetry
constexpr double kRadius = 10.0;           // mm

Volume sample_field(const VolumeGeometry& g, const std::function<double(const glm::dvec3&)>& f) {
  Volume v(g, 0.0f);
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i)
        v.at(i, j, k) = static_cast<float>(f(g.world_from_voxel(glm::dvec3(i, j, k))));
  return v;
}

// An air ball (the lumen) in tissue: -650 HU at radius r, 175 HU/mm, clamped to CT range.
Volume air_ball(const VolumeGeometry& g) {
  return sample_field(g, [](const glm::dvec3& p) {
    return std::clamp(-650.0 + 175.0 * (glm::length(p - kCentre) - kRadius), -1000.0, 300.0);
  });
}

VolumeGeometry cube_geometry(int n, double spacing) {
  VolumeGeometry g;
  g.dims = {n, n, n};
  g.spacing = glm::dvec3(spacing);
  g.origin = glm::dvec3(-0.5 * (n - 1) * spacing);
  return g;
}

// Anisotropic spacing and a rotated direction matrix, centred on the world origin.
VolumeGeometry oblique_geometry() {
  VolumeGeometry g;
  g.dims = {33, 29, 25};
  g.spacing = {0.8, 0.9, 1.1};
  g.direction = glm::dmat3(glm::rotate(glm::dmat4(1.0), 0.5, glm::normalize(glm::dvec3(1.0, 2.0, 0.5))));
  g.origin = glm::dvec3(0.0) - g.linear_world_from_voxel() * (0.5 * glm::dvec3(g.dims - 1));
  return g;
}

void expect_closed_sphere(const MeshTopology& t, const std::string& what) {
  EXPECT_GT(t.faces, 0u) << what;
  EXPECT_TRUE(t.closed_and_consistent()) << what << ": boundary " << t.boundary_edges << ", non-manifold "
                                         << t.non_manifold_edges << ", inconsistent " << t.inconsistent_edges;
  EXPECT_EQ(t.degenerate_faces, 0u) << what;
  EXPECT_EQ(t.components, 1u) << what;
  EXPECT_EQ(t.euler_characteristic, 2) << what;
}

// Area and volume of a marching-cubes sphere sampled with cells of edge h fall short of
// 4πr² and 4/3πr³ by O((h/r)²): chords over arcs of length ~h lie inside the circle by
// ~h²/(8r), which costs about 2δ/r of the area and 3δ/r of the volume. Bounds:
// 0.4·(h/r)² + 0.005 (area) and 0.75·(h/r)² + 0.005 (volume); measured at r = 10 mm on
// the cube grid: area 0.31 %, 1.3 %, 5.2 % and volume 0.60 %, 2.4 %, 9.7 % at steps 1, 2, 4.
double area_bound(double h) { return 0.4 * (h / kRadius) * (h / kRadius) + 0.005; }
double volume_bound(double h) { return 0.75 * (h / kRadius) * (h / kRadius) + 0.005; }

void check_stepped_sphere(const Volume& v, int step, double h, const std::string& what) {
  const IsoSurface s = marching_cubes_stepped(v, MarchingCubesOptions{}, step);
  const MeshTopology t = analyze_topology(s);
  expect_closed_sphere(t, what);
  const double area_error = std::abs(t.area_mm2 / (4.0 * kPi * kRadius * kRadius) - 1.0);
  const double volume_error =
      std::abs(-t.enclosed_volume_mm3 / (4.0 / 3.0 * kPi * kRadius * kRadius * kRadius) - 1.0);
  EXPECT_LT(area_error, area_bound(h)) << what << ": area " << t.area_mm2;
  EXPECT_LT(volume_error, volume_bound(h)) << what << ": volume " << t.enclosed_volume_mm3;
  // Vertices lie on coarse edges: interpolating the distance field along an edge of
  // length h is off the sphere by at most h²/(8r) plus the float sampling.
  const double radial_bound = h * h / (8.0 * kRadius) + 0.02;
  for (std::size_t i = 0; i < s.positions.size(); ++i) {
    const glm::dvec3 radial = s.positions[i] - kCentre;
    ASSERT_NEAR(glm::length(radial), kRadius, radial_bound) << what << ": vertex " << i;
    // Normals from the full-resolution gradient: unit and radial, into the lumen
    // (towards the centre of an air ball).
    ASSERT_NEAR(glm::length(s.normals[i]), 1.0f, 1e-5f) << what << ": vertex " << i;
    ASSERT_GT(glm::dot(glm::dvec3(s.normals[i]), -glm::normalize(radial)), 0.995) << what << ": vertex " << i;
  }
}

TEST(MarchingCubesStepped, SphereAreaAndVolumeWithinABoundThatScalesWithTheStep) {
  const Volume v = air_ball(cube_geometry(41, 1.0));
  for (int step : {1, 2, 4}) {
    check_stepped_sphere(v, step, step * 1.0, "cube grid, step " + std::to_string(step));
  }
}

TEST(MarchingCubesStepped, HonoursSpacingAndDirectionMatrix) {
  const VolumeGeometry g = oblique_geometry();
  const Volume v = air_ball(g);
  for (int step : {1, 2, 3}) {
    const double h = step * std::max({g.spacing.x, g.spacing.y, g.spacing.z});
    check_stepped_sphere(v, step, h, "oblique anisotropic grid, step " + std::to_string(step));
  }
}

TEST(MarchingCubesStepped, StepOneIsPlainMarchingCubesAndErrorsGrowWithTheStep) {
  const Volume v = air_ball(cube_geometry(41, 1.0));
  const IsoSurface plain = marching_cubes(v, MarchingCubesOptions{});
  const IsoSurface one = marching_cubes_stepped(v, MarchingCubesOptions{}, 1);
  ASSERT_EQ(plain.positions.size(), one.positions.size());
  ASSERT_EQ(plain.triangles, one.triangles);
  const double a1 = analyze_topology(one).area_mm2;
  const double a2 = analyze_topology(marching_cubes_stepped(v, MarchingCubesOptions{}, 2)).area_mm2;
  const double a4 = analyze_topology(marching_cubes_stepped(v, MarchingCubesOptions{}, 4)).area_mm2;
  const double exact = 4.0 * kPi * kRadius * kRadius;
  EXPECT_LT(std::abs(a1 - exact), std::abs(a4 - exact));
  EXPECT_LT(std::abs(a2 - exact), std::abs(a4 - exact));
  EXPECT_GT(plain.triangle_count(), 3 * marching_cubes_stepped(v, MarchingCubesOptions{}, 2).triangle_count());
}

TEST(MarchingCubesStepped, RejectsBadSteps) {
  const Volume v = air_ball(cube_geometry(9, 1.0));
  EXPECT_THROW(marching_cubes_stepped(v, MarchingCubesOptions{}, 0), InvalidInput);
  EXPECT_THROW(marching_cubes_stepped(v, MarchingCubesOptions{}, 9), InvalidInput);  // 1 sample left
  EXPECT_NO_THROW(marching_cubes_stepped(v, MarchingCubesOptions{}, 8));            // 2 samples left
}

TEST(DecimateMesh, KeepsWatertightnessAndTheRequestedFaceFraction) {
  const Volume v = air_ball(cube_geometry(27, 1.0));
  const SurfaceMesh original = to_surface_mesh(marching_cubes(v, MarchingCubesOptions{}));
  const double area0 = analyze_topology(original).area_mm2;
  for (double keep : {0.5, 0.25, 0.1}) {
    SurfaceMesh mesh = original;
    const DecimationReport r = decimate_mesh(mesh, v, keep);
    const std::string what = "keep " + std::to_string(keep);
    EXPECT_EQ(r.faces_before, original.n_faces()) << what;
    EXPECT_EQ(r.faces_after, mesh.n_faces()) << what;
    // Each collapse on a closed mesh removes two faces: the target is met within 2 faces,
    // well inside a 2 % tolerance.
    const double fraction = static_cast<double>(mesh.n_faces()) / static_cast<double>(original.n_faces());
    EXPECT_NEAR(fraction, keep, 0.02 * keep) << what << ": " << mesh.n_faces() << " of " << original.n_faces();
    const MeshTopology t = analyze_topology(mesh);
    expect_closed_sphere(t, what);
    EXPECT_EQ(t.isolated_vertices, 0u) << what;
    // Half-edge collapses keep original vertices, which lie on the sphere; the area
    // shrinks as chords get longer but stays within a few percent.
    EXPECT_NEAR(t.area_mm2 / area0, 1.0, 0.05) << what;
    for (const auto vh : mesh.vertices()) {
      const SurfaceMesh::Point& p = mesh.point(vh);
      const glm::dvec3 radial = glm::dvec3(p[0], p[1], p[2]) - kCentre;
      ASSERT_NEAR(glm::length(radial), kRadius, 0.05) << what;
      const SurfaceMesh::Normal& n = mesh.normal(vh);
      const glm::dvec3 normal(n[0], n[1], n[2]);
      ASSERT_NEAR(glm::length(normal), 1.0, 1e-5) << what;
      ASSERT_GT(glm::dot(normal, -glm::normalize(radial)), 0.995) << what;
    }
  }
}

TEST(DecimateMesh, WorkUnitsCountTheCollapses) {
  EXPECT_EQ(decimation_work_units(1000, 0.5), 250u);
  EXPECT_EQ(decimation_work_units(1000, 1.0), 0u);
  EXPECT_EQ(decimation_work_units(1000, 0.1), 450u);
  const Volume v = air_ball(cube_geometry(21, 1.0));
  SurfaceMesh mesh = to_surface_mesh(marching_cubes(v, MarchingCubesOptions{}));
  Progress progress("decimate", decimation_work_units(mesh.n_faces(), 0.3), false);
  const DecimationReport r = decimate_mesh(mesh, v, 0.3, &progress);
  EXPECT_NEAR(static_cast<double>(r.faces_after) / static_cast<double>(r.faces_before), 0.3, 0.006);
}

TEST(DecimateMesh, FractionOneLeavesTheMeshAloneAndBadFractionsThrow) {
  const Volume v = air_ball(cube_geometry(17, 1.5));
  SurfaceMesh mesh = to_surface_mesh(marching_cubes(v, MarchingCubesOptions{}));
  const std::size_t faces = mesh.n_faces();
  EXPECT_EQ(decimate_mesh(mesh, v, 1.0).faces_after, faces);
  EXPECT_EQ(mesh.n_faces(), faces);
  for (double bad : {0.0, -0.5, 1.5, std::nan("")}) {
    EXPECT_THROW(decimate_mesh(mesh, v, bad), InvalidInput) << bad;
  }
}

}  // namespace
}  // namespace colonray
