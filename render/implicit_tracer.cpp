#include "render/implicit_tracer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/geometry.h"

namespace colonray {

// What cast() found: where, and in which cell (for the hit record).
struct ImplicitTracer::Crossing {
  double t = 0.0;                   // mm along the unit ray
  glm::ivec3 cell{0};               // the cell holding the crossing
  glm::dvec3 index{0.0};            // continuous index of the crossing
  std::array<double, 8> corners{};  // the cell's corner values minus iso
};

namespace {

// The caller passed a ray no tracer can trace: a bug, reported with the ray.
[[noreturn]] void fail_ray(const Ray& ray) {
  throw InternalError(concat("implicit tracer: ray with a non-finite origin (", ray.origin.x, ", ",
                             ray.origin.y, ", ", ray.origin.z, ") or direction (", ray.direction.x,
                             ", ", ray.direction.y, ", ", ray.direction.z,
                             ") or a negative tnear (", ray.tnear, ")"));
}

// Checks a ray as the mesh path does; returns false for an empty interval.
inline bool check_ray(const Ray& ray) {
  if (!(finite3(ray.origin) && finite3(ray.direction) && ray.tnear >= 0.0)) [[unlikely]] {
    fail_ray(ray);
  }
  DCHECK(std::abs(glm::dot(ray.direction, ray.direction) - 1.0) < 1e-6,
         "ray direction is not unit");
  return ray.tnear <= ray.tfar;
}

// The cell (0 .. cells − 1) holding coordinate x for a ray moving with d along the axis:
// a point exactly on a cell boundary belongs to the cell the ray moves into.
inline int cell_coordinate(double x, double d, int cells) {
  const double f = std::floor(x);
  const double c = (d < 0.0 && f == x) ? f - 1.0 : f;
  if (!(c > 0.0)) return 0;  // also NaN
  if (c >= static_cast<double>(cells - 1)) return cells - 1;
  return static_cast<int>(c);
}

inline double lerp(double a, double b, double t) { return a + t * (b - a); }

// How far (voxels) outside a face of the sample box a ray parallel to it may lie and
// still count as on it: world coordinates of 1e5 mm round to ~1e-11 mm.
constexpr double kFaceSlackVox = 1e-9;

// Gradient, in index space, of the trilinear interpolant of corners c (x + 2y + 4z) at
// local coordinates q.
glm::dvec3 trilinear_gradient(const std::array<double, 8>& c, const glm::dvec3& q) {
  const double gx = lerp(lerp(c[1] - c[0], c[3] - c[2], q.y), lerp(c[5] - c[4], c[7] - c[6], q.y), q.z);
  const double gy = lerp(lerp(c[2] - c[0], c[3] - c[1], q.x), lerp(c[6] - c[4], c[7] - c[5], q.x), q.z);
  const double gz = lerp(lerp(c[4] - c[0], c[5] - c[1], q.x), lerp(c[6] - c[2], c[7] - c[3], q.x), q.y);
  return {gx, gy, gz};
}

// −v/|v| if |v| is positive and finite, else false.
bool into_lumen(const glm::dvec3& v, glm::dvec3& n, double* length = nullptr) {
  const double len = glm::length(v);
  if (length) *length = len;
  if (!(len > 0.0 && std::isfinite(len))) return false;
  n = v * (-1.0 / len);
  return true;
}

}  // namespace

ImplicitTracer::ImplicitTracer(std::shared_ptr<const Volume> volume, float iso,
                               const ImplicitOptions& options)
    : volume_(std::move(volume)), iso_(iso), options_(options) {
  if (!volume_) throw InvalidInput("implicit tracer: no volume given");
  const VolumeGeometry& geometry = volume_->geometry();
  const glm::ivec3 dims = geometry.dims;
  if (dims.x < 2 || dims.y < 2 || dims.z < 2) {
    throw InvalidInput(concat("implicit tracer: volume is ", dims.x, " x ", dims.y, " x ", dims.z,
                              " samples; expected at least 2 on every axis"));
  }
  if (!std::isfinite(iso)) {
    throw InvalidInput(concat("implicit tracer: iso-value ", iso, " HU is not finite"));
  }
  switch (options.mode) {
    case RootMode::kExact:
    case RootMode::kIsvr:
    case RootMode::kMidpoint:
    case RootMode::kLinear: break;
    default:
      throw InvalidInput(concat("implicit tracer: root mode ", static_cast<int>(options.mode),
                                " is not a RootMode value"));
  }
  if (options.isvr_subdivisions < 0 || options.isvr_subdivisions > 30) {
    throw InvalidInput(concat("implicit tracer: isvr_subdivisions is ", options.isvr_subdivisions,
                              "; expected 0 to 30"));
  }
  if (options.regula_falsi_iterations < 0 || options.regula_falsi_iterations > 100) {
    throw InvalidInput(concat("implicit tracer: regula_falsi_iterations is ",
                              options.regula_falsi_iterations, "; expected 0 to 100"));
  }
  if (!(options.tolerance_vox > 0.0 && options.tolerance_vox <= 0.5)) {
    throw InvalidInput(concat("implicit tracer: tolerance_vox is ", options.tolerance_vox,
                              " voxel; expected a value in (0, 0.5]"));
  }
  if (options.brick_cells < 1 || options.brick_cells > 1024) {
    throw InvalidInput(concat("implicit tracer: brick_cells is ", options.brick_cells,
                              "; expected 1 to 1024"));
  }
  cell_dims_ = dims - 1;
  const double cells = static_cast<double>(cell_dims_.x) * cell_dims_.y * cell_dims_.z;
  if (cells >= static_cast<double>(kInvalidPrimitive)) {
    throw InvalidInput(concat("implicit tracer: ", cells,
                              " cells do not fit 32-bit primitive ids; expected fewer than 2^32 - 1"));
  }

  bricks_ = MinMaxBricks(*volume_, options.brick_cells);
  voxel_from_world_linear_ = glm::inverse(geometry.linear_world_from_voxel());
  world_gradient_from_index_ = glm::transpose(voxel_from_world_linear_);
  origin_ = geometry.origin;
  samples_ = volume_->samples().data();
  stride_y_ = static_cast<std::size_t>(dims.x);
  stride_z_ = stride_y_ * static_cast<std::size_t>(dims.y);

  // Secondary-ray offset: far above the exact mode's error (tolerance_vox in index
  // space is at most tolerance_vox · max spacing in mm) and the rounding of world
  // positions (ulps of the largest coordinate), far below a voxel.
  glm::dvec3 lo, hi;
  geometry.world_bounds(lo, hi);
  const double largest = std::max({std::abs(lo.x), std::abs(lo.y), std::abs(lo.z), std::abs(hi.x),
                                   std::abs(hi.y), std::abs(hi.z), 1.0});
  const double ulp = largest * std::numeric_limits<double>::epsilon();
  const double max_spacing = std::max({geometry.spacing.x, geometry.spacing.y, geometry.spacing.z});
  secondary_ray_offset_ = std::max({1e-3 * geometry.min_spacing(),
                                    4.0 * options.tolerance_vox * max_spacing, 64.0 * ulp});
}

// Hand-written on purpose: none of the libraries in the stack walks a voxel grid or
// isolates the roots of a cell's cubic. Embree traces triangles (and user geometry only
// through per-primitive callbacks, which would put a BVH and a callback per cell on top
// of this walk without skipping anything the bricks do not already skip); CGAL's
// algebraic kernel isolates roots exactly but costs microseconds per polynomial and
// would pull CGAL into render/ (LIBS.md: keep it in one or two .cpp files).
template <bool kLocate>
bool ImplicitTracer::cast(const Ray& ray, Crossing& out, ImplicitTraversalStats* stats) const {
  if (!check_ray(ray)) return false;

  // 1. The ray in index space: index(t) = v0 + t·dv, t in world mm.
  const glm::dvec3 v0 = voxel_from_world_linear_ * (ray.origin - origin_);
  glm::dvec3 dv = voxel_from_world_linear_ * ray.direction;
  glm::dvec3 inv(0.0);
  glm::ivec3 step(0);

  // 2. Clip to the sample box [0, n − 1]³ (slab test). An axis the ray does not move
  // along (zero or denormal component) only checks that the ray lies within the slab,
  // faces included with kFaceSlackVox of slack (a ray placed on a face in world mm lands
  // a rounding error off it in index space), so no 0·inf appears.
  double t0 = ray.tnear;
  double t1 = ray.tfar;
  for (int a = 0; a < 3; ++a) {
    const double hi = static_cast<double>(cell_dims_[a]);
    const double r = 1.0 / dv[a];
    if (dv[a] == 0.0 || !std::isfinite(r)) {
      dv[a] = 0.0;
      if (!(v0[a] >= -kFaceSlackVox && v0[a] <= hi + kFaceSlackVox)) return false;
      continue;
    }
    inv[a] = r;
    step[a] = dv[a] > 0.0 ? 1 : -1;
    double ta = -v0[a] * r;
    double tb = (hi - v0[a]) * r;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  // An infinite t1 means the ray moves along no axis in index space (a degenerate
  // geometry, spacing near the double range): f is constant along it, no crossing.
  if (!(t0 <= t1) || !std::isfinite(t1)) return false;

  CrossingParams params;
  params.mode = options_.mode;
  params.isvr_subdivisions = options_.isvr_subdivisions;
  params.regula_falsi_iterations = options_.regula_falsi_iterations;
  params.tolerance = options_.tolerance_vox / glm::length(dv);  // voxels -> mm along the ray

  const float iso = iso_;
  const double iso_d = iso;
  const bool skip = options_.empty_space_skipping;
  const int B = bricks_.brick_cells();
  const glm::ivec3& brick_dims = bricks_.brick_dims();

  std::array<double, 8> corners{};
  auto load_corners = [&](const glm::ivec3& c) -> const float* {
    return samples_ + static_cast<std::size_t>(c.x) + stride_y_ * static_cast<std::size_t>(c.y) +
           stride_z_ * static_cast<std::size_t>(c.z);
  };
  auto to_double = [&](const float* p) {
    const std::size_t y = stride_y_, z = stride_z_;
    corners = {p[0] - iso_d,         p[1] - iso_d,         p[y] - iso_d,         p[y + 1] - iso_d,
               p[z] - iso_d,         p[z + 1] - iso_d,     p[z + y] - iso_d,     p[z + y + 1] - iso_d};
  };

  // 3. The side the ray starts on, from the start cell's own cubic (the same numbers
  // the first cell below computes, so the two agree bit for bit).
  double t = t0;
  glm::ivec3 cell;
  {
    const glm::dvec3 p = v0 + t * dv;
    for (int a = 0; a < 3; ++a) cell[a] = cell_coordinate(p[a], dv[a], cell_dims_[a]);
    to_double(load_corners(cell));
  }
  const bool inside = trilinear_cubic(corners, v0 + t * dv - glm::dvec3(cell), dv).c0 >= 0.0;

  // One cell's segment [t, t_end]: true if it holds the crossing.
  auto search_cell = [&](double t_end) -> bool {
    const float* p = load_corners(cell);
    if (skip) {
      // The interpolant lies within the corners' range: skip the cell unless some corner
      // is on the other side.
      const std::size_t y = stride_y_, z = stride_z_;
      const float c[8] = {p[0], p[1], p[y], p[y + 1], p[z], p[z + 1], p[z + y], p[z + y + 1]};
      bool any = false;
      if (inside) {
        for (float v : c) any |= v < iso;
      } else {
        for (float v : c) any |= v >= iso;
      }
      if (!any) return false;
    }
    if (stats) ++stats->cubics;
    to_double(p);
    const glm::dvec3 local = v0 + t * dv - glm::dvec3(cell);
    const Cubic g = trilinear_cubic(corners, local, dv);
    const double length = t_end - t;
    if constexpr (kLocate) {
      double s = 0.0;
      if (!first_crossing(g, length, inside, params, s)) return false;
      out.t = t + s;
      out.cell = cell;
      out.index = v0 + out.t * dv;
      out.corners = corners;
      return true;
    } else {
      return has_crossing(g, length, inside, params);
    }
  };

  // 4. Amanatides & Woo over bricks; inside a brick that may hold a crossing, over its
  // cells. Every boundary time is computed from the integer boundary, (k − v0)·(1/dv),
  // never accumulated, so a cell face and the brick face it lies on give the same
  // double and the walks agree; times are kept non-decreasing against rounding.
  glm::ivec3 brick = cell / B;
  for (;;) {
    if (stats) ++stats->bricks;
    glm::ivec3 first_cell, last_cell;  // the brick's cells, inclusive
    double t_brick_end = t1;
    int brick_axis = -1;
    for (int a = 0; a < 3; ++a) {
      first_cell[a] = brick[a] * B;
      last_cell[a] = std::min(first_cell[a] + B, cell_dims_[a]) - 1;
      if (step[a] == 0) continue;
      const double boundary = step[a] > 0 ? last_cell[a] + 1 : first_cell[a];
      const double te = (boundary - v0[a]) * inv[a];
      if (te < t_brick_end) {
        t_brick_end = te;
        brick_axis = a;
      }
    }
    t_brick_end = std::max(t_brick_end, t);
    const std::size_t b = bricks_.brick_index(brick.x, brick.y, brick.z);
    const bool candidate = !skip || (inside ? bricks_.may_reach_outside(b, iso)
                                            : bricks_.may_reach_inside(b, iso));
    if (candidate) {
      cell = glm::clamp(cell, first_cell, last_cell);
      for (;;) {
        if (stats) ++stats->cells;
        double t_cell_end = t_brick_end;
        int cell_axis = -1;
        for (int a = 0; a < 3; ++a) {
          if (step[a] == 0) continue;
          const double boundary = step[a] > 0 ? cell[a] + 1 : cell[a];
          const double te = (boundary - v0[a]) * inv[a];
          if (te < t_cell_end) {
            t_cell_end = te;
            cell_axis = a;
          }
        }
        t_cell_end = std::max(t_cell_end, t);
        if (search_cell(t_cell_end)) return true;
        if (cell_axis < 0) break;  // the brick's end
        t = t_cell_end;
        cell[cell_axis] += step[cell_axis];
        // Leaving the brick here skips nothing: its face is the last cell's face, the
        // same double, so that step can only have been a zero-length one at t_brick_end.
        if (cell[cell_axis] < first_cell[cell_axis] || cell[cell_axis] > last_cell[cell_axis]) break;
      }
    }
    if (brick_axis < 0) return false;  // reached t1
    t = t_brick_end;
    brick[brick_axis] += step[brick_axis];
    if (brick[brick_axis] < 0 || brick[brick_axis] >= brick_dims[brick_axis]) return false;
    // The entry cell: the first cell of the new brick along the axis just crossed, the
    // cell of the entry point on the others (clamped into the brick above).
    const glm::dvec3 p = v0 + t * dv;
    for (int a = 0; a < 3; ++a) {
      if (a == brick_axis) {
        cell[a] = step[a] > 0 ? brick[a] * B : std::min(brick[a] * B + B, cell_dims_[a]) - 1;
      } else {
        cell[a] = cell_coordinate(p[a], dv[a], cell_dims_[a]);
      }
    }
  }
}

void ImplicitTracer::fill_hit(const Ray& ray, const Crossing& c, SurfaceHit& hit) const {
  hit = SurfaceHit{};
  hit.hit = true;
  hit.t = c.t;
  hit.position = ray.origin + c.t * ray.direction;
  hit.primitive = static_cast<std::uint32_t>(
      static_cast<std::size_t>(c.cell.x) +
      static_cast<std::size_t>(cell_dims_.x) *
          (static_cast<std::size_t>(c.cell.y) +
           static_cast<std::size_t>(cell_dims_.y) * static_cast<std::size_t>(c.cell.z)));

  // Exact gradient of the cell's interpolant (geometric normal) and the interpolated
  // voxel gradient (shading normal, as the mesh path's vertex normals).
  const glm::dvec3 local = c.index - glm::dvec3(c.cell);
  const glm::dvec3 exact = world_gradient_from_index_ * trilinear_gradient(c.corners, local);
  const glm::dvec3 shading = volume_->gradient_trilinear(c.index);
  double exact_length = 0.0, shading_length = 0.0;
  const bool have_exact = into_lumen(exact, hit.geometric_normal, &exact_length);
  const bool have_shading = into_lumen(shading, hit.normal, &shading_length) &&
                            (!have_exact || shading_length > 1e-6 * exact_length);
  if (!have_exact) hit.geometric_normal = have_shading ? hit.normal : -ray.direction;
  if (!have_shading) hit.normal = hit.geometric_normal;
}

SurfaceHit ImplicitTracer::trace(const Ray& ray, ImplicitTraversalStats* stats) const {
  SurfaceHit hit;
  Crossing crossing;
  if (cast<true>(ray, crossing, stats)) fill_hit(ray, crossing, hit);
  return hit;
}

bool ImplicitTracer::trace_occluded(const Ray& ray, ImplicitTraversalStats* stats) const {
  Crossing unused;
  return cast<false>(ray, unused, stats);
}

void ImplicitTracer::intersect(std::span<const Ray> rays, std::span<SurfaceHit> hits) const {
  CHECK(hits.size() == rays.size(), "intersect: ", rays.size(), " rays but ", hits.size(), " hits");
  for (std::size_t i = 0; i < rays.size(); ++i) {
    Crossing crossing;
    if (cast<true>(rays[i], crossing, nullptr)) {
      fill_hit(rays[i], crossing, hits[i]);
    } else {
      hits[i] = SurfaceHit{};
    }
  }
}

void ImplicitTracer::occluded(std::span<const Ray> rays, std::span<std::uint8_t> occluded) const {
  CHECK(occluded.size() == rays.size(), "occluded: ", rays.size(), " rays but ", occluded.size(),
        " results");
  for (std::size_t i = 0; i < rays.size(); ++i) {
    Crossing unused;
    occluded[i] = cast<false>(rays[i], unused, nullptr) ? 1 : 0;
  }
}

}  // namespace colonray
