// Axis ticks, apart from plot.cpp: the drawing lives in the OpenImageIO module
// (oiio_module.h), the ticks need no image library and stay in colonray_io.
#include <algorithm>
#include <cmath>

#include "src/io/plot.h"

namespace colonray {

std::vector<double> nice_ticks(double lo, double hi, int target_count) {
  if (!(hi > lo)) {
    const double pad = std::max(1e-12, std::abs(lo) * 0.1 + 1e-12);
    lo -= pad;
    hi += pad;
  }
  const double raw = (hi - lo) / std::max(1, target_count);
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  double step = magnitude;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * magnitude;
    if (step >= raw) break;
  }
  std::vector<double> ticks;
  for (double t = std::ceil(lo / step) * step; t <= hi + 1e-9 * step; t += step) {
    ticks.push_back(std::abs(t) < 1e-12 * step ? 0.0 : t);
  }
  return ticks;
}

}  // namespace colonray
