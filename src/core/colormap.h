// Colour maps for curvature visualization (thesis §6.2: "shape index visualization: more
// red means higher shape index") and their legends.
//
// A Colormap maps a value range [lo, hi] onto piecewise-linear colour stops given in sRGB
// (as published maps are), interpolated in sRGB and returned as linear RGB for the shaders
// (shading.h: linear RGB before the film's sRGB encoding), so the image after encoding shows
// the published ramp. Values outside the range are clamped to it; NaN maps to nan_color.
//
// The two maps colonray uses:
//  - shape_index_colormap(): diverging, cup 0 blue → saddle 0.5 white → cap 1 red, the
//    ColorBrewer RdBu scheme (Harrower & Brewer 2003, 11 classes, reversed so red is high)
//    with its centre replaced by pure white. Ruts (0.25, the colon wall) read light blue,
//    ridges (0.75, fold crests) light red, caps (polyps) dark red.
//  - curvedness_colormap(max): sequential, 0 (flat) light yellow → max dark blue, the
//    ColorBrewer YlGnBu scheme (9 classes); light where the wall is flat so the Phong
//    shading stays readable there. Default range 0–0.25 mm⁻¹ (radii down to 4 mm; the
//    polyp window of DESIGN.md, 0.08–0.20 mm⁻¹, sits in the middle).
#pragma once

#include <span>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace colonray {

struct ColorStop {
  double position = 0.0;  // [0, 1] along the map, increasing
  glm::vec3 srgb{0.0f};   // sRGB-encoded, [0, 1]
};

class Colormap {
 public:
  // Throws InvalidInput (naming the map) unless there are at least two stops, positions
  // start at 0, end at 1 and increase strictly, colours are in [0, 1], and lo < hi are
  // finite.
  Colormap(std::string name, std::vector<ColorStop> stops, double lo, double hi);

  // Linear RGB of `value` (clamped to [lo, hi]; NaN gives nan_color()).
  glm::vec3 linear_rgb(double value) const;
  // The same colour sRGB-encoded.
  glm::vec3 srgb(double value) const;

  const std::string& name() const { return name_; }
  double lo() const { return lo_; }
  double hi() const { return hi_; }
  std::span<const ColorStop> stops() const { return stops_; }
  // Mid grey (linear 0.2), for values that are not numbers.
  static glm::vec3 nan_color() { return glm::vec3(0.2f); }

 private:
  std::string name_;
  std::vector<ColorStop> stops_;
  double lo_;
  double hi_;
};

// The shape index map over [0, 1] (see above).
Colormap shape_index_colormap();
// The curvedness map over [0, max_mm_inv] mm⁻¹; throws InvalidInput unless max_mm_inv is
// positive and finite.
Colormap curvedness_colormap(double max_mm_inv = 0.25);

// sRGB transfer function (IEC 61966-2-1) of a linear value, clamped to [0, 1]; NaN
// and infinities become 0. This is how film colour is displayed and written to PNG.
float linear_to_srgb(float linear);
// sRGB decoding (IEC 61966-2-1) of one encoded value in [0, 1].
float srgb_to_linear(float encoded);

struct LegendTick {
  double value = 0.0;
  std::string label;  // e.g. "cap" or "0.10"
  int x = 0;          // filled by make_legend: pixel column of the tick's centre
};

// Shape index ticks: cup 0, rut 0.25, saddle 0.5, ridge 0.75, cap 1.
std::vector<LegendTick> shape_index_ticks();
// Curvedness ticks every `step` mm⁻¹ from 0 to max (labels with two decimals). Throws
// InvalidInput unless 0 < step <= max, both finite.
std::vector<LegendTick> curvedness_ticks(double max_mm_inv = 0.25, double step = 0.05);

struct LegendOptions {
  int width = 512;             // pixels; the bar spans all of it
  int bar_height = 32;         // rows of colour
  int tick_height = 10;        // rows below the bar that hold the tick marks
  int tick_width = 2;          // pixels
  glm::vec3 background{1.0f};  // linear RGB behind the ticks
  glm::vec3 tick_color{0.0f};  // linear RGB
};

// A horizontal legend: rows [0, bar_height) are the colour bar, column c showing the
// value lo + (hi − lo)·(c + 0.5)/width; rows [bar_height, bar_height + tick_height) are
// background with a tick mark of tick_width pixels centred on each tick (ticks outside
// [lo, hi] are dropped). The text labels are not drawn (there is no font here): each tick
// carries its label and column so the caller can set them with OpenImageIO's
// ImageBufAlgo::render_text, say.
struct LegendImage {
  int width = 0;
  int height = 0;
  std::vector<glm::vec3> linear_rgb;  // width × height, row 0 at the top, x fastest
  std::vector<LegendTick> ticks;      // with x set
};

// Throws InvalidInput unless width >= 2, bar_height >= 1, tick_height >= 0,
// tick_width >= 1, all at most 16384, and the colours are finite and non-negative.
LegendImage make_legend(const Colormap& map, std::vector<LegendTick> ticks,
                        const LegendOptions& options = {});

}  // namespace colonray
