#include "features/masked_filter.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <tbb/blocked_range2d.h>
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

}  // namespace

Volume masked_wall_filter(const Volume& volume, const WallMasks& masks,
                          const MaskedFilterParams& params) {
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
  const int r = params.size_vox / 2;
  const int w = params.size_vox;
  // Window weights, indexed (dx + r) + w * ((dy + r) + w * (dz + r)).
  std::vector<double> weight(static_cast<std::size_t>(w * w * w), 1.0);
  if (params.kind == MaskedFilterKind::kGaussian) {
    const double inv = 1.0 / (2.0 * params.sigma_vox * params.sigma_vox);
    for (int dz = -r; dz <= r; ++dz)
      for (int dy = -r; dy <= r; ++dy)
        for (int dx = -r; dx <= r; ++dx)
          weight[static_cast<std::size_t>((dx + r) + w * ((dy + r) + w * (dz + r)))] =
              std::exp(-(dx * dx + dy * dy + dz * dz) * inv);
  }

  Volume out = volume;
  const glm::ivec3 d = volume.dims();
  const float* in = volume.samples().data();
  float* dst = out.samples().data();
  const std::uint8_t* layer = masks.layer.data();
  const std::size_t nx = static_cast<std::size_t>(d.x);
  const std::size_t nxy = nx * static_cast<std::size_t>(d.y);
  tbb::parallel_for(tbb::blocked_range2d<int>(0, d.z, 1, 0, d.y, 16),
                    [&](const tbb::blocked_range2d<int>& range) {
    for (int z = range.rows().begin(); z != range.rows().end(); ++z) {
      const int z0 = std::max(0, z - r), z1 = std::min(d.z - 1, z + r);
      for (int y = range.cols().begin(); y != range.cols().end(); ++y) {
        const std::size_t row = nx * static_cast<std::size_t>(y) + nxy * static_cast<std::size_t>(z);
        const int y0 = std::max(0, y - r), y1 = std::min(d.y - 1, y + r);
        for (int x = 0; x < d.x; ++x) {
          const std::uint8_t own = layer[row + static_cast<std::size_t>(x)];
          if (own == 0) continue;
          const int x0 = std::max(0, x - r), x1 = std::min(d.x - 1, x + r);
          double sum = 0.0, wsum = 0.0;
          // Steps 2-5: the window centred on the voxel, masked by its own layer,
          // renormalised over the voxels the mask keeps (the centre always counts).
          for (int zz = z0; zz <= z1; ++zz) {
            for (int yy = y0; yy <= y1; ++yy) {
              const std::size_t base =
                  nx * static_cast<std::size_t>(yy) + nxy * static_cast<std::size_t>(zz);
              const std::size_t wrow = static_cast<std::size_t>(w * ((yy - y + r) + w * (zz - z + r)));
              for (int xx = x0; xx <= x1; ++xx) {
                const std::size_t q = base + static_cast<std::size_t>(xx);
                if (layer[q] != own) continue;
                const double wt = weight[wrow + static_cast<std::size_t>(xx - x + r)];
                sum += wt * static_cast<double>(in[q]);
                wsum += wt;
              }
            }
          }
          dst[row + static_cast<std::size_t>(x)] = static_cast<float>(sum / wsum);
        }
      }
    }
  });
  return out;
}

}  // namespace colonray
