#include "render/image_metrics.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

Film gradient_film(int w, int h, float offset) {
  Film f(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float v = 0.05f + 0.8f * static_cast<float>((x * 7 + y * 3) % 17) / 17.0f;
      f.color()[f.pixel_index(x, y)] = glm::vec3(v + offset);
    }
  return f;
}

TEST(ImageMetrics, IdenticalImages) {
  const Film a = gradient_film(40, 30, 0.0f);
  const ImageErrorMetrics m = compare_images(a, a);
  EXPECT_EQ(m.rmse, 0.0);
  EXPECT_TRUE(std::isinf(m.psnr_db));
  EXPECT_NEAR(m.ssim, 1.0, 1e-12);
}

TEST(ImageMetrics, RmseAndPsnrOfAConstantDisplayOffset) {
  Film a(8, 8), b(8, 8);
  for (auto& c : a.color()) c = glm::vec3(0.0f);
  for (auto& c : b.color()) c = glm::vec3(1.0f);  // display values 0 and 1
  const ImageErrorMetrics m = compare_images(a, b);
  EXPECT_NEAR(m.rmse, 1.0, 1e-6);  // the float sRGB curve gives 1 - 6e-8 at 1.0
  EXPECT_NEAR(m.psnr_db, 0.0, 1e-5);
  EXPECT_LT(m.ssim, 0.01);
}

// SSIM against scikit-image's structural_similarity (Debian's python3-skimage) on a fixed
// pair: a structured image and a blurred, darkened, partly overwritten copy. Inequalities
// alone passed with a wrong window, wrong constants or a border treated differently.
TEST(ImageMetrics, SsimEqualsScikitImageOnAFixedPair) {
  const int w = 48, h = 37;
  Film a(w, h), b(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float u = 0.5f + 0.4f * std::sin(0.37f * static_cast<float>(x)) * std::cos(0.23f * static_cast<float>(y));
      a.color()[a.pixel_index(x, y)] = glm::vec3(u, 0.8f * u, 0.3f + 0.5f * u);
      const float v = (x > 30 && y < 12) ? 0.9f : 0.85f * u + 0.05f * static_cast<float>((x + 2 * y) % 5) / 5.0f;
      b.color()[b.pixel_index(x, y)] = glm::vec3(v, 0.75f * v, 0.35f + 0.45f * v);
    }
  const double ours = compare_images(a, b).ssim;

  // The luma both sides see: Rec. 709 of the sRGB display values, as image_metrics.h says.
  TempDir dir;
  const auto write_luma = [&](const Film& f, const std::string& name) {
    std::vector<double> y(f.pixel_count());
    for (std::size_t p = 0; p < y.size(); ++p) {
      const glm::vec3& c = f.color()[p];
      y[p] = 0.2126 * linear_to_srgb(c.r) + 0.7152 * linear_to_srgb(c.g) + 0.0722 * linear_to_srgb(c.b);
    }
    std::ofstream(dir.path() / name, std::ios::binary)
        .write(reinterpret_cast<const char*>(y.data()), static_cast<std::streamsize>(y.size() * sizeof(double)));
  };
  write_luma(a, "a.f64");
  write_luma(b, "b.f64");
  const std::string script =
      "import numpy as np, sys\n"
      "from skimage.metrics import structural_similarity\n"
      "a = np.fromfile(sys.argv[1], dtype='<f8').reshape(" + std::to_string(h) + ", " + std::to_string(w) + ")\n"
      "b = np.fromfile(sys.argv[2], dtype='<f8').reshape(a.shape)\n"
      "print(repr(structural_similarity(a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,"
      " data_range=1.0)))\n";
  std::ofstream(dir.path() / "ssim.py") << script;
  const std::string command = "/usr/bin/python3 '" + (dir.path() / "ssim.py").string() + "' '" +
                              (dir.path() / "a.f64").string() + "' '" + (dir.path() / "b.f64").string() + "' 2>&1";
  FILE* pipe = ::popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string out;
  char buffer[256];
  while (std::fgets(buffer, sizeof buffer, pipe)) out += buffer;
  ASSERT_EQ(::pclose(pipe), 0) << command << ":\n" << out << "(python3-skimage is a declared dependency, see "
                               << "scripts/lib/common.sh)";
  const double reference = std::stod(out);
  EXPECT_GT(reference, 0.3);
  EXPECT_LT(reference, 0.95) << "the pair must be neither identical nor unrelated";
  EXPECT_NEAR(ours, reference, 1e-9) << "scikit-image " << out;
}

