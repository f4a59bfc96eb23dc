#include "features/masked_filter.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <cmath>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "src/core/errors.h"
#include "src/core/gaussian.h"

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
// keeps (the centre always counts). The weights are separable, wx·wy·wz (masked_filter_axis_weights).
class LayerFilter {
 public:
  LayerFilter(const Volume& volume, const WallMasks& masks, const MaskedFilterParams& params)
      : in_(volume.samples().data()),
        layer_(masks.filter_groups().data()),
        d_(volume.dims()),
        nx_(static_cast<std::size_t>(d_.x)),
        nxy_(nx_ * static_cast<std::size_t>(d_.y)) {
    for (int a = 0; a < 3; ++a) {
      w_[static_cast<std::size_t>(a)] = masked_filter_axis_weights(params, volume.geometry().spacing[a]);
      r_[a] = static_cast<int>(w_[static_cast<std::size_t>(a)].size() / 2);
    }
  }

  float operator()(int x, int y, int z, std::uint8_t own) const {
    const int x0 = std::max(0, x - r_.x), x1 = std::min(d_.x - 1, x + r_.x);
    const int y0 = std::max(0, y - r_.y), y1 = std::min(d_.y - 1, y + r_.y);
    const int z0 = std::max(0, z - r_.z), z1 = std::min(d_.z - 1, z + r_.z);
    const double* wx = w_[0].data() + (r_.x - x);  // wx[xx] for xx in x0..x1
    double sum = 0.0, wsum = 0.0;
    for (int zz = z0; zz <= z1; ++zz) {
      const double wz = w_[2][static_cast<std::size_t>(zz - z + r_.z)];
      for (int yy = y0; yy <= y1; ++yy) {
        const double wzy = wz * w_[1][static_cast<std::size_t>(yy - y + r_.y)];
        const std::size_t base = nx_ * static_cast<std::size_t>(yy) + nxy_ * static_cast<std::size_t>(zz);
        const std::uint8_t* l = layer_ + base;
        const float* v = in_ + base;
        // Branch-free over the row: voxels of other layers weigh 0.
        double row_sum = 0.0, row_w = 0.0;
        for (int xx = x0; xx <= x1; ++xx) {
          const double w = l[xx] == own ? wx[xx] : 0.0;
          row_sum += w * static_cast<double>(v[xx]);
          row_w += w;
        }
        sum += wzy * row_sum;
        wsum += wzy * row_w;
      }
    }
    return static_cast<float>(sum / wsum);
  }

 private:
  const float* in_;
  const std::uint8_t* layer_;
  glm::ivec3 d_;
  std::size_t nx_, nxy_;
  glm::ivec3 r_{0};
  std::array<std::vector<double>, 3> w_;
};

void validate(const Volume& volume, const WallMasks& masks, const MaskedFilterParams& params) {
  check_masks(volume, masks, "masked wall filter");
  for (int a = 0; a < 3; ++a) masked_filter_axis_weights(params, volume.geometry().spacing[a]);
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
  const std::uint8_t* layer = masks.filter_groups().data();  // 0 exactly outside the wall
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

std::vector<double> masked_filter_axis_weights(const MaskedFilterParams& params, double spacing_mm) {
  if (!std::isfinite(params.width_mm) || !(params.width_mm > 0.0)) {
    throw InvalidInput(concat("masked wall filter: window of ", params.width_mm,
                              " mm; expected a positive, finite width"));
  }
  if (params.kind == MaskedFilterKind::kGaussian && (!std::isfinite(params.sigma_mm) || !(params.sigma_mm > 0.0))) {
    throw InvalidInput(concat("masked wall filter: Gaussian sigma of ", params.sigma_mm,
                              " mm; expected a positive, finite value"));
  }
  if (!std::isfinite(spacing_mm) || !(spacing_mm > 0.0)) {
    throw InvalidInput(concat("masked wall filter: spacing of ", spacing_mm, " mm"));
  }
  // Sample j stands for the cell [(j - 1/2) s, (j + 1/2) s]; its weight is the part of the
  // cell inside [-W/2, W/2], in cells. The last offset with a part inside is r.
  const double half = 0.5 * params.width_mm / spacing_mm;  // in cells
  const double reach = std::ceil(half - 0.5 - 1e-9);
  if (reach > 15.0) {
    throw InvalidInput(concat("masked wall filter: a window of ", params.width_mm, " mm covers ",
                              2.0 * reach + 1.0, " samples at a spacing of ", spacing_mm, " mm; at most 31"));
  }
  const int r = std::max(0, static_cast<int>(reach));
  std::vector<double> w(static_cast<std::size_t>(2 * r + 1));
  const std::vector<double> gauss = params.kind == MaskedFilterKind::kGaussian
                                        ? gaussian_weights(r, params.sigma_mm, spacing_mm)
                                        : std::vector<double>(w.size(), 1.0);
  for (int j = -r; j <= r; ++j) {
    const double lo = std::max(-half, j - 0.5), hi = std::min(half, j + 0.5);
    const auto k = static_cast<std::size_t>(j + r);
    w[k] = std::max(0.0, hi - lo) * gauss[k];
  }
  return w;
}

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
