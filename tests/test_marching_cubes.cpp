#include "meshing/marching_cubes.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <numbers>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <glm/gtc/matrix_transform.hpp>

#include "meshing/mesh_topology.h"
#include "meshing/surface_mesh.h"
#include "src/core/errors.h"
#include "src/core/progress.h"
#include "src/core/random.h"

namespace colonray {
namespace {

constexpr double kPi = std::numbers::pi;

// Samples f(world) into a volume of the given geometry.
Volume sample_field(const VolumeGeometry& g, const std::function<double(const glm::dvec3&)>& f) {
  Volume v(g, 0.0f);
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i)
        v.at(i, j, k) = static_cast<float>(f(g.world_from_voxel(glm::dvec3(i, j, k))));
  return v;
}

VolumeGeometry cube_geometry(int n, double spacing = 1.0) {
  VolumeGeometry g;
  g.dims = {n, n, n};
  g.spacing = glm::dvec3(spacing);
  g.origin = glm::dvec3(-0.5 * (n - 1) * spacing);  // world origin at the volume centre
  return g;
}

// HU-like field around the -650 HU iso-surface at signed distance 0: `sign` = -1 puts
// air (low values) where sd < 0, +1 puts tissue there. 175 HU/mm, clamped to CT range.
double hu_from_signed_distance(double sd, double sign) {
  return std::clamp(-650.0 - sign * 175.0 * sd, -1000.0, 300.0);
}

glm::dvec3 face_normal(const IsoSurface& s, const std::array<std::uint32_t, 3>& t) {
  return glm::cross(s.positions[t[1]] - s.positions[t[0]], s.positions[t[2]] - s.positions[t[0]]);
}

void expect_unit_normals(const IsoSurface& s) {
  for (std::size_t v = 0; v < s.normals.size(); ++v) {
    const glm::vec3 n = s.normals[v];
    ASSERT_TRUE(std::isfinite(n.x) && std::isfinite(n.y) && std::isfinite(n.z)) << "vertex " << v;
    ASSERT_NEAR(glm::length(n), 1.0f, 1e-5f) << "vertex " << v;
  }
}

void expect_closed_sphere_topology(const MeshTopology& t, const std::string& what) {
  EXPECT_GT(t.faces, 0u) << what;
  EXPECT_EQ(t.boundary_edges, 0u) << what;
  EXPECT_EQ(t.non_manifold_edges, 0u) << what;
  EXPECT_EQ(t.inconsistent_edges, 0u) << what;
  EXPECT_EQ(t.degenerate_faces, 0u) << what;
  EXPECT_EQ(t.duplicate_faces, 0u) << what;
  EXPECT_EQ(t.isolated_vertices, 0u) << what;
  EXPECT_EQ(t.components, 1u) << what;
  EXPECT_EQ(t.euler_characteristic, 2) << what;
  EXPECT_EQ(2 * t.edges, 3 * t.faces) << what;  // closed triangle mesh
}

// Face normals agree with the gradient normals of their vertices.
void expect_faces_follow_vertex_normals(const IsoSurface& s, const std::string& what) {
  double sum = 0.0;
  for (const auto& t : s.triangles) {
    const glm::dvec3 fn = glm::normalize(face_normal(s, t));
    const glm::dvec3 vn =
        glm::normalize(glm::dvec3(s.normals[t[0]] + s.normals[t[1]] + s.normals[t[2]]));
    const double c = glm::dot(fn, vn);
    ASSERT_GT(c, 0.0) << what << ": face normal opposes its vertex normals";
    sum += c;
  }
  EXPECT_GT(sum / static_cast<double>(s.triangles.size()), 0.98) << what;
}

struct SphereCase {
  std::string name;
  VolumeGeometry geometry;
  double radius_mm;
  double sign;  // -1: air ball in tissue (lumen inside), +1: tissue ball in air
  double tolerance;
};

void check_sphere(const SphereCase& c) {
  const glm::dvec3 centre(0.3, -0.2, 0.1);  // off the grid's symmetry
  const Volume v = sample_field(c.geometry, [&](const glm::dvec3& p) {
    return hu_from_signed_distance(glm::length(p - centre) - c.radius_mm, c.sign);
  });
  const IsoSurface s = marching_cubes(v, MarchingCubesOptions{});
  const MeshTopology t = analyze_topology(s);
  const double r = c.radius_mm;
  const std::string what = c.name + " (r = " + std::to_string(r) + " mm)";
  expect_closed_sphere_topology(t, what);
  EXPECT_NEAR(t.area_mm2 / (4.0 * kPi * r * r), 1.0, c.tolerance)
      << what << ": area " << t.area_mm2;
  // Normals into the lumen: an air ball encloses its volume with inward normals.
  const double expected_volume = 4.0 / 3.0 * kPi * r * r * r * (c.sign < 0 ? -1.0 : 1.0);
  EXPECT_NEAR(t.enclosed_volume_mm3 / expected_volume, 1.0, c.tolerance)
      << what << ": volume " << t.enclosed_volume_mm3;
  expect_unit_normals(s);
  for (std::size_t i = 0; i < s.positions.size(); ++i) {
    const glm::dvec3 radial = s.positions[i] - centre;
    ASSERT_NEAR(glm::length(radial), r, 0.1) << what << ": vertex " << i;
    // Lumen inside: normals point to the centre; tissue ball: away from it.
    const double cosine =
        glm::dot(glm::dvec3(s.normals[i]), glm::normalize(radial)) * (c.sign < 0 ? -1.0 : 1.0);
    ASSERT_GT(cosine, 0.99) << what << ": vertex " << i;
  }
  expect_faces_follow_vertex_normals(s, what);
}

TEST(MarchingCubes, SphereOfAirInTissue) {
  check_sphere({"air ball", cube_geometry(27), 10.0, -1.0, 0.01});
}

TEST(MarchingCubes, SphereOfTissueInAir) {
  check_sphere({"tissue ball", cube_geometry(27), 10.0, +1.0, 0.01});
}

TEST(MarchingCubes, AnisotropicSpacing) {
  VolumeGeometry g;
  g.dims = {35, 35, 21};
  g.spacing = {0.7, 0.7, 1.25};
  g.origin = {-17 * 0.7, -17 * 0.7, -10 * 1.25};
  check_sphere({"anisotropic air ball", g, 10.0, -1.0, 0.01});
  check_sphere({"anisotropic tissue ball", g, 10.0, +1.0, 0.01});
}

VolumeGeometry oblique_geometry(bool reflect) {
  VolumeGeometry g;
  g.dims = {37, 37, 23};
  g.spacing = {0.7, 0.7, 1.25};
  glm::dmat3 r(
      glm::rotate(glm::dmat4(1.0), glm::radians(30.0), glm::normalize(glm::dvec3(1, 2, 3))));
  if (reflect) r[0] = -r[0];  // a left-handed index frame, as RAS-ordered scans have in LPS
  g.direction = r;
  g.origin = glm::dvec3(100.0, -200.0, 300.0);
  return g;
}

TEST(MarchingCubes, ObliqueAndReflectedDirectionMatrices) {
  for (bool reflect : {false, true}) {
    VolumeGeometry g = oblique_geometry(reflect);
    // Centre the grid on the world origin so check_sphere's centre is inside it.
    g.origin = -(g.linear_world_from_voxel() * glm::dvec3(18, 18, 11));
    const std::string name = reflect ? "reflected" : "oblique";
    check_sphere({name + " air ball", g, 10.0, -1.0, 0.01});
    check_sphere({name + " tissue ball", g, 10.0, +1.0, 0.01});
  }
}

TEST(MarchingCubes, TorusHasGenusOne) {
  VolumeGeometry g;
  g.dims = {37, 37, 17};
  g.spacing = glm::dvec3(1.0);
  g.origin = {-18.0, -18.0, -8.0};
  const double major = 11.0, minor = 4.5;
  for (double sign : {-1.0, 1.0}) {
    const Volume v = sample_field(g, [&](const glm::dvec3& p) {
      const double q = std::hypot(p.x, p.y) - major;
      return hu_from_signed_distance(std::hypot(q, p.z + 0.2) - minor, sign);
    });
    const IsoSurface s = marching_cubes(v, MarchingCubesOptions{});
    const MeshTopology t = analyze_topology(s);
    const std::string what = std::string(sign < 0 ? "air" : "tissue") + " torus R = 11, r = 4.5";
    EXPECT_EQ(t.euler_characteristic, 0) << what;
    EXPECT_EQ(t.components, 1u) << what;
    EXPECT_TRUE(t.closed_and_consistent()) << what;
    EXPECT_EQ(t.degenerate_faces, 0u) << what;
    EXPECT_EQ(t.duplicate_faces, 0u) << what;
    EXPECT_NEAR(t.area_mm2 / (4 * kPi * kPi * major * minor), 1.0, 0.015) << what;
    EXPECT_NEAR(t.enclosed_volume_mm3 / (2 * kPi * kPi * major * minor * minor * sign), 1.0, 0.015)
        << what;
    expect_faces_follow_vertex_normals(s, what);
    MeshBuildReport report;
    to_surface_mesh(s, &report);
    EXPECT_EQ(report.rejected_faces, 0u) << what;
  }
}

// ---------------------------------------------------------------------------------
// Exhaustive configurations on one cell and on two cells sharing a face.
// ---------------------------------------------------------------------------------

struct EdgeUse {
  int forward = 0;  // traversed as (lower id -> higher id)
  int backward = 0;
};

using EdgeMap = std::map<std::pair<std::uint32_t, std::uint32_t>, EdgeUse>;

EdgeMap edge_uses(const IsoSurface& s) {
  EdgeMap edges;
  for (const auto& t : s.triangles) {
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t a = t[c], b = t[(c + 1) % 3];
      EdgeUse& u = edges[{std::min(a, b), std::max(a, b)}];
      (a < b ? u.forward : u.backward) += 1;
    }
  }
  return edges;
}

