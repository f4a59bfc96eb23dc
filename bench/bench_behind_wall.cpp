// Transparency step-size sweep (thesis §5.3.2; DESIGN.md "What compare reports"): image
// error against run time on the default phantom, reference a fine step.
//
// Renders scenes/transparency.toml's camera (512 x 512, mesh path, default transfer
// function) with the behind-the-wall march at each step, without falloff (max depth
// 20 mm) and with the thesis's falloff of 5 voxels (3.5 mm), plus the transparency
// colour mapping with the 5 × 5 Gaussian wall-parallel filter. One StageCache: the phantom,
// mesh and BVH are built once; only the frame is timed (wall clock of render_frame, trace
// + shade, both threads). The error of each frame is the image RMSE / PSNR / SSIM
// (render/image_metrics.h) against the same series at the reference step 0.02 mm.
//
// Run: build/bench/bench_behind_wall [SCENES_DIR]   (default: the source tree's scenes/)
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "render/image_metrics.h"
#include "src/core/progress.h"
#include "src/phantom/phantom_cache.h"
#include "src/pipeline/pipeline.h"
#include "src/scene/scene.h"

namespace colonray {
namespace {

struct Series {
  const char* name;
  std::vector<std::string> sets;
};

int run(const std::filesystem::path& scenes) {
  const std::filesystem::path scene_file = scenes / "transparency.toml";
  const std::vector<double> steps = {0.05, 0.1, 0.2, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0};
  const double reference_step = 0.02;
  const std::vector<Series> series = {
      {"transparency, no falloff (max depth 20 mm)", {}},
      {"transparency, falloff 5 voxels (3.5 mm)", {"transparency.falloff_vox=5.0"}},
      {"colour mapping, falloff 5 vox, gaussian5", {"shading.model=\"transparency_color\"", "transparency.falloff_vox=5.0",
                                                    "transparency.filter=\"gaussian5\""}},
  };
  StageCache cache;
  Timings timings;
  const auto render = [&](const std::vector<std::string>& sets, double step, double& seconds, RenderStats& stats) {
    std::vector<std::string> all = sets;
    all.push_back("transparency.step=" + std::to_string(step));
    Pipeline pipeline(load_scene(scene_file, all), cache, timings, default_phantom_cache_dir());
    pipeline.set_progress_lines(false);
    (void)pipeline.tracer(RenderPath::kMesh);  // build outside the timed frame
    const auto t0 = std::chrono::steady_clock::now();
    Film film = pipeline.render(RenderPath::kMesh, &stats);
    seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return film;
  };
  for (const Series& s : series) {
    double ref_seconds = 0.0;
    RenderStats ref_stats;
    const Film reference = render(s.sets, reference_step, ref_seconds, ref_stats);
    std::printf("\n%s; reference step %.2f mm: %.2f s\n", s.name, reference_step, ref_seconds);
    std::printf("%9s %9s %10s %10s %9s %8s\n", "step_mm", "frame_s", "shade_cpu_s", "rmse", "psnr_db", "ssim");
    for (double step : steps) {
      double seconds = 0.0;
      RenderStats stats;
      const Film film = render(s.sets, step, seconds, stats);
      const ImageErrorMetrics e = compare_images(film, reference);
      std::printf("%9.2f %9.3f %10.3f %10.5f %9.2f %8.4f\n", step, seconds, stats.shade_seconds, e.rmse, e.psnr_db,
                  e.ssim);
      std::fflush(stdout);
    }
  }
  return 0;
}

}  // namespace
}  // namespace colonray

int main(int argc, char** argv) {
  const std::filesystem::path scenes = argc > 1 ? argv[1] : COLONRAY_SOURCE_DIR "/scenes";
  return colonray::run(scenes);
}
