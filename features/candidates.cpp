#include "features/candidates.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <limits>
#include <numbers>

#include <tbb/parallel_for.h>

#include "features/distance_transform.h"
#include "src/core/atomic_file.h"
#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/progress.h"

namespace colonray {

std::string_view candidate_kind_name(CandidateKind kind) {
  switch (kind) {
    case CandidateKind::kContrastCluster:
      return "contrast-cluster";
    case CandidateKind::kContrastElevated:
      return "contrast-elevated";
  }
  throw InvalidInput(concat("candidate kind has the invalid value ", static_cast<int>(kind)));
}

CandidateKind parse_candidate_kind(std::string_view text) {
  if (text == "contrast-cluster") return CandidateKind::kContrastCluster;
  if (text == "contrast-elevated") return CandidateKind::kContrastElevated;
  throw InvalidInput(concat("candidate kind \"", text,
                            "\" is not known; expected contrast-cluster or contrast-elevated"));
}

namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;

double ramp(double x, double a, double b) { return std::clamp((x - a) / (b - a), 0.0, 1.0); }

double median(std::vector<double> values) {
  CHECK(!values.empty());
  const std::size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid), values.end());
  double m = values[mid];
  if (values.size() % 2 == 0) {
    m = 0.5 * (m + *std::max_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid)));
  }
  return m;
}

void validate(const ElevationParams& p) {
  auto positive = [](double v, const char* name) {
    if (!std::isfinite(v) || v <= 0.0) {
      throw InvalidInput(concat("candidates: ", name, " is ", v, "; expected a positive, finite value"));
    }
  };
  positive(p.lumen_radius_mm, "lumen_radius_mm");
  positive(p.ball_radius_mm, "ball_radius_mm");
  positive(p.ring_inner_mm, "ring_inner_mm");
  positive(p.ring_outer_mm, "ring_outer_mm");
  positive(p.probe_range_mm, "probe_range_mm");
  positive(p.step_mm, "step_mm");
  positive(p.contrast_entry_mm, "contrast_entry_mm");
  if (!std::isfinite(p.top_disc_radius_mm) || p.top_disc_radius_mm < 0.0) {
    throw InvalidInput(concat("candidates: top_disc_radius_mm is ", p.top_disc_radius_mm,
                              "; expected a finite value >= 0"));
  }
  if (p.ring_inner_mm >= p.ring_outer_mm) {
    throw InvalidInput(concat("candidates: ring_inner_mm ", p.ring_inner_mm,
                              " must be smaller than ring_outer_mm ", p.ring_outer_mm));
  }
  if (p.ring_angles < 3 || p.ring_radii < 1 || p.min_ring_inliers < 6) {
    throw InvalidInput(concat("candidates: ", p.ring_angles, " ring angles, ", p.ring_radii,
                              " ring radii and ", p.min_ring_inliers,
                              " ring inliers; expected at least 3, 1 and 6"));
  }
  if (!(p.min_elevation_mm < p.full_elevation_mm) ||
      !(p.min_tissue_elevation_mm < p.full_tissue_elevation_mm) ||
      !(p.min_contrast_depth_mm < p.max_contrast_depth_mm) || !(p.elevated_peak_lo_hu < p.elevated_peak_hi_hu) ||
      !std::isfinite(p.max_elevation_mm) || !std::isfinite(p.tissue_threshold_hu)) {
    throw InvalidInput("candidates: the elevation ramps need min < full and finite bounds");
  }
  if (!std::isfinite(p.level_angle_deg) || p.level_angle_deg < 0.0 || p.level_angle_deg > 90.0) {
    throw InvalidInput(concat("candidates: level_angle_deg is ", p.level_angle_deg,
                              "; expected 0 to 90"));
  }
  const double g = glm::length(p.gravity);
  if (!std::isfinite(g) || g < 1e-9) {
    throw InvalidInput("candidates: the gravity vector must be finite and non-zero");
  }
}

// Samples the volume along world lines.
class Prober {
 public:
  Prober(const Volume& volume, float iso, double step)
      : volume_(volume),
        iso_(iso),
        step_(step),
        voxel_from_world_(glm::inverse(volume.geometry().linear_world_from_voxel())),
        origin_(volume.geometry().origin) {}

  double value(const glm::dvec3& world) const {
    return volume_.sample_trilinear(voxel_from_world_ * (world - origin_));
  }