// Index-space coordinates of a vertex (the test volumes have unit spacing at the origin).
bool on_plane(const glm::dvec3& p, int axis, double value) {
  return std::abs(p[axis] - value) < 1e-12;
}

// A small volume from bit pattern `pattern` (bit n: sample n above, x fastest) with
// magnitudes |value - iso| drawn by `magnitude(n)`.
Volume pattern_volume(glm::ivec3 dims, std::uint32_t pattern, float iso,
                      const std::function<double(int)>& magnitude) {
  VolumeGeometry g;
  g.dims = dims;
  Volume v(g, 0.0f);
  for (int n = 0; n < dims.x * dims.y * dims.z; ++n) {
    const bool above = (pattern >> n) & 1;
    v.samples()[static_cast<std::size_t>(n)] =
        static_cast<float>(iso + (above ? 1.0 : -1.0) * magnitude(n));
  }
  return v;
}

// Checks one cell's or two cells' output; `outer` tells whether a point lies on the
// outer boundary of the block of cells, `shared_axis` (or -1) the plane between them.
void check_block(const Volume& v, const IsoSurface& s, int shared_axis, const std::string& what) {
  const glm::ivec3 d = v.dims();
  auto on_outer_face = [&](const glm::dvec3& a, const glm::dvec3& b) {
    for (int axis = 0; axis < 3; ++axis) {
      for (double value : {0.0, static_cast<double>(d[axis] - 1)}) {
        if (on_plane(a, axis, value) && on_plane(b, axis, value)) return true;
      }
    }
    return false;
  };
  for (const auto& t : s.triangles) {
    ASSERT_GT(0.5 * glm::length(face_normal(s, t)), 1e-9) << what << ": triangle area";
    // No triangle lies flat in a grid plane (a cell face).
    for (int axis = 0; axis < 3; ++axis) {
      const double c = s.positions[t[0]][axis];
      const bool in_plane =
          c == std::round(c) && s.positions[t[1]][axis] == c && s.positions[t[2]][axis] == c;
      ASSERT_FALSE(in_plane) << what << ": a triangle lies in the plane "
                             << "xyz"[axis] << " = " << c;
    }
  }
  for (const auto& [edge, use] : edge_uses(s)) {
    const glm::dvec3 a = s.positions[edge.first], b = s.positions[edge.second];
    const int uses = use.forward + use.backward;
    ASSERT_LE(uses, 2) << what << ": an edge has " << uses << " triangles";
    if (uses == 2) {
      ASSERT_EQ(use.forward, 1) << what << ": an edge is traversed twice in one direction";
    } else {
      ASSERT_TRUE(on_outer_face(a, b))
          << what << ": boundary edge (" << a.x << ", " << a.y << ", " << a.z << ") - (" << b.x
          << ", " << b.y << ", " << b.z << ") inside the block";
    }
    if (shared_axis >= 0 && on_plane(a, shared_axis, 1.0) && on_plane(b, shared_axis, 1.0)) {
      ASSERT_EQ(uses, 2) << what << ": an edge in the shared face is open";
    }
  }
}

