#include "render/integrator.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <new>
#include <chrono>
#include <limits>
#include <span>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "src/core/errors.h"
#include "src/core/cancel.h"
#include "src/core/progress.h"

namespace colonray {

namespace {

constexpr int kBlock = 4;  // 4 x 4 pixels = one 16-ray packet
constexpr int kBlockRays = kBlock * kBlock;

// Raw pointers into the film's AOV channels (null where the film has none).
struct AovTargets {
  float* depth = nullptr;
  std::array<float*, 3> normal{};
  std::array<float*, 3> position{};
  float* ao = nullptr;  // written by the shader; 1 where it has no AO, 0 on a miss
  float* shadow = nullptr;  // the same for the lit fraction of the lights
  float* probe_depth = nullptr;  // written by behind-the-wall shaders; NaN otherwise

  explicit AovTargets(Film& film) {
    auto find = [&](const char* name) -> float* {
      const int index = film.find_channel(name);
      return index < 0 ? nullptr : film.channel(index).data.data();
    };
    depth = find("depth");
    normal = {find("normal.x"), find("normal.y"), find("normal.z")};
    position = {find("position.x"), find("position.y"), find("position.z")};
    ao = find("ao");
    shadow = find("shadow");
    probe_depth = find("probe_depth");
  }

  void write_miss(std::size_t pixel) const {
    if (depth) depth[pixel] = std::numeric_limits<float>::infinity();
    for (int a = 0; a < 3; ++a) {
      if (normal[a]) normal[a][pixel] = 0.0f;
      if (position[a]) position[a][pixel] = 0.0f;
    }
    if (ao) ao[pixel] = 0.0f;
    if (shadow) shadow[pixel] = 0.0f;
    if (probe_depth) probe_depth[pixel] = std::numeric_limits<float>::quiet_NaN();
  }

