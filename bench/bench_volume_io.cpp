// Volume IO throughput: reading and writing a CT-sized volume in every format,
// including colonray's pre-allocation checks (header parsing, the extra decompression
// pass over gzip/zlib streams, the element walk of every DICOM file).
//
// bench_volume_io [--benchmark_filter=...]; the fixture is 256 x 256 x 96 voxels
// (int16 on disk: 12 MiB; float32: 24 MiB), written once into a temporary folder.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "src/io/dicom_series.h"
#include "src/io/volume_io.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

// A tube of air (-1000 HU) in soft tissue (40 HU) with a rim of fat: a colon-like value range.
Volume ct_like_volume() {
  VolumeGeometry g;
  g.dims = {256, 256, 96};
  g.spacing = {0.7, 0.7, 1.0};
  g.origin = {-90.0, -90.0, -500.0};
  Volume v(g, 0.0f);
  for (int k = 0; k < g.dims.z; ++k) {
    for (int j = 0; j < g.dims.y; ++j) {
      for (int i = 0; i < g.dims.x; ++i) {
        const double x = (i - 128.0 + 20.0 * std::sin(k * 0.05)) * 0.7;
        const double y = (j - 128.0) * 0.7;
        const double r = std::sqrt(x * x + y * y);
        v.at(i, j, k) = static_cast<float>(r < 25.0 ? -1000.0 : (r < 32.0 ? 40.0 : -100.0));
      }
    }
  }
  return v;
}

struct Fixture {
  fs::path dir;
  Volume volume;
  Fixture() : dir(fs::temp_directory_path() / ("colonray-bench-io-" + std::to_string(::getpid()))), volume(ct_like_volume()) {
    fs::remove_all(dir);
    fs::create_directories(dir);
    for (const char* file : {"v.nii", "v.nii.gz", "v.nrrd", "v.mha", "v.json"}) {
      write_volume(volume, dir / file, {SampleType::kInt16});
    }
    write_dicom_series(volume, dir / "dicom");
  }
  ~Fixture() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};

Fixture& fixture() {
  static Fixture f;  // built on first use, removed at exit
  return f;
}

const char* const kFiles[] = {"v.nii", "v.nii.gz", "v.nrrd", "v.mha", "v.json"};

void BM_Read(benchmark::State& state) {
  const fs::path path = fixture().dir / kFiles[state.range(0)];
  state.SetLabel(kFiles[state.range(0)]);
  for (auto _ : state) {
    Volume v = read_volume(path);
    benchmark::DoNotOptimize(v.samples().data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(fixture().volume.size() * sizeof(float)));
}
BENCHMARK(BM_Read)->DenseRange(0, 4)->Unit(benchmark::kMillisecond);

void BM_ReadDicomSeries(benchmark::State& state) {
  const fs::path dir = fixture().dir / "dicom";
  for (auto _ : state) {
    Volume v = read_volume(dir);
    benchmark::DoNotOptimize(v.samples().data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(fixture().volume.size() * sizeof(float)));
}
BENCHMARK(BM_ReadDicomSeries)->Unit(benchmark::kMillisecond);

// Only the element walk of the 96 files (what `colonray info` on a folder costs before
// it reads pixels).
void BM_ListDicomSeries(benchmark::State& state) {
  const fs::path dir = fixture().dir / "dicom";
  for (auto _ : state) benchmark::DoNotOptimize(list_dicom_series(dir));
}
BENCHMARK(BM_ListDicomSeries)->Unit(benchmark::kMillisecond);

void BM_Write(benchmark::State& state) {
  const std::string file = std::string("w") + (kFiles[state.range(0)] + 1);
  state.SetLabel(file);
  for (auto _ : state) write_volume(fixture().volume, fixture().dir / file, {SampleType::kInt16});
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(fixture().volume.size() * sizeof(float)));
}
BENCHMARK(BM_Write)->DenseRange(0, 4)->Unit(benchmark::kMillisecond);

void BM_WriteDicomSeries(benchmark::State& state) {
  for (auto _ : state) write_dicom_series(fixture().volume, fixture().dir / "dicom-out");
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(fixture().volume.size() * sizeof(float)));
}
BENCHMARK(BM_WriteDicomSeries)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace colonray

BENCHMARK_MAIN();