// The corner classification of cell corner c (x + 2y + 4z) of a 2x2x2 pattern.
bool corner_above(std::uint32_t pattern, int c) {
  return (pattern >> c) & 1;
}

// For a boundary segment a -> b on a cube face (outward normal n): the face edge under
// `a` must have its counter-clockwise-first corner (seen from outside) below.
void check_segment_orientation(std::uint32_t pattern, const glm::dvec3& a, const glm::dvec3& b,
                               const std::string& what) {
  for (int axis = 0; axis < 3; ++axis) {
    for (int side = 0; side < 2; ++side) {
      if (!on_plane(a, axis, side) || !on_plane(b, axis, side)) continue;
      glm::dvec3 n(0.0);
      n[axis] = side ? 1.0 : -1.0;
      glm::dvec3 centre(0.5);
      centre[axis] = side;
      // The cube edge under a vertex: the coordinate strictly inside (0, 1) is its axis.
      auto edge_corners = [&](const glm::dvec3& p) {
        int along = -1;
        for (int q = 0; q < 3; ++q) {
          if (p[q] > 0.0 && p[q] < 1.0) along = q;
        }
        glm::dvec3 u = glm::round(p), w = glm::round(p);
        u[along] = 0.0;
        w[along] = 1.0;
        // Order the two corners counter-clockwise about n seen from outside.
        if (glm::dot(n, glm::cross(u - centre, w - u)) < 0.0) std::swap(u, w);
        return std::pair<int, int>(static_cast<int>(u.x + 2 * u.y + 4 * u.z),
                                   static_cast<int>(w.x + 2 * w.y + 4 * w.z));
      };
      const auto [a_first, a_second] = edge_corners(a);
      const auto [b_first, b_second] = edge_corners(b);
      ASSERT_FALSE(corner_above(pattern, a_first)) << what << ": segment start";
      ASSERT_TRUE(corner_above(pattern, a_second)) << what << ": segment start";
      ASSERT_TRUE(corner_above(pattern, b_first)) << what << ": segment end";
      ASSERT_FALSE(corner_above(pattern, b_second)) << what << ": segment end";
      return;
    }
  }
  FAIL() << what << ": boundary edge not on one cube face";
}

