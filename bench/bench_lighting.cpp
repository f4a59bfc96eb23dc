// Lighting, shadows and AO on the `default` phantom: a
// side-by-side program (plain main; each figure is one frame or one ray set, best of
// a few runs), printing the tables of bench/README.md "Lighting, shadows and AO":
//   1. per-pixel AO, 128 rays per pixel, 3 voxels, 512 x 512 (the thesis: ~5 minutes);
//   2. a shadowed ViewForum frame at 1024 x 1024 (frames per second);
//   3. occlusion rays per second: the AO rays of a 512 x 512 frame (every 4th pixel in
//      x and y, 128 rays each) through MeshTracer::occluded (batches of one shading
//      point's 128 rays) against bare rtcOccluded16 on the same rays, pre-packed in the
//      local frame (the implicit caster's rate is that of its AO frame in 1.);
//   4. variance of the per-pixel AO estimate against the ray count for each sequence.
// Run: build/bench/bench_lighting [--quick]   (--quick: one repetition, a smaller sweep)
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "render/ambient_occlusion.h"
#include "render/embree_device.h"
#include "render/integrator.h"
#include "render/mesh_tracer.h"
#include "src/core/progress.h"
#include "src/phantom/phantom_cache.h"
#include "src/pipeline/pipeline.h"

namespace colonray {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// CPU seconds (all threads) of the fastest run of the last best_of(): on a shared,
// loaded machine the wall time overstates the cost; CPU / 2 is the wall time the run
// would take with both cores to itself.
double g_last_cpu = 0.0;

template <typename F>
double best_of(int runs, F&& f) {
  double best = 1e300;
  for (int i = 0; i < runs; ++i) {
    const Clock::time_point t0 = Clock::now();
    const double c0 = process_cpu_seconds();
    f();
    const double wall = seconds_since(t0);
    if (wall < best) {
      best = wall;
      g_last_cpu = process_cpu_seconds() - c0;
    }
  }
  return best;
}

double frame_seconds(Pipeline& pipeline, RenderPath path, int runs, RenderStats* stats = nullptr) {
  const std::unique_ptr<Camera> camera = pipeline.make_camera();
  const std::unique_ptr<Shader> shader = pipeline.make_shader(*camera, path);
  const auto tracer = pipeline.tracer(path, shader->required_attributes());
  Film film(camera->width(), camera->height());
  ShadingServices services;
  services.tracer = tracer.get();
  services.seed = pipeline.scene().render.seed;
  return best_of(runs, [&] { render_frame(*camera, *tracer, *shader, services, film, RenderSettings{}, nullptr, stats); });
}

struct Hit {
  glm::dvec3 position, normal, geometric;
  int x, y;
};

// Primary hits of the scene camera at every `step`-th pixel (normals turned to the viewer).
std::vector<Hit> primary_hits(Pipeline& pipeline, int step) {
  const std::unique_ptr<Camera> camera = pipeline.make_camera();
  const auto tracer = pipeline.tracer(RenderPath::kMesh);
  std::vector<Hit> hits;
  for (int y = 0; y < camera->height(); y += step) {
    for (int x = 0; x < camera->width(); x += step) {
      Ray ray;
      if (!camera->generate_ray(x + 0.5, y + 0.5, ray)) continue;
      SurfaceHit h;
      tracer->intersect(std::span<const Ray>(&ray, 1), std::span<SurfaceHit>(&h, 1));
      if (!h.hit) continue;
      const double side = glm::dot(h.geometric_normal, ray.direction) > 0.0 ? -1.0 : 1.0;
      hits.push_back({h.position, side * h.normal, side * h.geometric_normal, x, y});
    }
  }
  return hits;
}

}  // namespace
}  // namespace colonray

