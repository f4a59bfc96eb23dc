#include "render/minmax_bricks.h"

#include <algorithm>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "src/core/errors.h"

namespace colonray {

MinMaxBricks::MinMaxBricks(const Volume& volume, int brick_cells) : brick_cells_(brick_cells) {
  const glm::ivec3 dims = volume.dims();
  if (dims.x < 2 || dims.y < 2 || dims.z < 2) {
    throw InvalidInput(concat("min/max bricks: volume is ", dims.x, " x ", dims.y, " x ", dims.z,
                              " samples; expected at least 2 on every axis (one cell)"));
  }
  if (brick_cells < 1 || brick_cells > 1024) {
    throw InvalidInput(concat("min/max bricks: brick size ", brick_cells,
                              " cells; expected 1 to 1024"));
  }
  cell_dims_ = dims - 1;
  brick_dims_ = (cell_dims_ + (brick_cells - 1)) / brick_cells;
  const std::size_t count = static_cast<std::size_t>(brick_dims_.x) *
                            static_cast<std::size_t>(brick_dims_.y) *
                            static_cast<std::size_t>(brick_dims_.z);
  min_.assign(count, std::numeric_limits<float>::infinity());
  max_.assign(count, -std::numeric_limits<float>::infinity());

  const float* samples = volume.samples().data();
  const std::size_t sx = static_cast<std::size_t>(dims.x);
  const std::size_t sxy = sx * static_cast<std::size_t>(dims.y);
  const int B = brick_cells;
  // One task per (by, bz) row of bricks; each writes only its own row.
  const int rows = brick_dims_.y * brick_dims_.z;
  tbb::parallel_for(tbb::blocked_range<int>(0, rows), [&](const tbb::blocked_range<int>& range) {
    for (int row = range.begin(); row != range.end(); ++row) {
      const int by = row % brick_dims_.y;
      const int bz = row / brick_dims_.y;
      // Sample ranges touching the cells of this brick row: cells c0..c1-1 touch
      // samples c0..c1 (inclusive).
      const int j0 = by * B, j1 = std::min(j0 + B, cell_dims_.y);
      const int k0 = bz * B, k1 = std::min(k0 + B, cell_dims_.z);
      for (int bx = 0; bx < brick_dims_.x; ++bx) {
        const int i0 = bx * B, i1 = std::min(i0 + B, cell_dims_.x);
        float lo = std::numeric_limits<float>::infinity();
        float hi = -std::numeric_limits<float>::infinity();
        for (int k = k0; k <= k1; ++k) {
          for (int j = j0; j <= j1; ++j) {
            const float* line = samples + static_cast<std::size_t>(k) * sxy +
                                static_cast<std::size_t>(j) * sx;
            for (int i = i0; i <= i1; ++i) {
              const float v = line[i];
              // Comparisons with NaN are false: NaNs never widen the range.
              if (v < lo) lo = v;
              if (v > hi) hi = v;
            }
          }
        }
        const std::size_t b = brick_index(bx, by, bz);
        min_[b] = lo;
        max_[b] = hi;
      }
    }
  });
}

}  // namespace colonray
