#include "render/integrator.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include "render/camera.h"
#include "render/film.h"
#include "render/mesh_tracer.h"
#include "render/phong_shader.h"
#include "src/core/errors.h"
#include "src/core/progress.h"
#include "tests/mesh_fixtures.h"

namespace colonray {
namespace {

using testing::Lumen;

Film film_with_aovs(int width, int height) {
  Film film(width, height);
  film.add_aov("depth");
  film.add_aov("normal");
  film.add_aov("position");
  return film;
}

struct Aovs {
  const float* depth;
  const float* normal[3];
  const float* position[3];
  explicit Aovs(const Film& f)
      : depth(f.channel(f.find_channel("depth")).data.data()),
        normal{f.channel(f.find_channel("normal.x")).data.data(),
               f.channel(f.find_channel("normal.y")).data.data(),
               f.channel(f.find_channel("normal.z")).data.data()},
        position{f.channel(f.find_channel("position.x")).data.data(),
                 f.channel(f.find_channel("position.y")).data.data(),
                 f.channel(f.find_channel("position.z")).data.data()} {}
  glm::dvec3 n(std::size_t i) const { return {normal[0][i], normal[1][i], normal[2][i]}; }
  glm::dvec3 p(std::size_t i) const { return {position[0][i], position[1][i], position[2][i]}; }
};

// Sees nothing in the left half of the image (as the unused squares of an unfolded cube).
class HalfBlindCamera final : public Camera {
 public:
  explicit HalfBlindCamera(const PinholeCameraParams& p) : inner_(p) {}
  int width() const override { return inner_.width(); }
  int height() const override { return inner_.height(); }
  bool generate_ray(double x, double y, Ray& ray) const override {
    if (x < inner_.width() / 2.0) return false;
    return inner_.generate_ray(x, y, ray);
  }
  glm::dvec3 view_plane_normal(const Ray& ray) const override { return inner_.view_plane_normal(ray); }