TEST(MarchingCubes, AllSingleCellConfigurations) {
  const float iso = 0.0f;
  std::size_t cells_with_triangles = 0;
  for (std::uint32_t pattern = 0; pattern < 256; ++pattern) {
    for (int trial = 0; trial < 24; ++trial) {
      Rng rng(7, pattern, static_cast<std::uint64_t>(trial));
      // Trial 0: all magnitudes 1000; others random, so ambiguous faces go both ways.
      const Volume v = pattern_volume({2, 2, 2}, pattern, iso, [&](int) {
        return trial == 0 ? 1000.0 : rng.uniform(1.0, 1000.0);
      });
      const std::string what =
          "pattern " + std::to_string(pattern) + " trial " + std::to_string(trial);
      const IsoSurface s = marching_cubes(v, MarchingCubesOptions{iso});
      int crossed = 0;
      for (int e = 0; e < 3; ++e) {
        for (int c = 0; c < 8; ++c) {
          const int o = c | (1 << e);
          if (o != c && corner_above(pattern, c) != corner_above(pattern, o)) ++crossed;
        }
      }
      ASSERT_EQ(s.vertex_count(), static_cast<std::size_t>(crossed)) << what;
      ASSERT_EQ(s.triangle_count() == 0, crossed == 0) << what;
      expect_unit_normals(s);
      check_block(v, s, -1, what);
      for (const auto& [edge, use] : edge_uses(s)) {
        if (use.forward + use.backward != 1) continue;
        const bool forward = use.forward == 1;
        const glm::dvec3 a = s.positions[forward ? edge.first : edge.second];
        const glm::dvec3 b = s.positions[forward ? edge.second : edge.first];
        check_segment_orientation(pattern, a, b, what);
      }
      cells_with_triangles += s.triangle_count() > 0 && trial > 0 ? 1 : 0;
    }
  }
  EXPECT_EQ(cells_with_triangles, 254u * 23u);  // every pattern but the two flat ones
}

// The decider outcome on the face shared by the two cells (at coordinate 1 of `axis`),
// as the test computes it: -1 if the face is not ambiguous, else 1 if the above corners
// are joined.
int shared_face_decision(const Volume& v, int axis, float iso) {
  glm::ivec3 p[4];
  int n = 0;
  for (int b = 0; b < 2; ++b)
    for (int a = 0; a < 2; ++a) {
      glm::ivec3 q(0);
      q[axis] = 1;
      q[(axis + 1) % 3] = a;
      q[(axis + 2) % 3] = b;
      p[n++] = q;
    }
  // p[0], p[3] and p[1], p[2] are the diagonals.
  auto g = [&](int m) { return static_cast<double>(v.at(p[m].x, p[m].y, p[m].z)) - iso; };
  const bool a0 = g(0) >= 0, a1 = g(1) >= 0, a2 = g(2) >= 0, a3 = g(3) >= 0;
  if (!(a0 == a3 && a1 == a2 && a0 != a1)) return -1;
  const double d03 = g(0) * g(3), d12 = g(1) * g(2);
  const double above = a0 ? d03 : d12, below = a0 ? d12 : d03;
  return below <= above ? 1 : 0;
}

TEST(MarchingCubes, AllPairsOfCellsSharingAFaceAreWatertight) {
  // Two cells along each axis: 12 samples, so all 4096 classifications (every pair of
  // 256-cases that agree on the shared face), each with magnitudes that force both
  // decider outcomes on an ambiguous shared face, the tie, and random magnitudes.
  const float iso = -650.0f;
  std::size_t decided[2] = {0, 0};
  for (int axis = 0; axis < 3; ++axis) {
    glm::ivec3 dims(2);
    dims[axis] = 3;
    for (std::uint32_t pattern = 0; pattern < 4096; ++pattern) {
      for (int trial = 0; trial < 5; ++trial) {
        Rng rng(11, pattern * 3 + static_cast<std::uint32_t>(axis),
                static_cast<std::uint64_t>(trial));
        const Volume v = pattern_volume(dims, pattern, iso, [&](int n) {
          const glm::ivec3 q(n % dims.x, (n / dims.x) % dims.y, n / (dims.x * dims.y));
          const bool on_shared = q[axis] == 1;
          const bool above = (pattern >> n) & 1;
          switch (trial) {
            case 0:
              return 500.0;  // tie: above joined
            case 1:
              return on_shared ? (above ? 20.0 : 400.0) : 300.0;  // below joined
            case 2:
              return on_shared ? (above ? 400.0 : 20.0) : 300.0;  // above joined
            default:
              return rng.uniform(0.5, 350.0);
          }
        });
        const std::string what = "axis " + std::to_string(axis) + " pattern " +
                                 std::to_string(pattern) + " trial " + std::to_string(trial);
        const IsoSurface s = marching_cubes(v, MarchingCubesOptions{iso});
        check_block(v, s, axis, what);
        if (::testing::Test::HasFatalFailure()) return;
        const int decision = shared_face_decision(v, axis, iso);
        if (decision >= 0) ++decided[decision];
        if (trial == 3 && decision >= 0) {
          MeshBuildReport report;
          to_surface_mesh(s, &report);
          ASSERT_EQ(report.rejected_faces, 0u) << what;
        }
      }
    }
  }
  // The shared face is ambiguous in 2 of its 16 patterns: 512 patterns per axis. The
  // forced trials give each decision at least once per such pattern and axis (the tie
  // and trial 2 join the above corners); the random trials add both.
  EXPECT_GT(decided[0], 3u * 512u);
  EXPECT_GT(decided[1], 2u * 3u * 512u);
}

