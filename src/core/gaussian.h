// Sampled Gaussian weights: the one helper behind every Gaussian kernel (volume smoothing,
// the centerline's smoothing, the lesion splats, the SSIM window).
#pragma once

#include <vector>

namespace colonray {

// w[i] = exp(−u²/2), u = (i − radius)·step / sigma, for i in [0, 2·radius]: unnormalised
// (the centre weight is 1). `sigma` and `step` in the same unit (mm, voxels, samples);
// sigma > 0, radius >= 0 (not checked: callers validate their parameters).
std::vector<double> gaussian_weights(int radius, double sigma, double step = 1.0);

// The same, divided by their sum (summed in index order), so they add up to 1.
std::vector<double> normalized_gaussian_weights(int radius, double sigma, double step = 1.0);

}  // namespace colonray
