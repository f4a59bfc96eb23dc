// Shape index and curvedness throughput, in vertices per second, for the volumetric
// estimate (features/shape_index.h, Gaussian-derivative filters at each vertex) and the
// mesh estimate (features/mesh_curvature.h, CGAL jet fitting on the 3-ring), on 1 and 2
// threads.
//
// The surface is a synthetic colon-like stand-in: a wandering air tube of radius about
// 20 mm with haustral folds every 25 mm and a dozen sessile polyps of 3–6 mm radius, in
// soft tissue, 0.7 × 0.7 × 1.0 mm voxels, a 0.6 mm partial-volume edge and 20 HU noise.
// make_colon_like_volume() is the one function to replace with the full phantom.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "features/mesh_curvature.h"
#include "features/shape_index.h"
#include "meshing/marching_cubes.h"
#include "meshing/surface_mesh.h"
#include "src/core/random.h"
#include "src/core/volume.h"

namespace colonray {
namespace {

struct Polyp {
  double z;      // mm along the tube
  double angle;  // around the tube
  double radius;
};

// The tube's centre in the slice at height z (mm).
glm::dvec2 centre_at(double z) {
  return {56.0 + 12.0 * std::sin(2.0 * std::numbers::pi * z / 150.0),
          56.0 + 8.0 * std::cos(2.0 * std::numbers::pi * z / 110.0)};
}

double tube_radius(double z) {
  const double fold = std::pow(std::max(0.0, std::cos(2.0 * std::numbers::pi * z / 25.0)), 8.0);
  return 20.0 * (1.0 - 0.22 * fold);
}

Volume make_colon_like_volume() {
  VolumeGeometry g;
  g.dims = {160, 160, 300};
  g.spacing = {0.7, 0.7, 1.0};
  Volume volume(g, 0.0f);
  std::vector<Polyp> polyps;
  Rng rng(7);
  for (int i = 0; i < 12; ++i)
    polyps.push_back({20.0 + 22.0 * i, rng.uniform(0.0, 6.283), rng.uniform(3.0, 6.0)});
  const std::size_t slice = static_cast<std::size_t>(g.dims.x) * static_cast<std::size_t>(g.dims.y);
  tbb::parallel_for(0, g.dims.z, [&](int k) {
    const double z = k * g.spacing.z;
    const glm::dvec2 c = centre_at(z);
    const double r = tube_radius(z);
    for (int j = 0; j < g.dims.y; ++j) {
      for (int i = 0; i < g.dims.x; ++i) {
        const glm::dvec2 p(i * g.spacing.x, j * g.spacing.y);
        // Signed distance, positive in tissue: the tube wall (approximately: in-slice
        // distance to the centre), united with the polyps (balls centred on the wall).
        double d = glm::length(p - c) - r;
        for (const Polyp& polyp : polyps) {
          if (std::abs(z - polyp.z) > polyp.radius + 3.0) continue;
          const glm::dvec2 pc = centre_at(polyp.z);
          const double pr = tube_radius(polyp.z);
          const glm::dvec3 centre(pc.x + pr * std::cos(polyp.angle),
                                  pc.y + pr * std::sin(polyp.angle), polyp.z);
          d = std::max(d, polyp.radius - glm::length(glm::dvec3(p, z) - centre));
        }
        Rng noise(11, static_cast<std::uint64_t>(k), static_cast<std::uint64_t>(i + j * g.dims.x));
        const double hu = -1000.0 + 1040.0 * 0.5 * std::erfc(-d / (0.6 * std::numbers::sqrt2));
        volume.samples()[slice * static_cast<std::size_t>(k) +
                         static_cast<std::size_t>(i + j * g.dims.x)] =
            static_cast<float>(hu + 20.0 * noise.normal());
      }
    }
  });
  return volume;
}

const Volume& bench_volume() {
  static const Volume volume = make_colon_like_volume();
  return volume;
}

SurfaceMesh& bench_mesh() {
  static SurfaceMesh mesh = to_surface_mesh(marching_cubes(bench_volume(), MarchingCubesOptions{}));
  return mesh;
}

void BM_VolumetricCurvature(benchmark::State& state) {
  const Volume& volume = bench_volume();
  SurfaceMesh& mesh = bench_mesh();
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism,
                              static_cast<std::size_t>(state.range(0)));
  CurvatureReport report;
  for (auto _ : state) {
    report = compute_volumetric_curvature(volume, mesh, VolumetricCurvatureOptions{});
    benchmark::DoNotOptimize(report);
  }
  state.counters["vertices/s"] = benchmark::Counter(static_cast<double>(mesh.n_vertices()),
                                                    benchmark::Counter::kIsIterationInvariantRate);
  state.counters["vertices"] = static_cast<double>(mesh.n_vertices());
  state.counters["undefined"] = static_cast<double>(report.undefined);
}

void BM_MeshCurvature(benchmark::State& state) {
  SurfaceMesh& mesh = bench_mesh();
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism,
                              static_cast<std::size_t>(state.range(0)));
  CurvatureReport report;
  for (auto _ : state) {
    report = compute_mesh_curvature(mesh, MeshCurvatureOptions{.property_suffix = "_mesh"});
    benchmark::DoNotOptimize(report);
  }
  state.counters["vertices/s"] = benchmark::Counter(static_cast<double>(mesh.n_vertices()),
                                                    benchmark::Counter::kIsIterationInvariantRate);
  state.counters["vertices"] = static_cast<double>(mesh.n_vertices());
  state.counters["undefined"] = static_cast<double>(report.undefined);
}

// One point at a time through the evaluator, as the implicit ray path calls it per hit.
void BM_VolumetricCurvaturePerPoint(benchmark::State& state) {
  const Volume& volume = bench_volume();
  const SurfaceMesh& mesh = bench_mesh();
  const VolumetricCurvature curvature(volume);
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& p = mesh.point(mesh.vertex_handle(static_cast<unsigned>(i)));
    benchmark::DoNotOptimize(curvature.at(glm::dvec3(p[0], p[1], p[2])));
    i = (i + 7919) % mesh.n_vertices();
  }
  state.counters["points/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

BENCHMARK(BM_VolumetricCurvature)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MeshCurvature)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_VolumetricCurvaturePerPoint)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace colonray

BENCHMARK_MAIN();
