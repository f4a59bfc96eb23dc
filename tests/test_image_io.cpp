#include "src/io/image_io.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include <gtest/gtest.h>

#include "render/film.h"
#include "src/core/errors.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

TEST(ImageIo, SrgbTransferFunction) {
  EXPECT_FLOAT_EQ(linear_to_srgb(0.0f), 0.0f);
  EXPECT_FLOAT_EQ(linear_to_srgb(1.0f), 1.0f);
  EXPECT_NEAR(linear_to_srgb(0.18f), 0.4614f, 1e-3f);  // mid grey
  EXPECT_FLOAT_EQ(linear_to_srgb(2.0f), 1.0f);
  EXPECT_FLOAT_EQ(linear_to_srgb(-1.0f), 0.0f);
}

TEST(ImageIo, PngHoldsSrgbBytesWithRowZeroAtTheTop) {
  TempDir dir;
  Film film(3, 2);
  film.color()[film.pixel_index(0, 0)] = {1.0f, 0.0f, 0.0f};
  film.color()[film.pixel_index(2, 1)] = {0.0f, 0.18f, 1.0f};
  film.color()[film.pixel_index(1, 0)] = {NAN, 5.0f, -1.0f};
  const fs::path png = dir.path() / "a.png";
  write_color_image(png, film.color_view());
  const Image image = read_image(png);
  ASSERT_EQ(image.width, 3);
  ASSERT_EQ(image.height, 2);
  ASSERT_EQ(image.channels, 3);
  EXPECT_FLOAT_EQ(image.at(0, 0, 0), 1.0f);
  EXPECT_FLOAT_EQ(image.at(0, 0, 1), 0.0f);
  EXPECT_NEAR(image.at(2, 1, 1), 118.0f / 255.0f, 1e-6f);  // round(0.4614 * 255)
  EXPECT_FLOAT_EQ(image.at(1, 0, 0), 0.0f);  // non-finite is written as black
  EXPECT_FLOAT_EQ(image.at(1, 0, 1), 1.0f);
}

TEST(ImageIo, ExrRoundTripsNamedFloatChannelsExactly) {
  TempDir dir;
  Film film(4, 3);
  film.add_aov("depth");
  film.add_aov("normal");
  film.channel(film.find_channel("depth")).data[5] = 123.456f;
  film.channel(film.find_channel("normal.y")).data[7] = -0.25f;
  const fs::path exr = dir.path() / "a.exr";
  write_aov_exr(exr, film.channels_view());
  const Image image = read_image(exr);
  ASSERT_EQ(image.channels, 4);
  int depth = -1, ny = -1;
  for (int c = 0; c < image.channels; ++c) {
    if (image.channel_names[static_cast<std::size_t>(c)] == "depth") depth = c;
    if (image.channel_names[static_cast<std::size_t>(c)] == "normal.y") ny = c;
  }
  ASSERT_GE(depth, 0);
  ASSERT_GE(ny, 0);
  EXPECT_EQ(image.at(1, 1, depth), 123.456f);
  EXPECT_EQ(image.at(0, 0, depth), std::numeric_limits<float>::infinity());  // a miss
  EXPECT_EQ(image.at(3, 1, ny), -0.25f);
}

TEST(ImageIo, FailuresNameTheFileAndLeaveNothing) {
  TempDir dir;
  Film film(2, 2);
  const fs::path blocker = dir.path() / "file";
  std::ofstream(blocker) << "x";
  try {
    write_color_image(blocker / "x.png", film.color_view());
    FAIL() << "expected IoError";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("x.png"), std::string::npos) << e.what();
  }
  EXPECT_THROW(write_color_image(dir.path() / "x.unknownformat", film.color_view()), IoError);
  EXPECT_THROW(write_aov_exr(dir.path() / "x.exr", film.channels_view()), InvalidInput);  // no channels
  EXPECT_THROW(read_image(dir.path() / "missing.png"), IoError);
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++entries;
  EXPECT_EQ(entries, 1u);
}

}  // namespace
}  // namespace colonray
