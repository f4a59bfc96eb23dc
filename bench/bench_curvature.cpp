// Shape index and curvedness throughput, in vertices per second, for the volumetric
// estimate (features/shape_index.h, Gaussian-derivative filters at each vertex) and the
// mesh estimate (features/mesh_curvature.h, CGAL jet fitting on the 3-ring), on 1 and 2
// threads.
//
// The surface is the marching-cubes surface (−650 HU) of the built-in `full` phantom
// (512 × 512 × 450 at 0.7 × 0.7 × 1.0 mm, seed 1): folds, polyps, flat lesions, noise.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "features/mesh_curvature.h"
#include "features/shape_index.h"
#include "bench/full_phantom.h"
#include "meshing/marching_cubes.h"
#include "meshing/surface_mesh.h"
#include "src/core/volume.h"

namespace colonray {
namespace {

const Volume& bench_volume() {
  return full_phantom_volume();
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
