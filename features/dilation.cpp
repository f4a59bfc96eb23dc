#include "features/dilation.h"

#include <algorithm>
#include <cmath>
#include <array>
#include <cstdint>
#include <numbers>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/gaussian.h"

namespace colonray {

namespace {

void validate_splat(const GaussianSplatParams& p) {
  if (!std::isfinite(p.box_mm) || !(p.box_mm > 0.0)) {
    throw InvalidInput(concat("dilation: Gaussian box of ", p.box_mm, " mm; expected a positive, finite edge"));
  }
  if (!std::isfinite(p.sigma_mm) || !(p.sigma_mm > 0.0) || p.sigma_mm > 50.0) {
    throw InvalidInput(concat("dilation: Gaussian sigma of ", p.sigma_mm, " mm; expected (0, 50]"));
  }
  if (!std::isfinite(p.peak_hu)) {
    throw InvalidInput(concat("dilation: Gaussian peak of ", p.peak_hu, " HU is not finite"));
  }
}

// The box's half edge in samples of spacing s, a hair over so that a box of exactly 2r + 1
// samples (the thesis's 9 at its 0.78 mm: a half edge of 4.5 samples) keeps its last ones
// despite rounding.
double half_box_samples(const GaussianSplatParams& p, double s) { return 0.5 * p.box_mm / s * (1.0 + 1e-12); }

}  // namespace

glm::ivec3 splat_reach(const GaussianSplatParams& params, const glm::dvec3& spacing) {
  validate_splat(params);
  glm::ivec3 r{0};
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(spacing[a]) || !(spacing[a] > 0.0)) {
      throw InvalidInput(concat("dilation: spacing of ", spacing[a], " mm"));
    }
    const double reach = std::floor(half_box_samples(params, spacing[a]));
    if (reach > 15.0) {
      throw InvalidInput(concat("dilation: a Gaussian box of ", params.box_mm, " mm covers ", 2.0 * reach + 1.0,
                                " samples at a spacing of ", spacing[a], " mm; at most 31"));
    }
    r[a] = static_cast<int>(reach);
  }
  return r;
}

double splat_value(const GaussianSplatParams& params, const glm::dvec3& offset_mm) {
  validate_splat(params);
  const double half = 0.5 * params.box_mm * (1.0 + 1e-12);
  if (std::abs(offset_mm.x) > half || std::abs(offset_mm.y) > half || std::abs(offset_mm.z) > half) return 0.0;
  return params.peak_hu * std::exp(-glm::dot(offset_mm, offset_mm) / (2.0 * params.sigma_mm * params.sigma_mm));
}

