// Wall-parallel filtering restricted to one wall layer (thesis §6.4.2, "Mean filtering",
// steps 1-5; the Gaussian of §6.4.1 as a variant).
//
// For every voxel of the wall mask, the filter window centred on it is multiplied by the
// mask of the voxel's own layer and renormalised to sum to one, so only voxels at the same
// depth in the wall contribute: the lumen (and the layers above and below) never leak into
// the value. Window and σ are physical lengths, the same on every axis, converted with the
// volume's spacing per axis: the thesis's 5 x 5 x 5 mean and σ of 2 voxels at its 0.78 mm
// (it accepted that a voxel window is anisotropic on anisotropic data; here resampling a
// scan does not change what the filter averages). The window is a box of width_mm whose
// edge samples count with the fraction of their cell (spacing wide, centred on the sample)
// inside the box, so a box that ends inside a 2.5 mm slice weights that slice by the part
// it covers instead of rounding it in or out.
#pragma once

#include <vector>

#include "features/wall_masks.h"
#include "src/core/volume.h"

namespace colonray {

enum class MaskedFilterKind {
  kMean,      // the box's weights alone (the thesis's 5 x 5 x 5, 0.008 each at its spacing)
  kGaussian,  // exp(-|d|² / 2σ²), d in mm
};

struct MaskedFilterParams {
  MaskedFilterKind kind = MaskedFilterKind::kMean;
  // Box edge, mm, on every axis: the thesis's 5 voxels of 0.78 mm (3.906 mm). At most 31
  // samples along any axis.
  double width_mm = 5.0 * kThesisSpacingMm.x;
  // Gaussian only, mm: the thesis's σ 2.0 voxels of §6.4.1 at 0.78 mm (1.5625 mm), inside
  // the same box.
  double sigma_mm = 2.0 * kThesisSpacingMm.x;
};

// The per-axis weights of the filter on a grid of `spacing_mm` along one axis: w[j + r] for
// offsets j = -r..r (r = w.size() / 2), the box fraction of each sample's cell, times
// exp(-(j·spacing)² / 2σ²) for the Gaussian. The 3D weight is the product over the axes.
// Throws InvalidInput as masked_wall_filter does.
std::vector<double> masked_filter_axis_weights(const MaskedFilterParams& params, double spacing_mm);

// A copy of `volume` in which every wall voxel (masks.layer != 0) holds its masked,
// renormalised filter value; every other voxel keeps its original value. Runs in parallel
// over the wall voxels only; deterministic. Throws InvalidInput if width_mm is not positive
// and finite or covers more than 31 samples along an axis, sigma_mm is not positive and
// finite (Gaussian), or the masks were made for a grid of other dimensions.
Volume masked_wall_filter(const Volume& volume, const WallMasks& masks,
                          const MaskedFilterParams& params = {});

// The same filtered values for the wall voxels only, in raster order (the k-th value
// belongs to the k-th voxel with masks.layer != 0), without copying the volume. Same
// preconditions and exceptions.
std::vector<float> masked_wall_filter_values(const Volume& volume, const WallMasks& masks,
                                             const MaskedFilterParams& params = {});

}  // namespace colonray
