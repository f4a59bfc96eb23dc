// Area distortion of the flattened colon wall (thesis §3.3.2) on the default phantom:
// the 3D wall area each pixel covers (render/flattened_wall_camera.h,
// wall_area_per_pixel, mesh path), for straight and bent rays, without and with the 2D
// area scaling, from scenes/flattened_wall.toml. A camera that keeps areas comparable
// has the same area everywhere: spread = p90/p10 = 1, mean |log2(area/median)| = 0.
// Also the wall and process CPU time of building the camera (the scaled variants march
// every grid node once) and of tracing its rays. Run:
//   bench_flattened [SCENE]

#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "bench/process_cpu.h"
#include "render/flattened_wall_camera.h"
#include "src/core/errors.h"
#include "src/phantom/phantom_cache.h"
#include "src/pipeline/pipeline.h"

namespace colonray {
namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace
}  // namespace colonray

int main(int argc, char** argv) {
  using namespace colonray;
  const std::string scene = argc > 1 ? argv[1] : COLONRAY_SOURCE_DIR "/scenes/flattened_wall.toml";
  StageCache cache;
  Timings timings;
  std::printf("| rays | area scaling | image | pixels measured | area/pixel p10 / median / p90 (mm²) | spread p90/p10 "
              "| mean abs log2(area/median) | within x1.5 of median | folded (seen backwards) | camera + trace wall (CPU) |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
  for (const char* rays : {"straight", "bent"}) {
    for (const char* scaling : {"false", "true"}) {
      Pipeline pipeline(load_scene(scene, {concat("camera.rays=\"", rays, "\""), concat("camera.area_scaling=", scaling)}),
                        cache, timings, default_phantom_cache_dir());
      pipeline.set_progress_lines(false);
      const std::shared_ptr<const SurfaceTracer> tracer = pipeline.tracer(RenderPath::kMesh);
      const double cpu0 = process_cpu_seconds(), t0 = now_s();
      const std::unique_ptr<Camera> camera = pipeline.make_camera();
      const WallAreaStats s = wall_area_per_pixel(*camera, *tracer);
      const double wall = now_s() - t0, cpu = process_cpu_seconds() - cpu0;
      std::printf("| %s | %s | %d x %d | %zu | %.3f / %.3f / %.3f | %.2f | %.3f | %.1f %% | %.2f %% | %.1f s (%.1f s) |\n",
                  rays, scaling, camera->width(), camera->height(), s.pixels, s.p10_mm2, s.median_mm2, s.p90_mm2,
                  s.spread, s.mean_abs_log2, 100.0 * s.within_factor_1_5, 100.0 * s.folded, wall, cpu);
      std::fflush(stdout);
    }
  }
  return 0;
}