// ---------------------------------------------------------------------------------
// Iso-values equal to sample values, random fields, placement and normals.
// ---------------------------------------------------------------------------------

// A volume whose border layer is `border`, so every surface inside is closed.
Volume with_border(Volume v, float border) {
  const glm::ivec3 d = v.dims();
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i)
        if (i == 0 || j == 0 || k == 0 || i == d.x - 1 || j == d.y - 1 || k == d.z - 1)
          v.at(i, j, k) = border;
  return v;
}

// `volume_sign`: +1 if tissue is enclosed (lumen outside), -1 for enclosed lumen.
void expect_watertight_manifold(const IsoSurface& s, const std::string& what,
                                double volume_sign = 1.0) {
  const MeshTopology t = analyze_topology(s);
  EXPECT_GT(t.faces, 0u) << what;
  EXPECT_TRUE(t.closed_and_consistent())
      << what << ": boundary " << t.boundary_edges << ", non-manifold " << t.non_manifold_edges
      << ", inconsistent " << t.inconsistent_edges;
  EXPECT_EQ(t.degenerate_faces, 0u) << what;
  EXPECT_EQ(t.duplicate_faces, 0u) << what;
  EXPECT_EQ(t.isolated_vertices, 0u) << what;
  EXPECT_GT(t.enclosed_volume_mm3 * volume_sign, 0.0)
      << what << ": volume " << t.enclosed_volume_mm3;
  MeshBuildReport report;
  const SurfaceMesh mesh = to_surface_mesh(s, &report);
  EXPECT_EQ(report.rejected_faces, 0u) << what;
  EXPECT_EQ(report.faces, s.triangle_count()) << what;
  // Closed, edge-manifold and vertex-manifold: OpenMesh sees no boundary either.
  std::size_t boundary_vertices = 0;
  for (const auto vh : mesh.vertices()) boundary_vertices += mesh.is_boundary(vh) ? 1 : 0;
  EXPECT_EQ(boundary_vertices, 0u) << what;
}

TEST(MarchingCubes, IsoEqualToSampleValues) {
  // A voxelised sphere of air with a -650 HU shell in 0 HU tissue, iso -650: every
  // surface vertex sits next to a sample equal to the iso-value.
  const VolumeGeometry g = cube_geometry(24);
  const Volume sphere = sample_field(g, [](const glm::dvec3& p) {
    const double r = glm::length(p);
    return r < 7.0 ? -1000.0 : r < 8.5 ? -650.0 : 0.0;
  });
  const IsoSurface s = marching_cubes(sphere, MarchingCubesOptions{-650.0f});
  expect_watertight_manifold(s, "voxelised sphere", -1.0);  // an air ball: lumen inside
  const MeshTopology t = analyze_topology(s);
  EXPECT_EQ(t.euler_characteristic, 2);
  EXPECT_EQ(t.components, 1u);

  // Random values from {-1000, -650, 0} with a lumen border: many cells whose corners
  // equal the iso-value, many ambiguous faces.
  VolumeGeometry rg;
  rg.dims = {20, 18, 16};
  Volume random(rg, 0.0f);
  for (std::size_t n = 0; n < random.size(); ++n) {
    Rng rng(3, 0, n);
    const double u = rng.uniform();
    random.samples()[n] = u < 0.4 ? -1000.0f : u < 0.7 ? -650.0f : 0.0f;
  }
  random = with_border(std::move(random), -1000.0f);
  expect_watertight_manifold(marching_cubes(random, MarchingCubesOptions{-650.0f}),
                             "random {-1000, -650, 0}");
}

TEST(MarchingCubes, RandomFieldsAreClosedManifolds) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    VolumeGeometry g;
    g.dims = {24, 20, 18};
    g.spacing = {0.7, 0.8, 1.25};
    Volume v(g, 0.0f);
    for (std::size_t n = 0; n < v.size(); ++n) {
      Rng rng(seed, 1, n);
      v.samples()[n] = static_cast<float>(rng.uniform(-1000.0, 300.0));
    }
    v = with_border(std::move(v), -1000.0f);
    expect_watertight_manifold(marching_cubes(v, MarchingCubesOptions{-350.0f}),
                               "uniform noise, seed " + std::to_string(seed));
  }
}

