#include "features/masked_filter.h"

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "src/core/errors.h"

namespace colonray {

namespace {

void check_masks(const Volume& volume, const WallMasks& masks, const char* who) {
  if (masks.geometry.dims != volume.dims() || masks.layer.size() != volume.size()) {
    throw InvalidInput(concat(who, ": wall masks of ", masks.geometry.dims.x, " x ",
                              masks.geometry.dims.y, " x ", masks.geometry.dims.z,
                              " voxels given for a volume of ", volume.dims().x, " x ",
                              volume.dims().y, " x ", volume.dims().z));
  }
}

// The filter of one wall voxel (x, y, z) of layer `own`: steps 2-5 of §6.4.2, the window
// centred on the voxel, masked by its own layer and renormalised over the voxels the mask
// keeps (the centre always counts).
class LayerFilter {
 public:
  LayerFilter(const Volume& volume, const WallMasks& masks, const MaskedFilterParams& params)
      : in_(volume.samples().data()),
        layer_(masks.layer.data()),
        d_(volume.dims()),
        nx_(static_cast<std::size_t>(d_.x)),
        nxy_(nx_ * static_cast<std::size_t>(d_.y)),
        r_(params.size_vox / 2),
        w_(params.size_vox),
        weight_(static_cast<std::size_t>(w_ * w_ * w_), 1.0),
        mean_(params.kind == MaskedFilterKind::kMean) {
    if (params.kind == MaskedFilterKind::kGaussian) {
      const double inv = 1.0 / (2.0 * params.sigma_vox * params.sigma_vox);
      for (int dz = -r_; dz <= r_; ++dz)
        for (int dy = -r_; dy <= r_; ++dy)
          for (int dx = -r_; dx <= r_; ++dx)
            weight_[static_cast<std::size_t>((dx + r_) + w_ * ((dy + r_) + w_ * (dz + r_)))] =
                std::exp(-(dx * dx + dy * dy + dz * dz) * inv);
    }
  }

  float operator()(int x, int y, int z, std::uint8_t own) const {
    const int x0 = std::max(0, x - r_), x1 = std::min(d_.x - 1, x + r_);
    const int y0 = std::max(0, y - r_), y1 = std::min(d_.y - 1, y + r_);
    const int z0 = std::max(0, z - r_), z1 = std::min(d_.z - 1, z + r_);
    if (mean_) {
      // Equal weights: a sum and a count, branch-free over each window row.
      double sum = 0.0;
      int count = 0;
      for (int zz = z0; zz <= z1; ++zz) {
        for (int yy = y0; yy <= y1; ++yy) {
          const std::size_t base = nx_ * static_cast<std::size_t>(yy) + nxy_ * static_cast<std::size_t>(zz);
          const std::uint8_t* l = layer_ + base;
          const float* v = in_ + base;
          float row_sum = 0.0f;
          for (int xx = x0; xx <= x1; ++xx) {
            const bool same = l[xx] == own;
            row_sum += same ? v[xx] : 0.0f;
            count += same ? 1 : 0;
          }
          sum += row_sum;
        }
      }
      return static_cast<float>(sum / count);
    }
    double sum = 0.0, wsum = 0.0;
    for (int zz = z0; zz <= z1; ++zz) {
      for (int yy = y0; yy <= y1; ++yy) {
        const std::size_t base = nx_ * static_cast<std::size_t>(yy) + nxy_ * static_cast<std::size_t>(zz);
        const std::size_t wrow = static_cast<std::size_t>(w_ * ((yy - y + r_) + w_ * (zz - z + r_)));
        for (int xx = x0; xx <= x1; ++xx) {
          const std::size_t q = base + static_cast<std::size_t>(xx);
          if (layer_[q] != own) continue;
          const double wt = weight_[wrow + static_cast<std::size_t>(xx - x + r_)];
          sum += wt * static_cast<double>(in_[q]);
          wsum += wt;
        }
      }
    }
    return static_cast<float>(sum / wsum);
  }

