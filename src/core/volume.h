// The CT volume: a regular grid of float32 HU samples with world geometry.
//
// Conventions (DESIGN.md): world coordinates are patient LPS in millimetres,
//   world = origin + direction · (spacing ⊙ index),
// where index is the continuous voxel index (integer at sample centres), the
// columns of `direction` are the world directions of the x, y and z index axes,
// and samples are stored x fastest, then y, then z.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace colonray {

struct VolumeGeometry {
  glm::ivec3 dims{0};          // samples along x, y, z
  glm::dvec3 spacing{1.0};     // mm between sample centres along each index axis
  glm::dvec3 origin{0.0};      // world LPS position of sample (0, 0, 0), mm
  glm::dmat3 direction{1.0};   // column k: unit world direction of index axis k

  std::size_t voxel_count() const {
    return static_cast<std::size_t>(dims.x) * static_cast<std::size_t>(dims.y) *
           static_cast<std::size_t>(dims.z);
  }
  // The linear part of world_from_voxel: direction · diag(spacing).
  glm::dmat3 linear_world_from_voxel() const;
  glm::dvec3 world_from_voxel(const glm::dvec3& index) const;
  glm::dvec3 voxel_from_world(const glm::dvec3& world) const;
  // Maps a gradient in index space (HU per voxel step) to world space (HU/mm):
  // (direction · diag(spacing))^-T · g. Exact for any non-singular direction matrix.
  glm::dvec3 world_gradient_from_index(const glm::dvec3& g_index) const;
  // The smallest of the three spacings, mm.
  double min_spacing() const;
  // World-space bounding box corners of the sample centres (min and max over the 8 corners).
  void world_bounds(glm::dvec3& lo, glm::dvec3& hi) const;

  // Throws InvalidInput (naming `what`, e.g. a file) unless the dimensions are positive,
  // the spacing positive and finite, the origin finite and the direction non-singular.
  void validate(const std::string& what) const;
};

// A dense float32 HU volume. Copyable (deep copy) and movable.
class Volume {
 public:
  Volume() = default;
  // All samples set to `fill` HU. Throws InvalidInput if the geometry is invalid.
  explicit Volume(const VolumeGeometry& geometry, float fill = 0.0f);
  // Takes ownership of `samples` (x fastest); throws InvalidInput unless its size
  // equals geometry.voxel_count().
  Volume(const VolumeGeometry& geometry, std::vector<float> samples);

  const VolumeGeometry& geometry() const { return geometry_; }
  const glm::ivec3& dims() const { return geometry_.dims; }
  std::size_t size() const { return samples_.size(); }
  bool empty() const { return samples_.empty(); }

  std::size_t index(int i, int j, int k) const {
    return static_cast<std::size_t>(i) +
           static_cast<std::size_t>(geometry_.dims.x) *
               (static_cast<std::size_t>(j) + static_cast<std::size_t>(geometry_.dims.y) *
                                                  static_cast<std::size_t>(k));
  }
  float at(int i, int j, int k) const { return samples_[index(i, j, k)]; }
  float& at(int i, int j, int k) { return samples_[index(i, j, k)]; }
  std::span<const float> samples() const { return samples_; }
  std::span<float> samples() { return samples_; }

  // Value of the nearest sample; indices outside the grid are clamped to the border.
  float sample_nearest(const glm::dvec3& index) const;
  // Trilinear interpolation at a continuous index; outside the grid the border
  // samples are repeated (clamp to edge).
  float sample_trilinear(const glm::dvec3& index) const;

  // Gradient at a sample in world space (HU/mm): central differences, one-sided at
  // the borders, mapped through the geometry. A single-sample axis has zero derivative.
  glm::dvec3 gradient_at_voxel(int i, int j, int k) const;
  // The voxel gradients interpolated trilinearly at a continuous index (HU/mm). This
  // is the gradient both ray paths use for normals.
  glm::dvec3 gradient_trilinear(const glm::dvec3& index) const;

  // The central-difference gradient at a sample in index space (HU per voxel step),
  // before the geometry maps it to world space.
  glm::dvec3 index_gradient_at_voxel(int i, int j, int k) const;

  // Smallest and largest sample value (NaNs are ignored). Empty volume: {0, 0}.
  std::pair<float, float> value_range() const;

 private:
  VolumeGeometry geometry_;
  // geometry_.world_gradient_from_index as a matrix, computed once (the geometry never
  // changes after construction).
  glm::dmat3 world_gradient_from_index_{1.0};
  std::vector<float> samples_;
};

}  // namespace colonray
