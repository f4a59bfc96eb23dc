// Test meshes built in code (STYLE.md, pattern 12), independent of marching cubes:
// an icosphere, a plane, a closed box (a thin plate) and a closed tube, each a
// SurfaceMesh with shared vertices, analytic vertex normals into the lumen and
// triangles counter-clockwise seen from the lumen (the contract of meshing/).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <numbers>
#include <utility>
#include <vector>

#include <glm/glm.hpp>

#include "meshing/surface_mesh.h"

namespace colonray::testing {

// Which side of a closed surface is air: inside (the colon, camera inside) or outside
// (a polyp or a plate seen from the air).
enum class Lumen { kInside, kOutside };

inline SurfaceMesh::VertexHandle add_vertex(SurfaceMesh& mesh, const glm::dvec3& p,
                                            const glm::dvec3& normal) {
  const auto vh = mesh.add_vertex(SurfaceMesh::Point(p.x, p.y, p.z));
  const glm::vec3 n(glm::normalize(normal));
  mesh.set_normal(vh, SurfaceMesh::Normal(n.x, n.y, n.z));
  return vh;
}

inline void add_triangle(SurfaceMesh& mesh, int a, int b, int c) {
  mesh.add_face(mesh.vertex_handle(a), mesh.vertex_handle(b), mesh.vertex_handle(c));
}

// Icosahedron subdivided `subdivisions` times (20·4^s triangles), vertices on the
// sphere, normals radial (outward for Lumen::kOutside, inward for kInside).
inline SurfaceMesh make_icosphere(const glm::dvec3& centre, double radius, int subdivisions,
                                  Lumen lumen) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<glm::dvec3> unit = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                                  {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                                  {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (glm::dvec3& p : unit) p = glm::normalize(p);
  // Counter-clockwise seen from outside.
  std::vector<std::array<int, 3>> faces = {
      {0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
      {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
      {3, 8, 9},  {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> midpoint;
    auto mid = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      unit.push_back(glm::normalize(unit[static_cast<std::size_t>(a)] + unit[static_cast<std::size_t>(b)]));
      const int index = static_cast<int>(unit.size()) - 1;
      midpoint.emplace(key, index);
      return index;
    };
    std::vector<std::array<int, 3>> finer;
    finer.reserve(faces.size() * 4);
    for (const auto& f : faces) {
      const int ab = mid(f[0], f[1]), bc = mid(f[1], f[2]), ca = mid(f[2], f[0]);
      finer.push_back({f[0], ab, ca});
      finer.push_back({f[1], bc, ab});
      finer.push_back({f[2], ca, bc});
      finer.push_back({ab, bc, ca});
    }
    faces = std::move(finer);
  }
  SurfaceMesh mesh;
  mesh.reserve(unit.size(), faces.size() * 3 / 2, faces.size());
  const double side = lumen == Lumen::kOutside ? 1.0 : -1.0;
  for (const glm::dvec3& u : unit) add_vertex(mesh, centre + radius * u, side * u);
  for (const auto& f : faces) {
    if (lumen == Lumen::kOutside) {
      add_triangle(mesh, f[0], f[1], f[2]);
    } else {
      add_triangle(mesh, f[0], f[2], f[1]);
    }
  }
  return mesh;
}

// The largest distance between the sphere and the inscribed icosphere's triangles
// (radius minus the smallest distance from the centre to a triangle's plane): the
// polygonal approximation's bound on radial error.
inline double icosphere_max_deviation(const SurfaceMesh& mesh, const glm::dvec3& centre,
                                      double radius) {
  double min_plane_distance = radius;
  for (const auto fh : mesh.faces()) {
    std::array<glm::dvec3, 3> p;
    int k = 0;
    for (const auto vh : mesh.fv_range(fh)) {
      const auto& q = mesh.point(vh);
      p[static_cast<std::size_t>(k++)] = glm::dvec3(q[0], q[1], q[2]);
    }
    const glm::dvec3 n = glm::normalize(glm::cross(p[1] - p[0], p[2] - p[0]));
    min_plane_distance = std::min(min_plane_distance, std::abs(glm::dot(p[0] - centre, n)));
  }
  return radius - min_plane_distance;
}

// A square grid of 2·n² triangles in the plane through `centre` spanned by the unit
// axes u and v (half-size `half` mm), lumen on the side of u × v.
inline SurfaceMesh make_plane(const glm::dvec3& centre, const glm::dvec3& u, const glm::dvec3& v,
                              double half, int n) {
  SurfaceMesh mesh;
  const glm::dvec3 normal = glm::normalize(glm::cross(u, v));
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      const double a = -half + 2.0 * half * i / n;
      const double b = -half + 2.0 * half * j / n;
      add_vertex(mesh, centre + a * u + b * v, normal);
    }
  }
  auto index = [n](int i, int j) { return j * (n + 1) + i; };
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      add_triangle(mesh, index(i, j), index(i + 1, j), index(i + 1, j + 1));
      add_triangle(mesh, index(i, j), index(i + 1, j + 1), index(i, j + 1));
    }
  }
  return mesh;
}