  // The −650 HU surface on the line o + t·n nearest to t = 0 with tissue below and lumen
  // above: from tissue, the first exit upwards; from lumen, the first entry downwards.
  std::optional<double> surface(const glm::dvec3& o, const glm::dvec3& n, double range) const {
    auto f = [&](double t) { return value(o + t * n) - iso_; };
    const bool tissue = f(0.0) >= 0.0;
    const double dir = tissue ? 1.0 : -1.0;
    double inside = 0.0;  // last t on the starting side
    for (double s = step_; s <= range + 1e-12; s += step_) {
      const double t = dir * s;
      const bool t_tissue = f(t) >= 0.0;
      if (t_tissue != tissue) return refine(f, inside, t, tissue);
      inside = t;
    }
    return std::nullopt;
  }

  // Going down (−n) from the surface at t_top: the top of the tissue under the contrast,
  // the first point back at or below `threshold` after the values rose above it. If they
  // do not rise above it within `entry_mm` there is no contrast here and the tissue top is
  // the surface itself; if they stay above it down to t_top − range, that is returned.
  // With half_max_tissue_hu finite, the edge is instead where the values, past their
  // largest value m under the surface, fall below half way from m to that tissue value:
  // the lower edge of the contrast whatever the blur (a wide blur pushes the fixed 100 HU
  // crossing of a thin, bright film a millimetre or more into the lesion under it).
  double tissue_top(const glm::dvec3& o, const glm::dvec3& n, double t_top, double threshold,
                    double entry_mm, double range, double half_max_tissue_hu) const {
    if (std::isfinite(half_max_tissue_hu)) {
      bool entered = false;
      double peak = -std::numeric_limits<double>::infinity(), last = t_top;
      for (double s = step_; s <= range + 1e-12; s += step_) {
        const double t = t_top - s;
        const double v = value(o + t * n);
        if (!entered) {
          if (v > threshold) {
            entered = true;
          } else if (s >= entry_mm) {
            return t_top;
          }
        }
        if (entered) {
          peak = std::max(peak, v);
          const double level = half_max_tissue_hu + 0.5 * (peak - half_max_tissue_hu);
          if (v < level) {
            double hi = last, lo = t;  // at or above the level at hi, below at lo
            for (int it = 0; it < 20; ++it) {
              const double mid = 0.5 * (hi + lo);
              (value(o + mid * n) >= level ? hi : lo) = mid;
            }
            return 0.5 * (hi + lo);
          }
        }
        last = t;
      }
      return t_top - range;
    }
    auto above = [&](double t) { return value(o + t * n) > threshold; };
    bool entered = false;
    double last = t_top;
    for (double s = step_; s <= range + 1e-12; s += step_) {
      const double t = t_top - s;
      const bool a = above(t);
      if (!entered) {
        if (a) {
          entered = true;
        } else if (s >= entry_mm) {
          return t_top;
        }
      } else if (!a) {
        double hi = last, lo = t;  // above at hi, not above at lo
        for (int it = 0; it < 20; ++it) {
          const double mid = 0.5 * (hi + lo);
          (above(mid) ? hi : lo) = mid;
        }
        return 0.5 * (hi + lo);
      }
      last = t;
    }
    return t_top - range;
  }

 private:
  template <typename F>
  static double refine(F& f, double a, double b, bool a_tissue) {
    for (int it = 0; it < 30; ++it) {
      const double mid = 0.5 * (a + b);
      ((f(mid) >= 0.0) == a_tissue ? a : b) = mid;
    }
    return 0.5 * (a + b);
  }

  const Volume& volume_;
  double iso_;
  double step_;
  glm::dmat3 voxel_from_world_;
  glm::dvec3 origin_;
};

