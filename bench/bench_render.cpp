// Primary-ray throughput of the mesh path and BVH build times.
//
// One 1024 x 1024 frame of the default scene (the `default` phantom's marching-cubes
// surface, about 1.3 M triangles, from the default camera inside the colon):
//   BM_BareEmbree   the camera's rays, precomputed in the local frame, traced as 4 x 4
//                   rtcIntersect16 packets over the same 16 x 16 tiles in parallel; no
//                   camera, hit record, shading or film;
//   BM_RenderFrame  render_frame with the ViewForum shader (camera, MeshTracer hit
//                   records, Phong, film; optionally the depth/normal/position AOVs);
//   BM_BvhBuild     EmbreeScene build at LOW / MEDIUM / HIGH, ROBUST off / on.
// The summary after the table gives Mrays/s for both paths and the overhead of
// shading + camera + film on top of the bare trace (goal: under 25 %).
//
// Run: bench_render [--benchmark_filter=...]
// [--benchmark_repetitions=5] (the summary uses the fastest repetition).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <unistd.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "meshing/surface_mesh.h"
#include "render/camera.h"
#include "render/embree_device.h"
#include "render/film.h"
#include "render/integrator.h"
#include "render/mesh_tracer.h"
#include "render/phong_shader.h"
#include "src/core/progress.h"
#include "src/phantom/phantom_cache.h"
#include "src/pipeline/pipeline.h"
#include "src/scene/scene.h"

namespace colonray {
namespace {

constexpr int kImageSize = 1024;
constexpr int kTile = 16;

// ---- mesh source (replaceable) -------------------------------------------------------

struct BenchMesh {
  SurfaceMesh mesh;
  glm::dvec3 camera_position{0.0};
  glm::dvec3 camera_look_at{0.0, 0.0, 1.0};
  glm::dvec3 camera_up{0.0, -1.0, 0.0};
  double fov_degrees = 60.0;
};

// The built-in default scene's surface and camera: the `default` phantom (256 x 256 x
// 200 at 0.7 x 0.7 x 1.0 mm) through the pipeline's marching cubes and OpenMesh build,
// seen from the default camera inside the colon (looking at the hero flat lesion
// between two folds).
BenchMesh make_bench_mesh() {
  StageCache cache;
  Timings timings;
  Pipeline pipeline(default_scene(), cache, timings, default_phantom_cache_dir());
  pipeline.set_progress_lines(false);
  BenchMesh out{*pipeline.surface_mesh()};
  const PinholeCameraParams& camera = pipeline.scene().camera.pinhole;
  out.camera_position = camera.position;
  out.camera_look_at = camera.look_at;
  out.camera_up = camera.up;
  out.fov_degrees = camera.fov_degrees;
  return out;
}

// ---- shared fixture ------------------------------------------------------------------

struct BenchScene {
  BenchMesh source;
  std::shared_ptr<const EmbreeDevice> device;
  std::unique_ptr<MeshTracer> tracer;  // MEDIUM, ROBUST (the defaults)
  std::unique_ptr<PinholeCamera> camera;
  // Local-frame vertices and triangles, for the build benchmark.
  std::vector<glm::vec3> local_vertices;
  std::vector<std::array<std::uint32_t, 3>> triangles;

