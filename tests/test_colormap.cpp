#include "src/core/colormap.h"

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "src/core/errors.h"

namespace colonray {
namespace {

glm::vec3 rgb8(int r, int g, int b) {
  return glm::vec3(r / 255.0f, g / 255.0f, b / 255.0f);
}

// Relative luminance of linear RGB (Rec. 709).
double luminance(const glm::vec3& c) {
  return 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b;
}

void expect_color(const glm::vec3& got, const glm::vec3& want, float tol, const std::string& what) {
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(got[i], want[i], tol) << what << " channel " << i;
}

TEST(Colormap, SrgbDecoding) {
  EXPECT_FLOAT_EQ(srgb_to_linear(0.0f), 0.0f);
  EXPECT_FLOAT_EQ(srgb_to_linear(1.0f), 1.0f);
  EXPECT_NEAR(srgb_to_linear(0.5f), 0.214041f, 1e-6f);
  EXPECT_NEAR(srgb_to_linear(0.04045f), 0.0031308f, 1e-6f);
  EXPECT_FLOAT_EQ(srgb_to_linear(2.0f), 1.0f);  // clamped
}

TEST(Colormap, ShapeIndexMapIsDivergingBlueWhiteRed) {
  const Colormap map = shape_index_colormap();
  EXPECT_EQ(map.lo(), 0.0);
  EXPECT_EQ(map.hi(), 1.0);
  expect_color(map.srgb(0.0), rgb8(5, 48, 97), 1e-6f, "cup");
  expect_color(map.srgb(0.5), glm::vec3(1.0f), 0.0f, "saddle is white");
  expect_color(map.linear_rgb(0.5), glm::vec3(1.0f), 0.0f, "saddle is white (linear)");
  expect_color(map.srgb(1.0), rgb8(103, 0, 31), 1e-6f, "cap");
  // Interpolated in sRGB between stops 0 and 0.1; clamped outside [0, 1].
  expect_color(map.srgb(0.05), 0.5f * (rgb8(5, 48, 97) + rgb8(33, 102, 172)), 1e-6f,
               "between stops");
  expect_color(map.srgb(-3.0), map.srgb(0.0), 0.0f, "below the range");
  expect_color(map.srgb(7.0), map.srgb(1.0), 0.0f, "above the range");
  expect_color(map.linear_rgb(std::nan("")), Colormap::nan_color(), 0.0f, "NaN");
  const glm::vec3 s = map.srgb(0.3);
  expect_color(map.linear_rgb(0.3),
               glm::vec3(srgb_to_linear(s.r), srgb_to_linear(s.g), srgb_to_linear(s.b)), 1e-7f,
               "linear is decoded sRGB");
  // Blue below the saddle, red above; lightest at the saddle, darkening to both ends.
  for (const double si : {0.0, 0.1, 0.25, 0.4}) {
    const glm::vec3 c = map.linear_rgb(si);
    EXPECT_GT(c.b, c.r) << "SI " << si;
  }
  for (const double si : {0.6, 0.75, 0.9, 1.0}) {
    const glm::vec3 c = map.linear_rgb(si);
    EXPECT_GT(c.r, c.b) << "SI " << si;
  }
  for (int i = 0; i < 50; ++i) {
    const double a = i / 100.0, b = (i + 1) / 100.0;
    EXPECT_LT(luminance(map.linear_rgb(a)), luminance(map.linear_rgb(b)) + 1e-7) << a;
    EXPECT_LT(luminance(map.linear_rgb(1.0 - a)), luminance(map.linear_rgb(1.0 - b)) + 1e-7) << a;
  }
}

TEST(Colormap, CurvednessMapIsSequential) {
  const Colormap map = curvedness_colormap(0.2);
  EXPECT_EQ(map.hi(), 0.2);
  expect_color(map.srgb(0.0), rgb8(255, 255, 217), 1e-6f, "flat");
  expect_color(map.srgb(0.2), rgb8(8, 29, 88), 1e-6f, "sharp");
  expect_color(map.srgb(0.1), rgb8(65, 182, 196), 1e-6f, "middle stop");
  for (int i = 0; i < 100; ++i) {
    const double a = 0.2 * i / 100.0, b = 0.2 * (i + 1) / 100.0;
    EXPECT_GT(luminance(map.linear_rgb(a)), luminance(map.linear_rgb(b))) << "CV " << a;
  }
  EXPECT_THROW(curvedness_colormap(0.0), InvalidInput);
  EXPECT_THROW(curvedness_colormap(std::numeric_limits<double>::infinity()), InvalidInput);
}

TEST(Colormap, RejectsBadStops) {
  auto make = [](std::vector<ColorStop> stops, double lo, double hi) {
    Colormap("test", std::move(stops), lo, hi);
  };
  EXPECT_THROW(make({{0.0, glm::vec3(0.0f)}}, 0.0, 1.0), InvalidInput);
  EXPECT_THROW(make({{0.1, glm::vec3(0.0f)}, {1.0, glm::vec3(1.0f)}}, 0.0, 1.0), InvalidInput);
  EXPECT_THROW(
      make({{0.0, glm::vec3(0.0f)}, {0.0, glm::vec3(0.5f)}, {1.0, glm::vec3(1.0f)}}, 0.0, 1.0),
      InvalidInput);
  EXPECT_THROW(make({{0.0, glm::vec3(0.0f)}, {1.0, glm::vec3(1.5f)}}, 0.0, 1.0), InvalidInput);
  EXPECT_THROW(make({{0.0, glm::vec3(0.0f)}, {1.0, glm::vec3(1.0f)}}, 1.0, 1.0), InvalidInput);
  try {
    make({{0.0, glm::vec3(0.0f)}, {1.0, glm::vec3(1.0f)}}, 2.0, std::nan(""));
    FAIL() << "a NaN range was accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("colour map test"), std::string::npos) << e.what();
  }
}

TEST(Colormap, Ticks) {
  const auto si = shape_index_ticks();
  ASSERT_EQ(si.size(), 5u);
  const char* names[] = {"cup", "rut", "saddle", "ridge", "cap"};
  for (std::size_t i = 0; i < si.size(); ++i) {
    EXPECT_DOUBLE_EQ(si[i].value, 0.25 * static_cast<double>(i));
    EXPECT_EQ(si[i].label, names[i]);
  }
  const auto cv = curvedness_ticks(0.25, 0.05);
  ASSERT_EQ(cv.size(), 6u);
  EXPECT_EQ(cv.front().label, "0.00");
  EXPECT_EQ(cv[2].label, "0.10");
  EXPECT_EQ(cv.back().label, "0.25");
  EXPECT_DOUBLE_EQ(cv.back().value, 0.25);
  EXPECT_THROW(curvedness_ticks(0.25, 0.0), InvalidInput);
  EXPECT_THROW(curvedness_ticks(0.1, 0.2), InvalidInput);
}

TEST(Colormap, LegendImage) {
  const Colormap map = shape_index_colormap();
  LegendOptions o;
  o.width = 101;
  o.bar_height = 6;
  o.tick_height = 4;
  o.tick_width = 3;
  o.background = glm::vec3(1.0f, 0.5f, 0.25f);
  o.tick_color = glm::vec3(0.0f, 0.1f, 0.2f);
  std::vector<LegendTick> ticks = shape_index_ticks();
  ticks.push_back({1.5, "outside", 0});
  const LegendImage legend = make_legend(map, ticks, o);
  ASSERT_EQ(legend.width, 101);
  ASSERT_EQ(legend.height, 10);
  ASSERT_EQ(legend.linear_rgb.size(), 1010u);
  // The bar: column c shows the value at its centre.
  for (int y = 0; y < o.bar_height; ++y)
    for (int x = 0; x < o.width; ++x)
      ASSERT_EQ(legend.linear_rgb[static_cast<std::size_t>(y * o.width + x)],
                map.linear_rgb((x + 0.5) / o.width))
          << x << ", " << y;
  // Ticks at the nearest column: 0 → 0, 0.25 → 25, 0.5 → 50, 0.75 → 75, 1 → 100; the
  // out-of-range tick is dropped.
  ASSERT_EQ(legend.ticks.size(), 5u);
  const int expected_x[] = {0, 25, 50, 75, 100};
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(legend.ticks[i].x, expected_x[i]) << legend.ticks[i].label;
    EXPECT_EQ(legend.ticks[i].label, shape_index_ticks()[i].label);
  }
  // Tick marks: 3 columns centred on x (shifted inside at the borders), background elsewhere.
  auto at = [&](int x, int y) {
    return legend.linear_rgb[static_cast<std::size_t>(y * o.width + x)];
  };
  for (int y = o.bar_height; y < legend.height; ++y) {
    for (int x = 0; x < o.width; ++x) {
      const bool tick =
          x <= 2 || (x >= 24 && x <= 26) || (x >= 49 && x <= 51) || (x >= 74 && x <= 76) || x >= 98;
      ASSERT_EQ(at(x, y), tick ? o.tick_color : o.background) << x << ", " << y;
    }
  }
  LegendOptions bad;
  bad.width = 1;
  EXPECT_THROW(make_legend(map, {}, bad), InvalidInput);
  bad = LegendOptions{};
  bad.tick_color = glm::vec3(-1.0f);
  EXPECT_THROW(make_legend(map, {}, bad), InvalidInput);
}

}  // namespace
}  // namespace colonray
