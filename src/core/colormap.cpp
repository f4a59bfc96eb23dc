#include "src/core/colormap.h"

#include <algorithm>
#include <charconv>
#include <cmath>

#include "src/core/errors.h"

namespace colonray {
namespace {

glm::vec3 rgb8(int r, int g, int b) {
  return glm::vec3(r / 255.0f, g / 255.0f, b / 255.0f);
}

std::vector<ColorStop> even_stops(const std::vector<glm::vec3>& colors) {
  std::vector<ColorStop> stops;
  const double n = static_cast<double>(colors.size() - 1);
  for (std::size_t i = 0; i < colors.size(); ++i)
    stops.push_back({static_cast<double>(i) / n, colors[i]});
  stops.back().position = 1.0;
  return stops;
}

bool finite_non_negative(const glm::vec3& c) {
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(c[i]) || c[i] < 0.0f) return false;
  }
  return true;
}

}  // namespace

float linear_to_srgb(float linear) {
  if (!std::isfinite(linear)) return 0.0f;
  const float c = std::clamp(linear, 0.0f, 1.0f);
  return c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
}

float srgb_to_linear(float encoded) {
  // Decoding written out (4 lines) rather than pulling the image IO library into render.
  const float c = std::clamp(encoded, 0.0f, 1.0f);
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

Colormap::Colormap(std::string name, std::vector<ColorStop> stops, double lo, double hi)
    : name_(std::move(name)), stops_(std::move(stops)), lo_(lo), hi_(hi) {
  if (stops_.size() < 2) {
    throw InvalidInput(
        concat("colour map ", name_, ": ", stops_.size(), " stops; expected at least 2"));
  }
  if (stops_.front().position != 0.0 || stops_.back().position != 1.0) {
    throw InvalidInput(concat("colour map ", name_, ": stops run from ", stops_.front().position,
                              " to ", stops_.back().position, "; expected 0 to 1"));
  }
  for (std::size_t i = 0; i < stops_.size(); ++i) {
    if (i > 0 && !(stops_[i].position > stops_[i - 1].position)) {
      throw InvalidInput(concat("colour map ", name_, ": stop ", i, " at ", stops_[i].position,
                                " does not follow ", stops_[i - 1].position));
    }
    const glm::vec3& c = stops_[i].srgb;
    if (!finite_non_negative(c) || c.r > 1.0f || c.g > 1.0f || c.b > 1.0f) {
      throw InvalidInput(concat("colour map ", name_, ": stop ", i, " colour (", c.r, ", ", c.g,
                                ", ", c.b, ") is outside [0, 1]"));
    }
  }
  if (!std::isfinite(lo_) || !std::isfinite(hi_) || !(lo_ < hi_)) {
    throw InvalidInput(
        concat("colour map ", name_, ": range [", lo_, ", ", hi_, "]; expected finite lo < hi"));
  }
}

glm::vec3 Colormap::srgb(double value) const {
  if (std::isnan(value)) {
    const glm::vec3 n = nan_color();
    return glm::vec3(linear_to_srgb(n.r), linear_to_srgb(n.g), linear_to_srgb(n.b));
  }
  const double t = std::clamp((value - lo_) / (hi_ - lo_), 0.0, 1.0);
  // The segment holding t (stops are few: a linear scan).
  std::size_t i = 1;
  while (i + 1 < stops_.size() && t > stops_[i].position) ++i;
  const ColorStop& a = stops_[i - 1];
  const ColorStop& b = stops_[i];
  const float f = static_cast<float>((t - a.position) / (b.position - a.position));
  return glm::mix(a.srgb, b.srgb, std::clamp(f, 0.0f, 1.0f));
}

glm::vec3 Colormap::linear_rgb(double value) const {
  if (std::isnan(value)) return nan_color();
  const glm::vec3 s = srgb(value);
  return glm::vec3(srgb_to_linear(s.r), srgb_to_linear(s.g), srgb_to_linear(s.b));
}

Colormap shape_index_colormap() {
  // ColorBrewer RdBu, 11 classes, from blue (low) to red (high); centre #f7f7f7 → white.
  return Colormap(
      "shape index",
      even_stops({rgb8(5, 48, 97), rgb8(33, 102, 172), rgb8(67, 147, 195), rgb8(146, 197, 222),
                  rgb8(209, 229, 240), rgb8(255, 255, 255), rgb8(253, 219, 199),
                  rgb8(244, 165, 130), rgb8(214, 96, 77), rgb8(178, 24, 43), rgb8(103, 0, 31)}),
      0.0, 1.0);
}

Colormap curvedness_colormap(double max_mm_inv) {
  if (!std::isfinite(max_mm_inv) || !(max_mm_inv > 0.0)) {
    throw InvalidInput(concat("curvedness colour map: maximum ", max_mm_inv,
                              " mm^-1; expected a positive, finite value"));
  }
  // ColorBrewer YlGnBu, 9 classes.
  return Colormap("curvedness (mm^-1)",
                  even_stops({rgb8(255, 255, 217), rgb8(237, 248, 177), rgb8(199, 233, 180),
                              rgb8(127, 205, 187), rgb8(65, 182, 196), rgb8(29, 145, 192),
                              rgb8(34, 94, 168), rgb8(37, 52, 148), rgb8(8, 29, 88)}),
                  0.0, max_mm_inv);
}

std::vector<LegendTick> shape_index_ticks() {
  return {
      {0.0, "cup", 0}, {0.25, "rut", 0}, {0.5, "saddle", 0}, {0.75, "ridge", 0}, {1.0, "cap", 0}};
}

std::vector<LegendTick> curvedness_ticks(double max_mm_inv, double step) {
  if (!std::isfinite(max_mm_inv) || !std::isfinite(step) || !(step > 0.0) ||
      !(step <= max_mm_inv)) {
    throw InvalidInput(concat("curvedness legend: step ", step, " and maximum ", max_mm_inv,
                              " mm^-1; expected finite 0 < step <= maximum"));
  }
  std::vector<LegendTick> ticks;
  const int count = static_cast<int>(std::floor(max_mm_inv / step + 1e-9));
  for (int i = 0; i <= count; ++i) {
    const double v = step * i;
    char text[32];
    const auto r = std::to_chars(text, text + sizeof text, v, std::chars_format::fixed, 2);
    ticks.push_back({v, std::string(text, r.ptr), 0});
  }
  return ticks;
}

LegendImage make_legend(const Colormap& map, std::vector<LegendTick> ticks,
                        const LegendOptions& o) {
  constexpr int kMax = 16384;
  if (o.width < 2 || o.width > kMax || o.bar_height < 1 || o.bar_height > kMax ||
      o.tick_height < 0 || o.tick_height > kMax || o.tick_width < 1 || o.tick_width > o.width) {
    throw InvalidInput(concat("legend: width ", o.width, ", bar height ", o.bar_height,
                              ", tick height ", o.tick_height, ", tick width ", o.tick_width,
                              "; expected 2 <= width <= 16384, bar height >= 1, tick height >= 0, "
                              "1 <= tick width <= width"));
  }
  if (!finite_non_negative(o.background) || !finite_non_negative(o.tick_color)) {
    throw InvalidInput("legend: background and tick colours must be finite and non-negative");
  }
  LegendImage image;
  image.width = o.width;
  image.height = o.bar_height + o.tick_height;
  image.linear_rgb.assign(
      static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height), o.background);
  const double span = map.hi() - map.lo();
  for (int x = 0; x < o.width; ++x) {
    const glm::vec3 c = map.linear_rgb(map.lo() + span * (x + 0.5) / o.width);
    for (int y = 0; y < o.bar_height; ++y)
      image.linear_rgb[static_cast<std::size_t>(y * o.width + x)] = c;
  }
  for (LegendTick& t : ticks) {
    if (!(t.value >= map.lo() && t.value <= map.hi())) continue;
    // The column whose centre value is nearest to the tick's.
    t.x = std::clamp(static_cast<int>(std::lround((t.value - map.lo()) / span * o.width - 0.5)), 0,
                     o.width - 1);
    const int first = std::clamp(t.x - (o.tick_width - 1) / 2, 0, o.width - o.tick_width);
    for (int y = o.bar_height; y < image.height; ++y)
      for (int x = first; x < first + o.tick_width; ++x)
        image.linear_rgb[static_cast<std::size_t>(y * o.width + x)] = o.tick_color;
    image.ticks.push_back(t);
  }
  return image;
}

}  // namespace colonray