// Everything but the lumen (so the air outside the body, removed from the lumen mask,
// counts as tissue: a colon close to the skin keeps its wall) in a box of the volume,
// opened by a ball: the field
// radius − (distance to the eroded tissue), >= 0 exactly inside the opening, sampled at
// the box's voxel centres and interpolated trilinearly.
class OpenedTissue {
 public:
  OpenedTissue(const WallMasks& masks, const glm::dvec3& center, double half_mm, double radius_mm)
      : geometry_(masks.geometry) {
    const glm::ivec3 ci = glm::ivec3(glm::round(geometry_.voxel_from_world(center)));
    for (int a = 0; a < 3; ++a) {
      const int reach = static_cast<int>(std::ceil(half_mm / geometry_.spacing[a]));
      lo_[a] = std::clamp(ci[a] - reach, 0, geometry_.dims[a] - 1);
      const int hi = std::clamp(ci[a] + reach, 0, geometry_.dims[a] - 1);
      dims_[a] = hi - lo_[a] + 1;
    }
    const std::size_t n = static_cast<std::size_t>(dims_.x) * static_cast<std::size_t>(dims_.y) *
                          static_cast<std::size_t>(dims_.z);
    std::vector<std::uint8_t> tissue(n);
    for (int z = 0; z < dims_.z; ++z)
      for (int y = 0; y < dims_.y; ++y)
        for (int x = 0; x < dims_.x; ++x)
          tissue[index(x, y, z)] = masks.lumen[masks.index(x + lo_.x, y + lo_.y, z + lo_.z)] ? 0 : 1;
    // Erosion: tissue farther than the radius from every lumen sample.
    const std::vector<float> to_lumen = distance_to_background_mm(tissue, dims_, geometry_.spacing);
    std::vector<std::uint8_t> not_eroded(n);
    bool any = false;
    for (std::size_t i = 0; i < n; ++i) {
      const bool eroded = tissue[i] && to_lumen[i] > radius_mm;
      not_eroded[i] = eroded ? 0 : 1;
      any = any || eroded;
    }
    valid_ = any;
    if (!any) return;
    // Dilation of the eroded set by the same ball.
    field_ = distance_to_background_mm(not_eroded, dims_, geometry_.spacing);
    for (float& d : field_) d = static_cast<float>(radius_mm) - d;
  }

  bool valid() const { return valid_; }

  double value(const glm::dvec3& world) const {
    const glm::dvec3 p = geometry_.voxel_from_world(world) - glm::dvec3(lo_);
    glm::ivec3 c;
    glm::dvec3 f;
    for (int a = 0; a < 3; ++a) {
      const double x = std::clamp(p[a], 0.0, static_cast<double>(dims_[a] - 1));
      c[a] = std::min(static_cast<int>(std::floor(x)), std::max(dims_[a] - 2, 0));
      f[a] = dims_[a] > 1 ? x - c[a] : 0.0;
    }
    auto at = [&](int dx, int dy, int dz) {
      return static_cast<double>(field_[index(std::min(c.x + dx, dims_.x - 1),
                                              std::min(c.y + dy, dims_.y - 1),
                                              std::min(c.z + dz, dims_.z - 1))]);
    };
    double acc = 0.0;
    for (int k = 0; k < 8; ++k) {
      const int dx = k & 1, dy = (k >> 1) & 1, dz = (k >> 2) & 1;
      acc += (dx ? f.x : 1.0 - f.x) * (dy ? f.y : 1.0 - f.y) * (dz ? f.z : 1.0 - f.z) * at(dx, dy, dz);
    }
    return acc;
  }

  // The opened surface on the line o + t·n nearest to t0: searching upwards from t0 if
  // t0 is inside the opening, downwards otherwise.
  std::optional<double> surface(const glm::dvec3& o, const glm::dvec3& n, double t0, double range,
                                double step) const {
    auto inside = [&](double t) { return value(o + t * n) >= 0.0; };
    const bool start = inside(t0);
    const double dir = start ? 1.0 : -1.0;
    double last = t0;
    for (double s = step; s <= range + 1e-12; s += step) {
      const double t = t0 + dir * s;
      if (inside(t) != start) {
        double a = last, b = t;
        for (int it = 0; it < 30; ++it) {
          const double mid = 0.5 * (a + b);
          (inside(mid) == start ? a : b) = mid;
        }
        return 0.5 * (a + b);
      }
      last = t;
    }
    return std::nullopt;
  }

 private:
  std::size_t index(int x, int y, int z) const {
    return static_cast<std::size_t>(x) +
           static_cast<std::size_t>(dims_.x) *
               (static_cast<std::size_t>(y) + static_cast<std::size_t>(dims_.y) * static_cast<std::size_t>(z));
  }

  const VolumeGeometry& geometry_;
  glm::ivec3 lo_{0}, dims_{0};
  std::vector<float> field_;
  bool valid_ = false;
};

