#include "features/distance_transform.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>

#include "src/core/errors.h"

namespace colonray {

namespace {

// Hand-written rather than ITK's SignedMaurerDistanceMapImageFilter: ITK is linked only
// into src/io (features stays free of it, DESIGN.md), and the separable transform is a
// few dozen lines, exact, and parallel over lines with output independent of the
// thread count.

constexpr double kInf = std::numeric_limits<double>::infinity();
// Lines gathered side by side for the y and z passes: 16 floats are one cache line, so
// a strided pass reads whole lines instead of one float a line.
constexpr int kBlock = 16;

// Scratch for one 1D transform of n samples: the lower envelope of parabolas.
struct Envelope {
  std::vector<int> v;        // sample index of each parabola in the envelope
  std::vector<double> base;  // its height f[v]
  std::vector<double> z;     // boundaries between consecutive parabolas, mm
  explicit Envelope(int n)
      : v(static_cast<std::size_t>(n)), base(static_cast<std::size_t>(n)),
        z(static_cast<std::size_t>(n) + 1) {}
};

// d[q] = min_p ((q − p)·h)² + f[p] over samples p with finite f; +inf if there are none.
// f and d may alias (the envelope keeps its own copy of the heights).
void transform_1d(const double* f, double* d, int n, double h, Envelope& env) {
  int k = -1;
  for (int q = 0; q < n; ++q) {
    if (!std::isfinite(f[q])) continue;
    const double xq = q * h;
    const double fq = f[q];
    if (k < 0) {
      k = 0;
      env.v[0] = q;
      env.base[0] = fq;
      env.z[0] = -kInf;
      env.z[1] = kInf;
      continue;
    }
    double s = 0.0;
    while (true) {
      const std::size_t kk = static_cast<std::size_t>(k);
      const double xp = env.v[kk] * h;
      s = ((fq + xq * xq) - (env.base[kk] + xp * xp)) / (2.0 * (xq - xp));
      // z[0] is -inf, so k never drops below 0.
      if (s <= env.z[kk]) {
        --k;
      } else {
        break;
      }
    }
    ++k;
    const std::size_t kk = static_cast<std::size_t>(k);
    env.v[kk] = q;
    env.base[kk] = fq;
    env.z[kk] = s;
    env.z[kk + 1] = kInf;
  }
  if (k < 0) {
    std::fill(d, d + n, kInf);
    return;
  }
  std::size_t m = 0;
  for (int q = 0; q < n; ++q) {
    const double xq = q * h;
    while (env.z[m + 1] < xq) ++m;
    const double dx = xq - env.v[m] * h;
    d[q] = dx * dx + env.base[m];
  }
}

// A line whose samples are all 0 is all background (after any pass a sample is 0
// exactly on a background voxel) and stays all 0: most lines of a lumen's bounding box
// are like that, so they are skipped.
bool all_zero(const double* line, int n) {
  for (int q = 0; q < n; ++q) {
    if (line[q] != 0.0) return false;
  }
  return true;
}

// One pass along `axis` (0, 1, 2) of the squared distance in `field` (in place). The
// field is stored as float (mm², 7 significant digits); each line is transformed in
// double.
void pass(std::vector<float>& field, const glm::ivec3& dims, int axis, double h) {
  const std::size_t nx = static_cast<std::size_t>(dims.x);
  const std::size_t nxy = nx * static_cast<std::size_t>(dims.y);
  const int n = dims[axis];
  if (axis == 0) {
    const int rows = dims.y * dims.z;
    tbb::parallel_for(tbb::blocked_range<int>(0, rows), [&](const tbb::blocked_range<int>& r) {
      Envelope env(n);
      std::vector<double> line(static_cast<std::size_t>(n));
      for (int row = r.begin(); row != r.end(); ++row) {
        float* base = field.data() + static_cast<std::size_t>(row) * nx;
        std::copy(base, base + n, line.begin());
        if (all_zero(line.data(), n)) continue;
        transform_1d(line.data(), line.data(), n, h, env);
        std::copy(line.begin(), line.end(), base);
      }
    });
    return;
  }
  // Lines along y (or z) are indexed by (x, z) (or (x, y)); blocks of kBlock x values.
  const std::size_t stride = axis == 1 ? nx : nxy;
  const int outer = axis == 1 ? dims.z : dims.y;
  const std::size_t outer_stride = axis == 1 ? nxy : nx;
  const int x_blocks = (dims.x + kBlock - 1) / kBlock;
  tbb::parallel_for(tbb::blocked_range2d<int>(0, outer, 0, x_blocks),
                    [&](const tbb::blocked_range2d<int>& r) {
    Envelope env(n);
    std::vector<float> gathered(static_cast<std::size_t>(n) * kBlock);
    std::vector<double> line(static_cast<std::size_t>(n));
    for (int o = r.rows().begin(); o != r.rows().end(); ++o) {
      for (int b = r.cols().begin(); b != r.cols().end(); ++b) {
        const int x0 = b * kBlock;
        const int width = std::min(kBlock, dims.x - x0);
        float* base = field.data() + static_cast<std::size_t>(o) * outer_stride + static_cast<std::size_t>(x0);
        for (int q = 0; q < n; ++q) {
          const float* src = base + static_cast<std::size_t>(q) * stride;
          std::copy(src, src + width, gathered.begin() + static_cast<std::ptrdiff_t>(q) * kBlock);
        }
        bool changed = false;
        for (int w = 0; w < width; ++w) {
          for (int q = 0; q < n; ++q) {
            line[static_cast<std::size_t>(q)] = gathered[static_cast<std::size_t>(q) * kBlock + static_cast<std::size_t>(w)];
          }
          if (all_zero(line.data(), n)) continue;
          transform_1d(line.data(), line.data(), n, h, env);
          for (int q = 0; q < n; ++q) {
            gathered[static_cast<std::size_t>(q) * kBlock + static_cast<std::size_t>(w)] =
                static_cast<float>(line[static_cast<std::size_t>(q)]);
          }
          changed = true;
        }
        if (!changed) continue;
        for (int q = 0; q < n; ++q) {
          float* dst = base + static_cast<std::size_t>(q) * stride;
          std::copy(gathered.begin() + static_cast<std::ptrdiff_t>(q) * kBlock,
                    gathered.begin() + static_cast<std::ptrdiff_t>(q) * kBlock + width, dst);
        }
      }
    }
  });
}

void validate(std::span<const std::uint8_t> mask, const glm::ivec3& dims, const glm::dvec3& spacing) {
  if (dims.x <= 0 || dims.y <= 0 || dims.z <= 0) {
    throw InvalidInput(concat("distance transform: dimensions ", dims.x, " x ", dims.y, " x ",
                              dims.z, " are not positive"));
  }
  const std::size_t count = static_cast<std::size_t>(dims.x) * static_cast<std::size_t>(dims.y) *
                            static_cast<std::size_t>(dims.z);
  if (mask.size() != count) {
    throw InvalidInput(concat("distance transform: mask has ", mask.size(), " voxels; expected ",
                              dims.x, " x ", dims.y, " x ", dims.z, " = ", count));
  }
  for (int a = 0; a < 3; ++a) {
    if (!(spacing[a] > 0.0) || !std::isfinite(spacing[a])) {
      throw InvalidInput(concat("distance transform: spacing ", spacing[a], " mm along axis ", a,
                                "; expected a positive finite value"));
    }
  }
}

}  // namespace

std::vector<float> squared_distance_to_background_mm2(std::span<const std::uint8_t> mask,
                                                      const glm::ivec3& dims,
                                                      const glm::dvec3& spacing_mm) {
  validate(mask, dims, spacing_mm);
  // Pass 0: background 0, foreground +inf. Passes 1-3: x, y, z, each line in double
  // (the parabola intersections), stored as float between passes.
  std::vector<float> field(mask.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, mask.size(), 1 << 16),
                    [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      field[i] = mask[i] ? std::numeric_limits<float>::infinity() : 0.0f;
    }
  });
  for (int axis = 0; axis < 3; ++axis) pass(field, dims, axis, spacing_mm[axis]);
  return field;
}

std::vector<float> distance_to_background_mm(std::span<const std::uint8_t> mask,
                                             const glm::ivec3& dims, const glm::dvec3& spacing_mm) {
  std::vector<float> d = squared_distance_to_background_mm2(mask, dims, spacing_mm);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, d.size(), 1 << 16),
                    [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) d[i] = std::sqrt(d[i]);
  });
  return d;
}

}  // namespace colonray