// A closed axis-aligned box [lo, hi] of 12 triangles with the lumen outside (a plate
// in the air); corner normals point outward along the corner diagonal.
inline SurfaceMesh make_box(const glm::dvec3& lo, const glm::dvec3& hi) {
  SurfaceMesh mesh;
  const glm::dvec3 c = 0.5 * (lo + hi);
  for (int k = 0; k < 8; ++k) {
    const glm::dvec3 p((k & 1) ? hi.x : lo.x, (k & 2) ? hi.y : lo.y, (k & 4) ? hi.z : lo.z);
    add_vertex(mesh, p, p - c);
  }
  // Quads counter-clockwise seen from outside: -x, +x, -y, +y, -z, +z.
  const int quads[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
  for (const auto& q : quads) {
    add_triangle(mesh, q[0], q[1], q[2]);
    add_triangle(mesh, q[0], q[2], q[3]);
  }
  return mesh;
}

// A closed cylinder with its lumen inside: axis along +z through `centre`, from
// z = centre.z - length/2 to centre.z + length/2, `around` segments and `along` rings
// on the wall, flat caps (own rim vertices so that cap normals are exact).
inline SurfaceMesh make_closed_tube(const glm::dvec3& centre, double radius, double length,
                                    int around, int along) {
  SurfaceMesh mesh;
  const double pi = std::numbers::pi;
  const double z0 = centre.z - 0.5 * length;
  auto ring_point = [&](int i, double z) {
    const double a = 2.0 * pi * i / around;
    return glm::dvec3(centre.x + radius * std::cos(a), centre.y + radius * std::sin(a), z);
  };
  for (int j = 0; j <= along; ++j) {
    const double z = z0 + length * j / along;
    for (int i = 0; i < around; ++i) {
      const glm::dvec3 p = ring_point(i, z);
      add_vertex(mesh, p, glm::dvec3(centre.x - p.x, centre.y - p.y, 0.0));
    }
  }
  auto wall = [around](int i, int j) { return j * around + (i % around); };
  for (int j = 0; j < along; ++j) {
    for (int i = 0; i < around; ++i) {
      // (i, j) -> (i + 1, j) -> (i + 1, j + 1) winds outward; reversed for the lumen inside.
      add_triangle(mesh, wall(i, j), wall(i + 1, j + 1), wall(i + 1, j));
      add_triangle(mesh, wall(i, j), wall(i, j + 1), wall(i + 1, j + 1));
    }
  }
  for (int cap = 0; cap < 2; ++cap) {
    const double z = cap == 0 ? z0 : z0 + length;
    const glm::dvec3 normal(0.0, 0.0, cap == 0 ? 1.0 : -1.0);  // into the tube
    const int first = static_cast<int>(mesh.n_vertices());
    add_vertex(mesh, glm::dvec3(centre.x, centre.y, z), normal);
    for (int i = 0; i < around; ++i) add_vertex(mesh, ring_point(i, z), normal);
    for (int i = 0; i < around; ++i) {
      const int a = first + 1 + i;
      const int b = first + 1 + (i + 1) % around;
      if (cap == 0) {
        add_triangle(mesh, first, a, b);
      } else {
        add_triangle(mesh, first, b, a);
      }
    }
  }
  return mesh;
}

}  // namespace colonray::testing