namespace {

void check_seeds(const Volume& volume, std::span<const std::size_t> seeds) {
  for (std::size_t s = 0; s < seeds.size(); ++s) {
    if (seeds[s] >= volume.size()) {
      throw InvalidInput(concat("dilation: seed ", s, " is voxel ", seeds[s], " of a grid of ",
                                volume.size(), " voxels"));
    }
    if (s > 0 && seeds[s] <= seeds[s - 1]) {
      throw InvalidInput(concat("dilation: seeds are not strictly ascending at ", s, " (voxel ",
                                seeds[s], " after ", seeds[s - 1], ")"));
    }
  }
}

// A separable kernel: per axis a profile of 2 r + 1 factors, centred.
struct SeparableKernel {
  std::array<std::vector<double>, 3> g;
  glm::ivec3 r{0};
};

// Adds weight(n) · gx·gy·gz around seed n to the volume; returns the largest total added.
template <typename Weight>
double splat_seeds(Volume& volume, std::span<const std::size_t> seeds, const SeparableKernel& kernel,
                   Weight weight) {
  if (seeds.empty()) return 0.0;
  const glm::ivec3 d = volume.dims();
  const std::size_t nx = static_cast<std::size_t>(d.x);
  const std::size_t nxy = nx * static_cast<std::size_t>(d.y);
  const glm::ivec3 r = kernel.r;
  const std::vector<double>& gx = kernel.g[0];
  const std::vector<double>& gy = kernel.g[1];
  const std::vector<double>& gz = kernel.g[2];
  float* samples = volume.samples().data();

  const int z_first = static_cast<int>(seeds.front() / nxy);
  const int z_last = static_cast<int>(seeds.back() / nxy);
  const int k_begin = std::max(0, z_first - r.z);
  const int k_end = std::min(d.z - 1, z_last + r.z) + 1;
  // Each task owns whole output slices and adds the seeds of slices k - r..k + r in seed
  // order, so every sample receives its contributions in the same order on any schedule.
  // One slice buffer per thread, reused: only the rectangle in use is cleared and read.
  tbb::enumerable_thread_specific<std::vector<float>> buffers([nxy] { return std::vector<float>(nxy); });
  return tbb::parallel_reduce(
      tbb::blocked_range<int>(k_begin, k_end, 1), 0.0,
      [&](const tbb::blocked_range<int>& range, double max_raise) {
        std::vector<float>& raise = buffers.local();
        for (int k = range.begin(); k != range.end(); ++k) {
          const std::size_t lo_index = static_cast<std::size_t>(std::max(0, k - r.z)) * nxy;
          const std::size_t hi_index = static_cast<std::size_t>(std::min(d.z - 1, k + r.z) + 1) * nxy;
          const auto lo = std::lower_bound(seeds.begin(), seeds.end(), lo_index);
          const auto hi = std::lower_bound(lo, seeds.end(), hi_index);
          if (lo == hi) continue;
          // Only the rectangle the seeds reach is cleared, raised and added.
          auto decode = [&](std::size_t s, int& sx, int& sy, int& sz) {
            sz = static_cast<int>(s / nxy);
            const std::size_t rem = s - static_cast<std::size_t>(sz) * nxy;
            sy = static_cast<int>(rem / nx);
            sx = static_cast<int>(rem - static_cast<std::size_t>(sy) * nx);
          };
          int bx0 = d.x, bx1 = -1, by0 = d.y, by1 = -1;
          for (auto it = lo; it != hi; ++it) {
            int sx, sy, sz;
            decode(*it, sx, sy, sz);
            bx0 = std::min(bx0, sx);
            bx1 = std::max(bx1, sx);
            by0 = std::min(by0, sy);
            by1 = std::max(by1, sy);
          }
          bx0 = std::max(0, bx0 - r.x);
          bx1 = std::min(d.x - 1, bx1 + r.x);
          by0 = std::max(0, by0 - r.y);
          by1 = std::min(d.y - 1, by1 + r.y);
          for (int y = by0; y <= by1; ++y) {
            std::fill(raise.begin() + static_cast<std::ptrdiff_t>(nx * static_cast<std::size_t>(y)) + bx0,
                      raise.begin() + static_cast<std::ptrdiff_t>(nx * static_cast<std::size_t>(y)) + bx1 + 1, 0.0f);
          }
          for (auto it = lo; it != hi; ++it) {
            int sx, sy, sz;
            decode(*it, sx, sy, sz);
            const double wz = weight(static_cast<std::size_t>(it - seeds.begin())) *
                              gz[static_cast<std::size_t>(k - sz + r.z)];
            const int y0 = std::max(0, sy - r.y), y1 = std::min(d.y - 1, sy + r.y);
            const int x0 = std::max(0, sx - r.x), x1 = std::min(d.x - 1, sx + r.x);
            for (int y = y0; y <= y1; ++y) {
              const double wzy = wz * gy[static_cast<std::size_t>(y - sy + r.y)];
              float* line = raise.data() + nx * static_cast<std::size_t>(y);
              for (int x = x0; x <= x1; ++x) {
                line[x] += static_cast<float>(wzy * gx[static_cast<std::size_t>(x - sx + r.x)]);
              }
            }
          }
          float* slice = samples + static_cast<std::size_t>(k) * nxy;
          for (int y = by0; y <= by1; ++y) {
            const std::size_t row = nx * static_cast<std::size_t>(y);
            for (int x = bx0; x <= bx1; ++x) {
              const float add = raise[row + static_cast<std::size_t>(x)];
              slice[row + static_cast<std::size_t>(x)] += add;
              max_raise = std::max(max_raise, static_cast<double>(std::abs(add)));
            }
          }
        }
        return max_raise;
      },
      [](double a, double b) { return std::max(a, b); });
}

// The kernel of a contrast splat on a grid: σ in mm, reach_sigmas · σ along each axis.
SeparableKernel contrast_kernel(const ContrastSplatParams& p, const glm::dvec3& spacing) {
  SeparableKernel k;
  for (int a = 0; a < 3; ++a) {
    k.r[a] = std::max(0, static_cast<int>(std::ceil(p.reach_sigmas * p.sigma_mm / spacing[a])));
    k.g[static_cast<std::size_t>(a)] = gaussian_weights(k.r[a], p.sigma_mm, spacing[a]);
  }
  return k;
}

}  // namespace