int main(int argc, char** argv) {
  using namespace colonray;
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  const int runs = quick ? 1 : 3;
  StageCache cache;
  Timings timings;
  const std::vector<std::string> ao128 = {"ao.samples=128", "ao.max_distance=3", "ao.unit=\"voxels\""};

  // 1. AO 128 rays / 3 voxels at 512 x 512, mesh path.
  Pipeline ao_scene(default_scene(ao128), cache, timings, default_phantom_cache_dir());
  ao_scene.set_progress_lines(false);
  ao_scene.tracer(RenderPath::kMesh);  // volume, mesh, BVH outside the timing
  std::printf("## Lighting, shadows and AO (default phantom, 2 cores, best of %d)\n\n", runs);
  {
    double load[3] = {0, 0, 0};
    if (getloadavg(load, 3) > 0) std::printf("load average at start: %.2f\n", load[0]);
  }
  std::printf("AO mm per voxel: %.3f\n\n", ao_scene.ao_max_distance_mm() / 3.0);
  std::printf("| figure | value | goal |\n|---|---|---|\n");
  for (const char* seq : {"random", "sobol"}) {
    std::vector<std::string> o = ao128;
    o.push_back(concat("ao.sequence=\"", seq, "\""));
    Pipeline p(default_scene(o), cache, timings, default_phantom_cache_dir());
    RenderStats stats;
    const double s = frame_seconds(p, RenderPath::kMesh, runs, &stats);
    std::printf("| AO 128 rays/px, 3 voxels, 512², %s, mesh path | %.2f s wall, %.2f CPU-s (%.1f M AO rays per CPU-s) | <= 2 s |\n",
                seq, s, g_last_cpu, static_cast<double>(stats.hits) * 128.0 / g_last_cpu * 1e-6);
  }
  {
    std::vector<std::string> o = ao128;
    o.push_back("camera.width=128");
    o.push_back("camera.height=128");
    Pipeline p(default_scene(o), cache, timings, default_phantom_cache_dir());
    RenderStats stats;
    const double s = frame_seconds(p, RenderPath::kImplicit, 1, &stats);
    std::printf("| AO 128 rays/px, 3 voxels, 128², implicit path (reference) | %.2f s wall, %.2f CPU-s (%.2f M AO rays per CPU-s) | — |\n",
                s, g_last_cpu, static_cast<double>(stats.hits) * 128.0 / g_last_cpu * 1e-6);
  }

  // 2. Shadowed ViewForum at 1024 x 1024.
  {
    Pipeline plain(default_scene({"camera.width=1024", "camera.height=1024"}), cache, timings, default_phantom_cache_dir());
    const double s0 = frame_seconds(plain, RenderPath::kMesh, runs);
    const double c0 = g_last_cpu;
    Pipeline shadowed(default_scene({"camera.width=1024", "camera.height=1024", "shadows.enabled=true"}), cache, timings, default_phantom_cache_dir());
    const double s1 = frame_seconds(shadowed, RenderPath::kMesh, runs);
    const double c1 = g_last_cpu;
    std::printf("| ViewForum 1024², no shadows | %.1f fps wall (%.3f s), %.3f CPU-s | — |\n", 1.0 / s0, s0, c0);
    std::printf("| ViewForum 1024², hard shadows (light 25 mm ahead) | %.1f fps wall (%.3f s), %.3f CPU-s | >= 5 fps |\n",
                1.0 / s1, s1, c1);
  }

  // 3. Occlusion rays per second: the same AO rays through MeshTracer and bare Embree.
  {
    const std::vector<Hit> hits = primary_hits(ao_scene, 4);
    AoParams params = ao_scene.scene().ao;
    params.samples = 128;
    const AoSampler sampler(params, ao_scene.ao_max_distance_mm());
    const auto tracer = std::dynamic_pointer_cast<const MeshTracer>(ao_scene.tracer(RenderPath::kMesh));
    const double offset = tracer->secondary_ray_offset();
    const std::size_t n_rays = hits.size() * 128;
    std::vector<Ray> rays(n_rays);
    tbb::parallel_for(std::size_t{0}, hits.size(), [&](std::size_t h) {
      for (int k = 0; k < 128; ++k) {
        Ray& r = rays[h * 128 + static_cast<std::size_t>(k)];
        r.origin = hits[h].position + offset * hits[h].geometric;
        r.direction = sampler.direction(sampler.sample_2d(1, static_cast<std::uint64_t>(hits[h].x),
                                                          static_cast<std::uint64_t>(hits[h].y), k),
                                        hits[h].normal);
        r.tnear = 0.0;
        r.tfar = sampler.max_distance_mm();
      }
    });
    std::vector<std::uint8_t> occluded(n_rays);
    std::atomic<std::size_t> blocked_wrapped{0};
    const double wrapped = best_of(runs, [&] {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, hits.size()), [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t h = r.begin(); h != r.end(); ++h) {
          tracer->occluded(std::span<const Ray>(rays.data() + h * 128, 128),
                           std::span<std::uint8_t>(occluded.data() + h * 128, 128));
        }
      });
    });
    const double wrapped_cpu = g_last_cpu;
    for (std::uint8_t o : occluded) blocked_wrapped += o;
    // Bare Embree: the same rays, packed beforehand into 16-wide packets in the local frame.
    const std::size_t n_packets = n_rays / 16;
    std::vector<RTCRay16> packets(n_packets);
    for (std::size_t p = 0; p < n_packets; ++p) {
      for (int lane = 0; lane < 16; ++lane) {
        const Ray& r = rays[p * 16 + static_cast<std::size_t>(lane)];
        set_packet_ray(packets[p], lane, tracer->local_from_world(r.origin), glm::vec3(r.direction), 0.0f,
                       static_cast<float>(r.tfar), static_cast<unsigned>(lane));
      }
    }
    std::vector<RTCRay16> work(n_packets);
    std::atomic<std::size_t> blocked_bare{0};
    const double bare = best_of(runs, [&] {
      std::memcpy(static_cast<void*>(work.data()), packets.data(), n_packets * sizeof(RTCRay16));
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_packets, 8), [&](const tbb::blocked_range<std::size_t>& r) {
        RTCIntersectContext context = make_intersect_context(false);
        alignas(64) int valid[16];
        std::fill(valid, valid + 16, -1);
        for (std::size_t p = r.begin(); p != r.end(); ++p) rtcOccluded16(valid, tracer->scene().handle(), &context, &work[p]);
      });
    });
    const double bare_cpu = g_last_cpu;
    for (const RTCRay16& p : work) {
      for (int lane = 0; lane < 16; ++lane) blocked_bare += p.tfar[lane] == -std::numeric_limits<float>::infinity();
    }
    std::printf("| occlusion rays, MeshTracer::occluded (128-ray batches) | %.1f M rays/s wall, %.1f M per CPU-s (%.1f %% occluded) | — |\n",
                static_cast<double>(n_rays) / wrapped * 1e-6, static_cast<double>(n_rays) / wrapped_cpu * 1e-6, 100.0 * static_cast<double>(blocked_wrapped) / static_cast<double>(n_rays));
    std::printf("| occlusion rays, bare rtcOccluded16 (same rays, pre-packed) | %.1f M rays/s wall, %.1f M per CPU-s (%.1f %% occluded) | — |\n",
                static_cast<double>(n_packets * 16) / bare * 1e-6, static_cast<double>(n_packets * 16) / bare_cpu * 1e-6,
                100.0 * static_cast<double>(blocked_bare) / static_cast<double>(n_packets * 16));
    std::printf("\n%zu shading points, %zu rays\n", hits.size(), n_rays);

    // 4. Variance against ray count: per pixel over 16 seeds, averaged over the points.
    std::printf("\n### AO estimate variance vs rays per pixel (3 voxels, uniform, mean over %zu pixels x 16 seeds)\n\n",
                std::min<std::size_t>(hits.size(), quick ? 200 : 1000));
    std::printf("| rays | random | stratified | sobol | halton |\n|---|---|---|---|---|\n");
    const std::size_t points = std::min<std::size_t>(hits.size(), quick ? 200 : 1000);
    for (int n : {4, 8, 16, 32, 64, 128, 256}) {
      std::printf("| %d |", n);
      for (AoSequence seq : {AoSequence::kRandom, AoSequence::kStratified, AoSequence::kSobol, AoSequence::kHalton}) {
        AoParams q = params;
        q.samples = n;
        q.sequence = seq;
        const AoSampler s(q, sampler.max_distance_mm());
        std::vector<double> var(points);
        tbb::parallel_for(std::size_t{0}, points, [&](std::size_t i) {
          const Hit& h = hits[i * (hits.size() / points)];
          double sum = 0.0, sum2 = 0.0;
          for (std::uint64_t seed = 0; seed < 16; ++seed) {
            const double a = s.occlusion_factor(*tracer, h.position, h.normal, h.geometric, seed,
                                                static_cast<std::uint64_t>(h.x), static_cast<std::uint64_t>(h.y));
            sum += a;
            sum2 += a * a;
          }
          var[i] = std::max(0.0, (sum2 - sum * sum / 16.0) / 15.0);
        });
        double mean = 0.0;
        for (double v : var) mean += v;
        std::printf(" %.2e |", mean / static_cast<double>(points));
      }
      std::printf("\n");
    }
  }
  return 0;
}