// Least squares h = a + b x + c y + d x² + e x y + f y² by the normal equations, solved by
// Gaussian elimination with partial pivoting (a 6 x 6 system: Eigen is not a dependency
// of colonray_features, and this is all that is needed). Returns false if singular.
bool fit_quadric(const std::vector<std::array<double, 3>>& pts, const std::vector<char>& use,
                 std::array<double, 6>& coef) {
  double m[6][7] = {};
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (!use[i]) continue;
    const double x = pts[i][0], y = pts[i][1], h = pts[i][2];
    const double basis[6] = {1.0, x, y, x * x, x * y, y * y};
    for (int r = 0; r < 6; ++r) {
      for (int c = 0; c < 6; ++c) m[r][c] += basis[r] * basis[c];
      m[r][6] += basis[r] * h;
    }
  }
  for (int col = 0; col < 6; ++col) {
    int pivot = col;
    for (int r = col + 1; r < 6; ++r)
      if (std::abs(m[r][col]) > std::abs(m[pivot][col])) pivot = r;
    if (std::abs(m[pivot][col]) < 1e-9 * (1.0 + std::abs(m[0][0]))) return false;
    if (pivot != col)
      for (int c = 0; c < 7; ++c) std::swap(m[pivot][c], m[col][c]);
    for (int r = 0; r < 6; ++r) {
      if (r == col) continue;
      const double k = m[r][col] / m[col][col];
      for (int c = col; c < 7; ++c) m[r][c] -= k * m[col][c];
    }
  }
  for (int r = 0; r < 6; ++r) coef[static_cast<std::size_t>(r)] = m[r][6] / m[r][r];
  return true;
}

double quadric_at(const std::array<double, 6>& k, double x, double y) {
  return k[0] + k[1] * x + k[2] * y + k[3] * x * x + k[4] * x * y + k[5] * y * y;
}

// The ring and ball for a cluster at scale step `step` (0: from its extent).
ElevationParams scaled_for(const ElevationParams& base, const ContrastCluster& cluster, const VolumeGeometry& g,
                           int step) {
  if (!base.adaptive_scale) return base;
  std::vector<double> d;
  d.reserve(cluster.voxels.size());
  const std::size_t nx = static_cast<std::size_t>(g.dims.x), nxy = nx * static_cast<std::size_t>(g.dims.y);
  for (const std::size_t v : cluster.voxels) {
    const glm::dvec3 ijk(static_cast<double>(v % nx), static_cast<double>(v % nxy / nx), static_cast<double>(v / nxy));
    d.push_back(glm::length(g.world_from_voxel(ijk) - cluster.centroid));
  }
  std::sort(d.begin(), d.end());
  const double extent = d.empty() ? 0.0 : d[std::min(d.size() - 1, static_cast<std::size_t>(0.9 * d.size()))];
  double inner = std::max(base.ring_inner_mm, extent + base.extent_margin_mm);
  for (int s = 0; s < step; ++s) inner *= base.rescale_factor;
  inner = std::min(inner, std::max(base.ring_inner_mm, base.max_scale_mm));
  ElevationParams p = base;
  const double grow = inner - base.ring_inner_mm;
  p.ring_inner_mm = inner;
  p.ring_outer_mm = base.ring_outer_mm + grow;
  p.ball_radius_mm = base.ball_radius_mm + grow;
  p.ring_angles = std::max(base.ring_angles, static_cast<int>(std::ceil(base.ring_angles * inner / base.ring_inner_mm)));
  return p;
}

}  // namespace

double contrast_peak_score(double peak_hu) { return 1.0 - ramp(peak_hu, 400.0, 800.0); }

double elevated_score(const CandidateFeatures& f, double peak_hu, const ElevationParams& p) {
  if (f.fluid_level || !f.elevation_mm || !f.tissue_elevation_mm) return 0.0;
  const double e = *f.elevation_mm;
  const double depth = e - *f.tissue_elevation_mm;
  return (1.0 - ramp(peak_hu, p.elevated_peak_lo_hu, p.elevated_peak_hi_hu)) *
         ramp(*f.tissue_elevation_mm, p.min_tissue_elevation_mm, p.full_tissue_elevation_mm) *
         ramp(e, p.min_elevation_mm, p.full_elevation_mm) *
         (1.0 - ramp(e, p.max_elevation_mm, p.max_elevation_mm + 4.0)) *
         (1.0 - ramp(depth, p.min_contrast_depth_mm, p.max_contrast_depth_mm));
}

