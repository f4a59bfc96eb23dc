#include "src/core/gaussian.h"

#include <cmath>
#include <cstddef>

namespace colonray {

std::vector<double> gaussian_weights(int radius, double sigma, double step) {
  std::vector<double> w(static_cast<std::size_t>(2 * radius + 1));
  for (int i = -radius; i <= radius; ++i) {
    const double u = static_cast<double>(i) * step / sigma;
    w[static_cast<std::size_t>(i + radius)] = std::exp(-0.5 * u * u);
  }
  return w;
}

std::vector<double> normalized_gaussian_weights(int radius, double sigma, double step) {
  std::vector<double> w = gaussian_weights(radius, sigma, step);
  double sum = 0.0;
  for (double v : w) sum += v;
  for (double& v : w) v /= sum;
  return w;
}

}  // namespace colonray