 private:
  PinholeCamera inner_;
};

class SphereScene : public ::testing::Test {
 protected:
  void SetUp() override {
    mesh_ = testing::make_icosphere(centre_, radius_, 5, Lumen::kInside);
    deviation_ = testing::icosphere_max_deviation(mesh_, centre_, radius_);
    tracer_ = std::make_unique<MeshTracer>(mesh_);
    services_.tracer = tracer_.get();
    ViewForumParams vf;
    vf.background = {0.1f, 0.2f, 0.3f};
    shader_ = make_viewforum_shader(vf);
  }
  PinholeCameraParams camera_params(const glm::dvec3& position, const glm::dvec3& look_at, int w,
                                    int h) const {
    PinholeCameraParams p;
    p.position = position;
    p.look_at = look_at;
    p.up = {0.0, -1.0, 0.0};
    p.fov_degrees = 75.0;
    p.width = w;
    p.height = h;
    return p;
  }
  const glm::dvec3 centre_{-40.0, 25.0, 180.0};
  const double radius_ = 20.0;
  SurfaceMesh mesh_;
  double deviation_ = 0.0;
  std::unique_ptr<MeshTracer> tracer_;
  std::unique_ptr<PhongShader> shader_;
  ShadingServices services_;
};

TEST_F(SphereScene, AovsHoldDepthNormalAndPositionOfEveryPixel) {
  const glm::dvec3 eye = centre_ + glm::dvec3(2.0, -3.0, -4.0);
  const PinholeCamera camera(camera_params(eye, eye + glm::dvec3(0.2, 0.1, 1.0), 48, 40));
  Film film = film_with_aovs(48, 40);
  render_frame(camera, *tracer_, *shader_, services_, film, RenderSettings{});
  const Aovs aov(film);
  for (int y = 0; y < 40; ++y) {
    for (int x = 0; x < 48; ++x) {
      const std::size_t i = film.pixel_index(x, y);
      Ray ray;
      camera.generate_ray(x + 0.5, y + 0.5, ray);
      const glm::dvec3 oc = ray.origin - centre_;
      const double b = glm::dot(oc, ray.direction);
      const double t_sphere = -b + std::sqrt(b * b - (glm::dot(oc, oc) - radius_ * radius_));
      ASSERT_TRUE(std::isfinite(aov.depth[i])) << "pixel " << x << ", " << y;
      EXPECT_LE(aov.depth[i], t_sphere + 1e-4) << "pixel " << x << ", " << y;
      EXPECT_GE(aov.depth[i], t_sphere - 1.2 * deviation_ - 1e-4) << "pixel " << x << ", " << y;
      EXPECT_LT(glm::length(aov.p(i) - (ray.origin + double(aov.depth[i]) * ray.direction)), 1e-3)
          << "pixel " << x << ", " << y;
      const glm::dvec3 inward = glm::normalize(centre_ - aov.p(i));
      EXPECT_GT(glm::dot(aov.n(i), inward), 0.9999) << "pixel " << x << ", " << y;
      // Lit: more than the ambient term.
      EXPECT_GT(film.color()[i].r, 0.3f) << "pixel " << x << ", " << y;
    }
  }
}

TEST_F(SphereScene, AMaskedFrameRendersItsPixelsAsTheFullFrameAndMissesTheRest) {
  // A checkerboard of 3 x 2 pixel cells, so blocks are partly masked.
  const int w = 37, h = 23;
  const glm::dvec3 eye = centre_ + glm::dvec3(-5.0, 4.0, 1.0);
  const PinholeCamera camera(camera_params(eye, centre_ + glm::dvec3(0.0, 0.0, 15.0), w, h));
  Film full = film_with_aovs(w, h), masked = film_with_aovs(w, h);
  render_frame(camera, *tracer_, *shader_, services_, full, RenderSettings{});
  std::vector<std::uint8_t> mask(full.pixel_count());
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) mask[full.pixel_index(x, y)] = static_cast<std::uint8_t>((x / 3 + y / 2) % 2);
  RenderSettings settings;
  settings.pixel_mask = &mask;
  render_frame(camera, *tracer_, *shader_, services_, masked, settings);
  const Aovs a(full), b(masked);
  for (std::size_t i = 0; i < mask.size(); ++i) {
    if (mask[i]) {
      EXPECT_EQ(masked.color()[i], full.color()[i]) << "pixel " << i;
      EXPECT_EQ(b.depth[i], a.depth[i]) << "pixel " << i;
    } else {
      EXPECT_EQ(masked.color()[i], shader_->background()) << "pixel " << i;
      EXPECT_TRUE(std::isinf(b.depth[i])) << "pixel " << i << " is a miss";
    }
  }
  std::vector<std::uint8_t> wrong(5, 1);
  settings.pixel_mask = &wrong;
  EXPECT_THROW(render_frame(camera, *tracer_, *shader_, services_, masked, settings), InvalidInput);
}

TEST_F(SphereScene, EveryPixelEqualsItsOwnRayTracedAlone) {
  // An odd size and a small tile: partial blocks and tiles at the right and bottom.
  const int w = 37, h = 23;
  const glm::dvec3 eye = centre_ + glm::dvec3(-5.0, 4.0, 1.0);
  const PinholeCamera camera(camera_params(eye, centre_ + glm::dvec3(0.0, 0.0, 15.0), w, h));
  Film film = film_with_aovs(w, h);
  RenderSettings settings;
  settings.tile_size = 8;
  render_frame(camera, *tracer_, *shader_, services_, film, settings);
  const Aovs aov(film);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      Ray ray;
      camera.generate_ray(x + 0.5, y + 0.5, ray);
      std::vector<SurfaceHit> hit(1);
      tracer_->intersect({&ray, 1}, hit);
      ASSERT_TRUE(hit[0].hit);
      const glm::vec3 expected =
          shader_->shade(ShadingPoint{ray, hit[0], camera.view_plane_normal(ray), x, y}, services_);
      const std::size_t i = film.pixel_index(x, y);
      EXPECT_NEAR(film.color()[i].r, expected.r, 1e-6) << "pixel " << x << ", " << y;
      EXPECT_NEAR(film.color()[i].g, expected.g, 1e-6) << "pixel " << x << ", " << y;
      EXPECT_NEAR(film.color()[i].b, expected.b, 1e-6) << "pixel " << x << ", " << y;
      EXPECT_NEAR(aov.depth[i], hit[0].t, 1e-5) << "pixel " << x << ", " << y;
    }
  }
}

