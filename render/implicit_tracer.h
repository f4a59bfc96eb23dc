// The implicit ray path: the iso-surface caster that is the reference for the mesh
// path (DESIGN.md, "The two ray paths"; thesis §2.3.2–2.3.3).
//
// Rays are transformed once into continuous index space (world = origin + direction ·
// (spacing ⊙ index), so any spacing and any direction matrix, reflections and oblique
// ones included, is honoured; t stays in world mm because the map is affine), clipped
// to the sample box [0, n − 1]³ (a ray parallel to a face and within 1e-9 voxel of it
// counts as on it), and walked cell by cell (Amanatides & Woo 1987) inside
// the bricks of MinMaxBricks whose range allows a crossing, brick by brick through the
// others (empty-space skipping). Each cell whose 8 corners allow a crossing gets the
// cubic of its trilinear interpolant along the ray, and the first crossing is found by
// the chosen RootMode (render/cubic_roots.h).
//
// What counts as a hit. "Inside tissue" is f >= iso, as in marching cubes. The side of
// the ray is the side at its first point in the grid (max(tnear, grid entry)); the hit
// is the first point after it where the trilinear interpolant f is on the other side:
//   - a ray from the lumen (f < iso) hits where f first reaches iso;
//   - a ray that starts inside tissue (a camera in the wall, a secondary ray started
//     below the surface) hits where f first drops below iso, its way out;
//   - a ray that enters the grid from outside takes the side where it enters: the
//     volume's border is no surface (the marching-cubes mesh is open there too).
// So shadow and AO rays and a camera inside tissue behave as on the mesh path, which
// hits the first triangle whatever its orientation. A ray that only touches the
// surface (tangent, double root) hits only if f reaches iso in double precision. A ray
// that starts exactly on the surface (f = iso) is inside and hits at its start if it
// heads into the lumen; secondary rays avoid that with secondary_ray_offset(). Cells
// with a non-finite corner sample have no surface. Outside [tnear, tfar] nothing hits.
//
// Hit record (render/ray.h), as on the mesh path: t in mm along the unit world ray;
// position = origin + t·direction (world mm); shading normal n = −g/|g| with
// g = Volume::gradient_trilinear at the hit (the voxel gradients interpolated
// trilinearly, the gradient the mesh path's vertex normals come from); geometric
// normal = −∇f/|∇f| of the exact trilinear interpolant of the hit cell (the true
// normal of the surface that was hit). Both point into the lumen. Fallbacks, so both
// are always finite and unit: where |g| <= 1e-6 |∇f| (or g is not finite) the shading
// normal is the geometric one; where ∇f vanishes, the geometric normal is the shading
// one; where both vanish, −direction. primitive = linear cell index
// i + (nx − 1)·(j + (ny − 1)·k); no attributes yet; barycentric 0.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string_view>

#include <glm/glm.hpp>

#include "render/cubic_roots.h"
#include "render/minmax_bricks.h"
#include "render/ray.h"
#include "render/tracer.h"
#include "src/core/volume.h"

namespace colonray {

struct ImplicitOptions {
  RootMode mode = RootMode::kExact;
  int isvr_subdivisions = 4;        // kIsvr: bisection levels, 0 to 30
  int regula_falsi_iterations = 4;  // kIsvr: Illinois steps, 0 to 100
  // kExact: the crossing is refined until it moves less than this, in voxel units
  // (index space) along the ray; (0, 0.5].
  double tolerance_vox = 1e-6;
  int brick_cells = kDefaultBrickCells;  // B of the min/max bricks, 1 to 1024
  // Off: no brick or corner range tests, every cell's cubic is examined (a reference
  // for tests and the benchmark; the hits are the same).
  bool empty_space_skipping = true;
};

// Work done by one ray, for benchmarks and tests.
struct ImplicitTraversalStats {
  std::uint64_t bricks = 0;        // bricks entered
  std::uint64_t cells = 0;         // cells entered inside candidate bricks
  std::uint64_t cubics = 0;        // cells whose cubic was built and searched

  ImplicitTraversalStats& operator+=(const ImplicitTraversalStats& o) {
    bricks += o.bricks;
    cells += o.cells;
    cubics += o.cubics;
    return *this;
  }
};

class ImplicitTracer final : public SurfaceTracer {
 public:
  // Shares ownership of `volume`, which must not be modified while the tracer lives
  // (the bricks are built once, here, in parallel). Throws InvalidInput if the volume
  // is null or has fewer than 2 samples on an axis, iso is not finite, an option is out
  // of its range (the message names it), or the grid has 2^32 − 1 cells or more.
  ImplicitTracer(std::shared_ptr<const Volume> volume, float iso, const ImplicitOptions& options = {});

  // Closest hits, ray by ray (parallelism comes from the integrator's tiles). Rays with
  // tnear > tfar miss. Throws InternalError for a non-finite origin or direction or a
  // negative tnear (a caller's bug), as the mesh path. Thread-safe, allocates nothing.
  void intersect(std::span<const Ray> rays, std::span<SurfaceHit> hits) const override;
  // occluded[i] = 1 if ray i crosses the surface within [tnear, tfar] (the same
  // crossings as intersect, found without refining them; stops at the first).
  void occluded(std::span<const Ray> rays, std::span<std::uint8_t> occluded) const override;
  // max(1e-3 · min spacing, 4 · tolerance_vox · max spacing, 64 ulp of the largest world
  // coordinate of the grid), mm: far above the exact mode's error, far below a voxel.
  // The approximate modes place hits up to a cell segment off the surface; their
  // secondary rays can start on the wrong side and self-occlude, which is part of what
  // comparing the modes shows.
  double secondary_ray_offset() const override { return secondary_ray_offset_; }
  std::string_view name() const override { return "implicit"; }

  // One ray; `stats` (may be null) accumulates the work done.
  SurfaceHit trace(const Ray& ray, ImplicitTraversalStats* stats = nullptr) const;
  bool trace_occluded(const Ray& ray, ImplicitTraversalStats* stats = nullptr) const;

  const Volume& volume() const { return *volume_; }
  float iso() const { return iso_; }
  const ImplicitOptions& options() const { return options_; }
  const MinMaxBricks& bricks() const { return bricks_; }

 private:
  struct Crossing;
  template <bool kLocate>
  bool cast(const Ray& ray, Crossing& crossing, ImplicitTraversalStats* stats) const;
  void fill_hit(const Ray& ray, const Crossing& crossing, SurfaceHit& hit) const;

  std::shared_ptr<const Volume> volume_;
  float iso_ = 0.0f;
  ImplicitOptions options_;
  MinMaxBricks bricks_;
  glm::dmat3 voxel_from_world_linear_{1.0};  // inverse of direction · diag(spacing)
  glm::dmat3 world_gradient_from_index_{1.0};  // its transpose
  glm::dvec3 origin_{0.0};
  glm::ivec3 cell_dims_{0};
  const float* samples_ = nullptr;  // volume_'s samples, x fastest
  std::size_t stride_y_ = 0;        // samples between (i, j, k) and (i, j + 1, k)
  std::size_t stride_z_ = 0;        // and (i, j, k + 1)
  double secondary_ray_offset_ = 0.0;
};

}  // namespace colonray
