#include "src/core/volume.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <glm/gtc/matrix_inverse.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include "src/core/check.h"
#include "src/core/errors.h"

namespace colonray {

glm::dmat3 VolumeGeometry::linear_world_from_voxel() const {
  glm::dmat3 m = direction;
  m[0] *= spacing.x;
  m[1] *= spacing.y;
  m[2] *= spacing.z;
  return m;
}

glm::dvec3 VolumeGeometry::world_from_voxel(const glm::dvec3& index) const {
  return origin + linear_world_from_voxel() * index;
}

glm::dvec3 VolumeGeometry::voxel_from_world(const glm::dvec3& world) const {
  return glm::inverse(linear_world_from_voxel()) * (world - origin);
}

glm::dvec3 VolumeGeometry::world_gradient_from_index(const glm::dvec3& g_index) const {
  return glm::inverseTranspose(linear_world_from_voxel()) * g_index;
}

double VolumeGeometry::min_spacing() const {
  return std::min({spacing.x, spacing.y, spacing.z});
}

void VolumeGeometry::world_bounds(glm::dvec3& lo, glm::dvec3& hi) const {
  lo = glm::dvec3(std::numeric_limits<double>::infinity());
  hi = -lo;
  const glm::dvec3 last = glm::dvec3(glm::max(dims - 1, glm::ivec3(0)));
  for (int c = 0; c < 8; ++c) {
    const glm::dvec3 corner((c & 1) ? last.x : 0.0, (c & 2) ? last.y : 0.0,
                            (c & 4) ? last.z : 0.0);
    const glm::dvec3 w = world_from_voxel(corner);
    lo = glm::min(lo, w);
    hi = glm::max(hi, w);
  }
}

void VolumeGeometry::validate(const std::string& what) const {
  for (int a = 0; a < 3; ++a) {
    if (dims[a] <= 0) {
      throw InvalidInput(concat(what, ": dimension ", "xyz"[a], " is ", dims[a],
                                "; expected a positive number of samples"));
    }
    if (!std::isfinite(spacing[a]) || spacing[a] <= 0.0) {
      throw InvalidInput(concat(what, ": spacing along ", "xyz"[a], " is ", spacing[a],
                                " mm; expected a positive, finite value"));
    }
    if (!std::isfinite(origin[a])) {
      throw InvalidInput(concat(what, ": origin ", "xyz"[a], " is not finite"));
    }
  }
  for (int c = 0; c < 3; ++c) {
    for (int r = 0; r < 3; ++r) {
      if (!std::isfinite(direction[c][r])) {
        throw InvalidInput(concat(what, ": direction matrix has a non-finite entry"));
      }
    }
  }
  const double det = glm::determinant(direction);
  if (!(std::abs(det) > 1e-6)) {
    throw InvalidInput(concat(what, ": direction matrix is singular (determinant ", det, ")"));
  }
}

Volume::Volume(const VolumeGeometry& geometry, float fill) : geometry_(geometry) {
  geometry_.validate("volume");
  world_gradient_from_index_ = glm::inverseTranspose(geometry_.linear_world_from_voxel());
  samples_.assign(geometry_.voxel_count(), fill);
}

Volume::Volume(const VolumeGeometry& geometry, std::vector<float> samples)
    : geometry_(geometry), samples_(std::move(samples)) {
  geometry_.validate("volume");
  world_gradient_from_index_ = glm::inverseTranspose(geometry_.linear_world_from_voxel());
  if (samples_.size() != geometry_.voxel_count()) {
    throw InvalidInput(concat("volume: ", samples_.size(), " samples given for a ",
                              geometry_.dims.x, " x ", geometry_.dims.y, " x ",
                              geometry_.dims.z, " grid"));
  }
}

float Volume::sample_nearest(const glm::dvec3& index) const {
  DCHECK(!samples_.empty());
  const glm::ivec3 hi = geometry_.dims - 1;
  const int i = std::clamp(static_cast<int>(std::lround(index.x)), 0, hi.x);
  const int j = std::clamp(static_cast<int>(std::lround(index.y)), 0, hi.y);
  const int k = std::clamp(static_cast<int>(std::lround(index.z)), 0, hi.z);
  return at(i, j, k);
}

namespace {

// Splits a continuous coordinate into a cell index in [0, n - 2] and a fraction in
// [0, 1], clamping to the edge; a single-sample axis yields cell 0, fraction 0.
inline void split_axis(double x, int n, int& cell, double& frac) {
  if (n <= 1) {
    cell = 0;
    frac = 0.0;
    return;
  }
  if (!(x > 0.0)) {  // also catches NaN
    cell = 0;
    frac = 0.0;
    return;
  }
  const double last = static_cast<double>(n - 1);
  if (x >= last) {
    cell = n - 2;
    frac = 1.0;
    return;
  }
  const double f = std::floor(x);
  cell = static_cast<int>(f);
  frac = x - f;
}

}  // namespace

float Volume::sample_trilinear(const glm::dvec3& index) const {
  DCHECK(!samples_.empty());
  const glm::ivec3& d = geometry_.dims;
  int i, j, k;
  double fx, fy, fz;
  split_axis(index.x, d.x, i, fx);
  split_axis(index.y, d.y, j, fy);
  split_axis(index.z, d.z, k, fz);
  const int i1 = std::min(i + 1, d.x - 1);
  const int j1 = std::min(j + 1, d.y - 1);
  const int k1 = std::min(k + 1, d.z - 1);
  const double c00 = at(i, j, k) + fx * (at(i1, j, k) - at(i, j, k));
  const double c10 = at(i, j1, k) + fx * (at(i1, j1, k) - at(i, j1, k));
  const double c01 = at(i, j, k1) + fx * (at(i1, j, k1) - at(i, j, k1));
  const double c11 = at(i, j1, k1) + fx * (at(i1, j1, k1) - at(i, j1, k1));
  const double c0 = c00 + fy * (c10 - c00);
  const double c1 = c01 + fy * (c11 - c01);
  return static_cast<float>(c0 + fz * (c1 - c0));
}

glm::dvec3 Volume::index_gradient_at_voxel(int i, int j, int k) const {
  const glm::ivec3& d = geometry_.dims;
  DCHECK(i >= 0 && j >= 0 && k >= 0 && i < d.x && j < d.y && k < d.z);
  auto diff = [&](int n, int c, auto value_at) -> double {
    if (n <= 1) return 0.0;
    if (c == 0) return value_at(1) - value_at(0);
    if (c == n - 1) return value_at(n - 1) - value_at(n - 2);
    return 0.5 * (value_at(c + 1) - value_at(c - 1));
  };
  return glm::dvec3(diff(d.x, i, [&](int x) { return static_cast<double>(at(x, j, k)); }),
                    diff(d.y, j, [&](int y) { return static_cast<double>(at(i, y, k)); }),
                    diff(d.z, k, [&](int z) { return static_cast<double>(at(i, j, z)); }));
}

glm::dvec3 Volume::gradient_at_voxel(int i, int j, int k) const {
  return world_gradient_from_index_ * index_gradient_at_voxel(i, j, k);
}

glm::dvec3 Volume::gradient_trilinear(const glm::dvec3& index) const {
  const glm::ivec3& d = geometry_.dims;
  int i, j, k;
  double fx, fy, fz;
  split_axis(index.x, d.x, i, fx);
  split_axis(index.y, d.y, j, fy);
  split_axis(index.z, d.z, k, fz);
  const int i1 = std::min(i + 1, d.x - 1);
  const int j1 = std::min(j + 1, d.y - 1);
  const int k1 = std::min(k + 1, d.z - 1);
  auto lerp = [](const glm::dvec3& a, const glm::dvec3& b, double t) { return a + t * (b - a); };
  // Blend in index space, map to world once (the map is linear).
  const glm::dvec3 c00 = lerp(index_gradient_at_voxel(i, j, k), index_gradient_at_voxel(i1, j, k), fx);
  const glm::dvec3 c10 = lerp(index_gradient_at_voxel(i, j1, k), index_gradient_at_voxel(i1, j1, k), fx);
  const glm::dvec3 c01 = lerp(index_gradient_at_voxel(i, j, k1), index_gradient_at_voxel(i1, j, k1), fx);
  const glm::dvec3 c11 = lerp(index_gradient_at_voxel(i, j1, k1), index_gradient_at_voxel(i1, j1, k1), fx);
  return world_gradient_from_index_ * lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz);
}

std::pair<float, float> Volume::value_range() const {
  if (samples_.empty()) return {0.0f, 0.0f};
  using Range = std::pair<float, float>;
  const Range init{std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity()};
  const Range r = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, samples_.size(), 1 << 16), init,
      [&](const tbb::blocked_range<std::size_t>& range, Range acc) {
        for (std::size_t n = range.begin(); n != range.end(); ++n) {
          const float v = samples_[n];
          if (v < acc.first) acc.first = v;
          if (v > acc.second) acc.second = v;
        }
        return acc;
      },
      [](Range a, Range b) { return Range{std::min(a.first, b.first), std::max(a.second, b.second)}; });
  if (r.first > r.second) return {0.0f, 0.0f};  // all NaN
  return r;
}

}  // namespace colonray