TEST_F(SphereScene, SeenFromOutsideNormalsAreStoredIntoTheLumenButShadedTwoSided) {
  const glm::dvec3 eye = centre_ + glm::dvec3(0.0, 0.0, -80.0);
  const PinholeCamera camera(camera_params(eye, centre_, 64, 64));
  Film film = film_with_aovs(64, 64);
  render_frame(camera, *tracer_, *shader_, services_, film, RenderSettings{});
  const Aovs aov(film);
  int hits = 0, misses = 0;
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) {
      const std::size_t i = film.pixel_index(x, y);
      Ray ray;
      camera.generate_ray(x + 0.5, y + 0.5, ray);
      if (std::isinf(aov.depth[i])) {
        ++misses;
        EXPECT_EQ(film.color()[i], glm::vec3(0.1f, 0.2f, 0.3f)) << "pixel " << x << ", " << y;
        EXPECT_EQ(aov.n(i), glm::dvec3(0.0));
        EXPECT_EQ(aov.p(i), glm::dvec3(0.0));
        continue;
      }
      ++hits;
      // The stored normal points into the lumen (the sphere's inside), away from us...
      EXPECT_GT(glm::dot(aov.n(i), ray.direction), 0.0) << "pixel " << x << ", " << y;
      // ...while the shader flipped it to face us: lit beyond the ambient term where
      // the wall faces the light (the centre of the disc).
      if (std::abs(x - 31.5) < 6 && std::abs(y - 31.5) < 6) {
        EXPECT_GT(film.color()[i].r, 0.5f) << "pixel " << x << ", " << y;
      }
    }
  }
  // The sphere fills a disc of half-angle asin(20/80) = 14.5° of the 75° fov: a radius
  // of 32 · tan(14.5°) / tan(37.5°) = 10.8 pixels, about 366 pixels.
  EXPECT_NEAR(hits, 366, 25);
  EXPECT_EQ(hits + misses, 64 * 64);
}

TEST_F(SphereScene, MissesAndBlindPixelsGetTheBackgroundAndInfiniteDepth) {
  const glm::dvec3 eye = centre_ + glm::dvec3(0.0, 0.0, -80.0);
  // Looking away from the sphere: every ray misses.
  {
    const PinholeCamera camera(camera_params(eye, eye - glm::dvec3(0.0, 0.0, 1.0), 20, 12));
    Film film = film_with_aovs(20, 12);
    render_frame(camera, *tracer_, *shader_, services_, film, RenderSettings{});
    const Aovs aov(film);
    for (std::size_t i = 0; i < film.pixel_count(); ++i) {
      EXPECT_EQ(film.color()[i], glm::vec3(0.1f, 0.2f, 0.3f)) << "pixel " << i;
      EXPECT_TRUE(std::isinf(aov.depth[i]) && aov.depth[i] > 0) << "pixel " << i;
    }
  }
  // A camera without rays on the left: those pixels are overwritten with the background
  // and empty AOVs; the right half sees the sphere as usual.
  {
    const HalfBlindCamera camera(camera_params(eye, centre_, 24, 16));
    Film film = film_with_aovs(24, 16);
    for (auto& c : film.color()) c = glm::vec3(7.0f);
    for (int k = 0; k < static_cast<int>(film.channels().size()); ++k) {
      for (float& v : film.channel(k).data) v = 7.0f;
    }
    render_frame(camera, *tracer_, *shader_, services_, film, RenderSettings{});
    const Aovs aov(film);
    for (int y = 0; y < 16; ++y) {
      for (int x = 0; x < 12; ++x) {
        const std::size_t i = film.pixel_index(x, y);
        EXPECT_EQ(film.color()[i], glm::vec3(0.1f, 0.2f, 0.3f)) << "pixel " << x << ", " << y;
        EXPECT_TRUE(std::isinf(aov.depth[i])) << "pixel " << x << ", " << y;
        EXPECT_EQ(aov.n(i), glm::dvec3(0.0)) << "pixel " << x << ", " << y;
        EXPECT_EQ(aov.p(i), glm::dvec3(0.0)) << "pixel " << x << ", " << y;
      }
    }
    const std::size_t centre_right = film.pixel_index(12, 8);
    Ray ray;
    camera.generate_ray(12.5, 8.5, ray);
    const glm::dvec3 oc = ray.origin - centre_;
    const double b = glm::dot(oc, ray.direction);
    const double t_entry = -b - std::sqrt(b * b - (glm::dot(oc, oc) - radius_ * radius_));
    EXPECT_NEAR(aov.depth[centre_right], t_entry, 1.2 * deviation_ + 1e-4);
  }
}