 private:
  const float* in_;
  const std::uint8_t* layer_;
  glm::ivec3 d_;
  std::size_t nx_, nxy_;
  int r_, w_;
  std::vector<double> weight_;
  bool mean_;
};

void validate(const Volume& volume, const WallMasks& masks, const MaskedFilterParams& params) {
  check_masks(volume, masks, "masked wall filter");
  if (params.size_vox < 1 || params.size_vox > 31 || params.size_vox % 2 == 0) {
    throw InvalidInput(concat("masked wall filter: window of ", params.size_vox,
                              " voxels; expected an odd size from 1 to 31"));
  }
  if (params.kind == MaskedFilterKind::kGaussian &&
      (!std::isfinite(params.sigma_vox) || params.sigma_vox <= 0.0)) {
    throw InvalidInput(concat("masked wall filter: Gaussian sigma of ", params.sigma_vox,
                              " voxels; expected a positive, finite value"));
  }
}

// Calls emit(row, x, value) for every wall voxel, rows (y, z) in parallel; rows without
// wall voxels cost one scan of their labels.
template <typename Emit>
void filter_wall_rows(const Volume& volume, const WallMasks& masks, const MaskedFilterParams& params,
                      Emit&& emit) {
  const LayerFilter filter(volume, masks, params);
  const glm::ivec3 d = volume.dims();
  const std::size_t nx = static_cast<std::size_t>(d.x);
  const std::size_t rows = static_cast<std::size_t>(d.y) * static_cast<std::size_t>(d.z);
  const std::uint8_t* layer = masks.layer.data();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows, 16),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t row = range.begin(); row != range.end(); ++row) {
                        const std::uint8_t* line = layer + row * nx;
                        const int y = static_cast<int>(row % static_cast<std::size_t>(d.y));
                        const int z = static_cast<int>(row / static_cast<std::size_t>(d.y));
                        for (int x = 0; x < d.x; ++x) {
                          if (line[x] == 0) continue;
                          emit(row, x, filter(x, y, z, line[x]));
                        }
                      }
                    });
}

}  // namespace

Volume masked_wall_filter(const Volume& volume, const WallMasks& masks,
                          const MaskedFilterParams& params) {
  validate(volume, masks, params);
  Volume out = volume;
  float* dst = out.samples().data();
  const std::size_t nx = static_cast<std::size_t>(volume.dims().x);
  filter_wall_rows(volume, masks, params, [&](std::size_t row, int x, float value) {
    dst[row * nx + static_cast<std::size_t>(x)] = value;
  });
  return out;
}

std::vector<float> masked_wall_filter_values(const Volume& volume, const WallMasks& masks,
                                             const MaskedFilterParams& params) {
  validate(volume, masks, params);
  // Count -> prefix sum -> write: each row writes its values at its own offset.
  const glm::ivec3 d = volume.dims();
  const std::size_t nx = static_cast<std::size_t>(d.x);
  const std::size_t rows = static_cast<std::size_t>(d.y) * static_cast<std::size_t>(d.z);
  std::vector<std::size_t> offset(rows + 1, 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows, 64),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t row = range.begin(); row != range.end(); ++row) {
                        const std::uint8_t* line = masks.layer.data() + row * nx;
                        offset[row + 1] = nx - static_cast<std::size_t>(std::count(line, line + nx, std::uint8_t{0}));
                      }
                    });
  for (std::size_t row = 0; row < rows; ++row) offset[row + 1] += offset[row];
  std::vector<float> values(offset[rows]);
  // Within a row the emits come in increasing x; a per-row cursor places them.
  std::vector<std::uint32_t> cursor(rows, 0);
  filter_wall_rows(volume, masks, params, [&](std::size_t row, int, float value) {
    values[offset[row] + cursor[row]++] = value;
  });
  return values;
}

}  // namespace colonray
