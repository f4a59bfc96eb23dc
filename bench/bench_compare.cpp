// The compare figures, side by side in one run: the default phantom from the default
// scene camera at 1024 x 1024 (ViewForum shading), implicit `exact` rays/s, mesh-path
// rays/s, the speed-up, and the mesh path's depth and normal error against the exact
// render; the same at surface.step 2 and decimation 0.25 for the cost/accuracy
// trade-off.
//
// Each frame is rendered `--repeat` times (default 5) through the pipeline's own
// render (camera, tile integrator, shading, AOVs: exactly what `colonray render` and
// `colonray compare` run) and the median wall time is reported, with the process CPU
// time a frame (process_cpu_seconds; steadier than wall time on a shared machine); stages are built
// once and timed by the pipeline. Run:
//   bench_compare [--size N] [--repeat R] [--threads T] [--no-variants | --mesh-only]
// (--no-variants: only step 1, no step-2 and decimated meshes; decimating the
// 2 M-face mesh takes about 35 s; --mesh-only: only the mesh frames, for a profiler).
// A plain program rather than Google Benchmark: one frame is ~0.1–2 s, the build
// stages are what they are once, and the figures need the two films for the errors.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

#include "bench/process_cpu.h"
#include "render/image_metrics.h"
#include "src/core/errors.h"
#include "src/core/parallel.h"
#include "src/core/progress.h"
#include "src/phantom/phantom_cache.h"
#include "src/pipeline/pipeline.h"

namespace colonray {
namespace {

struct Frame {
  Film film{1, 1};
  double median_s = 0.0;
  double min_s = 0.0;
  double cpu_s = 0.0;  // process CPU seconds a frame (mean)
  RenderStats stats;
};

Frame render_repeated(Pipeline& pipeline, RenderPath path, int repeat) {
  (void)pipeline.tracer(path);  // build the stages first, outside the timed frames
  Frame f;
  std::vector<double> times;
  const double cpu0 = process_cpu_seconds();
  for (int i = 0; i < repeat; ++i) {
    Stopwatch w;
    RenderStats stats;
    Film film = pipeline.render(path, &stats);
    times.push_back(w.seconds());
    f.film = std::move(film);
    f.stats = stats;
  }
  f.cpu_s = (process_cpu_seconds() - cpu0) / repeat;
  std::sort(times.begin(), times.end());
  f.median_s = times[times.size() / 2];
  f.min_s = times.front();
  return f;
}

void print_errors(const char* what, const Frame& mesh, const Frame& exact, double voxel_mm) {
  const GeometryErrorMetrics g = compare_geometry(mesh.film, exact.film, voxel_mm);
  const ImageErrorMetrics im = compare_images(mesh.film, exact.film);
  std::printf("%-22s %8.2f Mrays/s  speed-up %6.2fx (CPU time: %.2fx)  depth vox rms %.4f p99 %.4f max %.3f (mm rms %.4f p99 %.4f)  "
              "normal deg rms %.3f p99 %.3f  mismatch %.4f %%  PSNR %.2f dB  SSIM %.4f\n",
              what, mesh.stats.rays / mesh.median_s * 1e-6, exact.median_s / mesh.median_s, exact.cpu_s / mesh.cpu_s,
              g.depth_vox.rms,
              g.depth_vox.p99, g.depth_vox.max, g.depth_mm.rms, g.depth_mm.p99, g.normal_deg.rms, g.normal_deg.p99,
              100.0 * g.mismatch_fraction, im.psnr_db, im.ssim);
}

int run(int argc, char** argv) {
  int size = 1024, repeat = 5, threads = 0;
  bool variants = true;
  bool mesh_only = false;  // for profiling the mesh frame: no implicit render, no errors
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--no-variants" || a == "--mesh-only") {
      variants = false;
      mesh_only = mesh_only || a == "--mesh-only";
      continue;
    }
    if (i + 1 >= argc) break;
    if (a == "--size") size = std::atoi(argv[i + 1]);
    else if (a == "--repeat") repeat = std::max(1, std::atoi(argv[i + 1]));
    else if (a == "--threads") threads = std::atoi(argv[i + 1]);
    ++i;
  }
  const ThreadLimit limit(threads);
  const std::vector<std::string> sets = {concat("camera.width=", size), concat("camera.height=", size),
                                         "output.aovs=[\"depth\", \"normal\"]"};
  StageCache cache;
  Timings timings;
  Pipeline exact_pipeline(default_scene(sets), cache, timings, default_phantom_cache_dir());
  exact_pipeline.set_progress_lines(false);
  const VolumeGeometry& g = exact_pipeline.volume()->geometry();
  const double voxel_mm = std::cbrt(g.spacing.x * g.spacing.y * g.spacing.z);
  std::printf("default phantom %d x %d x %d, spacing %.3f x %.3f x %.3f mm (voxel %.3f mm); frame %d x %d, "
              "%d repeats, median wall time\n",
              g.dims.x, g.dims.y, g.dims.z, g.spacing.x, g.spacing.y, g.spacing.z, voxel_mm, size, size, repeat);