TEST_F(SphereScene, RejectsAMismatchedFilmAndABadTileSize) {
  const PinholeCamera camera(camera_params(centre_, centre_ + glm::dvec3(0, 0, 1), 16, 16));
  Film small(8, 16);
  EXPECT_THROW(render_frame(camera, *tracer_, *shader_, services_, small, RenderSettings{}),
               InvalidInput);
  Film film(16, 16);
  for (int tile : {0, -4, 6}) {
    RenderSettings s;
    s.tile_size = tile;
    EXPECT_THROW(render_frame(camera, *tracer_, *shader_, services_, film, s), InvalidInput)
        << "tile " << tile;
  }
}

bool same_film(const Film& a, const Film& b) {
  if (a.color().size() != b.color().size() || a.channels().size() != b.channels().size()) return false;
  if (std::memcmp(a.color().data(), b.color().data(), a.color().size() * sizeof(glm::vec3)) != 0) {
    return false;
  }
  for (std::size_t c = 0; c < a.channels().size(); ++c) {
    const auto& x = a.channels()[c].data;
    const auto& y = b.channels()[c].data;
    if (x.size() != y.size() || std::memcmp(x.data(), y.data(), x.size() * sizeof(float)) != 0) {
      return false;
    }
  }
  return true;
}

TEST(Integrator, ImagesAreIdenticalForOneAndTwoThreadsAndAnyTileSize) {
  // Inside a closed tube looking down its axis, a little off-centre and tilted.
  const glm::dvec3 c(60.0, -30.0, 400.0);
  const SurfaceMesh mesh = testing::make_closed_tube(c, 15.0, 200.0, 96, 64);
  const MeshTracer tracer(mesh);
  const std::unique_ptr<PhongShader> shader = make_viewforum_shader();
  ShadingServices services;
  services.tracer = &tracer;
  services.seed = 99;
  PinholeCameraParams p;
  p.position = c + glm::dvec3(3.0, -2.0, -90.0);
  p.look_at = c + glm::dvec3(-4.0, 1.0, 0.0);
  p.fov_degrees = 80.0;
  p.width = 150;  // not a multiple of the tile or the block
  p.height = 101;
  const PinholeCamera camera(p);

  auto render = [&](int threads, int tile) {
    Film film = film_with_aovs(p.width, p.height);
    RenderSettings settings;
    settings.tile_size = tile;
    Progress progress("test render", film.pixel_count(), /*enabled=*/false);
    tbb::task_arena arena(threads);
    arena.execute([&] { render_frame(camera, tracer, *shader, services, film, settings, &progress); });
    return film;
  };
  const Film one = render(1, 16);
  const Film two = render(2, 16);
  const Film big_tiles = render(2, 32);
  EXPECT_TRUE(same_film(one, two));
  EXPECT_TRUE(same_film(one, big_tiles));
  // And it is a real picture: every ray hits the closed tube, depths vary.
  const Aovs aov(one);
  float lo = std::numeric_limits<float>::infinity(), hi = 0.0f;
  for (std::size_t i = 0; i < one.pixel_count(); ++i) {
    ASSERT_TRUE(std::isfinite(aov.depth[i])) << "pixel " << i;
    lo = std::min(lo, aov.depth[i]);
    hi = std::max(hi, aov.depth[i]);
  }
  EXPECT_LT(lo, 30.0f);
  EXPECT_GT(hi, 150.0f);
}

}  // namespace
}  // namespace colonray
