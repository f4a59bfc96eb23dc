// Small inline SVG charts for the study report: the page stays one self-contained file
// with no image files beside it and no plotting library.
#pragma once

#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace colonray::study {

struct SvgSeries {
  std::string name;
  std::string color;                // CSS colour
  bool lines = true;                // join the points in order; otherwise markers only
  std::vector<glm::dvec2> points;   // non-finite points are skipped
};

struct SvgPlot {
  std::string title;
  std::string x_label;
  std::string y_label;
  std::vector<SvgSeries> series;
  int width = 720;
  int height = 420;
};

// The chart as an <svg> element: linear axes with ticks at 1, 2 or 5 times a power of ten,
// a legend, one polyline or marker set per series. Empty string without a finite point.
std::string svg_plot(const SvgPlot& plot);

}  // namespace colonray::study
