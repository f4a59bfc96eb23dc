#include "meshing/mesh_topology.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "meshing/marching_cubes.h"
#include "meshing/surface_mesh.h"
#include "src/core/errors.h"

namespace colonray {
namespace {

// A tetrahedron wound counter-clockwise seen from outside (normals outward).
IsoSurface tetrahedron(const glm::dvec3& offset = glm::dvec3(0.0)) {
  IsoSurface s;
  s.positions = {offset + glm::dvec3(0, 0, 0), offset + glm::dvec3(1, 0, 0),
                 offset + glm::dvec3(0, 1, 0), offset + glm::dvec3(0, 0, 1)};
  s.normals.assign(4, glm::vec3(0, 0, 1));
  s.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return s;
}

// An axis-aligned box [0, a] x [0, b] x [0, c] + offset, 12 outward-wound triangles.
IsoSurface box(double a, double b, double c, const glm::dvec3& offset) {
  IsoSurface s;
  for (int n = 0; n < 8; ++n) {
    s.positions.push_back(offset + glm::dvec3((n & 1) * a, ((n >> 1) & 1) * b, ((n >> 2) & 1) * c));
  }
  s.normals.assign(8, glm::vec3(0, 0, 1));
  // Faces as quads counter-clockwise from outside, split into two triangles each.
  const std::uint32_t quads[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4},
                                     {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
  for (const auto& q : quads) {
    s.triangles.push_back({q[0], q[1], q[2]});
    s.triangles.push_back({q[0], q[2], q[3]});
  }
  return s;
}

// A torus from a (u, v) grid: genus 1.
IsoSurface grid_torus(int nu, int nv, double major, double minor) {
  IsoSurface s;
  const double two_pi = 2.0 * std::numbers::pi;
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const double u = two_pi * i / nu, v = two_pi * j / nv;
      s.positions.push_back({(major + minor * std::cos(v)) * std::cos(u),
                             (major + minor * std::cos(v)) * std::sin(u), minor * std::sin(v)});
    }
  s.normals.assign(s.positions.size(), glm::vec3(0, 0, 1));
  auto id = [&](int i, int j) { return static_cast<std::uint32_t>((i % nu) * nv + (j % nv)); };
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      s.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      s.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return s;
}

TEST(MeshTopology, ClosedTetrahedron) {
  const MeshTopology t = analyze_topology(tetrahedron());
  EXPECT_EQ(t.vertices, 4u);
  EXPECT_EQ(t.edges, 6u);
  EXPECT_EQ(t.faces, 4u);
  EXPECT_EQ(t.euler_characteristic, 2);
  EXPECT_TRUE(t.closed_and_consistent());
  EXPECT_EQ(t.components, 1u);
  EXPECT_EQ(t.degenerate_faces, 0u);
  EXPECT_EQ(t.duplicate_faces, 0u);
  EXPECT_NEAR(t.area_mm2, 1.5 + std::sqrt(3.0) / 2.0, 1e-12);
  EXPECT_NEAR(t.enclosed_volume_mm3, 1.0 / 6.0, 1e-12);  // outward normals: positive
}

TEST(MeshTopology, VolumeSignFollowsWindingAndIgnoresPosition) {
  // Far from the world origin (a scan's LPS coordinates) the volume stays exact.
  const glm::dvec3 far(-1.0e5, 2.5e5, 7.0e4);
  IsoSurface b = box(2.0, 3.0, 5.0, far);
  MeshTopology t = analyze_topology(b);
  EXPECT_TRUE(t.closed_and_consistent());
  EXPECT_EQ(t.euler_characteristic, 2);
  EXPECT_NEAR(t.enclosed_volume_mm3, 30.0, 1e-6);
  EXPECT_NEAR(t.area_mm2, 2 * (6.0 + 10.0 + 15.0), 1e-6);
  for (auto& tri : b.triangles)
    std::swap(tri[1], tri[2]);  // normals inward, as an air box in tissue
  t = analyze_topology(b);
  EXPECT_TRUE(t.closed_and_consistent());
  EXPECT_NEAR(t.enclosed_volume_mm3, -30.0, 1e-6);
}

TEST(MeshTopology, OpenAndInconsistentMeshes) {
  IsoSurface open = tetrahedron();
  open.triangles.pop_back();
  MeshTopology t = analyze_topology(open);
  EXPECT_EQ(t.boundary_edges, 3u);
  EXPECT_EQ(t.edges, 6u);
  EXPECT_EQ(t.euler_characteristic, 1);  // a disk
  EXPECT_FALSE(t.closed_and_consistent());

  IsoSurface flipped = tetrahedron();
  std::swap(flipped.triangles[3][1], flipped.triangles[3][2]);
  t = analyze_topology(flipped);
  EXPECT_EQ(t.boundary_edges, 0u);
  EXPECT_EQ(t.inconsistent_edges, 3u);  // the flipped face's three edges

  // A fin: a third triangle on edge (1, 2) makes it non-manifold.
  IsoSurface fin = tetrahedron();
  fin.positions.push_back({1, 1, 1});
  fin.normals.push_back({0, 0, 1});
  fin.triangles.push_back({1, 2, 4});
  t = analyze_topology(fin);
  EXPECT_EQ(t.non_manifold_edges, 1u);
  EXPECT_EQ(t.boundary_edges, 2u);  // (2, 4) and (4, 1)
  EXPECT_EQ(t.components, 1u);
}

TEST(MeshTopology, DegenerateDuplicateIsolatedAndComponents) {
  IsoSurface s = tetrahedron();
  const IsoSurface second = tetrahedron(glm::dvec3(10, 0, 0));
  for (const auto& p : second.positions) s.positions.push_back(p);
  for (const auto& tri : second.triangles)
    s.triangles.push_back({tri[0] + 4, tri[1] + 4, tri[2] + 4});
  s.positions.push_back({50, 50, 50});  // isolated vertex 8
  s.positions.push_back({0.5, 0, 0});   // vertex 9 on edge (0, 1): a collinear face
  s.normals.assign(s.positions.size(), glm::vec3(0, 0, 1));
  s.triangles.push_back({2, 1, 0});  // duplicate of (0, 2, 1), as a vertex set
  s.triangles.push_back({0, 9, 1});  // zero area
  s.triangles.push_back({3, 3, 2});  // repeated index
  const MeshTopology t = analyze_topology(s);
  EXPECT_EQ(t.vertices, 10u);
  EXPECT_EQ(t.faces, 11u);
  EXPECT_EQ(t.duplicate_faces, 1u);
  EXPECT_EQ(t.degenerate_faces, 2u);
  EXPECT_EQ(t.isolated_vertices, 1u);
  EXPECT_EQ(t.components, 2u);
  EXPECT_GT(t.non_manifold_edges, 0u);
}

TEST(MeshTopology, TorusAndSurfaceMeshAgree) {
  const IsoSurface torus = grid_torus(48, 24, 5.0, 2.0);
  const MeshTopology t = analyze_topology(torus);
  EXPECT_EQ(t.euler_characteristic, 0);
  EXPECT_TRUE(t.closed_and_consistent());
  EXPECT_EQ(t.components, 1u);
  // A polyhedral torus: area and volume a little below 4 pi^2 R r and 2 pi^2 R r^2.
  const double pi2 = std::numbers::pi * std::numbers::pi;
  EXPECT_NEAR(t.area_mm2 / (4 * pi2 * 5.0 * 2.0), 1.0, 0.01);
  EXPECT_NEAR(std::abs(t.enclosed_volume_mm3) / (2 * pi2 * 5.0 * 4.0), 1.0, 0.02);

  MeshBuildReport report;
  const SurfaceMesh mesh = to_surface_mesh(torus, &report);
  ASSERT_EQ(report.rejected_faces, 0u);
  const MeshTopology m = analyze_topology(mesh);
  EXPECT_EQ(m.vertices, t.vertices);
  EXPECT_EQ(m.edges, t.edges);
  EXPECT_EQ(m.faces, t.faces);
  EXPECT_EQ(m.euler_characteristic, t.euler_characteristic);
  EXPECT_EQ(m.components, t.components);
  EXPECT_DOUBLE_EQ(m.area_mm2, t.area_mm2);
  EXPECT_DOUBLE_EQ(m.enclosed_volume_mm3, t.enclosed_volume_mm3);
  EXPECT_EQ(mesh.n_edges(), t.edges);  // OpenMesh's own edge count
}

TEST(MeshTopology, RejectsOutOfRangeIndices) {
  IsoSurface s = tetrahedron();
  s.triangles.push_back({0, 1, 7});
  try {
    analyze_topology(s);
    FAIL() << "index 7 of 4 vertices was accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("vertex 7"), std::string::npos) << e.what();
  }
}

TEST(MeshTopology, EmptyMesh) {
  const MeshTopology t = analyze_topology(IsoSurface{});
  EXPECT_EQ(t.vertices, 0u);
  EXPECT_EQ(t.faces, 0u);
  EXPECT_EQ(t.components, 0u);
  EXPECT_EQ(t.euler_characteristic, 0);
  EXPECT_EQ(t.area_mm2, 0.0);
}

}  // namespace
}  // namespace colonray