CandidateFeatures measure_cluster_shape(const Volume& volume, const WallMasks& masks,
                                        const ContrastCluster& cluster, float iso_hu,
                                        const ElevationParams& params) {
  validate(params);
  if (masks.lumen.size() != volume.size() || masks.geometry.dims != volume.dims()) {
    throw InvalidInput("candidates: the wall masks belong to a volume of another size");
  }
  CandidateFeatures out;
  const VolumeGeometry& g = volume.geometry();
  const glm::dvec3 c = cluster.centroid;

  // 1. Lumen direction: mean offset from c to the lumen voxels within lumen_radius_mm.
  {
    const glm::dmat3 inv = glm::inverse(g.linear_world_from_voxel());
    const glm::dvec3 ci = g.voxel_from_world(c);
    glm::ivec3 lo, hi;
    for (int a = 0; a < 3; ++a) {
      const double reach = params.lumen_radius_mm *
                           std::sqrt(inv[0][a] * inv[0][a] + inv[1][a] * inv[1][a] + inv[2][a] * inv[2][a]);
      lo[a] = std::max(0, static_cast<int>(std::floor(ci[a] - reach)));
      hi[a] = std::min(g.dims[a] - 1, static_cast<int>(std::ceil(ci[a] + reach)));
    }
    glm::dvec3 sum(0.0);
    const double r2 = params.lumen_radius_mm * params.lumen_radius_mm;
    for (int z = lo.z; z <= hi.z; ++z)
      for (int y = lo.y; y <= hi.y; ++y)
        for (int x = lo.x; x <= hi.x; ++x) {
          if (!masks.lumen[masks.index(x, y, z)]) continue;
          const glm::dvec3 d = g.world_from_voxel(glm::dvec3(x, y, z)) - c;
          if (glm::dot(d, d) <= r2) sum += d;
        }
    const double len = glm::length(sum);
    if (!(len > 1e-9)) return out;
    out.lumen_direction = sum / len;
  }
  const glm::dvec3 n = out.lumen_direction;
  const glm::dvec3 up = -glm::normalize(params.gravity);
  const glm::dvec3 helper = std::abs(n.x) < 0.9 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, 1, 0);
  const glm::dvec3 u = glm::normalize(glm::cross(n, helper));
  const glm::dvec3 v = glm::cross(n, u);
  const Prober prober(volume, iso_hu, params.step_mm);

  // 2. The wall a ball can touch: the opened tissue in a box that holds every ball
  // reaching the probes (within ring_outer_mm + probe_range_mm of c).
  const double reach = std::max(params.ring_outer_mm, params.top_disc_radius_mm) + params.probe_range_mm;
  const OpenedTissue opened(masks, c, reach + 2.0 * params.ball_radius_mm, params.ball_radius_mm);
  if (!opened.valid()) return out;

  // 3. The bare wall on the ring: opened-surface heights (folds and stool removed by the
  // ball), fitted by a trimmed quadric; the offset of the −650 HU surface from the opened
  // one where they nearly agree (the bias of the voxel-centred distance transforms).
  std::vector<std::array<double, 3>> ring;
  std::vector<double> agreement;
  for (int ai = 0; ai < params.ring_angles; ++ai) {
    const double phi = 2.0 * std::numbers::pi * ai / params.ring_angles;
    for (int ri = 0; ri < params.ring_radii; ++ri) {
      const double r = params.ring_radii == 1
                           ? params.ring_inner_mm
                           : params.ring_inner_mm + (params.ring_outer_mm - params.ring_inner_mm) *
                                                        ri / (params.ring_radii - 1);
      const double x = r * std::cos(phi), y = r * std::sin(phi);
      const glm::dvec3 o = c + x * u + y * v;
      const std::optional<double> top = prober.surface(o, n, params.probe_range_mm);
      if (!top) continue;
      const std::optional<double> base =
          opened.surface(o, n, *top, params.probe_range_mm, params.step_mm);
      if (!base) continue;
      ring.push_back({x, y, *base});
      if (std::abs(*top - *base) < 1.0) agreement.push_back(*top - *base);
    }
  }
  out.ring_probes = ring.size();
  if (ring.size() < params.min_ring_inliers) return out;
  std::vector<char> use(ring.size(), 1);
  std::array<double, 6> k{};
  bool fitted = false;
  for (int iteration = 0; iteration < 5; ++iteration) {
    if (!fit_quadric(ring, use, k)) break;
    fitted = true;
    std::vector<double> abs_res;
    for (std::size_t i = 0; i < ring.size(); ++i)
      if (use[i]) abs_res.push_back(std::abs(ring[i][2] - quadric_at(k, ring[i][0], ring[i][1])));
    const double scale = 1.4826 * median(abs_res);
    const double hi = std::max(2.0 * scale, 0.75), lo = -std::max(3.0 * scale, 1.5);
    std::vector<char> next(ring.size(), 0);
    std::size_t kept = 0;
    for (std::size_t i = 0; i < ring.size(); ++i) {
      const double res = ring[i][2] - quadric_at(k, ring[i][0], ring[i][1]);
      next[i] = res <= hi && res >= lo;
      kept += next[i] ? 1 : 0;
    }
    if (kept < params.min_ring_inliers || next == use) break;
    use = std::move(next);
  }
  if (!fitted) return out;
  double ss = 0.0;
  std::size_t inliers = 0;
  for (std::size_t i = 0; i < ring.size(); ++i) {
    if (!use[i]) continue;
    const double res = ring[i][2] - quadric_at(k, ring[i][0], ring[i][1]);
    ss += res * res;
    ++inliers;
  }
  out.ring_inliers = inliers;
  if (inliers < params.min_ring_inliers) return out;
  out.ring_rms_mm = std::sqrt(ss / static_cast<double>(inliers));
  const double offset = agreement.empty() ? 0.0 : median(agreement);
  out.wall_offset_mm = offset;
  const glm::dvec3 normal = glm::normalize(n - k[1] * u - k[2] * v);
  out.surface_normal = normal;
  out.level_angle_deg = std::acos(std::clamp(glm::dot(normal, up), -1.0, 1.0)) * kDegPerRad;

  // 4. Heights above the fitted wall (plus the offset) at c and on a small disc around it.
  std::vector<double> surface_heights;
  const int disc = params.top_disc_radius_mm > 0.0 ? 6 : 0;
  for (int i = -1; i < disc; ++i) {
    double x = 0.0, y = 0.0;
    if (i >= 0) {
      const double phi = 2.0 * std::numbers::pi * i / disc;
      x = params.top_disc_radius_mm * std::cos(phi);
      y = params.top_disc_radius_mm * std::sin(phi);
    }
    const glm::dvec3 o = c + x * u + y * v;
    const std::optional<double> top = prober.surface(o, n, params.probe_range_mm);
    if (!top) continue;
    const double wall = quadric_at(k, x, y) + offset;
    surface_heights.push_back(*top - wall);
    if (i < 0) {
      out.tissue_elevation_mm = prober.tissue_top(o, n, *top, params.tissue_threshold_hu,
                                                  params.contrast_entry_mm, params.probe_range_mm,
                                                  params.half_max_tissue_hu) -
                                wall;
    }
  }
  if (!surface_heights.empty()) out.elevation_mm = median(surface_heights);
  // A level surface that does not rise, or whose contrast reaches down to the wall: a
  // pool, or a fragment of one (a lesion on the dependent wall rises under its film).
  out.fluid_level = out.elevation_mm && *out.level_angle_deg <= params.level_angle_deg &&
                    (*out.elevation_mm < params.min_elevation_mm ||
                     (out.tissue_elevation_mm && *out.tissue_elevation_mm < params.level_tissue_elevation_mm));
  return out;
}