double add_gaussians(Volume& volume, std::span<const std::size_t> seeds,
                     const GaussianSplatParams& params) {
  const glm::dvec3 spacing = volume.geometry().spacing;
  SeparableKernel kernel;
  kernel.r = splat_reach(params, spacing);
  check_seeds(volume, seeds);
  for (int a = 0; a < 3; ++a) {
    kernel.g[static_cast<std::size_t>(a)] = gaussian_weights(kernel.r[a], params.sigma_mm, spacing[a]);
  }
  return splat_seeds(volume, seeds, kernel, [&](std::size_t) { return params.peak_hu; });
}

namespace {

void validate_contrast_splat(const ContrastSplatParams& p) {
  if (!std::isfinite(p.sigma_mm) || !(p.sigma_mm > 0.0) || p.sigma_mm > 50.0) {
    throw InvalidInput(concat("dilation: Gaussian sigma of ", p.sigma_mm, " mm; expected (0, 50]"));
  }
  if (!std::isfinite(p.reach_sigmas) || p.reach_sigmas < 1.0 || p.reach_sigmas > 6.0) {
    throw InvalidInput(concat("dilation: kernel reach of ", p.reach_sigmas, " sigmas; expected 1 to 6"));
  }
  if (!std::isfinite(p.gain) || p.gain < 0.0) {
    throw InvalidInput(concat("dilation: gain ", p.gain, "; expected a finite value >= 0"));
  }
}

}  // namespace

double contrast_splat_centre_hu(const ContrastSplatParams& p, double excess_hu, double sheet_mm) {
  return p.gain * excess_hu * sheet_mm / (std::sqrt(2.0 * std::numbers::pi) * p.sigma_mm);
}

double add_contrast_gaussians(Volume& volume, std::span<const std::size_t> seeds,
                              std::span<const float> excess_hu, const ContrastSplatParams& params) {
  validate_contrast_splat(params);
  check_seeds(volume, seeds);
  if (excess_hu.size() != seeds.size()) {
    throw InvalidInput(concat("dilation: ", excess_hu.size(), " contrast amounts for ", seeds.size(), " seeds"));
  }
  const SeparableKernel kernel = contrast_kernel(params, volume.geometry().spacing);
  double sum = 1.0;
  for (const auto& g : kernel.g) {
    double s = 0.0;
    for (const double v : g) s += v;
    sum *= s;
  }
  const double scale = params.gain / sum;
  return splat_seeds(volume, seeds, kernel, [&](std::size_t n) {
    return scale * std::max(0.0, static_cast<double>(excess_hu[n]));
  });
}

