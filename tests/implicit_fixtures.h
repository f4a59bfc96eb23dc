// Fixtures for the implicit ray path tests (STYLE.md, pattern 12): volumes sampled from
// analytic fields, geometries with any spacing and direction matrix, an independent
// double-precision trilinear interpolant and a brute-force first-crossing search
// (dense sampling + bisection) to check the caster against.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

#include <glm/glm.hpp>

#include "meshing/marching_cubes.h"
#include "meshing/surface_mesh.h"
#include "render/mesh_tracer.h"
#include "render/ray.h"
#include "src/core/volume.h"

namespace colonray::testing {

inline VolumeGeometry make_geometry(const glm::ivec3& dims, const glm::dvec3& spacing,
                                    const glm::dvec3& origin = glm::dvec3(0.0),
                                    const glm::dmat3& direction = glm::dmat3(1.0)) {
  VolumeGeometry g;
  g.dims = dims;
  g.spacing = spacing;
  g.origin = origin;
  g.direction = direction;
  return g;
}

// Rotation by `angle` radians about the unit `axis` (Rodrigues).
inline glm::dmat3 rotation(const glm::dvec3& axis, double angle) {
  const glm::dvec3 k = glm::normalize(axis);
  const double c = std::cos(angle), s = std::sin(angle);
  glm::dmat3 m(c);
  // m = c·I + s·[k]x + (1 − c)·k kᵀ, column-major (m[col][row]).
  for (int col = 0; col < 3; ++col) {
    for (int row = 0; row < 3; ++row) m[col][row] += (1.0 - c) * k[row] * k[col];
  }
  m[1][0] -= s * k.z;
  m[2][0] += s * k.y;
  m[0][1] += s * k.z;
  m[2][1] -= s * k.x;
  m[0][2] -= s * k.y;
  m[1][2] += s * k.x;
  return m;
}

// A volume whose sample at index (i, j, k) is field(world_from_voxel(i, j, k)).
template <typename Field>
std::shared_ptr<const Volume> sample_field(const VolumeGeometry& geometry, Field field) {
  auto volume = std::make_shared<Volume>(geometry);
  const glm::ivec3 d = geometry.dims;
  for (int k = 0; k < d.z; ++k) {
    for (int j = 0; j < d.y; ++j) {
      for (int i = 0; i < d.x; ++i) {
        volume->at(i, j, k) = static_cast<float>(field(geometry.world_from_voxel(glm::dvec3(i, j, k))));
      }
    }
  }
  return volume;
}

// The trilinear interpolant at a continuous index inside the grid, in double, from the
// product form Σ w_i w_j w_k c_ijk (independent of Volume::sample_trilinear's lerps).
inline double trilinear_reference(const Volume& volume, const glm::dvec3& index) {
  const glm::ivec3 d = volume.dims();
  int c[3];
  double f[3];
  for (int a = 0; a < 3; ++a) {
    const double x = std::clamp(index[a], 0.0, static_cast<double>(d[a] - 1));
    c[a] = std::min(static_cast<int>(std::floor(x)), d[a] - 2);
    f[a] = x - c[a];
  }
  double sum = 0.0;
  for (int corner = 0; corner < 8; ++corner) {
    const int dx = corner & 1, dy = (corner >> 1) & 1, dz = (corner >> 2) & 1;
    const double w = (dx ? f[0] : 1.0 - f[0]) * (dy ? f[1] : 1.0 - f[1]) * (dz ? f[2] : 1.0 - f[2]);
    sum += w * static_cast<double>(volume.at(c[0] + dx, c[1] + dy, c[2] + dz));
  }
  return sum;
}

// The first crossing of the trilinear interpolant along `ray` by brute force: clips the
// ray to the sample box (slab test) and to [tnear, min(tfar, t_max)], samples every
// `step_vox` voxels (index-space length); the side is that of the first sample; the
// first sample on the other side (inside = f >= iso) is bisected against its
// predecessor to 1e-13 mm. Crossing pairs closer than step_vox can be missed: use it
// where the field has none.
inline std::optional<double> brute_force_crossing(const Volume& volume, float iso, const Ray& ray,
                                                  double step_vox, double t_max) {
  const glm::dmat3 m = glm::inverse(volume.geometry().linear_world_from_voxel());
  const glm::dvec3 v0 = m * (ray.origin - volume.geometry().origin);
  const glm::dvec3 dv = m * ray.direction;
  double t_begin = ray.tnear;
  double t_end = std::min(ray.tfar, t_max);
  for (int a = 0; a < 3; ++a) {
    const double hi = volume.dims()[a] - 1;
    if (dv[a] == 0.0) {
      if (v0[a] < 0.0 || v0[a] > hi) return std::nullopt;
      continue;
    }
    double ta = -v0[a] / dv[a], tb = (hi - v0[a]) / dv[a];
    if (ta > tb) std::swap(ta, tb);
    t_begin = std::max(t_begin, ta);
    t_end = std::min(t_end, tb);
  }
  if (!(t_begin <= t_end)) return std::nullopt;
  const double dt = step_vox / glm::length(dv);
  auto value = [&](double t) { return trilinear_reference(volume, v0 + t * dv) - iso; };
  const bool inside = value(t_begin) >= 0.0;
  double t_prev = t_begin;
  for (double t = t_begin + dt;; t += dt) {
    const bool last = t >= t_end;
    if (last) t = t_end;
    if ((value(t) >= 0.0) != inside) {
      double lo = t_prev, hi = t;
      for (int i = 0; i < 200 && hi - lo > 1e-13 * std::max(1.0, std::abs(hi)); ++i) {
        const double mid = 0.5 * (lo + hi);
        if ((value(mid) >= 0.0) != inside) {
          hi = mid;
        } else {
          lo = mid;
        }
      }
      return 0.5 * (lo + hi);
    }
    t_prev = t;
    if (last) break;
  }
  return std::nullopt;
}

// Index-space length of one mm along the unit world direction d: converts a depth
// difference in mm into voxels along the ray.
inline double voxels_per_mm(const VolumeGeometry& geometry, const glm::dvec3& d) {
  return glm::length(glm::inverse(geometry.linear_world_from_voxel()) * d);
}

// The mesh path over the same volume: marching cubes -> SurfaceMesh -> MeshTracer.
// `faces` (may be null) receives the triangle count; rejected faces are a failure of
// the marching-cubes contract and reported through `rejected`.
inline std::unique_ptr<MeshTracer> make_mesh_tracer(const Volume& volume, float iso,
                                                    std::size_t* faces = nullptr,
                                                    std::size_t* rejected = nullptr) {
  MarchingCubesOptions options;
  options.iso = iso;
  const IsoSurface surface = marching_cubes(volume, options);
  MeshBuildReport report;
  const SurfaceMesh mesh = to_surface_mesh(surface, &report);
  if (faces) *faces = report.faces;
  if (rejected) *rejected = report.rejected_faces;
  return std::make_unique<MeshTracer>(mesh);
}

}  // namespace colonray::testing