TEST(MarchingCubes, VerticesOnALinearFieldAndTheirNormals) {
  // f = a . world + b is reproduced exactly by linear interpolation and by central
  // differences, so vertices lie on the plane and normals equal -a / |a|.
  for (bool reflect : {false, true}) {
    const VolumeGeometry g = oblique_geometry(reflect);
    const glm::dvec3 a(3.0, -4.0, 12.0);  // |a| = 13 HU/mm
    const double b = -650.0 - glm::dot(a, g.world_from_voxel(glm::dvec3(18.3, 17.6, 11.2)));
    const Volume v = sample_field(g, [&](const glm::dvec3& p) { return glm::dot(a, p) + b; });
    const IsoSurface s = marching_cubes(v, MarchingCubesOptions{});
    ASSERT_GT(s.triangle_count(), 100u);
    const glm::dvec3 expected = -a / glm::length(a);
    for (std::size_t i = 0; i < s.vertex_count(); ++i) {
      const double plane = (glm::dot(a, s.positions[i]) + b + 650.0) / glm::length(a);
      // Float32 samples of values up to ~8000 HU round by ~5e-4 HU (4e-5 mm here), and
      // the kMinEdgeFraction clamp moves a vertex by at most 1e-3 of an edge.
      ASSERT_NEAR(plane, 0.0, 1.3e-3) << "reflect " << reflect << " vertex " << i;
      ASSERT_NEAR(glm::dot(glm::dvec3(s.normals[i]), expected), 1.0, 1e-5) << "vertex " << i;
    }
    // Face normals: the plane's normal, except on slivers a micrometre wide whose
    // vertices the rounding above tilts.
    for (const auto& t : s.triangles) {
      const glm::dvec3 n = face_normal(s, t);
      const double cosine = glm::dot(glm::normalize(n), expected);
      ASSERT_GT(cosine, 0.0) << "reflect " << reflect;
      if (0.5 * glm::length(n) > 1e-2) {
        ASSERT_GT(cosine, 0.9999) << "reflect " << reflect;
      }
    }
  }
}

TEST(MarchingCubes, NormalsInterpolateVolumeGradients) {
  const VolumeGeometry g = oblique_geometry(false);
  const glm::dvec3 centre = g.world_from_voxel(glm::dvec3(18.2, 17.7, 11.1));
  const Volume v = sample_field(g, [&](const glm::dvec3& p) {
    return hu_from_signed_distance(glm::length(p - centre) - 9.0, -1.0) +
           30.0 * std::sin(p.x / 3.0);
  });
  const IsoSurface s = marching_cubes(v, MarchingCubesOptions{});
  ASSERT_GT(s.vertex_count(), 100u);
  for (std::size_t n = 0; n < s.vertex_count(); ++n) {
    const glm::dvec3 index = g.voxel_from_world(s.positions[n]);
    // The owner sample and the edge axis: the one coordinate that is not an integer.
    glm::ivec3 p0(glm::round(index));
    int axis = -1;
    for (int q = 0; q < 3; ++q) {
      if (std::abs(index[q] - std::round(index[q])) > 1e-6) axis = q;
    }
    ASSERT_GE(axis, 0) << "vertex " << n << " is not inside a grid edge";
    p0[axis] = static_cast<int>(std::floor(index[axis]));
    glm::ivec3 p1 = p0;
    p1[axis] += 1;
    const double t = index[axis] - p0[axis];
    // t from the samples, and the vertex on the edge's linear interpolant.
    const double v0 = v.at(p0.x, p0.y, p0.z), v1 = v.at(p1.x, p1.y, p1.z);
    ASSERT_NEAR(t, std::clamp((-650.0 - v0) / (v1 - v0), kMinEdgeFraction, 1 - kMinEdgeFraction),
                1e-9);
    const glm::dvec3 grad =
        v.gradient_at_voxel(p0.x, p0.y, p0.z) +
        t * (v.gradient_at_voxel(p1.x, p1.y, p1.z) - v.gradient_at_voxel(p0.x, p0.y, p0.z));
    const glm::dvec3 expected = -grad / glm::length(grad);
    ASSERT_NEAR(glm::length(glm::dvec3(s.normals[n]) - expected), 0.0, 1e-6) << "vertex " << n;
  }
}

TEST(MarchingCubes, VanishingGradientFallsBackToTheEdgeDirection) {
  // Along x: 5, -1, 1, 3. The edge from x = 1 to x = 2 crosses 0 at t = 0.5, where the
  // central differences (1 - 5) / 2 and (3 - -1) / 2 cancel: the normal must point
  // along the edge towards the lower sample (x = 1), i.e. along -column 0.
  VolumeGeometry g = oblique_geometry(false);
  g.dims = {4, 2, 2};
  Volume v(g, 0.0f);
  const float row[4] = {5.0f, -1.0f, 1.0f, 3.0f};
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 4; ++i) v.at(i, j, k) = row[i];
  const IsoSurface s = marching_cubes(v, MarchingCubesOptions{0.0f});
  expect_unit_normals(s);
  const glm::dvec3 minus_x = -g.direction[0];
  std::size_t fallbacks = 0;
  for (std::size_t n = 0; n < s.vertex_count(); ++n) {
    const glm::dvec3 index = g.voxel_from_world(s.positions[n]);
    if (std::abs(index.x - 1.5) > 1e-9) continue;
    EXPECT_NEAR(glm::dot(glm::dvec3(s.normals[n]), minus_x), 1.0, 1e-6) << "vertex " << n;
    ++fallbacks;
  }
  EXPECT_EQ(fallbacks, 4u);  // the four x-edges from x = 1 to x = 2
}

