#include "src/io/plot.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <utility>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "src/io/image_io.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

struct Blob {
  std::size_t pixels = 0;
  double x = 0.0, y = 0.0;  // centroid, pixels (row 0 at the top)
};

// The pixels of `image` within 0.05 of `color` on every channel.
Blob find_color(const Image& image, const glm::vec3& color) {
  Blob b;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      bool match = true;
      for (int c = 0; c < 3; ++c) match = match && std::abs(image.at(x, y, c) - color[c]) < 0.05f;
      if (!match) continue;
      ++b.pixels;
      b.x += x;
      b.y += y;
    }
  }
  if (b.pixels > 0) {
    b.x /= static_cast<double>(b.pixels);
    b.y /= static_cast<double>(b.pixels);
  }
  return b;
}

PlotSpec two_points(bool log_axes, glm::dvec2 low, glm::dvec2 high) {
  PlotSpec spec;
  spec.title = "error against time";
  spec.x_label = "time (s)";
  spec.y_label = "error";
  spec.log_x = spec.log_y = log_axes;
  spec.width = 400;
  spec.height = 300;
  spec.series.push_back({"", {low}, {}, {1.0f, 0.0f, 0.0f}, false});
  spec.series.push_back({"", {high}, {}, {0.0f, 0.0f, 1.0f}, false});
  return spec;
}

TEST(Plot, PointsLandWhereTheirValuesSay) {
  for (bool log_axes : {false, true}) {
    TempDir dir;
    const fs::path png = dir.path() / "plot.png";
    write_plot(png, two_points(log_axes, {1.0, 10.0}, {100.0, 1000.0}));
    const Image image = read_image(png);
    ASSERT_EQ(image.width, 400);
    ASSERT_EQ(image.height, 300);
    EXPECT_GE(image.at(0, 0, 0), 0.99f) << "the background is white";
    const Blob low = find_color(image, {1.0f, 0.0f, 0.0f});
    const Blob high = find_color(image, {0.0f, 0.0f, 1.0f});
    // Each point is a 7 x 7 marker.
    EXPECT_EQ(low.pixels, 49u) << (log_axes ? "log" : "linear");
    EXPECT_EQ(high.pixels, 49u) << (log_axes ? "log" : "linear");
    EXPECT_LT(low.x + 50.0, high.x) << "larger x lies to the right";
    EXPECT_GT(low.y - 50.0, high.y) << "larger y lies higher up";
  }
}

TEST(Plot, LogAxesPlaceDecadesEvenly) {
  TempDir dir;
  const fs::path png = dir.path() / "plot.png";
  PlotSpec spec = two_points(true, {1.0, 1.0}, {100.0, 100.0});
  spec.series.push_back({"", {{10.0, 10.0}}, {}, {0.0f, 0.6f, 0.0f}, false});
  write_plot(png, spec);
  const Image image = read_image(png);
  const Blob a = find_color(image, {1.0f, 0.0f, 0.0f});
  const Blob b = find_color(image, {0.0f, 0.6f, 0.0f});
  const Blob c = find_color(image, {0.0f, 0.0f, 1.0f});
  ASSERT_EQ(b.pixels, 49u);
  EXPECT_NEAR(b.x - a.x, c.x - b.x, 1.0) << "10 sits half way between 1 and 100 on a log axis";
  EXPECT_NEAR(b.y - a.y, c.y - b.y, 1.0);
}

TEST(Plot, NothingToDrawIsInvalidInputAndWritesNothing) {
  TempDir dir;
  const fs::path png = dir.path() / "plot.png";
  PlotSpec none = two_points(false, {std::nan(""), 1.0}, {1.0, INFINITY});
  EXPECT_THROW(write_plot(png, none), InvalidInput);
  PlotSpec negative = two_points(true, {-1.0, 1.0}, {0.0, 5.0});
  EXPECT_THROW(write_plot(png, negative), InvalidInput);
  EXPECT_FALSE(fs::exists(png));
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(Plot, UnwritablePathIsAnIoError) {
  TempDir dir;
  const fs::path blocker = dir.path() / "file";
  { std::ofstream(blocker) << "x"; }
  EXPECT_THROW(write_plot(blocker / "plot.png", two_points(false, {0.0, 0.0}, {1.0, 1.0})), IoError);
}

TEST(NiceTicks, StepsOfOneTwoOrFiveSpanTheRange) {
  for (const auto& [lo, hi] :
       std::vector<std::pair<double, double>>{{0.0, 1.0}, {0.013, 0.87}, {-3.0, 47.0}, {1e3, 1.7e4}, {0.5, 3.0}}) {
    const std::vector<double> t = nice_ticks(lo, hi);
    ASSERT_GE(t.size(), 2u) << lo << ".." << hi;
    const double step = t[1] - t[0];
    // Inside the range, and within one step of either end.
    EXPECT_GE(t.front(), lo - 1e-9 * step) << lo << ".." << hi;
    EXPECT_LE(t.back(), hi + 1e-9 * step) << lo << ".." << hi;
    EXPECT_LT(t.front() - lo, step) << lo << ".." << hi;
    EXPECT_LT(hi - t.back(), step) << lo << ".." << hi;
    const double mantissa = step / std::pow(10.0, std::floor(std::log10(step) + 1e-9));
    EXPECT_TRUE(std::abs(mantissa - 1.0) < 1e-6 || std::abs(mantissa - 2.0) < 1e-6 || std::abs(mantissa - 5.0) < 1e-6)
        << lo << ".." << hi << ": step " << step;
    EXPECT_LE(t.size(), 12u) << "about 6 ticks asked for";
    for (std::size_t i = 1; i < t.size(); ++i) EXPECT_NEAR(t[i] - t[i - 1], step, 1e-9 * std::abs(step));
  }
  // A single value still gets ticks around it.
  const std::vector<double> one = nice_ticks(5.0, 5.0);
  ASSERT_FALSE(one.empty());
  EXPECT_NEAR(one.front(), 5.0, 0.6);
}

}  // namespace
}  // namespace colonray
