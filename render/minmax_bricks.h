// Min/max bricks: the empty-space skipping structure of the implicit ray path
// (DESIGN.md, "The two ray paths"; thesis §2.3.2).
//
// The grid of cells (cell (i, j, k) spans samples i..i+1, j..j+1, k..k+1) is cut into
// bricks of B × B × B cells (the last brick on an axis may be smaller). Each brick keeps
// the smallest and largest value of the samples touching its cells, i.e. samples
// b·B .. min(b·B + B, n − 1) on each axis, so two neighbouring bricks share one sample
// layer. The trilinear interpolant inside a brick lies within [min, max], so a ray can
// skip a brick whose range cannot reach the other side of the iso-value.
//
// NaN samples are ignored (a cell with a NaN corner has no surface for the implicit
// tracer); a brick whose samples are all NaN gets the empty range min = +inf,
// max = −inf, which contains nothing.
#pragma once

#include <cstddef>
#include <vector>

#include <glm/glm.hpp>

#include "src/core/volume.h"

namespace colonray {

inline constexpr int kDefaultBrickCells = 8;

class MinMaxBricks {
 public:
  MinMaxBricks() = default;
  // Builds the bricks of `volume` in parallel (TBB, one task per brick slab; every brick
  // is written by exactly one task, so the result does not depend on the thread count).
  // The volume is not referenced afterwards. Throws InvalidInput if the volume has fewer
  // than 2 samples on an axis (no cells) or brick_cells is not in [1, 1024].
  explicit MinMaxBricks(const Volume& volume, int brick_cells = kDefaultBrickCells);

  int brick_cells() const { return brick_cells_; }
  // Cells per axis (dims − 1) and bricks per axis (ceil(cells / B)).
  const glm::ivec3& cell_dims() const { return cell_dims_; }
  const glm::ivec3& brick_dims() const { return brick_dims_; }
  std::size_t brick_count() const { return min_.size(); }

  std::size_t brick_index(int bx, int by, int bz) const {
    return static_cast<std::size_t>(bx) +
           static_cast<std::size_t>(brick_dims_.x) *
               (static_cast<std::size_t>(by) +
                static_cast<std::size_t>(brick_dims_.y) * static_cast<std::size_t>(bz));
  }
  // Value range (HU) of brick (bx, by, bz); indices must be inside brick_dims().
  float min(int bx, int by, int bz) const { return min_[brick_index(bx, by, bz)]; }
  float max(int bx, int by, int bz) const { return max_[brick_index(bx, by, bz)]; }
  float min(std::size_t brick) const { return min_[brick]; }
  float max(std::size_t brick) const { return max_[brick]; }

  // May the brick contain the iso-surface, i.e. a change between "inside" (f >= iso,
  // the marching-cubes classification) and "outside"? True iff min < iso <= max.
  bool may_contain(int bx, int by, int bz, float iso) const {
    const std::size_t b = brick_index(bx, by, bz);
    return min_[b] < iso && iso <= max_[b];
  }
  // One-sided forms for a ray that knows which side it is on: can a ray that is
  // outside (f < iso) reach f >= iso inside the brick, or one that is inside reach
  // f < iso?
  bool may_reach_inside(std::size_t brick, float iso) const { return iso <= max_[brick]; }
  bool may_reach_outside(std::size_t brick, float iso) const { return min_[brick] < iso; }

 private:
  int brick_cells_ = kDefaultBrickCells;
  glm::ivec3 cell_dims_{0};
  glm::ivec3 brick_dims_{0};
  std::vector<float> min_;
  std::vector<float> max_;
};

}  // namespace colonray