  void write_hit(std::size_t pixel, const SurfaceHit& hit) const {
    if (depth) depth[pixel] = static_cast<float>(hit.t);
    for (int a = 0; a < 3; ++a) {
      if (normal[a]) normal[a][pixel] = static_cast<float>(hit.normal[a]);
      if (position[a]) position[a][pixel] = static_cast<float>(hit.position[a]);
    }
  }
};

// One thread's scratch for one 4 x 4 block; lives on the worker's stack, reused for
// every block of a tile, so no pixel allocates. Every entry is written before it is
// read, so nothing is initialised per block (zeroing these arrays showed in perf).
struct BlockScratch {
  std::array<Ray, kBlockRays> rays;
  std::array<SurfaceHit, kBlockRays> hits;
  std::array<std::size_t, kBlockRays> pixels;
  std::array<glm::ivec2, kBlockRays> xy;  // kept: a division per pixel was measurable
  // The shading points of the block's hits (ShadingPoint holds references, so it is
  // constructed in place, never assigned), their pixels and colours.
  alignas(ShadingPoint) unsigned char point_storage[kBlockRays * sizeof(ShadingPoint)];
  std::array<const ShadingPoint*, kBlockRays> shaded;
  std::array<std::size_t, kBlockRays> shaded_pixel;
  std::array<glm::vec3, kBlockRays> shaded_color;
};

}  // namespace

void render_frame(const Camera& camera, const SurfaceTracer& tracer, const Shader& shader,
                  const ShadingServices& services, Film& film, const RenderSettings& settings,
                  Progress* progress, RenderStats* stats) {
  const int width = camera.width();
  const int height = camera.height();
  if (film.width() != width || film.height() != height) {
    throw InvalidInput(concat("render: film is ", film.width(), " x ", film.height(),
                              " pixels but the camera is ", width, " x ", height,
                              "; expected the same size"));
  }
  const int tile = settings.tile_size;
  if (tile <= 0 || tile % kBlock != 0) {
    throw InvalidInput(concat("render: tile size ", tile, " is not a positive multiple of ",
                              kBlock));
  }
  const std::vector<std::uint8_t>* mask = settings.pixel_mask;
  if (mask && mask->size() != film.pixel_count()) {
    throw InvalidInput(concat("render: the pixel mask has ", mask->size(), " entries for ", film.pixel_count(),
                              " pixels"));
  }
  const int tiles_x = (width + tile - 1) / tile;
  const int tiles_y = (height + tile - 1) / tile;
  const AovTargets aov(film);
  std::vector<glm::vec3>& color = film.color();
  const glm::vec3 background = shader.background();
  using Clock = std::chrono::steady_clock;
  std::atomic<long long> trace_ns{0}, shade_ns{0};
  std::atomic<std::size_t> ray_count{0}, hit_count{0};

  // On the final camera type the compiler inlines the per-pixel ray and view-plane-normal
  // calls, which through Camera are two virtual calls a pixel.
  auto render_tile = [&](const auto& cam, int tile_index) {
    if (settings.cancel) settings.cancel->throw_if_requested("render");
    const int x0 = (tile_index % tiles_x) * tile;
    const int y0 = (tile_index / tiles_x) * tile;
    const int x1 = std::min(x0 + tile, width);
    const int y1 = std::min(y0 + tile, height);
    BlockScratch scratch;
    long long tile_trace_ns = 0, tile_shade_ns = 0;
    std::size_t tile_rays = 0, tile_hits = 0;
    for (int by = y0; by < y1; by += kBlock) {
      for (int bx = x0; bx < x1; bx += kBlock) {
        // 1. Rays of the block's pixels inside the image, row by row.
        std::size_t n = 0;
        for (int y = by; y < std::min(by + kBlock, y1); ++y) {
          for (int x = bx; x < std::min(bx + kBlock, x1); ++x) {
            const std::size_t pixel = film.pixel_index(x, y);
            Ray& ray = scratch.rays[n];
            if ((!mask || (*mask)[pixel] != 0) && cam.generate_ray(x + 0.5, y + 0.5, ray)) {
              scratch.xy[n] = glm::ivec2(x, y);
              scratch.pixels[n++] = pixel;
            } else {
              color[pixel] = background;
              aov.write_miss(pixel);
            }
          }
        }
        if (n == 0) continue;
        // 2. One batch for the block.
        const Clock::time_point t0 = stats ? Clock::now() : Clock::time_point{};
        tracer.intersect(std::span<const Ray>(scratch.rays.data(), n),
                         std::span<SurfaceHit>(scratch.hits.data(), n));
        const Clock::time_point t1 = stats ? Clock::now() : Clock::time_point{};
        tile_rays += n;
        // 3. Shade the block's hits together (shadow rays as one batch) and write. Each
        // shading point is built in place: a temporary copied into a slot stalls on
        // store forwarding, which showed in perf.
        std::size_t m = 0;
        for (std::size_t k = 0; k < n; ++k) {
          const std::size_t pixel = scratch.pixels[k];
          const SurfaceHit& hit = scratch.hits[k];
          if (!hit.hit) {
            color[pixel] = background;
            aov.write_miss(pixel);
            continue;
          }
          const Ray& ray = scratch.rays[k];
          float* ao_out = nullptr;
          if (aov.ao) {
            aov.ao[pixel] = 1.0f;
            ao_out = aov.ao + pixel;
          }
          float* shadow_out = nullptr;
          if (aov.shadow) {
            aov.shadow[pixel] = 1.0f;
            shadow_out = aov.shadow + pixel;
          }
          float* probe_depth_out = nullptr;
          if (aov.probe_depth) {
            aov.probe_depth[pixel] = std::numeric_limits<float>::quiet_NaN();
            probe_depth_out = aov.probe_depth + pixel;
          }
          scratch.shaded[m] = ::new (static_cast<void*>(scratch.point_storage + m * sizeof(ShadingPoint)))
              ShadingPoint{ray, hit, cam.view_plane_normal(ray), scratch.xy[k].x, scratch.xy[k].y,
                           ao_out, shadow_out, probe_depth_out};
          scratch.shaded_pixel[m++] = pixel;
          aov.write_hit(pixel, hit);
          ++tile_hits;
        }
        shader.shade_block(std::span<const ShadingPoint* const>(scratch.shaded.data(), m), services,
                           std::span<glm::vec3>(scratch.shaded_color.data(), m));
        for (std::size_t i = 0; i < m; ++i) color[scratch.shaded_pixel[i]] = scratch.shaded_color[i];
        if (stats) {
          tile_trace_ns += std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count();
          tile_shade_ns += std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t1).count();
        }
      }
    }
    if (stats) {
      trace_ns += tile_trace_ns;
      shade_ns += tile_shade_ns;
      ray_count += tile_rays;
      hit_count += tile_hits;
    }
    if (progress) {
      progress->advance(static_cast<std::size_t>(x1 - x0) * static_cast<std::size_t>(y1 - y0));
    }
  };

  auto render_tiles = [&](const auto& cam) {
    tbb::parallel_for(tbb::blocked_range<int>(0, tiles_x * tiles_y), [&](const tbb::blocked_range<int>& range) {
      for (int t = range.begin(); t != range.end(); ++t) render_tile(cam, t);
    });
  };
  if (const auto* pinhole = dynamic_cast<const PinholeCamera*>(&camera)) {
    render_tiles(*pinhole);
  } else {
    render_tiles(camera);
  }
  if (stats) {
    stats->trace_seconds = static_cast<double>(trace_ns.load()) * 1e-9;
    stats->shade_seconds = static_cast<double>(shade_ns.load()) * 1e-9;
    stats->rays = ray_count.load();
    stats->hits = hit_count.load();
  }
}

}  // namespace colonray
