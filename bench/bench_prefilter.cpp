// Curvature noise on the phantom with and without a volume pre-filter (thesis §2.2.2):
// the RMS error of the volumetric shape index and curvedness (features/shape_index.h,
// σ of [curvature], default 1 mm) at the vertices of the noise-free phantom's −650 HU
// surface, against the noise-free volume's values at the same points. Rows: the noisy
// phantom as generated (noise σ 20 HU), after the default gradient and curvature
// anisotropic diffusion (src/prefilter), after a Gaussian pre-filter (the thesis's
// alternative, features/gaussian_smooth.h), and the noise-free phantom diffused (the bias
// of the filter alone). Wall and process CPU time of each filter. Run:
//   bench_prefilter [--size small|default] [--stride N] [--sigma MM] [--iterations N] [--conductance K]
// (--stride: every N-th vertex is evaluated, default 4; --iterations, --conductance:
// the diffusion's, default those of AnisotropicDiffusionParams.)

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <tbb/parallel_for.h>

#include "bench/process_cpu.h"
#include "features/gaussian_smooth.h"
#include "features/shape_index.h"
#include "meshing/marching_cubes.h"
#include "src/phantom/phantom.h"
#include "src/prefilter/anisotropic_diffusion.h"

namespace colonray {
namespace {

struct Timed {
  Volume volume;
  double wall_s = 0.0, cpu_s = 0.0;
};

template <typename F>
Timed timed(F f) {
  const double cpu = process_cpu_seconds();
  const auto start = std::chrono::steady_clock::now();
  Timed t{f(), 0.0, 0.0};
  t.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  t.cpu_s = process_cpu_seconds() - cpu;
  return t;
}

std::vector<CurvatureSample> curvature_at(const Volume& v, const std::vector<glm::dvec3>& points, double sigma) {
  VolumetricCurvatureOptions o;
  o.sigma_mm = sigma;
  const VolumetricCurvature c(v, o);
  std::vector<CurvatureSample> out(points.size());
  tbb::parallel_for(std::size_t{0}, points.size(), [&](std::size_t i) { out[i] = c.at(points[i]); });
  return out;
}

void row(const char* name, const std::vector<CurvatureSample>& ref, const std::vector<CurvatureSample>& got,
         double wall_s, double cpu_s) {
  double cv = 0.0, si = 0.0, cv_rel = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < ref.size(); ++i) {
    if (!ref[i].defined || !got[i].defined) continue;
    const double dcv = got[i].curvedness - ref[i].curvedness;
    cv += dcv * dcv;
    si += std::pow(got[i].shape_index - ref[i].shape_index, 2);
    cv_rel += std::abs(dcv) / std::max(ref[i].curvedness, 1e-3);
    ++n;
  }
  std::printf("| %-36s | %.4f | %.4f | %5.1f %% | %6.2f s | %6.2f s |\n", name, std::sqrt(cv / n), std::sqrt(si / n),
              100.0 * cv_rel / n, wall_s, cpu_s);
}

}  // namespace
}  // namespace colonray

int main(int argc, char** argv) {
  using namespace colonray;
  PhantomSize size = PhantomSize::kDefault;
  std::size_t stride = 4;
  double sigma = 1.0;
  AnisotropicDiffusionParams gradient;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--size")) size = parse_phantom_size(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--stride")) stride = std::stoul(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--sigma")) sigma = std::stod(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--iterations")) gradient.iterations = std::stoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--conductance")) gradient.conductance = std::stod(argv[i + 1]);
    else {
      std::fprintf(stderr, "usage: bench_prefilter [--size small|default] [--stride N] [--sigma MM] "
                           "[--iterations N] [--conductance K]\n");
      return 2;
    }
  }
  PhantomParams params;
  params.size = size;
  params.seed = 1;
  const Volume noisy = make_phantom(params).volume;
  params.noise_sigma_hu = 0.0;
  const Volume clean = make_phantom(params).volume;
  const IsoSurface surface = marching_cubes(clean, MarchingCubesOptions{});
  std::vector<glm::dvec3> points;
  for (std::size_t i = 0; i < surface.positions.size(); i += std::max<std::size_t>(stride, 1)) {
    points.push_back(surface.positions[i]);
  }
  std::printf("phantom %s, %d x %d x %d, noise 20 HU; %zu surface points (every %zu-th vertex of the noise-free "
              "surface); curvature sigma %.2f mm; diffusion: %d iterations, conductance %.2f\n\n",
              std::string(phantom_size_name(size)).c_str(), clean.dims().x, clean.dims().y, clean.dims().z,
              points.size(), stride, sigma, gradient.iterations, gradient.conductance);
  std::printf("| volume | CV RMS error (mm⁻¹) | SI RMS error | mean relative CV error | filter wall | filter CPU |\n");
  std::printf("|---|---|---|---|---|---|\n");
  const auto ref = curvature_at(clean, points, sigma);
  row("noisy (no pre-filter)", ref, curvature_at(noisy, points, sigma), 0.0, 0.0);
  const Timed g = timed([&] { return anisotropic_diffusion(noisy, gradient); });
  row("gradient anisotropic diffusion", ref, curvature_at(g.volume, points, sigma), g.wall_s, g.cpu_s);
  AnisotropicDiffusionParams curvature = gradient;
  curvature.method = DiffusionMethod::kCurvature;
  const Timed c = timed([&] { return anisotropic_diffusion(noisy, curvature); });
  row("curvature anisotropic diffusion", ref, curvature_at(c.volume, points, sigma), c.wall_s, c.cpu_s);
  const Timed s = timed([&] { return gaussian_smooth(noisy, 1.0); });
  row("Gaussian pre-filter, sigma 1 mm", ref, curvature_at(s.volume, points, sigma), s.wall_s, s.cpu_s);
  const Timed b = timed([&] { return anisotropic_diffusion(clean, gradient); });
  row("noise-free, gradient diffusion (bias)", ref, curvature_at(b.volume, points, sigma), b.wall_s, b.cpu_s);
  return 0;
}
