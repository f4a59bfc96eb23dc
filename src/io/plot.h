// Small charts as PNG images: error against run time for sweeps, variance against
// sample count. Drawn with OpenImageIO's line and text rendering (DejaVu Sans from
// Debian's fonts-dejavu-core), so reports need no plotting program.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace colonray {

struct PlotSeries {
  std::string name;
  std::vector<glm::dvec2> points;  // (x, y); non-finite points are skipped
  std::vector<std::string> labels;  // optional, one per point, drawn beside it
  glm::vec3 color{0.12f, 0.36f, 0.70f};
  bool lines = true;   // join the points in order
};

struct PlotSpec {
  std::string title;
  std::string x_label;
  std::string y_label;
  bool log_x = false;  // log10 axes need positive values
  bool log_y = false;
  int width = 800;
  int height = 520;
  std::vector<PlotSeries> series;
};

// Writes the chart as a PNG (through AtomicOutput). Throws InvalidInput if there is no
// finite point (or a non-positive one on a log axis), IoError if the file cannot be
// written or the font is missing.
void write_plot(const std::filesystem::path& path, const PlotSpec& spec);

// "Nice" axis ticks covering [lo, hi]: 1, 2 or 5 times a power of ten.
std::vector<double> nice_ticks(double lo, double hi, int target_count = 6);

}  // namespace colonray
