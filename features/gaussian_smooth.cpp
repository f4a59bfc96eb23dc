#include "features/gaussian_smooth.h"

#include <algorithm>
#include <cmath>

#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>

#include "src/core/errors.h"
#include "src/core/gaussian.h"

namespace colonray {

std::vector<double> gaussian_kernel(double sigma_mm, double spacing_mm) {
  if (!(sigma_mm >= 0.0) || !std::isfinite(sigma_mm)) {
    throw InvalidInput(concat("Gaussian sigma is ", sigma_mm, " mm; expected a finite value >= 0"));
  }
  const double sigma_vox = sigma_mm / spacing_mm;
  if (sigma_vox < 1e-6) return {1.0};
  const int radius = std::max(1, static_cast<int>(std::ceil(3.0 * sigma_vox)));
  return normalized_gaussian_weights(radius, sigma_vox);
}

namespace {

// One separable pass along `axis` from `src` into `dst` (same geometry).
void convolve_axis(const Volume& src, Volume& dst, int axis, const std::vector<double>& w) {
  const glm::ivec3 d = src.dims();
  const int radius = static_cast<int>(w.size() / 2);
  const int n = d[axis];
  const std::size_t stride = axis == 0 ? 1
                             : axis == 1 ? static_cast<std::size_t>(d.x)
                                         : static_cast<std::size_t>(d.x) * static_cast<std::size_t>(d.y);
  // Lines along `axis` are indexed by the two other coordinates (a, b).
  const int a_axis = axis == 0 ? 1 : 0;
  const int b_axis = axis == 2 ? 1 : 2;
  const float* in = src.samples().data();
  float* out = dst.samples().data();
  tbb::parallel_for(tbb::blocked_range2d<int>(0, d[b_axis], 0, d[a_axis]),
                    [&](const tbb::blocked_range2d<int>& r) {
    std::vector<float> line(static_cast<std::size_t>(n));
    for (int b = r.rows().begin(); b != r.rows().end(); ++b) {
      for (int a = r.cols().begin(); a != r.cols().end(); ++a) {
        glm::ivec3 start(0);
        start[a_axis] = a;
        start[b_axis] = b;
        const std::size_t base = src.index(start.x, start.y, start.z);
        for (int i = 0; i < n; ++i) line[static_cast<std::size_t>(i)] = in[base + stride * static_cast<std::size_t>(i)];
        for (int i = 0; i < n; ++i) {
          double acc = 0.0;
          for (int k = -radius; k <= radius; ++k) {
            const int s = std::clamp(i + k, 0, n - 1);
            acc += w[static_cast<std::size_t>(k + radius)] * line[static_cast<std::size_t>(s)];
          }
          out[base + stride * static_cast<std::size_t>(i)] = static_cast<float>(acc);
        }
      }
    }
  });
}

}  // namespace

Volume gaussian_smooth(const Volume& volume, double sigma_mm) {
  const glm::dvec3 spacing = volume.geometry().spacing;
  Volume a = volume;
  Volume b(volume.geometry(), 0.0f);
  for (int axis = 0; axis < 3; ++axis) {
    const std::vector<double> w = gaussian_kernel(sigma_mm, spacing[axis]);
    if (w.size() == 1 || volume.dims()[axis] == 1) continue;
    convolve_axis(a, b, axis, w);
    std::swap(a, b);
  }
  return a;
}

}  // namespace colonray