TEST(MarchingCubes, FlatFieldAndSmallestVolume) {
  VolumeGeometry g;
  g.dims = {5, 4, 3};
  const IsoSurface flat = marching_cubes(Volume(g, -1000.0f), MarchingCubesOptions{});
  EXPECT_EQ(flat.vertex_count(), 0u);
  EXPECT_EQ(flat.triangle_count(), 0u);
  EXPECT_EQ(marching_cubes(Volume(g, -650.0f), MarchingCubesOptions{}).triangle_count(),
            0u);  // all above

  // 2 x 2 x 2, only corner 0 in air: one triangle cutting that corner, vertices at the
  // linear crossings, normal towards the corner.
  g.dims = {2, 2, 2};
  g.spacing = {0.5, 1.0, 2.0};
  Volume v(g, 0.0f);
  v.at(0, 0, 0) = -1000.0f;
  const IsoSurface s = marching_cubes(v, MarchingCubesOptions{-650.0f});
  ASSERT_EQ(s.vertex_count(), 3u);
  ASSERT_EQ(s.triangle_count(), 1u);
  const double t = 350.0 / 1000.0;
  // Vertex order: the owner voxel's x, y, z edges.
  EXPECT_NEAR(glm::length(s.positions[0] - glm::dvec3(0.5 * t, 0, 0)), 0.0, 1e-12);
  EXPECT_NEAR(glm::length(s.positions[1] - glm::dvec3(0, 1.0 * t, 0)), 0.0, 1e-12);
  EXPECT_NEAR(glm::length(s.positions[2] - glm::dvec3(0, 0, 2.0 * t)), 0.0, 1e-12);
  const glm::dvec3 n = face_normal(s, s.triangles[0]);
  EXPECT_LT(n.x, 0.0);
  EXPECT_LT(n.y, 0.0);
  EXPECT_LT(n.z, 0.0);
}

TEST(MarchingCubes, RejectsBadInput) {
  VolumeGeometry g;
  g.dims = {1, 4, 4};
  try {
    marching_cubes(Volume(g, 0.0f), MarchingCubesOptions{});
    FAIL() << "a 1 x 4 x 4 volume was accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("along x"), std::string::npos) << e.what();
  }
  g.dims = {4, 4, 1};
  EXPECT_THROW(marching_cubes(Volume(g, 0.0f), MarchingCubesOptions{}), InvalidInput);
  g.dims = {4, 4, 4};
  EXPECT_THROW(marching_cubes(Volume(g, 0.0f), MarchingCubesOptions{NAN}), InvalidInput);
  EXPECT_THROW(marching_cubes(Volume(g, 0.0f), MarchingCubesOptions{INFINITY}), InvalidInput);
  EXPECT_THROW(marching_cubes(Volume(), MarchingCubesOptions{}), InvalidInput);
}

// A field with many rows, ambiguous cells and empty stretches.
Volume busy_volume() {
  VolumeGeometry g;
  g.dims = {150, 61, 47};  // rows longer than one 64-bit word, not a multiple of 64
  g.spacing = {0.7, 0.7, 1.0};
  return sample_field(g, [](const glm::dvec3& p) {
    return -400.0 + 500.0 * std::sin(p.x * 0.31) * std::cos(p.y * 0.23 + p.z * 0.17) +
           200.0 * std::sin(p.z * 0.9 + p.x * 0.05);
  });
}

TEST(MarchingCubes, OutputDoesNotDependOnThreadCount) {
  const Volume v = busy_volume();
  IsoSurface one, two;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = marching_cubes(v, MarchingCubesOptions{});
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    Progress progress("marching cubes", marching_cubes_work_units(v.geometry()), false);
    two = marching_cubes(v, MarchingCubesOptions{}, &progress);
  }
  ASSERT_GT(one.triangle_count(), 10000u);
  ASSERT_EQ(one.vertex_count(), two.vertex_count());
  ASSERT_EQ(one.triangle_count(), two.triangle_count());
  for (std::size_t n = 0; n < one.vertex_count(); ++n) {
    ASSERT_EQ(one.positions[n], two.positions[n]) << "vertex " << n;
    ASSERT_EQ(one.normals[n], two.normals[n]) << "vertex " << n;
  }
  for (std::size_t n = 0; n < one.triangle_count(); ++n)
    ASSERT_EQ(one.triangles[n], two.triangles[n]) << n;

  // The reusing overload gives the same surface, also into a used buffer.
  IsoSurface reused = marching_cubes(v, MarchingCubesOptions{-100.0f});
  marching_cubes(v, MarchingCubesOptions{}, reused);
  EXPECT_EQ(reused.positions, one.positions);
  EXPECT_EQ(reused.triangles, one.triangles);
}

TEST(MarchingCubes, VerticesAndTrianglesComeInRowMajorOrder) {
  const Volume v = busy_volume();
  const VolumeGeometry& g = v.geometry();
  const IsoSurface s = marching_cubes(v, MarchingCubesOptions{});
  auto linear = [&](const glm::ivec3& p) {
    return static_cast<std::int64_t>(p.x) +
           g.dims.x * (static_cast<std::int64_t>(p.y) + g.dims.y * static_cast<std::int64_t>(p.z));
  };
  std::int64_t previous = -1;
  for (std::size_t n = 0; n < s.vertex_count(); ++n) {
    const glm::dvec3 index = g.voxel_from_world(s.positions[n]);
    glm::ivec3 owner(glm::floor(index + 1e-9));
    int axis = 0;
    for (int q = 0; q < 3; ++q) {
      if (std::abs(index[q] - std::round(index[q])) > 1e-6) axis = q;
    }
    const std::int64_t key = 3 * linear(owner) + axis;
    ASSERT_GT(key, previous) << "vertex " << n;
    previous = key;
  }
  previous = -1;
  for (std::size_t n = 0; n < s.triangle_count(); ++n) {
    const auto& t = s.triangles[n];
    const glm::dvec3 centroid = (s.positions[t[0]] + s.positions[t[1]] + s.positions[t[2]]) / 3.0;
    const std::int64_t cell = linear(glm::ivec3(glm::floor(g.voxel_from_world(centroid))));
    ASSERT_GE(cell, previous) << "triangle " << n;
    previous = cell;
  }
}