std::vector<std::size_t> dilation_seeds(const Volume& volume, const WallMasks& masks,
                                        std::span<const float> filtered_wall_values, float threshold_hu,
                                        std::size_t* wall_voxels, std::vector<float>* seed_values) {
  if (masks.geometry.dims != volume.dims() || masks.layer.size() != volume.size()) {
    throw InvalidInput(concat("dilation: wall masks of ", masks.geometry.dims.x, " x ",
                              masks.geometry.dims.y, " x ", masks.geometry.dims.z,
                              " voxels given for a volume of ", volume.dims().x, " x ",
                              volume.dims().y, " x ", volume.dims().z));
  }
  if (!std::isfinite(threshold_hu)) {
    throw InvalidInput(concat("dilation: threshold ", threshold_hu, " HU is not finite"));
  }
  const bool filtered = !filtered_wall_values.empty();
  const float* samples = volume.samples().data();

  // Seeds in ascending order: wall voxels counted per row, prefix-summed (the index into
  // the filtered values), then rows in chunks in parallel, concatenated in chunk order.
  const glm::ivec3 d = volume.dims();
  const std::size_t nx = static_cast<std::size_t>(d.x);
  const std::size_t rows = static_cast<std::size_t>(d.y) * static_cast<std::size_t>(d.z);
  std::vector<std::size_t> offset(rows + 1, 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows, 64),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t row = range.begin(); row != range.end(); ++row) {
                        const std::uint8_t* line = masks.layer.data() + row * nx;
                        offset[row + 1] = nx - static_cast<std::size_t>(std::count(line, line + nx, std::uint8_t{0}));
                      }
                    });
  for (std::size_t row = 0; row < rows; ++row) offset[row + 1] += offset[row];
  const std::size_t wall = offset[rows];
  if (filtered && filtered_wall_values.size() != wall) {
    throw InvalidInput(concat("dilation: ", filtered_wall_values.size(), " filtered values given for ", wall,
                              " wall voxels"));
  }
  const std::size_t grain = 256;
  std::vector<std::vector<std::size_t>> parts((rows + grain - 1) / grain);
  std::vector<std::vector<float>> part_values(seed_values ? parts.size() : 0);
  tbb::parallel_for(std::size_t{0}, parts.size(), [&](std::size_t c) {
    for (std::size_t row = c * grain; row < std::min(rows, (c + 1) * grain); ++row) {
      if (offset[row + 1] == offset[row]) continue;
      std::size_t k = offset[row];
      for (std::size_t i = row * nx; i < (row + 1) * nx; ++i) {
        if (masks.layer[i] == 0) continue;
        const float value = filtered ? filtered_wall_values[k] : samples[i];
        ++k;
        if (value > threshold_hu) {
          parts[c].push_back(i);
          if (seed_values) part_values[c].push_back(value);
        }
      }
    }
  });
  std::vector<std::size_t> seeds;
  for (const auto& part : parts) seeds.insert(seeds.end(), part.begin(), part.end());
  if (seed_values) {
    seed_values->clear();
    for (const auto& part : part_values) seed_values->insert(seed_values->end(), part.begin(), part.end());
  }
  if (wall_voxels) *wall_voxels = wall;
  return seeds;
}

Volume dilate_lesions(const Volume& volume, const WallMasks& masks, const DilationParams& params,
                      DilationReport* report) {
  if (masks.geometry.dims != volume.dims() || masks.layer.size() != volume.size()) {
    throw InvalidInput(concat("dilation: wall masks of ", masks.geometry.dims.x, " x ",
                              masks.geometry.dims.y, " x ", masks.geometry.dims.z,
                              " voxels given for a volume of ", volume.dims().x, " x ",
                              volume.dims().y, " x ", volume.dims().z));
  }
  if (!std::isfinite(params.threshold_hu)) {
    throw InvalidInput(concat("dilation: threshold ", params.threshold_hu, " HU is not finite"));
  }
  if (params.amplitude == DilationAmplitude::kPerSeed) {
    splat_reach(params.splat, volume.geometry().spacing);
  } else {
    validate_contrast_splat(params.contrast);
  }
  // Filtered values of the wall voxels in raster order (no copy of the volume).
  std::vector<float> filtered;
  if (params.filter_wall) filtered = masked_wall_filter_values(volume, masks, params.filter);
  std::size_t wall = 0;
  std::vector<float> values;
  const std::vector<std::size_t> seeds = dilation_seeds(volume, masks, filtered, params.threshold_hu, &wall,
                                                        params.amplitude == DilationAmplitude::kContrast ? &values
                                                                                                         : nullptr);
  filtered = std::vector<float>();

  Volume out = volume;
  double max_raise = 0.0;
  if (params.amplitude == DilationAmplitude::kPerSeed) {
    max_raise = add_gaussians(out, seeds, params.splat);
  } else {
    for (float& v : values) v -= params.threshold_hu;
    max_raise = add_contrast_gaussians(out, seeds, values, params.contrast);
  }
  if (report) {
    report->wall_voxels = wall;
    report->seed_voxels = seeds.size();
    report->max_raise_hu = max_raise;
  }
  return out;
}