std::vector<Candidate> candidates_from_clusters(const Volume& volume, const WallMasks& masks,
                                                const ContrastClusters& clusters,
                                                const CandidateParams& params,
                                                CandidateReport* report) {
  validate(params.elevation);
  if (!(params.min_score >= 0.0 && params.min_score <= 1.0)) {
    throw InvalidInput(concat("candidates: min_score is ", params.min_score, "; expected 0 to 1"));
  }
  if (!std::isfinite(params.iso_hu)) {
    throw InvalidInput(concat("candidates: iso_hu ", params.iso_hu, " is not finite"));
  }
  const VolumeGeometry& a = volume.geometry();
  const VolumeGeometry& b = clusters.geometry;
  if (a.dims != b.dims || a.spacing != b.spacing || a.origin != b.origin || a.direction != b.direction ||
      masks.lumen.size() != volume.size()) {
    throw InvalidInput("candidates: clusters, masks and volume must share one geometry");
  }
  Stopwatch watch;
  const std::size_t count = clusters.clusters.size();
  std::vector<CandidateFeatures> features(count);
  tbb::parallel_for(std::size_t{0}, count, [&](std::size_t i) {
    const ContrastCluster& cluster = clusters.clusters[i];
    const ElevationParams& base = params.elevation;
    // The fixed ring first: a fluid level is judged on it (a wider ring around a pool
    // reaches the tube's sides and tilts the fitted wall).
    features[i] = measure_cluster_shape(volume, masks, cluster, params.iso_hu, base);
    if (!base.adaptive_scale || features[i].fluid_level) return;
    // Only what may be a film on a lesion wider than the ring is measured again: contrast
    // through its height (stool, most pools) stays rejected.
    {
      const CandidateFeatures& f = features[i];
      if (!f.elevation_mm || !f.tissue_elevation_mm) return;
      if (*f.elevation_mm - *f.tissue_elevation_mm >= base.max_contrast_depth_mm) return;
    }
    // Then rings scaled to the cluster and, for a lesion much wider than its film, wider
    // still; the best score is kept.
    const double enough = std::max(params.min_score, 0.5);
    double previous_ring = base.ring_inner_mm;
    for (int step = 0; step <= 2; ++step) {
      if (elevated_score(features[i], cluster.peak_hu, base) >= enough) break;
      const ElevationParams wider = scaled_for(base, cluster, a, step);
      if (wider.ring_inner_mm <= previous_ring + 1e-9) continue;
      previous_ring = wider.ring_inner_mm;
      CandidateFeatures f = measure_cluster_shape(volume, masks, cluster, params.iso_hu, wider);
      if (f.fluid_level) {
        features[i] = std::move(f);
        break;
      }
      if (elevated_score(f, cluster.peak_hu, base) > elevated_score(features[i], cluster.peak_hu, base)) {
        features[i] = std::move(f);
      }
    }
  });
  std::vector<Candidate> out;
  auto make = [&](CandidateKind kind, std::size_t i, double score) {
    const ContrastCluster& cl = clusters.clusters[i];
    Candidate c;
    c.kind = kind;
    c.cluster = cl.id;
    c.center = cl.centroid;
    c.voxels = cl.voxels.size();
    c.volume_mm3 = cl.volume_mm3;
    c.peak_hu = cl.peak_hu;
    c.score = score;
    c.features = features[i];
    return c;
  };
  std::size_t fluid = 0;
  for (std::size_t i = 0; i < count; ++i) {
    out.push_back(make(CandidateKind::kContrastCluster, i,
                       contrast_peak_score(clusters.clusters[i].peak_hu)));
    if (features[i].fluid_level) ++fluid;
  }
  std::size_t elevated = 0;
  for (std::size_t i = 0; i < count; ++i) {
    const double score =
        elevated_score(features[i], clusters.clusters[i].peak_hu, params.elevation);
    if (score >= params.min_score && score > 0.0) {
      out.push_back(make(CandidateKind::kContrastElevated, i, score));
      ++elevated;
    }
  }
  if (report) {
    report->clusters = count;
    report->contrast_cluster = count;
    report->contrast_elevated = elevated;
    report->fluid_levels = fluid;
    report->features_seconds = watch.seconds();
  }
  return out;
}

std::vector<Candidate> find_candidates(const Volume& volume, const CandidateParams& params,
                                       CandidateReport* report) {
  const ContrastClusterParams cluster_params =
      resolve_cluster_params(params.clusters, volume.geometry(), params.masks);
  const WallMaskParams mask_params = deep_enough(params.masks, volume.geometry(), params.clusters.wall_depth_mm);
  Stopwatch watch;
  const WallMasks masks = layered_wall_masks(volume, mask_params);
  const double masks_seconds = watch.seconds();
  watch.restart();
  const ContrastClusters clusters = find_contrast_clusters(volume, masks, cluster_params);
  const double clusters_seconds = watch.seconds();
  std::vector<Candidate> out = candidates_from_clusters(volume, masks, clusters, params, report);
  if (report) {
    report->masks_seconds = masks_seconds;
    report->clusters_seconds = clusters_seconds;
  }
  return out;
}

}  // namespace colonray
