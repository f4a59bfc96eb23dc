// Primary-ray throughput of the implicit path (every root-finding mode) against the
// mesh path on the same frame, with the accuracy of each next to its speed.
//
// One 512 x 512 frame (90° pinhole, ViewForum shading) from inside a synthetic curved
// air tube: 256 x 256 x 200 samples of 0.7 x 0.7 x 1.0 mm, air −1000 HU in a 25 mm lumen
// with haustral folds, soft tissue 40 HU, a 0.8 mm partial-volume edge and Gaussian
// noise (σ 25 HU, seeded per voxel). Iso −650 HU.
//   BM_Implicit  render_frame on ImplicitTracer: mode, threads, empty-space skipping;
//   BM_Mesh      render_frame on MeshTracer (marching cubes -> OpenMesh -> Embree).
// The summary after the table gives Mrays/s for every mode, the mesh path's speed-up,
// the build times (bricks; marching cubes + mesh + BVH), work per ray, and each mode's
// and the mesh's depth error against the exact mode on this frame.
//
// The volume comes from make_bench_volume(): replace it with the phantom when the
// phantom pipeline lands. Run: bench_implicit [--benchmark_filter=...].
#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <numbers>
#include <span>
#include <string>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "meshing/marching_cubes.h"
#include "meshing/surface_mesh.h"
#include "render/camera.h"
#include "render/film.h"
#include "render/implicit_tracer.h"
#include "render/integrator.h"
#include "render/mesh_tracer.h"
#include "render/phong_shader.h"
#include "src/core/progress.h"
#include "src/core/random.h"

namespace colonray {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kImageSize = 512;
constexpr float kIso = -650.0f;
constexpr double kRaysPerFrame = static_cast<double>(kImageSize) * kImageSize;
constexpr RootMode kModes[] = {RootMode::kExact, RootMode::kIsvr, RootMode::kMidpoint, RootMode::kLinear};

// ---- volume source (replaceable) -----------------------------------------------------

struct BenchVolume {
  std::shared_ptr<const Volume> volume;
  glm::dvec3 camera_position{0.0};
  glm::dvec3 camera_look_at{0.0, 0.0, 1.0};
  glm::dvec3 camera_up{0.0, -1.0, 0.0};
};

// The tube's centreline wanders in x and y as z (the slice axis) advances; the lumen
// radius is measured within the slice, which is enough for a benchmark.
BenchVolume make_bench_volume() {
  VolumeGeometry g;
  g.dims = {256, 256, 200};
  g.spacing = {0.7, 0.7, 1.0};
  g.origin = {-89.25, -120.0, 750.0};  // scanner-like, far from 0
  const glm::dvec3 centre0 = g.world_from_voxel(glm::dvec3(127.5, 127.5, 0.0));
  auto centre = [&](double s) {
    return glm::dvec2(centre0.x + 25.0 * std::sin(2.0 * kPi * s / 200.0),
                      centre0.y + 18.0 * std::sin(2.0 * kPi * s / 130.0 + 0.7));
  };
  auto radius = [&](double s, double a) {
    const double fold = std::pow(std::max(0.0, std::cos(2.0 * kPi * s / 25.0)), 12.0);
    return 25.0 * (1.0 - 0.25 * fold * (0.8 + 0.2 * std::cos(3.0 * a))) * (1.0 + 0.04 * std::cos(3.0 * a + 0.5));
  };
  auto volume = std::make_shared<Volume>(g);
  const std::size_t nx = static_cast<std::size_t>(g.dims.x);
  tbb::parallel_for(tbb::blocked_range<int>(0, g.dims.z), [&](const tbb::blocked_range<int>& range) {
    for (int k = range.begin(); k != range.end(); ++k) {
      const double s = k * g.spacing.z;
      const glm::dvec2 c = centre(s);
      for (int j = 0; j < g.dims.y; ++j) {
        for (int i = 0; i < g.dims.x; ++i) {
          const glm::dvec3 p = g.world_from_voxel(glm::dvec3(i, j, k));
          const glm::dvec2 q(p.x - c.x, p.y - c.y);
          const double d = glm::length(q);
          const double inside = 1.0 / (1.0 + std::exp(-(radius(s, std::atan2(q.y, q.x)) - d) / 0.8));
          const std::size_t n = static_cast<std::size_t>(i) + nx * static_cast<std::size_t>(j);
          Rng rng(2024, static_cast<std::uint64_t>(k), n);
          volume->at(i, j, k) = static_cast<float>(40.0 - 1040.0 * inside + 25.0 * rng.normal());
        }
      }
    }
  });
  BenchVolume out;
  out.volume = volume;
  const auto world_on_centreline = [&](double s) {
    const glm::dvec2 c = centre(s);
    return glm::dvec3(c.x, c.y, g.origin.z + s);
  };
  out.camera_position = world_on_centreline(40.0) + glm::dvec3(2.0, -1.5, 0.0);
  out.camera_look_at = world_on_centreline(90.0);
  return out;
}

// ---- shared fixture ------------------------------------------------------------------

struct BenchScene {
  BenchVolume source;
  std::unique_ptr<PinholeCamera> camera;
  std::unique_ptr<PhongShader> shader = make_viewforum_shader();
  std::unique_ptr<MeshTracer> mesh;
  std::size_t triangles = 0;
  double volume_seconds = 0.0;
  double mesh_seconds = 0.0;    // marching cubes + OpenMesh + BVH
  double bricks_seconds = 0.0;  // min/max bricks (ImplicitTracer construction)

