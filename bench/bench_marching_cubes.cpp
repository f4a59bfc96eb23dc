// Marching cubes on a CT-sized volume (512 x 512 x 450, 0.7 x 0.7 x 1.0 mm) and the
// OpenMesh build that follows it.
//
//   bench_marching_cubes [benchmark flags]     run the benchmarks (1 and 2 threads)
//   bench_marching_cubes --write-volume PATH   write the volume as raw float32 (x
//                                              fastest, little-endian) plus PATH.json
//                                              (dims, spacing, origin, iso) for
//                                              bench/flying_edges_vtk.py, and exit
//
// The volume is a synthetic stand-in for a CT colonography scan until the phantom
// lands: make_colon_like_volume() is the one function to replace.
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

#include "meshing/marching_cubes.h"
#include "meshing/surface_mesh.h"
#include "src/core/random.h"
#include "src/core/volume.h"

namespace colonray {
namespace {

constexpr float kIso = -650.0f;

struct ColonLikeParams {
  glm::ivec3 dims{512, 512, 450};
  glm::dvec3 spacing{0.7, 0.7, 1.0};
  std::uint64_t seed = 1;
};

// A point on a smooth closed-form path through the body, s in [0, 1]: up the right
// side, across, down the left side and a sigmoid-like loop (world mm, origin at the
// volume corner).
glm::dvec3 colon_path(double s, const glm::dvec3& extent) {
  const double pi = 3.14159265358979;
  const double x = 0.5 * extent.x + 0.33 * extent.x * std::cos(pi * (1.0 - s) * 1.6);
  const double y = 0.5 * extent.y + 0.22 * extent.y * std::sin(pi * s * 3.0);
  const double z =
      0.5 * extent.z + 0.38 * extent.z * std::sin(pi * s * 1.6 + 0.3) * std::cos(pi * s * 0.7);
  return {x, y, z};
}

// A curved air tube (radius about 20 mm, haustral folds every 25 mm) inside a soft-tissue
// body of elliptical section surrounded by air, with a partial-volume edge of about
// 0.6 mm and Gaussian noise of 20 HU. Values in HU, the colon wall at -650.
Volume make_colon_like_volume(const ColonLikeParams& params) {
  VolumeGeometry g;
  g.dims = params.dims;
  g.spacing = params.spacing;
  Volume volume(g, 0.0f);
  const glm::dvec3 extent = glm::dvec3(g.dims - 1) * g.spacing;

  // The centreline sampled every millimetre, with the arc length at each sample.
  std::vector<glm::dvec3> path{colon_path(0.0, extent)};
  std::vector<double> arc{0.0};
  double length = 0.0;
  glm::dvec3 previous = path.back();
  for (int n = 1; n <= 20000; ++n) {
    const glm::dvec3 p = colon_path(n / 20000.0, extent);
    length += glm::length(p - previous);
    previous = p;
    if (length - arc.back() >= 1.0) {
      path.push_back(p);
      arc.push_back(length);
    }
  }
  auto radius_at = [](double s_mm) {
    const double fold =
        std::pow(std::max(0.0, std::cos(2.0 * 3.14159265358979 * s_mm / 25.0)), 8.0);
    return 20.0 * (1.0 - 0.22 * fold);
  };
  const double reach = 20.0 + 4.0;  // beyond this, the tube no longer changes a sample

  const std::size_t slice = static_cast<std::size_t>(g.dims.x) * static_cast<std::size_t>(g.dims.y);
  tbb::parallel_for(0, g.dims.z, [&](int k) {
    const double z = k * g.spacing.z;
    // Nearest centreline sample of every voxel of the slice within reach, as
    // (distance^2, index); the body and the noise for the rest.
    std::vector<double> best_d2(slice, reach * reach);
    std::vector<int> best_n(slice, -1);
    for (std::size_t n = 0; n < path.size(); ++n) {
      const glm::dvec3& c = path[n];
      const double dz = z - c.z;
      if (std::abs(dz) >= reach) continue;
      const double r = std::sqrt(reach * reach - dz * dz);
      const int i0 = std::max(0, static_cast<int>(std::floor((c.x - r) / g.spacing.x)));
      const int i1 = std::min(g.dims.x - 1, static_cast<int>(std::ceil((c.x + r) / g.spacing.x)));
      const int j0 = std::max(0, static_cast<int>(std::floor((c.y - r) / g.spacing.y)));
      const int j1 = std::min(g.dims.y - 1, static_cast<int>(std::ceil((c.y + r) / g.spacing.y)));
      for (int j = j0; j <= j1; ++j) {
        const double dy = j * g.spacing.y - c.y;
        for (int i = i0; i <= i1; ++i) {
          const double dx = i * g.spacing.x - c.x;
          const double d2 = dx * dx + dy * dy + dz * dz;
          const std::size_t at =
              static_cast<std::size_t>(i) + static_cast<std::size_t>(j) * g.dims.x;
          if (d2 < best_d2[at]) {
            best_d2[at] = d2;
            best_n[at] = static_cast<int>(n);
          }
        }
      }
    }
    float* out = volume.samples().data() + slice * static_cast<std::size_t>(k);
    for (int j = 0; j < g.dims.y; ++j) {
      for (int i = 0; i < g.dims.x; ++i) {
        const std::size_t at = static_cast<std::size_t>(i) + static_cast<std::size_t>(j) * g.dims.x;
        // Body: an ellipse filling most of the slice; air outside it.
        const double bx = (i * g.spacing.x - 0.5 * extent.x) / (0.47 * extent.x);
        const double by = (j * g.spacing.y - 0.5 * extent.y) / (0.40 * extent.y);
        const double body_mm =
            (1.0 - std::sqrt(bx * bx + by * by)) * 0.42 * extent.x;  // ~ mm inside
        double hu = -1000.0 + 1040.0 / (1.0 + std::exp(-body_mm / 0.6));
        if (best_n[at] >= 0) {
          const double wall_mm =
              radius_at(arc[static_cast<std::size_t>(best_n[at])]) - std::sqrt(best_d2[at]);
          hu += (-1000.0 - hu) / (1.0 + std::exp(-wall_mm / 0.6));  // air inside the tube
        }
        Rng rng(params.seed, static_cast<std::uint64_t>(k), at);
        out[at] = static_cast<float>(hu + 20.0 * rng.normal());
      }
    }
  });
  return volume;
}

const Volume& bench_volume() {
  static const Volume volume = make_colon_like_volume(ColonLikeParams{});
  return volume;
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
