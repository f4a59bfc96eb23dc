// Marching cubes on a CT-sized volume (512 x 512 x 450, 0.7 x 0.7 x 1.0 mm) and the
// OpenMesh build that follows it.
//
//   bench_marching_cubes [benchmark flags]     run the benchmarks (1 and 2 threads)
//   bench_marching_cubes --write-volume PATH   write the volume as raw float32 (x
//                                              fastest, little-endian) plus PATH.json
//                                              (dims, spacing, origin, iso) for
//                                              bench/flying_edges_vtk.py, and exit
//
// The volume is the built-in `full` phantom (seed 1), generated once per run (about 10 s).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "bench/full_phantom.h"
#include "meshing/marching_cubes.h"
#include "meshing/surface_mesh.h"
#include "src/core/random.h"
#include "src/core/volume.h"

namespace colonray {
namespace {

constexpr float kIso = -650.0f;

const Volume& bench_volume() {
  return full_phantom_volume();
}

void BM_MarchingCubes(benchmark::State& state) {
  const Volume& volume = bench_volume();
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism,
                              static_cast<std::size_t>(state.range(0)));
  std::size_t triangles = 0, vertices = 0;
  for (auto _ : state) {
    IsoSurface surface = marching_cubes(volume, MarchingCubesOptions{kIso});
    triangles = surface.triangle_count();
    vertices = surface.vertex_count();
    benchmark::DoNotOptimize(surface.triangles.data());
  }
  state.counters["voxels/s"] = benchmark::Counter(static_cast<double>(volume.size()),
                                                  benchmark::Counter::kIsIterationInvariantRate);
  state.counters["triangles"] = static_cast<double>(triangles);
  state.counters["vertices"] = static_cast<double>(vertices);
}

// The same with the output buffers reused between calls (no first-touch page faults).
void BM_MarchingCubesReusingOutput(benchmark::State& state) {
  const Volume& volume = bench_volume();
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism,
                              static_cast<std::size_t>(state.range(0)));
  IsoSurface surface;
  for (auto _ : state) {
    marching_cubes(volume, MarchingCubesOptions{kIso}, surface);
    benchmark::DoNotOptimize(surface.triangles.data());
  }
  state.counters["voxels/s"] = benchmark::Counter(static_cast<double>(volume.size()),
                                                  benchmark::Counter::kIsIterationInvariantRate);
  state.counters["triangles"] = static_cast<double>(surface.triangle_count());
}

void BM_ToSurfaceMesh(benchmark::State& state) {
  static const IsoSurface surface = marching_cubes(bench_volume(), MarchingCubesOptions{kIso});
  MeshBuildReport report;
  for (auto _ : state) {
    SurfaceMesh mesh = to_surface_mesh(surface, &report);
    benchmark::DoNotOptimize(mesh.n_faces());
  }
  state.counters["triangles"] = static_cast<double>(surface.triangle_count());
  state.counters["rejected"] = static_cast<double>(report.rejected_faces);
}

BENCHMARK(BM_MarchingCubes)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MarchingCubesReusingOutput)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_ToSurfaceMesh)->Unit(benchmark::kMillisecond)->UseRealTime();

// Raw float32 samples plus a JSON sidecar, for the VTK comparison script.
int write_volume(const std::string& path) {
  const Volume& volume = bench_volume();
  const VolumeGeometry& g = volume.geometry();
  {
    std::ofstream raw(path, std::ios::binary);
    raw.write(reinterpret_cast<const char*>(volume.samples().data()),
              static_cast<std::streamsize>(volume.size() * sizeof(float)));
    if (!raw) {
      std::cerr << path << ": cannot write the volume\n";
      return 1;
    }
  }
  std::ofstream json(path + ".json");
  json << "{\"dims\": [" << g.dims.x << ", " << g.dims.y << ", " << g.dims.z << "], "
       << "\"spacing\": [" << g.spacing.x << ", " << g.spacing.y << ", " << g.spacing.z << "], "
       << "\"origin\": [" << g.origin.x << ", " << g.origin.y << ", " << g.origin.z << "], "
       << "\"iso\": " << kIso << ", \"type\": \"float32\", \"byte_order\": \"little\", "
       << "\"order\": \"x fastest\"}\n";
  if (!json) {
    std::cerr << path << ".json: cannot write the sidecar\n";
    return 1;
  }
  std::cout << "wrote " << path << " (" << g.dims.x << " x " << g.dims.y << " x " << g.dims.z
            << " float32) and " << path << ".json\n";
  return 0;
}

}  // namespace
}  // namespace colonray

int main(int argc, char** argv) {
  for (int a = 1; a < argc; ++a) {
    if (std::strcmp(argv[a], "--write-volume") == 0) {
      if (a + 1 >= argc) {
        std::cerr << "usage: bench_marching_cubes --write-volume PATH\n";
        return 2;
      }
      return colonray::write_volume(argv[a + 1]);
    }
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