double displacement_at(const Volume& original, const glm::dvec3& point, const glm::dvec3& normal, float iso,
                       const DisplacementParams& params, bool* unresolved) {
  const VolumeGeometry& geo = original.geometry();
  const double step = params.step_mm > 0.0 ? params.step_mm : 0.25 * geo.min_spacing();
  const double max_t = params.max_distance_mm;
  const glm::dmat3 voxel_from_world_linear = glm::inverse(geo.linear_world_from_voxel());
  if (unresolved) *unresolved = false;
  const double len = glm::length(normal);
  if (!(len > 0.0) || !std::isfinite(len)) return 0.0;
  const glm::dvec3 n = normal / len;
  // Index-space start and direction of the probe p - t n.
  const glm::dvec3 p0 = voxel_from_world_linear * (point - geo.origin);
  const glm::dvec3 dir = voxel_from_world_linear * (-n);
  auto g = [&](double t) { return static_cast<double>(original.sample_trilinear(p0 + t * dir)) - iso; };
  if (g(0.0) >= 0.0) return 0.0;
  double t_lo = 0.0, t_hi = -1.0;
  for (double t = step;; t += step) {
    const double tt = std::min(t, max_t);
    if (g(tt) >= 0.0) {
      t_hi = tt;
      break;
    }
    t_lo = tt;
    if (tt >= max_t) break;
  }
  if (t_hi < 0.0) {
    if (unresolved) *unresolved = true;
    return max_t;
  }
  // Bisection on the bracket [t_lo, t_hi] with g(t_lo) < 0 <= g(t_hi).
  while (t_hi - t_lo > 1e-4) {
    const double mid = 0.5 * (t_lo + t_hi);
    (g(mid) >= 0.0 ? t_hi : t_lo) = mid;
  }
  return 0.5 * (t_lo + t_hi);
}

DisplacementReport compute_displacement(const Volume& original, SurfaceMesh& dilated_surface,
                                        float iso, const DisplacementParams& params) {
  if (!std::isfinite(iso)) {
    throw InvalidInput(concat("displacement: iso-value ", iso, " HU is not finite"));
  }
  if (!std::isfinite(params.max_distance_mm) || params.max_distance_mm < 0.0) {
    throw InvalidInput(concat("displacement: max_distance_mm ", params.max_distance_mm,
                              "; expected a finite value >= 0"));
  }
  if (!std::isfinite(params.step_mm) || params.step_mm < 0.0) {
    throw InvalidInput(
        concat("displacement: step_mm ", params.step_mm, "; expected a finite value >= 0"));
  }
  const auto handle =
      ensure_vertex_property<float>(dilated_surface, vertex_property::kDisplacement);
  const std::size_t nv = dilated_surface.n_vertices();

  struct Acc {
    std::size_t displaced = 0, unresolved = 0;
    double max_mm = 0.0, sum_mm = 0.0;
  };
  const Acc acc = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, nv, 1024), Acc{},
      [&](const tbb::blocked_range<std::size_t>& range, Acc a) {
        for (std::size_t v = range.begin(); v != range.end(); ++v) {
          const SurfaceMesh::VertexHandle vh(static_cast<int>(v));
          const SurfaceMesh::Point& pp = dilated_surface.point(vh);
          const SurfaceMesh::Normal& nn = dilated_surface.normal(vh);
          bool unresolved = false;
          const double t_hit = displacement_at(original, glm::dvec3(pp[0], pp[1], pp[2]),
                                               glm::dvec3(nn[0], nn[1], nn[2]), iso, params, &unresolved);
          if (unresolved) ++a.unresolved;
          dilated_surface.property(handle, vh) = static_cast<float>(t_hit);
          if (t_hit > 0.01) {
            ++a.displaced;
            a.sum_mm += t_hit;
          }
          a.max_mm = std::max(a.max_mm, t_hit);
        }
        return a;
      },
      [](Acc a, const Acc& b) {
        a.displaced += b.displaced;
        a.unresolved += b.unresolved;
        a.max_mm = std::max(a.max_mm, b.max_mm);
        a.sum_mm += b.sum_mm;
        return a;
      });
  DisplacementReport report;
  report.vertices = nv;
  report.displaced = acc.displaced;
  report.unresolved = acc.unresolved;
  report.max_mm = acc.max_mm;
  report.mean_displaced_mm = acc.displaced ? acc.sum_mm / static_cast<double>(acc.displaced) : 0.0;
  return report;
}

}  // namespace colonray