  if (mesh_only) {
    (void)exact_pipeline.tracer(RenderPath::kMesh);
    // Process CPU time of the frames: on a shared machine it moves much less
    // than wall time, so it is what A/B comparisons of the frame's code should read.
    const double cpu0 = process_cpu_seconds();
    const Frame mesh = render_repeated(exact_pipeline, RenderPath::kMesh, repeat);
    const double cpu = (process_cpu_seconds() - cpu0) / repeat;
    std::printf("mesh frame %.3f s wall (median), %.3f s CPU (mean), %.2f Mrays/s wall, %.2f Mrays per CPU second, "
                "trace %.0f %% of CPU\n",
                mesh.median_s, cpu, mesh.stats.rays / mesh.median_s * 1e-6, mesh.stats.rays / cpu * 1e-6,
                100.0 * mesh.stats.trace_seconds / (mesh.stats.trace_seconds + mesh.stats.shade_seconds));
    return 0;
  }
  const Frame exact = render_repeated(exact_pipeline, RenderPath::kImplicit, std::max(1, repeat / 2));
  std::printf("%-22s %8.2f Mrays/s  (%.3f s a frame, %.3f CPU s, trace %.0f %% of CPU)\n", "implicit exact",
              exact.stats.rays / exact.median_s * 1e-6, exact.median_s, exact.cpu_s,
              100.0 * exact.stats.trace_seconds / (exact.stats.trace_seconds + exact.stats.shade_seconds));

  const Frame mesh = render_repeated(exact_pipeline, RenderPath::kMesh, repeat);
  std::printf("%-22s %8.3f s a frame, %.3f CPU s, trace %.0f %% of CPU\n", "mesh frame", mesh.median_s, mesh.cpu_s,
              100.0 * mesh.stats.trace_seconds / (mesh.stats.trace_seconds + mesh.stats.shade_seconds));
  print_errors("mesh (step 1)", mesh, exact, voxel_mm);

  if (!variants) {
    timings.print(std::cerr, "stage times (all frames)", true);
    return 0;
  }
  std::vector<std::string> step2 = sets;
  step2.emplace_back("surface.step=2");
  Pipeline p2(default_scene(step2), cache, timings, default_phantom_cache_dir());
  p2.set_progress_lines(false);
  print_errors("mesh step 2", render_repeated(p2, RenderPath::kMesh, repeat), exact, voxel_mm);

  std::vector<std::string> dec = sets;
  dec.emplace_back("surface.decimate=0.25");
  Pipeline p3(default_scene(dec), cache, timings, default_phantom_cache_dir());
  p3.set_progress_lines(false);
  print_errors("mesh decimate 0.25", render_repeated(p3, RenderPath::kMesh, repeat), exact, voxel_mm);

  timings.print(std::cerr, "stage times (all frames)", true);
  return 0;
}

}  // namespace
}  // namespace colonray

int main(int argc, char** argv) { return colonray::run(argc, argv); }