  BenchScene() : source(make_bench_mesh()), device(std::make_shared<const EmbreeDevice>()) {
    MeshTracerOptions options;
    options.device = device;
    tracer = std::make_unique<MeshTracer>(source.mesh, options);
    PinholeCameraParams p;
    p.position = source.camera_position;
    p.look_at = source.camera_look_at;
    p.up = source.camera_up;
    p.fov_degrees = source.fov_degrees;
    p.width = kImageSize;
    p.height = kImageSize;
    camera = std::make_unique<PinholeCamera>(p);
    for (const auto v : source.mesh.vertices()) {
      const auto& q = source.mesh.point(v);
      local_vertices.push_back(tracer->local_from_world({q[0], q[1], q[2]}));
    }
    for (const auto f : source.mesh.faces()) {
      std::array<std::uint32_t, 3> t{};
      int k = 0;
      for (const auto v : source.mesh.fv_range(f)) t[static_cast<std::size_t>(k++)] = static_cast<std::uint32_t>(v.idx());
      triangles.push_back(t);
    }
  }
};

const BenchScene& bench_scene() {
  static const BenchScene scene;  // built once, read-only afterwards
  return scene;
}

// The camera's rays in the local frame, grouped 16 a packet in 4 x 4 blocks, blocks in
// tile order: packet k holds rays 16k .. 16k + 15.
struct PacketRays {
  std::vector<glm::vec3> origin, direction;
  int tiles_x = 0, tiles_y = 0;
};

PacketRays make_packet_rays(const PinholeCamera& camera, const MeshTracer& tracer) {
  PacketRays r;
  r.tiles_x = kImageSize / kTile;
  r.tiles_y = kImageSize / kTile;
  r.origin.reserve(static_cast<std::size_t>(kImageSize) * kImageSize);
  r.direction.reserve(r.origin.capacity());
  for (int ty = 0; ty < r.tiles_y; ++ty)
    for (int tx = 0; tx < r.tiles_x; ++tx)
      for (int by = 0; by < kTile; by += 4)
        for (int bx = 0; bx < kTile; bx += 4)
          for (int y = 0; y < 4; ++y)
            for (int x = 0; x < 4; ++x) {
              Ray ray;
              camera.generate_ray(tx * kTile + bx + x + 0.5, ty * kTile + by + y + 0.5, ray);
              r.origin.push_back(tracer.local_from_world(ray.origin));
              r.direction.push_back(glm::vec3(ray.direction));
            }
  return r;
}

// Traces all packets with rtcIntersect16, tiles in parallel; returns the hit count.
std::size_t trace_bare(RTCScene scene, const PacketRays& rays) {
  const int tiles = rays.tiles_x * rays.tiles_y;
  constexpr int kPacketsPerTile = (kTile / 4) * (kTile / 4);
  std::atomic<std::size_t> hits{0};
  tbb::parallel_for(tbb::blocked_range<int>(0, tiles), [&](const tbb::blocked_range<int>& range) {
    RTCIntersectContext context = make_intersect_context(true);
    std::size_t local_hits = 0;
    for (int t = range.begin(); t != range.end(); ++t) {
      for (int p = 0; p < kPacketsPerTile; ++p) {
        const std::size_t first = (static_cast<std::size_t>(t) * kPacketsPerTile + p) * 16;
        RTCRayHit16 packet;
        alignas(64) int valid[16];
        for (int lane = 0; lane < 16; ++lane) {
          set_packet_ray(packet, lane, rays.origin[first + lane], rays.direction[first + lane], 0.0f,
                         std::numeric_limits<float>::infinity(), static_cast<unsigned>(lane));
          valid[lane] = -1;
        }
        rtcIntersect16(valid, scene, &context, &packet);
        for (int lane = 0; lane < 16; ++lane) local_hits += packet.hit.geomID[lane] != RTC_INVALID_GEOMETRY_ID;
      }
    }
    hits += local_hits;
  });
  return hits.load();
}

constexpr double kRaysPerFrame = static_cast<double>(kImageSize) * kImageSize;

// Args: threads, robust (0/1), quality (0 LOW, 1 MEDIUM, 2 HIGH).
void BM_BareEmbree(benchmark::State& state) {
  const BenchScene& s = bench_scene();
  const int threads = static_cast<int>(state.range(0));
  EmbreeSceneOptions options;
  options.robust = state.range(1) != 0;
  options.quality = static_cast<BvhQuality>(state.range(2));
  EmbreeScene scene(s.device, options);
  scene.add_triangle_mesh(s.local_vertices, s.triangles);
  scene.commit();
  const PacketRays rays = make_packet_rays(*s.camera, *s.tracer);
  tbb::task_arena arena(threads);
  std::size_t hits = 0;
  for (auto _ : state) {
    arena.execute([&] { hits = trace_bare(scene.handle(), rays); });
    benchmark::DoNotOptimize(hits);
  }
  s.device->check("bench rtcIntersect16");
  state.counters["Mrays/s"] = benchmark::Counter(kRaysPerFrame * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["hit%"] = 100.0 * static_cast<double>(hits) / kRaysPerFrame;
}
BENCHMARK(BM_BareEmbree)
    ->ArgNames({"threads", "robust", "quality"})
    ->Args({1, 1, 1})
    ->Args({2, 1, 1})
    ->Args({2, 0, 1})
    ->Args({2, 1, 2})
    ->Args({2, 0, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Args: threads, aovs (0/1), shadows (0/1: hard shadows of the ViewForum light, one
// shadow ray per hit, the rays of a 4 x 4 block traced as one packet).
void BM_RenderFrame(benchmark::State& state) {
  const BenchScene& s = bench_scene();
  const int threads = static_cast<int>(state.range(0));
  std::unique_ptr<PhongShader> shader = make_viewforum_shader();
  if (state.range(2) != 0) {
    PhongOcclusion occlusion;
    occlusion.shadows = true;
    std::vector<std::shared_ptr<const Light>> lights(shader->lights().begin(), shader->lights().end());
    shader = std::make_unique<PhongShader>(shader->params(), std::move(lights), occlusion);
  }
  ShadingServices services;
  services.tracer = s.tracer.get();
  Film film(kImageSize, kImageSize);
  if (state.range(1) != 0) {
    film.add_aov("depth");
    film.add_aov("normal");
    film.add_aov("position");
  }
  tbb::task_arena arena(threads);
  for (auto _ : state) {
    arena.execute([&] { render_frame(*s.camera, *s.tracer, *shader, services, film, RenderSettings{}); });
    benchmark::DoNotOptimize(film.color().data());
  }
  state.counters["Mrays/s"] = benchmark::Counter(kRaysPerFrame * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_RenderFrame)
    ->ArgNames({"threads", "aovs", "shadows"})
    ->Args({1, 0, 0})
    ->Args({2, 0, 0})
    ->Args({2, 1, 0})
    ->Args({1, 0, 1})
    ->Args({2, 0, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The tracer alone: the camera's rays (precomputed, world frame) through
// MeshTracer::intersect in the same 4 x 4 blocks, filling the hit records (double
// position, normals) but not shading. Splits render_frame's overhead into the hit
// records and the camera + shading + film. Args: threads.
void BM_TracerIntersect(benchmark::State& state) {
  const BenchScene& s = bench_scene();
  const int threads = static_cast<int>(state.range(0));
  const int tiles_x = kImageSize / kTile;
  std::vector<Ray> rays(static_cast<std::size_t>(kImageSize) * kImageSize);
  for (int t = 0; t < tiles_x * tiles_x; ++t) {
    for (int b = 0; b < (kTile / 4) * (kTile / 4); ++b) {
      for (int k = 0; k < 16; ++k) {
        const int x = (t % tiles_x) * kTile + (b % (kTile / 4)) * 4 + k % 4;
        const int y = (t / tiles_x) * kTile + (b / (kTile / 4)) * 4 + k / 4;
        s.camera->generate_ray(x + 0.5, y + 0.5, rays[(static_cast<std::size_t>(t) * 16 + b) * 16 + k]);
      }
    }
  }
  std::vector<SurfaceHit> hits(rays.size());
  tbb::task_arena arena(threads);
  for (auto _ : state) {
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rays.size() / 16), [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t p = r.begin(); p != r.end(); ++p) {
          s.tracer->intersect(std::span<const Ray>(rays.data() + p * 16, 16), std::span<SurfaceHit>(hits.data() + p * 16, 16));
        }
      });
    });
    benchmark::DoNotOptimize(hits.data());
  }
  state.counters["Mrays/s"] = benchmark::Counter(kRaysPerFrame * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_TracerIntersect)->ArgNames({"threads"})->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// Args: quality (0 LOW, 1 MEDIUM, 2 HIGH), robust (0/1). Build on all threads.
void BM_BvhBuild(benchmark::State& state) {
  const BenchScene& s = bench_scene();
  EmbreeSceneOptions options;
  options.quality = static_cast<BvhQuality>(state.range(0));
  options.robust = state.range(1) != 0;
  for (auto _ : state) {
    EmbreeScene scene(s.device, options);
    scene.add_triangle_mesh(s.local_vertices, s.triangles);
    scene.commit();
    benchmark::DoNotOptimize(scene.handle());
  }
  state.counters["Mtri"] = static_cast<double>(s.triangles.size()) * 1e-6;
}
BENCHMARK(BM_BvhBuild)
    ->ArgNames({"quality", "robust"})
    ->ArgsProduct({{0, 1, 2}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Console output as usual, plus the seconds per iteration of every run for the summary:
// the fastest repetition, so that --benchmark_repetitions=N filters out the noise of a
// shared machine.
class SummaryReporter : public benchmark::ConsoleReporter {
 public:
  // Colour only on a terminal (the library's --benchmark_color applies to its own
  // reporter, not to one passed in).
  SummaryReporter() : ConsoleReporter(::isatty(STDOUT_FILENO) ? OO_Defaults : OO_Tabular) {}
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& run : runs) {
      if (run.run_type == Run::RT_Iteration && run.iterations > 0) {
        const double s = run.real_accumulated_time / static_cast<double>(run.iterations);
        const auto [it, inserted] = seconds_.emplace(run.benchmark_name(), s);
        if (!inserted) it->second = std::min(it->second, s);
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

void print_summary(const SummaryReporter& r) {
  const double bare1 = r.seconds("BM_BareEmbree/threads:1/robust:1/quality:1/real_time");
  const double bare2 = r.seconds("BM_BareEmbree/threads:2/robust:1/quality:1/real_time");
  const double full1 = r.seconds("BM_RenderFrame/threads:1/aovs:0/shadows:0/real_time");
  const double full2 = r.seconds("BM_RenderFrame/threads:2/aovs:0/shadows:0/real_time");
  const double aov2 = r.seconds("BM_RenderFrame/threads:2/aovs:1/shadows:0/real_time");
  const double shadow1 = r.seconds("BM_RenderFrame/threads:1/aovs:0/shadows:1/real_time");
  const double shadow2 = r.seconds("BM_RenderFrame/threads:2/aovs:0/shadows:1/real_time");
  std::printf("\nsummary (%d x %d primary rays, %zu triangles, MEDIUM + ROBUST):\n", kImageSize,
              kImageSize, bench_scene().triangles.size());
  auto line = [](const char* what, double bare, double full) {
    if (bare <= 0.0 || full <= 0.0) return;
    std::printf("  %-10s bare Embree %6.1f Mrays/s, render_frame %6.1f Mrays/s, overhead %+5.1f %%\n",
                what, kRaysPerFrame * 1e-6 / bare, kRaysPerFrame * 1e-6 / full,
                100.0 * (full / bare - 1.0));
  };
  const double tracer1 = r.seconds("BM_TracerIntersect/threads:1/real_time");
  const double tracer2 = r.seconds("BM_TracerIntersect/threads:2/real_time");
  line("1 thread", bare1, full1);
  line("2 threads", bare2, full2);
  line("2 thr+AOV", bare2, aov2);
  line("shadow 1t", bare1, shadow1);
  line("shadow 2t", bare2, shadow2);
  // The goals, as ratios to the bare packet trace of the same rays (one run).
  auto goal = [](const char* what, double bare, double frame, double target) {
    if (bare <= 0.0 || frame <= 0.0) return;
    std::printf("  %-34s %5.2fx bare (goal <= %.1fx): %s\n", what, frame / bare, target,
                frame / bare <= target ? "met" : "missed");
  };
  goal("shaded ViewForum frame, 1 thread", bare1, full1, 1.3);
  goal("shaded ViewForum frame, 2 threads", bare2, full2, 1.3);
  goal("with hard shadows, 1 thread", bare1, shadow1, 2.3);
  goal("with hard shadows, 2 threads", bare2, shadow2, 2.3);
  if (tracer1 > 0.0 && tracer2 > 0.0 && bare1 > 0.0 && bare2 > 0.0) {
    std::printf("  hit records (MeshTracer::intersect vs bare): %+5.1f %% (1 thread), %+5.1f %% (2 threads)\n",
                100.0 * (tracer1 / bare1 - 1.0), 100.0 * (tracer2 / bare2 - 1.0));
  }
  const double plain = r.seconds("BM_BareEmbree/threads:2/robust:0/quality:1/real_time");
  if (plain > 0.0 && bare2 > 0.0) {
    std::printf("  ROBUST costs %+5.1f %% in trace time (MEDIUM, 2 threads)\n", 100.0 * (bare2 / plain - 1.0));
  }
  std::printf("  BVH build, ms (ROBUST off / on):");
  const char* names[] = {"LOW", "MEDIUM", "HIGH"};
  for (int q = 0; q < 3; ++q) {
    const double off = r.seconds("BM_BvhBuild/quality:" + std::to_string(q) + "/robust:0/real_time");
    const double on = r.seconds("BM_BvhBuild/quality:" + std::to_string(q) + "/robust:1/real_time");
    std::printf("  %s %.0f / %.0f", names[q], off * 1e3, on * 1e3);
  }
  std::printf("\n");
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
