// Fixtures for the lighting, shadow and AO tests (STYLE.md, pattern 12): analytic fields
// sampled into volumes (iso 0, tissue where f >= 0), so the mesh path (marching cubes +
// Embree) and the implicit path (the caster) see the same surface.
#pragma once

#include <algorithm>
#include <cmath>
#include <memory>

#include <glm/glm.hpp>

#include "render/implicit_tracer.h"
#include "render/mesh_tracer.h"
#include "tests/implicit_fixtures.h"

namespace colonray::testing {

// Both ray paths over one volume.
struct BothPaths {
  std::shared_ptr<const Volume> volume;
  std::unique_ptr<MeshTracer> mesh;
  std::unique_ptr<ImplicitTracer> implicit;
  const SurfaceTracer& path(int i) const {
    return i == 0 ? static_cast<const SurfaceTracer&>(*mesh) : static_cast<const SurfaceTracer&>(*implicit);
  }
};

// The grid starts 0.1 mm below `lo` on every axis, so no sample of the fixtures' planes
// (z = 0, plate faces and edges on the mm grid) is exactly at the iso-value (marching
// cubes nudges such samples off it, which would lift the surface off the analytic one).
template <typename Field>
BothPaths make_both_paths(glm::dvec3 lo, const glm::dvec3& hi, double spacing, Field field) {
  lo -= glm::dvec3(0.1);
  const glm::ivec3 dims = glm::ivec3(glm::ceil((hi - lo) / spacing)) + 1;
  BothPaths p;
  p.volume = sample_field(make_geometry(dims, glm::dvec3(spacing), lo), field);
  p.mesh = make_mesh_tracer(*p.volume, 0.0f);
  p.implicit = std::make_unique<ImplicitTracer>(p.volume, 0.0f);
  return p;
}

// A hemispherical cup of radius R centred at the origin, opening towards +z: tissue
// outside the sphere and below z = 0 (the rim plane, an annulus flush with the rim).
inline BothPaths make_cup(double radius, double spacing) {
  const double m = radius + 3.0;
  return make_both_paths(glm::dvec3(-m, -m, -radius - 3.0), glm::dvec3(m, m, 3.0), spacing,
                         [radius](const glm::dvec3& p) { return std::min(glm::length(p) - radius, -p.z); });
}

// The plane z = 0 (tissue below) over [-half, half]² (plus a margin below and above).
inline BothPaths make_floor(double half, double spacing, double above = 4.0) {
  return make_both_paths(glm::dvec3(-half, -half, -3.0), glm::dvec3(half, half, above), spacing,
                         [](const glm::dvec3& p) { return -p.z; });
}

// The floor z = 0 plus a tissue sphere of radius r centred at `centre` in the air above.
inline BothPaths make_sphere_over_floor(double half, double spacing, const glm::dvec3& centre, double r) {
  return make_both_paths(glm::dvec3(-half, -half, -3.0), glm::dvec3(half, half, centre.z + r + 3.0), spacing,
                         [centre, r](const glm::dvec3& p) { return std::max(-p.z, r - glm::length(p - centre)); });
}

// The floor z = 0 plus a square plate |x|, |y| <= a, thickness t, centred at height h.
inline BothPaths make_plate_over_floor(double half, double spacing, double a, double t, double h) {
  return make_both_paths(glm::dvec3(-half, -half, -3.0), glm::dvec3(half, half, h + 4.0), spacing,
                         [a, t, h](const glm::dvec3& p) {
                           const double plate = std::min({t / 2.0 - std::abs(p.z - h), a - std::abs(p.x), a - std::abs(p.y)});
                           return std::max(-p.z, plate);
                         });
}

// The hit of a ray from `origin` along `direction` (unit), or a failed expectation.
inline SurfaceHit trace_one(const SurfaceTracer& tracer, const glm::dvec3& origin, const glm::dvec3& direction) {
  Ray ray;
  ray.origin = origin;
  ray.direction = glm::normalize(direction);
  SurfaceHit hit;
  tracer.intersect(std::span<const Ray>(&ray, 1), std::span<SurfaceHit>(&hit, 1));
  return hit;
}

}  // namespace colonray::testing
