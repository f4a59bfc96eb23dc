// Image and geometry error metrics between two renders of the same camera.
//
// Image metrics compare the displayed images: linear film colour clamped to [0, 1] and
// sRGB-encoded, as written to PNG. Hand-written because OpenImageIO's compare (RMS,
// PSNR) is kept out of render/, and SSIM is in none of the project's libraries.
#pragma once

#include <cstddef>
#include <vector>

#include <glm/glm.hpp>

#include "render/film.h"

namespace colonray {

struct ImageErrorMetrics {
  double rmse = 0.0;     // over all pixels and the 3 channels, display values in [0, 1]
  double psnr_db = 0.0;  // 20·log10(1 / rmse); +inf for identical images
  double ssim = 1.0;     // mean SSIM of the luma, Wang et al. 2004: 11 x 11 Gaussian window (σ 1.5),
                         // K1 = 0.01, K2 = 0.03, dynamic range 1, population covariances, the
                         // mean over pixels 5 or more from the edge (scikit-image's
                         // structural_similarity with gaussian_weights, sigma 1.5,
                         // use_sample_covariance False, data_range 1; tested against it)
};

// Throws InvalidInput if the films differ in size.
ImageErrorMetrics compare_images(const Film& a, const Film& b);

// Summary of a set of non-negative errors.
struct ErrorStats {
  std::size_t count = 0;
  double rms = 0.0;
  double p99 = 0.0;  // 99th percentile (nearest rank)
  double max = 0.0;
  double mean = 0.0;
};
ErrorStats error_stats(std::vector<double> errors);

// Where two renders agree about hits, and how far apart their depths and normals are.
// Both films need the "depth" channel and, for normals, "normal.x/y/z".
struct GeometryErrorMetrics {
  std::size_t pixels = 0;
  std::size_t both_hit = 0;
  std::size_t only_a = 0;        // a hits, b misses
  std::size_t only_b = 0;
  double mismatch_fraction = 0;  // (only_a + only_b) / pixels
  ErrorStats depth_mm;           // |depth_a - depth_b| over pixels both hit
  ErrorStats depth_vox;          // the same in voxels of `voxel_mm`
  ErrorStats normal_deg;         // angle between the normals over pixels both hit
};

// `voxel_mm` converts depth errors to voxels (colonray uses the geometric mean of the
// spacing: the edge of a cube with the voxel's volume). Throws InvalidInput if the films
// differ in size or lack the depth channel.
GeometryErrorMetrics compare_geometry(const Film& a, const Film& b, double voxel_mm);

// Per-pixel absolute depth difference in mm (+inf where exactly one film hits, 0 where
// neither does), row 0 at the top.
std::vector<float> depth_difference(const Film& a, const Film& b);

}  // namespace colonray