// Marching cubes within a region writes exactly the whole extraction's triangles and
// vertices wherever the region may reach, with the whole surface's ids and bounds.
TEST(MarchingCubes, WithinARegionWritesTheWholeSurfacesTrianglesThere) {
  struct Case {
    std::string name;
    VolumeGeometry geometry;
  };
  VolumeGeometry wide;
  wide.dims = {70, 21, 19};  // more than one 64-bit word and several runs of 16 cells per row
  wide.spacing = {0.7, 0.8, 1.25};
  wide.origin = glm::dvec3(-24.0, -8.0, -11.0);
  const VolumeGeometry oblique = oblique_geometry(true);
  for (const Case& c : {Case{"wide", wide}, Case{"oblique, reflected", oblique}}) {
    Volume v(c.geometry, 0.0f);
    for (std::size_t n = 0; n < v.size(); ++n) {
      Rng rng(7, 1, n);
      v.samples()[n] = static_cast<float>(rng.uniform(-1000.0, 300.0));
    }
    const MarchingCubesOptions options{-350.0f};
    const IsoSurface whole = marching_cubes(v, options);
    ASSERT_GT(whole.triangle_count(), 1000u) << c.name;
    glm::dvec3 lo(std::numeric_limits<double>::infinity()), hi(-std::numeric_limits<double>::infinity());
    for (const glm::dvec3& p : whole.positions) {
      lo = glm::min(lo, p);
      hi = glm::max(hi, p);
    }
    // A half-space x + 0.5 y <= offset through the middle of the surface, and a region
    // that excludes nothing.
    const glm::dvec3 normal = glm::normalize(glm::dvec3(1.0, 0.5, 0.0));
    const double offset = glm::dot(normal, 0.5 * (lo + hi));
    const auto excludes = [&](const glm::dvec3& a, const glm::dvec3& b) {
      const glm::dvec3 inner(normal.x >= 0.0 ? a.x : b.x, normal.y >= 0.0 ? a.y : b.y, normal.z >= 0.0 ? a.z : b.z);
      return glm::dot(normal, inner) > offset;
    };
    const auto nothing = [](const glm::dvec3&, const glm::dvec3&) { return false; };
    for (int region = 0; region < 2; ++region) {
      const std::string what = c.name + (region == 0 ? ", half-space" : ", all of space");
      const WorldBoxExcluded test = region == 0 ? WorldBoxExcluded(excludes) : WorldBoxExcluded(nothing);
      const PartialIsoSurface part = marching_cubes_within(v, options, test);
      ASSERT_EQ(part.vertex_count, whole.vertex_count()) << what;
      ASSERT_EQ(part.triangle_count, whole.triangle_count()) << what;
      EXPECT_EQ(part.lo, lo) << what;
      EXPECT_EQ(part.hi, hi) << what;
      std::vector<std::uint8_t> written(whole.triangle_count(), 0);
      std::size_t previous_end = 0;
      for (const auto& range : part.written) {
        ASSERT_LT(range[0], range[1]) << what;
        ASSERT_LE(range[1], whole.triangle_count()) << what;
        if (&range != &part.written.front()) {
          ASSERT_LT(previous_end, range[0]) << what << ": ascending, disjoint";
        }
        previous_end = range[1];
        for (std::size_t f = range[0]; f < range[1]; ++f) {
          written[f] = 1;
          ASSERT_EQ(part.triangles[f], whole.triangles[f]) << what << ", triangle " << f;
          for (const std::uint32_t corner : part.triangles[f]) {
            ASSERT_EQ(part.positions[corner], whole.positions[corner]) << what << ", vertex " << corner;
            ASSERT_EQ(part.normals[corner], whole.normals[corner]) << what << ", vertex " << corner;
          }
        }
      }
      std::size_t kept = 0, count = 0;
      for (std::size_t f = 0; f < whole.triangle_count(); ++f) {
        const auto& t = whole.triangles[f];
        const glm::dvec3& a = whole.positions[t[0]];
        const glm::dvec3& b = whole.positions[t[1]];
        const glm::dvec3& d = whole.positions[t[2]];
        count += written[f];
        if (test(glm::min(a, glm::min(b, d)), glm::max(a, glm::max(b, d)))) continue;
        ++kept;
        ASSERT_TRUE(written[f]) << what << ": triangle " << f << " may be reached but was not written";
      }
      EXPECT_GT(kept, 0u) << what;
      if (region == 0) {
        EXPECT_LT(count, whole.triangle_count() * 3 / 4) << what << ": about half the surface is left out";
      } else {
        EXPECT_EQ(count, whole.triangle_count()) << what;
      }
    }
  }
}

}  // namespace
}  // namespace colonray