  BenchScene() {
    Stopwatch watch;
    source = make_bench_volume();
    volume_seconds = watch.seconds();
    PinholeCameraParams p;
    p.position = source.camera_position;
    p.look_at = source.camera_look_at;
    p.up = source.camera_up;
    p.fov_degrees = 90.0;
    p.width = p.height = kImageSize;
    camera = std::make_unique<PinholeCamera>(p);

    watch.restart();
    MarchingCubesOptions mc;
    mc.iso = kIso;
    const IsoSurface surface = marching_cubes(*source.volume, mc);
    const SurfaceMesh surface_mesh = to_surface_mesh(surface);
    mesh = std::make_unique<MeshTracer>(surface_mesh);
    mesh_seconds = watch.seconds();
    triangles = mesh->triangle_count();

    watch.restart();
    const ImplicitTracer timing(source.volume, kIso);
    bricks_seconds = watch.seconds();
  }

  std::unique_ptr<ImplicitTracer> implicit(RootMode mode, bool skipping) const {
    ImplicitOptions o;
    o.mode = mode;
    o.empty_space_skipping = skipping;
    return std::make_unique<ImplicitTracer>(source.volume, kIso, o);
  }
};

const BenchScene& bench_scene() {
  static const BenchScene scene;  // built once, read-only afterwards
  return scene;
}

void render(const BenchScene& s, const SurfaceTracer& tracer, Film& film) {
  ShadingServices services;
  services.tracer = &tracer;
  services.volume = s.source.volume.get();
  render_frame(*s.camera, tracer, *s.shader, services, film, RenderSettings{});
}

// Args: mode (RootMode index), threads, skipping (0/1).
void BM_Implicit(benchmark::State& state) {
  const BenchScene& s = bench_scene();
  const auto mode = static_cast<RootMode>(state.range(0));
  const auto tracer = s.implicit(mode, state.range(2) != 0);
  tbb::task_arena arena(static_cast<int>(state.range(1)));
  Film film(kImageSize, kImageSize);
  for (auto _ : state) {
    arena.execute([&] { render(s, *tracer, film); });
    benchmark::DoNotOptimize(film.color().data());
  }
  state.SetLabel(std::string(root_mode_name(mode)));
  state.counters["Mrays/s"] = benchmark::Counter(kRaysPerFrame * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_Implicit)
    ->ArgNames({"mode", "threads", "skip"})
    ->Args({0, 1, 1})
    ->Args({0, 2, 1})
    ->Args({1, 2, 1})
    ->Args({2, 2, 1})
    ->Args({3, 2, 1})
    ->Args({0, 2, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Args: threads.
void BM_Mesh(benchmark::State& state) {
  const BenchScene& s = bench_scene();
  tbb::task_arena arena(static_cast<int>(state.range(0)));
  Film film(kImageSize, kImageSize);
  for (auto _ : state) {
    arena.execute([&] { render(s, *s.mesh, film); });
    benchmark::DoNotOptimize(film.color().data());
  }
  state.counters["Mrays/s"] = benchmark::Counter(kRaysPerFrame * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_Mesh)->ArgNames({"threads"})->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// The camera's rays in 4 x 4 blocks (16 rays a batch, as render_frame issues them),
// blocks row by row: the tracers alone, without camera, shading or film.
std::vector<Ray> block_rays(const PinholeCamera& camera) {
  std::vector<Ray> rays;
  rays.reserve(static_cast<std::size_t>(kImageSize) * kImageSize);
  for (int by = 0; by < kImageSize; by += 4)
    for (int bx = 0; bx < kImageSize; bx += 4)
      for (int y = by; y < by + 4; ++y)
        for (int x = bx; x < bx + 4; ++x) {
          Ray ray;
          camera.generate_ray(x + 0.5, y + 0.5, ray);
          rays.push_back(ray);
        }
  return rays;
}

std::size_t trace_blocks(const SurfaceTracer& tracer, const std::vector<Ray>& rays) {
  const int blocks = static_cast<int>(rays.size() / 16);
  std::atomic<std::size_t> hits{0};
  tbb::parallel_for(tbb::blocked_range<int>(0, blocks, 16), [&](const tbb::blocked_range<int>& range) {
    std::array<SurfaceHit, 16> out;
    std::size_t local = 0;
    for (int b = range.begin(); b != range.end(); ++b) {
      tracer.intersect(std::span<const Ray>(rays.data() + static_cast<std::size_t>(b) * 16, 16), out);
      for (const SurfaceHit& h : out) local += h.hit;
    }
    hits += local;
  });
  return hits.load();
}

// Args: path (0..3 the RootMode of the implicit path, 4 the mesh path), threads.
void BM_Trace(benchmark::State& state) {
  const BenchScene& s = bench_scene();
  const int path = static_cast<int>(state.range(0));
  const std::unique_ptr<ImplicitTracer> implicit = path < 4 ? s.implicit(static_cast<RootMode>(path), true) : nullptr;
  const SurfaceTracer& tracer = implicit ? static_cast<const SurfaceTracer&>(*implicit) : *s.mesh;
  const std::vector<Ray> rays = block_rays(*s.camera);
  tbb::task_arena arena(static_cast<int>(state.range(1)));
  std::size_t hits = 0;
  for (auto _ : state) {
    arena.execute([&] { hits = trace_blocks(tracer, rays); });
    benchmark::DoNotOptimize(hits);
  }
  state.SetLabel(implicit ? std::string(root_mode_name(static_cast<RootMode>(path))) : "mesh");
  state.counters["Mrays/s"] = benchmark::Counter(kRaysPerFrame * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["hit%"] = 100.0 * static_cast<double>(hits) / kRaysPerFrame;
}
BENCHMARK(BM_Trace)
    ->ArgNames({"path", "threads"})
    ->ArgsProduct({{0, 1, 2, 3, 4}, {2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Console output as usual, plus the seconds per iteration of every run for the summary.
class SummaryReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& run : runs) {
      if (run.run_type == Run::RT_Iteration && run.iterations > 0) {
        seconds_[run.benchmark_name()] = run.real_accumulated_time / static_cast<double>(run.iterations);
      }
    }
    ConsoleReporter::ReportRuns(runs);
  }
  double seconds(const std::string& name) const {
    const auto it = seconds_.find(name);
    return it == seconds_.end() ? 0.0 : it->second;
  }

 private:
  std::map<std::string, double> seconds_;
};

std::vector<float> depth_frame(const BenchScene& s, const SurfaceTracer& tracer) {
  Film film(kImageSize, kImageSize);
  film.add_aov("depth");
  render(s, tracer, film);
  return film.channel(film.find_channel("depth")).data;
}

// Depth error of `depth` against `reference` (mm): RMS and max over pixels both hit,
// and the pixels only one of them hits.
// |Δ| is in mm; `over_voxel` counts pixels whose surfaces differ by more than one voxel
// (a fold's silhouette: one path sees the fold, the other the wall behind it).
struct DepthError {
  double rms = 0.0, median = 0.0, p99 = 0.0, max = 0.0;
  std::size_t mismatched = 0, over_voxel = 0;
};
DepthError compare_depth(const std::vector<float>& depth, const std::vector<float>& reference, double voxel) {
  DepthError e;
  std::vector<double> errors;
  double sum = 0.0;
  for (std::size_t i = 0; i < depth.size(); ++i) {
    const bool a = std::isfinite(depth[i]), b = std::isfinite(reference[i]);
    if (a != b) ++e.mismatched;
    if (!a || !b) continue;
    const double d = std::abs(static_cast<double>(depth[i]) - reference[i]);
    sum += d * d;
    errors.push_back(d);
    e.over_voxel += d > voxel;
  }
  if (errors.empty()) return e;
  std::sort(errors.begin(), errors.end());
  e.rms = std::sqrt(sum / static_cast<double>(errors.size()));
  e.median = errors[errors.size() / 2];
  e.p99 = errors[std::min(errors.size() - 1, errors.size() * 99 / 100)];
  e.max = errors.back();
  return e;
}

void print_summary(const SummaryReporter& r) {
  const BenchScene& s = bench_scene();
  const glm::ivec3 d = s.source.volume->dims();
  std::printf("\nsummary (%d x %d primary rays, volume %d x %d x %d, %zu mesh triangles):\n", kImageSize,
              kImageSize, d.x, d.y, d.z, s.triangles);
  std::printf("  build: volume %.2f s, min/max bricks %.3f s, marching cubes + mesh + BVH %.2f s\n",
              s.volume_seconds, s.bricks_seconds, s.mesh_seconds);
  const double mesh2 = r.seconds("BM_Mesh/threads:2/real_time");
  const double mesh1 = r.seconds("BM_Mesh/threads:1/real_time");
  auto mrays = [](double seconds) { return seconds > 0.0 ? kRaysPerFrame * 1e-6 / seconds : 0.0; };
  if (mesh1 > 0.0 || mesh2 > 0.0) {
    std::printf("  mesh path: %.2f Mrays/s (1 thread), %.2f Mrays/s (2 threads)\n", mrays(mesh1), mrays(mesh2));
  }

  // Accuracy against the exact mode on the same frame (2 threads, not timed).
  const auto exact = s.implicit(RootMode::kExact, true);
  const std::vector<float> reference = depth_frame(s, *exact);
  const double vox = s.source.volume->geometry().min_spacing();
  std::printf("  %-9s %9s %9s %8s %9s %8s | depth vs exact, voxel: %8s %8s %8s %7s  %s\n", "path", "Mrays/s",
              "ms/frame", "mesh x", "trace", "mesh x", "median", "p99", "RMS", "max", "px > 1 vox / mismatched");
  const double mesh_trace = r.seconds("BM_Trace/path:4/threads:2/real_time");
  auto row = [&](const char* name, double frame, double trace, const DepthError& e) {
    std::printf("  %-9s %9.3f %9.1f %8.1f %9.3f %8.1f | %31.3g %8.3g %8.3g %7.3g  %zu / %zu\n", name, mrays(frame),
                frame * 1e3, mesh2 > 0.0 ? frame / mesh2 : 0.0, mrays(trace),
                mesh_trace > 0.0 ? trace / mesh_trace : 0.0, e.median / vox, e.p99 / vox, e.rms / vox, e.max / vox,
                e.over_voxel, e.mismatched);
  };
  for (RootMode mode : kModes) {
    const int m = static_cast<int>(mode);
    const double frame = r.seconds("BM_Implicit/mode:" + std::to_string(m) + "/threads:2/skip:1/real_time");
    const double trace = r.seconds("BM_Trace/path:" + std::to_string(m) + "/threads:2/real_time");
    const auto tracer = s.implicit(mode, true);
    row(std::string(root_mode_name(mode)).c_str(), frame, trace, compare_depth(depth_frame(s, *tracer), reference, vox));
  }
  row("mesh", mesh2, mesh_trace, compare_depth(depth_frame(s, *s.mesh), reference, vox));
  std::printf("  (Mrays/s and ms/frame: render_frame with ViewForum shading, 2 threads; trace: the tracer alone on\n"
              "   16-ray blocks, Mrays/s; mesh x: how many times the mesh path is faster)\n");
  const double exact1 = r.seconds("BM_Implicit/mode:0/threads:1/skip:1/real_time");
  const double exact2 = r.seconds("BM_Implicit/mode:0/threads:2/skip:1/real_time");
  const double noskip = r.seconds("BM_Implicit/mode:0/threads:2/skip:0/real_time");
  if (exact1 > 0.0 && exact2 > 0.0) {
    std::printf("  exact mode: %.3f Mrays/s on 1 thread, %.2fx on 2\n", mrays(exact1), exact1 / exact2);
  }
  if (noskip > 0.0 && exact2 > 0.0) {
    std::printf("  empty-space skipping: %.1fx faster (exact, 2 threads: %.0f ms without, %.0f ms with)\n",
                noskip / exact2, noskip * 1e3, exact2 * 1e3);
  }
  // Work per ray on every 7th pixel (exact mode), with and without skipping.
  const auto plain = s.implicit(RootMode::kExact, false);
  ImplicitTraversalStats with, without;
  std::size_t rays = 0;
  for (int y = 0; y < kImageSize; y += 7) {
    for (int x = 0; x < kImageSize; x += 7) {
      Ray ray;
      s.camera->generate_ray(x + 0.5, y + 0.5, ray);
      exact->trace(ray, &with);
      plain->trace(ray, &without);
      ++rays;
    }
  }
  const double n = static_cast<double>(rays);
  std::printf("  per ray (exact): bricks %.1f, cells %.1f, cubics %.1f; without skipping cells = cubics %.1f\n",
              with.bricks / n, with.cells / n, with.cubics / n, without.cubics / n);
}

}  // namespace
}  // namespace colonray

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  colonray::SummaryReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  colonray::print_summary(reporter);
  benchmark::Shutdown();
  return 0;
}
