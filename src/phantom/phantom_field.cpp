// The HU model of the phantom evaluated at a point: tube coordinates, the lumen radius with
// folds and flat lesions, the body and the composited colon (phantom_anatomy.h).
#include "src/phantom/phantom_anatomy.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/random.h"
#include "src/phantom/phantom_shapes.h"

namespace colonray {

using namespace phantom_material;
using namespace phantom_shapes;

namespace {

double smootherstep(double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  return x * x * x * (x * (6.0 * x - 15.0) + 10.0);
}

double smootherstep_slope(double x) {
  if (x <= 0.0 || x >= 1.0) return 0.0;
  const double w = 1.0 - x;
  return 30.0 * x * x * w * w;
}

// ---------------------------------------------------------------------------------
// Shapes.

double fold_angular(const FoldSpec& f, double theta, double& d_dtheta) {
  d_dtheta = 0.0;
  if (f.full_ring()) return 1.0;
  const double delta = wrap_angle(theta - f.angle);
  const double half = 0.5 * f.extent;
  const double taper = std::min(0.35, 0.3 * half);
  const double x = (std::abs(delta) - (half - taper)) / (2.0 * taper);
  d_dtheta = -smootherstep_slope(x) / (2.0 * taper) * (delta < 0.0 ? -1.0 : 1.0);
  return 1.0 - smootherstep(x);
}

// Cross-section of a fold along s: a ridge of full width `thickness` at half height
// with smooth flanks, flat within ±thickness/4 of the crest and zero beyond ±3/4 of it
// (the blur rounds the crest).
double fold_profile(const FoldSpec& f, double offset, double& slope) {
  const double x = (std::abs(offset) - 0.25 * f.thickness_mm) / (0.5 * f.thickness_mm);
  slope = -smootherstep_slope(x) / (0.5 * f.thickness_mm) * (offset < 0.0 ? -1.0 : 1.0);
  return 1.0 - smootherstep(x);
}

// Lateral position of (s, θ) relative to a flat lesion's centre, mm on the wall.
struct Lateral {
  double ds = 0.0, dt = 0.0, rho = 0.0;  // along s, around (r · Δθ), distance
};
Lateral flat_lateral(const FlatLesionSpec& f, double s, double theta) {
  Lateral l;
  l.ds = f.stretch * (s - f.s);
  l.dt = f.wall_radius_mm * wrap_angle(theta - f.theta);
  l.rho = std::sqrt(l.ds * l.ds + l.dt * l.dt);
  return l;
}

// Plateau profile: 1 inside radius - edge, 0 beyond radius + edge, 1/2 at the radius.
double plateau(double rho, double radius, double edge, double& slope) {
  const double x = (rho - (radius - edge)) / (2.0 * edge);
  slope = -smootherstep_slope(x) / (2.0 * edge);
  return 1.0 - smootherstep(x);
}

double ellipsoid_sdf(double q_normal, double q_lateral_sq, double a, double an) {
  // First-order distance of an ellipsoid (exact zero set, good near the surface).
  const double k0 = std::sqrt(q_lateral_sq / (a * a) + q_normal * q_normal / (an * an));
  const double k1 =
      std::sqrt(q_lateral_sq / (a * a * a * a) + q_normal * q_normal / (an * an * an * an));
  if (k1 < 1e-12) return -std::min(a, an);
  return k0 * (k0 - 1.0) / k1;
}

double smooth_min(double a, double b, double k) {
  const double h = std::clamp(0.5 + 0.5 * (b - a) / k, 0.0, 1.0);
  return b + (a - b) * h - k * h * (1.0 - h);
}

double polyp_sdf(const PolypSpec& polyp, const glm::dvec3& p) {
  const glm::dvec3 q = p - polyp.head_center;
  const double qn = glm::dot(q, polyp.normal);
  const double ql_sq = std::max(glm::dot(q, q) - qn * qn, 0.0);
  double sd = ellipsoid_sdf(qn, ql_sq, polyp.lateral_semi_axis_mm, polyp.normal_semi_axis_mm);
  if (polyp.kind == LesionKind::kPolypPedunculated) {
    // The stalk: a capsule from inside the wall to the head centre, blended into both.
    const glm::dvec3 base = polyp.wall_point - 1.0 * polyp.normal;
    const double len = glm::length(polyp.head_center - base);
    const double t = std::clamp(glm::dot(p - base, polyp.normal), 0.0, len);
    const double stalk = glm::length(p - (base + t * polyp.normal)) - polyp.stalk_radius_mm;
    sd = smooth_min(sd, stalk, 1.0);
  }
  return sd;
}

double blob_sdf(const BlobSpec& b, const glm::dvec3& p) {
  const glm::dvec3 q = p - b.center;
  const double len = glm::length(q);
  if (len < 1e-9) return -b.radius_mm;
  const glm::dvec3 dir = q / len;
  double m = 1.0;
  for (int k = 0; k < 3; ++k) {
    m += b.lump_amplitude[k] *
         std::sin(b.lump_frequency[k] * std::numbers::pi * glm::dot(dir, b.lump_direction[k]) + b.lump_phase[k]);
  }
  return len - b.radius_mm * m;
}


}  // namespace

bool FoldSpec::full_ring() const {
  return extent >= kTwoPi - 1e-12;
}

double PolypSpec::height_mm() const {
  return glm::dot(head_center - wall_point, normal) + normal_semi_axis_mm;
}

double BlobSpec::max_radius_mm() const {
  double m = 1.0;
  for (double a : lump_amplitude) m += std::abs(a);
  return radius_mm * m;
}

double blurred_step(double x, double sigma_mm) {
  if (!(sigma_mm > 0.0)) return x > 0.0 ? 1.0 : (x < 0.0 ? 0.0 : 0.5);
  const double z = x / sigma_mm;
  if (z > 6.0) return 1.0;
  if (z < -6.0) return 0.0;
  return 0.5 * std::erfc(-z * 0.70710678118654752440);
}

TubePoint tube_point(const CenterlineCurve& curve, const glm::dvec3& p,
                     const CenterlineProjection& proj) {
  const CenterlineSample c = curve.at_segment(proj.segment, proj.t);
  const glm::dvec3 rho = p - proj.closest;
  TubePoint tp;
  tp.s = c.arc_length_mm;
  tp.d = std::sqrt(proj.distance_sq);
  tp.theta = std::atan2(glm::dot(rho, c.frame_v), glm::dot(rho, c.frame_u));
  tp.metric = 1.0 / std::max(1.0 - glm::dot(rho, c.curvature), 0.1);
  tp.radius_mm = c.radius_mm;
  tp.radius_slope = c.radius_slope;
  return tp;
}

LumenRadius lumen_radius(const PhantomAnatomy& a, double s, double theta) {
  const CenterlineSample c = a.curve.at(s);
  return lumen_radius(a, s, theta, c.radius_mm, c.radius_slope);
}

LumenRadius lumen_radius(const PhantomAnatomy& a, double s, double theta, double radius_mm,
                         double radius_slope) {
  LumenRadius out;
  out.radius_mm = radius_mm;
  out.d_ds = radius_slope;
  // Folds within reach of s (sorted by crest).
  auto f = std::lower_bound(a.folds.begin(), a.folds.end(), s - a.max_fold_support_mm,
                            [](const FoldSpec& x, double v) { return x.s < v; });
  for (; f != a.folds.end() && f->s <= s + a.max_fold_support_mm; ++f) {
    const double offset = s - f->s;
    if (std::abs(offset) >= f->support_mm()) continue;
    double along_slope;
    const double along = fold_profile(*f, offset, along_slope);
    double around_slope;
    const double around = fold_angular(*f, theta, around_slope);
    out.radius_mm -= f->height_mm * along * around;
    out.d_ds -= f->height_mm * along_slope * around;
    out.d_dtheta -= f->height_mm * along * around_slope;
  }
  auto l = std::lower_bound(a.flats.begin(), a.flats.end(), s - a.max_flat_support_mm,
                            [](const FlatLesionSpec& x, double v) { return x.s < v; });
  for (; l != a.flats.end() && l->s <= s + a.max_flat_support_mm; ++l) {
    const Lateral lat = flat_lateral(*l, s, theta);
    if (lat.rho >= l->support_mm()) continue;
    double slope;
    const double h = plateau(lat.rho, l->radius_mm, l->edge_mm, slope);
    out.radius_mm -= l->height_mm * h;
    if (lat.rho > 1e-12) {
      out.d_ds -= l->height_mm * slope * lat.ds * l->stretch / lat.rho;
      out.d_dtheta -= l->height_mm * slope * lat.dt * l->wall_radius_mm / lat.rho;
    }
  }
  return out;
}

double anatomy_reach_mm(const PhantomAnatomy& a, double sigma_mm) {
  return a.radius_hi_mm + kWallThicknessMm + a.fat_mm + 6.0 * sigma_mm + 0.5;
}

std::vector<ItemBounds> anatomy_item_bounds(const PhantomAnatomy& a, double sigma_mm) {
  std::vector<ItemBounds> out;
  const double margin = 6.0 * sigma_mm + 0.5;
  for (const PolypSpec& p : a.polyps) {
    const double r =
        std::max({p.lateral_semi_axis_mm, p.normal_semi_axis_mm,
                  p.stalk_length_mm + 1.0 + p.lateral_semi_axis_mm + p.stalk_radius_mm + 1.0});
    out.push_back({p.head_center, r + margin});
  }
  for (const BlobSpec& b : a.blobs) out.push_back({b.center, b.max_radius_mm() + margin});
  return out;
}

double body_hu(const PhantomAnatomy& a, const glm::dvec3& p, double sigma_mm) {
  const double ax = a.body_semi_axes_mm.x, ay = a.body_semi_axes_mm.y;
  const double q = std::sqrt((p.x * p.x) / (ax * ax) + (p.y * p.y) / (ay * ay));
  // First-order distance to the ellipse, (1 - q) / |∇q| (exact on the axes).
  double sd;
  if (q < 1e-9) {
    sd = std::min(ax, ay);
  } else {
    const double gx = p.x / (ax * ax * q), gy = p.y / (ay * ay * q);
    sd = (1.0 - q) / std::sqrt(gx * gx + gy * gy);
  }
  return mix(kAirHu, kSoftTissueHu, blurred_step(sd, sigma_mm));
}

double colon_hu(const PhantomAnatomy& a, const glm::dvec3& p, const TubePoint& tp,
                std::span<const std::uint32_t> items, double sigma_mm, double body) {
  double v = body;
  const double d = tp.d;
  const double r = tp.radius_mm;
  const double slope = tp.radius_slope * tp.metric;
  const double radial_norm = 1.0 / std::sqrt(1.0 + slope * slope);
  const std::size_t polyp_count = a.polyps.size();

  // 1. Fat around the wall, then blood in it.
  v = mix(v, kFatHu, blurred_step((r + kWallThicknessMm + a.fat_mm - d) * radial_norm, sigma_mm));
  for (std::uint32_t i : items) {
    if (i < polyp_count) continue;
    const BlobSpec& b = a.blobs[i - polyp_count];
    if (b.kind == DistractorKind::kBlood) v = mix(v, b.hu, blurred_step(-blob_sdf(b, p), sigma_mm));
  }
  // 2. The wall disc (folds and lesions are carved from it by the lumen below), its
  // HU raised under flat lesions.
  double raise = 0.0;
  auto l = std::lower_bound(a.flats.begin(), a.flats.end(), tp.s - a.max_flat_support_mm,
                            [](const FlatLesionSpec& x, double s) { return x.s < s; });
  const auto l_first = l;
  for (; l != a.flats.end() && l->s <= tp.s + a.max_flat_support_mm; ++l) {
    const Lateral lat = flat_lateral(*l, tp.s, tp.theta);
    if (lat.rho >= l->support_mm()) continue;
    double unused;
    raise += kFlatLesionRaiseHu * plateau(lat.rho, l->radius_mm, l->edge_mm, unused);
  }
  v = mix(v, kWallHu + raise, blurred_step((r + kWallThicknessMm - d) * radial_norm, sigma_mm));
  // 3. Polyps (tissue in the lumen): the lumen below leaves them out.
  double polyp = 0.0;
  for (std::uint32_t i : items) {
    if (i >= polyp_count) continue;
    const double alpha = blurred_step(-polyp_sdf(a.polyps[i], p), sigma_mm);
    polyp = 1.0 - (1.0 - polyp) * (1.0 - alpha);
  }
  v = mix(v, kPolypHu, polyp);
  // 4. The lumen and what it holds: air, contrast film, pool, stool.
  const LumenRadius lr = lumen_radius(a, tp.s, tp.theta, tp.radius_mm, tp.radius_slope);
  const double gs = lr.d_ds * tp.metric;
  const double gt = lr.d_dtheta / std::max(d, 1.0);
  const double norm = 1.0 / std::sqrt(1.0 + gs * gs + gt * gt);
  const double lumen = blurred_step((lr.radius_mm - d) * norm, sigma_mm) * (1.0 - polyp);
  if (!(lumen > 0.0)) return v;
  double content = kAirHu;
  for (l = l_first; l != a.flats.end() && l->s <= tp.s + a.max_flat_support_mm; ++l) {
    if (!l->contrast) continue;
    const Lateral lat = flat_lateral(*l, tp.s, tp.theta);
    if (lat.rho >= l->film_radius_mm + l->film_edge_mm) continue;
    double unused;
    const double lateral = plateau(lat.rho, l->film_radius_mm, l->film_edge_mm, unused);
    const double inner = (d - (lr.radius_mm - l->film_thickness_mm)) * norm;
    content = mix(content, l->film_hu, lateral * blurred_step(inner, sigma_mm));
  }
  for (const PoolSpec& pool : a.pools) {
    const double margin = 6.0 * sigma_mm + 1.0;
    if (tp.s < pool.s_begin - margin || tp.s > pool.s_end + margin) continue;
    const double window =
        blurred_step(tp.s - pool.s_begin, sigma_mm) * blurred_step(pool.s_end - tp.s, sigma_mm);
    const double below = blurred_step(glm::dot(a.gravity, p) - pool.level, sigma_mm);
    content = mix(content, pool.hu, window * below);
  }
  for (std::uint32_t i : items) {
    if (i < polyp_count) continue;
    const BlobSpec& b = a.blobs[i - polyp_count];
    if (b.kind == DistractorKind::kBlood) continue;
    content = mix(content, b.hu, blurred_step(-blob_sdf(b, p), sigma_mm));
  }
  return mix(v, content, lumen);
}

double anatomy_hu(const PhantomAnatomy& a, const glm::dvec3& p, double sigma_mm) {
  const CenterlineProjection proj = a.curve.project(p);
  const TubePoint tp = tube_point(a.curve, p, proj);
  if (tp.d > anatomy_reach_mm(a, sigma_mm)) return body_hu(a, p, sigma_mm);
  const std::vector<ItemBounds> bounds = anatomy_item_bounds(a, sigma_mm);
  std::vector<std::uint32_t> items;
  for (std::size_t i = 0; i < bounds.size(); ++i) {
    if (glm::length(p - bounds[i].center) <= bounds[i].radius_mm)
      items.push_back(static_cast<std::uint32_t>(i));
  }
  return colon_hu(a, p, tp, items, sigma_mm, body_hu(a, p, sigma_mm));
}

}  // namespace colonray