TEST(ImageMetrics, SsimDropsWithStructureNotWithBrightnessAlone) {
  const Film a = gradient_film(64, 64, 0.0f);
  Film noisy = a;
  for (std::size_t p = 0; p < noisy.pixel_count(); p += 3) noisy.color()[p] = glm::vec3(0.0f);
  const double structural = compare_images(a, noisy).ssim;
  const double bright = compare_images(a, gradient_film(64, 64, 0.02f)).ssim;
  EXPECT_LT(structural, 0.8);
  EXPECT_GT(bright, 0.95);
}

TEST(ImageMetrics, SizeMismatchIsRefused) {
  EXPECT_THROW(compare_images(Film(4, 4), Film(4, 5)), InvalidInput);
}

TEST(ImageMetrics, ErrorStats) {
  std::vector<double> e;
  for (int i = 1; i <= 100; ++i) e.push_back(i);
  const ErrorStats s = error_stats(e);
  EXPECT_EQ(s.count, 100u);
  EXPECT_DOUBLE_EQ(s.max, 100.0);
  EXPECT_DOUBLE_EQ(s.p99, 99.0);
  EXPECT_DOUBLE_EQ(s.mean, 50.5);
  EXPECT_NEAR(s.rms, std::sqrt(338350.0 / 100.0), 1e-9);
  EXPECT_EQ(error_stats({}).count, 0u);
}

TEST(ImageMetrics, GeometryCountsMismatchesDepthAndNormalErrors) {
  Film a(2, 2), b(2, 2);
  for (Film* f : {&a, &b}) {
    f->add_aov("depth");
    f->add_aov("normal");
  }
  const float inf = std::numeric_limits<float>::infinity();
  auto set = [](Film& f, int p, float depth, glm::vec3 n) {
    f.channel(f.find_channel("depth")).data[static_cast<std::size_t>(p)] = depth;
    for (int c = 0; c < 3; ++c) f.channel(f.find_channel("normal.x") + c).data[static_cast<std::size_t>(p)] = n[c];
  };
  set(a, 0, 10.0f, {0, 0, 1});
  set(b, 0, 10.5f, {0, 0, 1});
  set(a, 1, 20.0f, {0, 0, 1});
  set(b, 1, 20.0f, {1, 0, 1});  // 45 degrees apart
  set(a, 2, 5.0f, {0, 0, 1});
  set(b, 2, inf, {0, 0, 0});     // only a hits
  set(a, 3, inf, {0, 0, 0});
  set(b, 3, inf, {0, 0, 0});     // neither
  const GeometryErrorMetrics m = compare_geometry(a, b, 0.5);
  EXPECT_EQ(m.pixels, 4u);
  EXPECT_EQ(m.both_hit, 2u);
  EXPECT_EQ(m.only_a, 1u);
  EXPECT_EQ(m.only_b, 0u);
  EXPECT_DOUBLE_EQ(m.mismatch_fraction, 0.25);
  EXPECT_DOUBLE_EQ(m.depth_mm.max, 0.5);
  EXPECT_DOUBLE_EQ(m.depth_vox.max, 1.0);
  EXPECT_NEAR(m.normal_deg.max, 45.0, 1e-4);
  const std::vector<float> diff = depth_difference(a, b);
  EXPECT_FLOAT_EQ(diff[0], 0.5f);
  EXPECT_TRUE(std::isinf(diff[2]));
  EXPECT_EQ(diff[3], 0.0f);
  EXPECT_THROW(compare_geometry(Film(2, 2), Film(2, 2), 1.0), InvalidInput);
}

}  // namespace
}  // namespace colonray
