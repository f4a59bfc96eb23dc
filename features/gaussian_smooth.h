// Gaussian smoothing of a volume in physical units.
//
// A separable convolution whose per-axis width follows the spacing, so that σ is the
// same number of millimetres along every axis of an anisotropic volume. Borders are
// handled by clamping to the edge sample (replicate), which keeps a constant field
// constant. Used by the volumetric curvature (features/shape_index.h) and the filters.
#pragma once

#include <vector>

#include "src/core/volume.h"

namespace colonray {

// Returns `volume` convolved with a normalised Gaussian of standard deviation
// `sigma_mm` along each index axis (kernel truncated at 3σ, at least one tap each side
// when σ ≥ half a voxel). sigma_mm == 0 returns a copy. Throws InvalidInput if
// sigma_mm is negative or not finite. Runs in parallel; deterministic.
Volume gaussian_smooth(const Volume& volume, double sigma_mm);

// The normalised 1D kernel used above for a spacing `spacing_mm`: weights[r] for
// offsets -radius..radius (radius = weights.size() / 2).
std::vector<double> gaussian_kernel(double sigma_mm, double spacing_mm);

}  // namespace colonray
