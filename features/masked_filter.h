// Wall-parallel filtering restricted to one wall layer (thesis §6.4.2, "Mean filtering",
// steps 1-5; the Gaussian of §6.4.1 as a variant).
//
// For every voxel of the wall mask, the filter window centred on it is multiplied by the
// mask of the voxel's own layer and renormalised to sum to one, so only voxels at the same
// depth in the wall contribute: the lumen (and the layers above and below) never leak into
// the value. Window and σ are in voxel steps, as the thesis's (it states that the filter
// is anisotropic on anisotropic data and accepts that); the layers are voxel steps too
// (features/wall_masks.h).
#pragma once

#include <vector>

#include "features/wall_masks.h"
#include "src/core/volume.h"

namespace colonray {

enum class MaskedFilterKind {
  kMean,      // equal weights (the thesis's 5 x 5 x 5, 0.008 each before masking)
  kGaussian,  // exp(-|d|² / 2σ²), d in voxel steps
};

struct MaskedFilterParams {
  MaskedFilterKind kind = MaskedFilterKind::kMean;
  int size_vox = 5;        // window edge, odd, 1..31
  double sigma_vox = 2.0;  // Gaussian only (the thesis's 5 x 5, σ 2.0 of §6.4.1)
};

// A copy of `volume` in which every wall voxel (masks.layer != 0) holds its masked,
// renormalised filter value; every other voxel keeps its original value. Runs in parallel
// over the wall voxels only; deterministic. Throws InvalidInput if size_vox is even or
// outside 1..31, sigma_vox is not positive and finite (Gaussian), or the masks were made
// for a grid of other dimensions.
Volume masked_wall_filter(const Volume& volume, const WallMasks& masks,
                          const MaskedFilterParams& params = {});

// The same filtered values for the wall voxels only, in raster order (the k-th value
// belongs to the k-th voxel with masks.layer != 0), without copying the volume. Same
// preconditions and exceptions.
std::vector<float> masked_wall_filter_values(const Volume& volume, const WallMasks& masks,
                                             const MaskedFilterParams& params = {});

}  // namespace colonray
