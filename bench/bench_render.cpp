// Primary-ray throughput of the mesh path and BVH build times.
//
// One 1024 x 1024 frame from inside a colon-like closed tube of about 1 M triangles:
//   BM_BareEmbree   the camera's rays, precomputed in the local frame, traced as 4 x 4
//                   rtcIntersect16 packets over the same 16 x 16 tiles in parallel; no
//                   camera, hit record, shading or film;
//   BM_RenderFrame  render_frame with the ViewForum shader (camera, MeshTracer hit
//                   records, Phong, film; optionally the depth/normal/position AOVs);
//   BM_BvhBuild     EmbreeScene build at LOW / MEDIUM / HIGH, ROBUST off / on.
// The summary after the table gives Mrays/s for both paths and the overhead of
// shading + camera + film on top of the bare trace (goal: under 25 %).
//
// The mesh comes from make_bench_mesh(): replace it with the phantom's mesh when the
// phantom pipeline lands. Run: bench_render [--benchmark_filter=...]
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

namespace colonray {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kImageSize = 1024;
constexpr int kTile = 16;

// ---- mesh source (replaceable) -------------------------------------------------------

struct BenchMesh {
  SurfaceMesh mesh;
  glm::dvec3 camera_position{0.0};
  glm::dvec3 camera_look_at{0.0, 0.0, 1.0};
  glm::dvec3 camera_up{0.0, -1.0, 0.0};
};

// A colon-like closed tube: a gently S-shaped centreline 300 mm long, radius 22 mm
// narrowed by haustral folds every 25 mm and three taeniae, closed by flat caps,
// lumen inside. 1000 segments around x 500 rings: 1.0 M wall triangles. Vertex normals
// from the faces (into the lumen, as the winding). The camera sits 40 mm in, looking
// down the lumen.
BenchMesh make_bench_mesh() {
  constexpr int kAround = 1000;
  constexpr int kAlong = 500;
  constexpr double kLength = 300.0;
  constexpr double kRadius = 22.0;
  const glm::dvec3 offset(-120.0, 80.0, 950.0);  // a scanner-like position far from 0
  auto centre = [&](double s) {
    return offset + glm::dvec3(12.0 * std::sin(2.0 * kPi * s / 220.0), 8.0 * std::sin(2.0 * kPi * s / 140.0), s);
  };
  auto tangent = [&](double s) { return glm::normalize(centre(s + 0.01) - centre(s - 0.01)); };
  auto radius = [&](double s, double a) {
    const double fold = std::pow(std::max(0.0, std::cos(2.0 * kPi * s / 25.0)), 12.0);
    return kRadius * (1.0 - 0.3 * fold * (0.8 + 0.2 * std::cos(3.0 * a))) *
           (1.0 + 0.04 * std::cos(3.0 * a + 0.5));
  };
  auto ring_point = [&](int i, double s) {
    const double a = 2.0 * kPi * i / kAround;
    const glm::dvec3 t = tangent(s);
    const glm::dvec3 u = glm::normalize(glm::cross(t, glm::dvec3(0.0, 1.0, 0.0)));
    const glm::dvec3 v = glm::cross(t, u);
    return centre(s) + radius(s, a) * (std::cos(a) * u + std::sin(a) * v);
  };

  BenchMesh out;
  SurfaceMesh& mesh = out.mesh;
  const std::size_t nv = static_cast<std::size_t>(kAround) * (kAlong + 1) + 2 * (kAround + 1);
  const std::size_t nf = 2 * static_cast<std::size_t>(kAround) * kAlong + 2 * kAround;
  mesh.reserve(nv, nf * 3 / 2, nf);
  for (int j = 0; j <= kAlong; ++j) {
    const double s = kLength * j / kAlong;
    for (int i = 0; i < kAround; ++i) {
      const glm::dvec3 p = ring_point(i, s);
      mesh.add_vertex(SurfaceMesh::Point(p.x, p.y, p.z));
    }
  }
  auto vh = [&](int i, int j) { return mesh.vertex_handle(j * kAround + (i % kAround)); };
  // Which way (u, v, t) winds decides the lumen side; pick the order whose face normal
  // points towards the centreline.
  const glm::dvec3 p00 = ring_point(0, 0.0), p10 = ring_point(1, 0.0), p11 = ring_point(1, kLength / kAlong);
  const bool outward = glm::dot(glm::cross(p10 - p00, p11 - p00), p00 - centre(0.0)) > 0.0;
  for (int j = 0; j < kAlong; ++j) {
    for (int i = 0; i < kAround; ++i) {
      if (outward) {
        mesh.add_face(vh(i, j), vh(i + 1, j + 1), vh(i + 1, j));
        mesh.add_face(vh(i, j), vh(i, j + 1), vh(i + 1, j + 1));
      } else {
        mesh.add_face(vh(i, j), vh(i + 1, j), vh(i + 1, j + 1));
        mesh.add_face(vh(i, j), vh(i + 1, j + 1), vh(i, j + 1));
      }
    }
  }
  for (int cap = 0; cap < 2; ++cap) {
    const double s = cap == 0 ? 0.0 : kLength;
    const glm::dvec3 c = centre(s);
    const auto first = mesh.add_vertex(SurfaceMesh::Point(c.x, c.y, c.z));
    std::vector<SurfaceMesh::VertexHandle> rim;
    for (int i = 0; i < kAround; ++i) {
      const glm::dvec3 p = ring_point(i, s);
      rim.push_back(mesh.add_vertex(SurfaceMesh::Point(p.x, p.y, p.z)));
    }
    const glm::dvec3 into = cap == 0 ? tangent(s) : -tangent(s);
    const bool ccw = glm::dot(glm::cross(ring_point(0, s) - c, ring_point(1, s) - c), into) > 0.0;
    for (int i = 0; i < kAround; ++i) {
      const auto a = rim[static_cast<std::size_t>(i)];
      const auto b = rim[static_cast<std::size_t>((i + 1) % kAround)];
      if (ccw) {
        mesh.add_face(first, a, b);
      } else {
        mesh.add_face(first, b, a);
      }
    }
  }
  mesh.request_face_normals();
  mesh.update_normals();
  mesh.release_face_normals();
  out.camera_position = centre(40.0) + glm::dvec3(2.0, -1.5, 0.0);
  out.camera_look_at = centre(90.0);
  out.camera_up = {0.0, -1.0, 0.0};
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
    p.fov_degrees = 90.0;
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

// Args: threads, aovs (0/1).
void BM_RenderFrame(benchmark::State& state) {
  const BenchScene& s = bench_scene();
  const int threads = static_cast<int>(state.range(0));
  const std::unique_ptr<PhongShader> shader = make_viewforum_shader();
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
    ->ArgNames({"threads", "aovs"})
    ->Args({1, 0})
    ->Args({2, 0})
    ->Args({2, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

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
  const double full1 = r.seconds("BM_RenderFrame/threads:1/aovs:0/real_time");
  const double full2 = r.seconds("BM_RenderFrame/threads:2/aovs:0/real_time");
  const double aov2 = r.seconds("BM_RenderFrame/threads:2/aovs:1/real_time");
  std::printf("\nsummary (%d x %d primary rays, %zu triangles, MEDIUM + ROBUST):\n", kImageSize,
              kImageSize, bench_scene().triangles.size());
  auto line = [](const char* what, double bare, double full) {
    if (bare <= 0.0 || full <= 0.0) return;
    std::printf("  %-10s bare Embree %6.1f Mrays/s, render_frame %6.1f Mrays/s, overhead %+5.1f %%\n",
                what, kRaysPerFrame * 1e-6 / bare, kRaysPerFrame * 1e-6 / full,
                100.0 * (full / bare - 1.0));
  };
  line("1 thread", bare1, full1);
  line("2 threads", bare2, full2);
  line("2 thr+AOV", bare2, aov2);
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
