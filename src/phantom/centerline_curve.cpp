#include "src/phantom/centerline_curve.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "src/core/check.h"
#include "src/core/errors.h"

namespace colonray {

namespace {

// Uniform cubic B-spline basis on one span, u in [0, 1], and its two derivatives.
struct Basis {
  double b[4], d1[4], d2[4];
};

Basis bspline_basis(double u) {
  const double u2 = u * u, u3 = u2 * u, w = 1.0 - u;
  Basis o{};
  o.b[0] = w * w * w / 6.0;
  o.b[1] = (3.0 * u3 - 6.0 * u2 + 4.0) / 6.0;
  o.b[2] = (-3.0 * u3 + 3.0 * u2 + 3.0 * u + 1.0) / 6.0;
  o.b[3] = u3 / 6.0;
  o.d1[0] = -0.5 * w * w;
  o.d1[1] = 1.5 * u2 - 2.0 * u;
  o.d1[2] = -1.5 * u2 + u + 0.5;
  o.d1[3] = 0.5 * u2;
  o.d2[0] = w;
  o.d2[1] = 3.0 * u - 2.0;
  o.d2[2] = -3.0 * u + 1.0;
  o.d2[3] = u;
  return o;
}

// The spline over control points; parameter x in [0, spans].
class Spline {
 public:
  explicit Spline(std::span<const CenterlineKnot> knots) {
    const std::size_t n = knots.size();
    // Positions: reflected end points make the curve interpolate the first and last
    // knot with zero second derivative there (a "natural" end).
    points_.push_back(2.0 * knots[0].position - knots[1].position);
    for (const CenterlineKnot& k : knots) points_.push_back(k.position);
    points_.push_back(2.0 * knots[n - 1].position - knots[n - 2].position);
    // Radii: repeated end values keep the spline inside the knot radii's range.
    radii_.push_back(knots[0].radius_mm);
    for (const CenterlineKnot& k : knots) radii_.push_back(k.radius_mm);
    radii_.push_back(knots[n - 1].radius_mm);
  }
  double spans() const { return static_cast<double>(points_.size() - 3); }

  void eval(double x, glm::dvec3& p, glm::dvec3& d1, glm::dvec3& d2, double& radius) const {
    const std::size_t span =
        std::min(static_cast<std::size_t>(std::max(x, 0.0)), points_.size() - 4);
    const Basis b = bspline_basis(std::clamp(x - static_cast<double>(span), 0.0, 1.0));
    p = d1 = d2 = glm::dvec3(0.0);
    radius = 0.0;
    for (int c = 0; c < 4; ++c) {
      p += b.b[c] * points_[span + c];
      d1 += b.d1[c] * points_[span + c];
      d2 += b.d2[c] * points_[span + c];
      radius += b.b[c] * radii_[span + c];
    }
  }

 private:
  std::vector<glm::dvec3> points_;
  std::vector<double> radii_;
};

glm::dvec3 perpendicular_unit(const glm::dvec3& v, const glm::dvec3& t) {
  glm::dvec3 p = v - glm::dot(v, t) * t;
  const double len = glm::length(p);
  if (len < 1e-9) {
    // `v` is parallel to the tangent: any perpendicular will do.
    p = std::abs(t.x) < 0.9 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, 1, 0);
    p -= glm::dot(p, t) * t;
    return glm::normalize(p);
  }
  return p / len;
}

}  // namespace

CenterlineCurve::CenterlineCurve(std::span<const CenterlineKnot> knots, double step_mm,
                                 const glm::dvec3& up) {
  if (knots.size() < 2) {
    throw InvalidInput(concat("centerline: ", knots.size(), " knots given; expected at least 2"));
  }
  if (!(step_mm > 0.0) || !std::isfinite(step_mm)) {
    throw InvalidInput(concat("centerline: sample step ", step_mm, " mm; expected > 0"));
  }
  for (std::size_t n = 0; n < knots.size(); ++n) {
    if (!(knots[n].radius_mm > 0.0)) {
      throw InvalidInput(
          concat("centerline: knot ", n, " has radius ", knots[n].radius_mm, " mm; expected > 0"));
    }
    if (n > 0 && glm::length(knots[n].position - knots[n - 1].position) < 1e-6) {
      throw InvalidInput(concat("centerline: knots ", n - 1, " and ", n, " coincide"));
    }
  }
  const Spline spline(knots);

  // Pass 1: a fine table of (parameter, cumulative chord length).
  constexpr int kPerSpan = 256;
  const int table_size = static_cast<int>(spline.spans()) * kPerSpan + 1;
  std::vector<double> table_x(static_cast<std::size_t>(table_size));
  std::vector<double> table_s(static_cast<std::size_t>(table_size));
  glm::dvec3 prev{0.0}, d1, d2;
  double radius;
  for (int n = 0; n < table_size; ++n) {
    const double x = static_cast<double>(n) / kPerSpan;
    glm::dvec3 p;
    spline.eval(x, p, d1, d2, radius);
    table_x[static_cast<std::size_t>(n)] = x;
    table_s[static_cast<std::size_t>(n)] =
        n == 0 ? 0.0 : table_s[static_cast<std::size_t>(n - 1)] + glm::length(p - prev);
    prev = p;
  }
  const double total = table_s.back();
  CHECK(total > 0.0, "centerline of zero length");

  // Pass 2: samples every `step_mm` of arc length from the start, evaluated on the
  // spline itself, and one at the very end (the last segment is 0.25 to 1.25 steps
  // long). A stretch of the curve that depends only on its first knots is therefore
  // sampled identically whatever the later knots are.
  std::size_t regular = static_cast<std::size_t>(std::floor(total / step_mm)) + 1;
  if (regular > 1 && total - static_cast<double>(regular - 1) * step_mm < 0.25 * step_mm) --regular;
  const std::size_t count = regular + 1;
  samples_.resize(count);
  for (std::size_t n = 0; n < count; ++n) {
    const double target = n + 1 == count ? total : static_cast<double>(n) * step_mm;
    const auto it = std::lower_bound(table_s.begin(), table_s.end(), target);
    std::size_t hi = static_cast<std::size_t>(it - table_s.begin());
    hi = std::clamp<std::size_t>(hi, 1, table_s.size() - 1);
    const std::size_t lo = hi - 1;
    const double span = table_s[hi] - table_s[lo];
    const double f = span > 0.0 ? (target - table_s[lo]) / span : 0.0;
    const double x = table_x[lo] + f * (table_x[hi] - table_x[lo]);
    CenterlineSample& c = samples_[n];
    spline.eval(x, c.position, d1, d2, c.radius_mm);
    const double speed = glm::length(d1);
    CHECK(speed > 1e-9, "centerline spline has zero speed at parameter ", x);
    c.tangent = d1 / speed;
    c.curvature = (d2 - glm::dot(d2, c.tangent) * c.tangent) / (speed * speed);
  }
  // The polyline defines the arc length from here on.
  samples_[0].arc_length_mm = 0.0;
  for (std::size_t n = 1; n < count; ++n) {
    samples_[n].arc_length_mm = samples_[n - 1].arc_length_mm +
                                glm::length(samples_[n].position - samples_[n - 1].position);
  }
  // Radius slope by central differences in arc length (one-sided at the ends).
  for (std::size_t n = 0; n < count; ++n) {
    const std::size_t a = n == 0 ? 0 : n - 1;
    const std::size_t b = n + 1 == count ? n : n + 1;
    const double ds = samples_[b].arc_length_mm - samples_[a].arc_length_mm;
    samples_[n].radius_slope =
        ds > 0.0 ? (samples_[b].radius_mm - samples_[a].radius_mm) / ds : 0.0;
  }
  // Rotation-minimising frame by double reflection (Wang et al. 2008, algorithm 1).
  samples_[0].frame_u = perpendicular_unit(up, samples_[0].tangent);
  for (std::size_t n = 0; n + 1 < count; ++n) {
    const CenterlineSample& a = samples_[n];
    CenterlineSample& b = samples_[n + 1];
    const glm::dvec3 v1 = b.position - a.position;
    const double c1 = glm::dot(v1, v1);
    glm::dvec3 r_l = a.frame_u, t_l = a.tangent;
    if (c1 > 0.0) {
      r_l = a.frame_u - (2.0 / c1) * glm::dot(v1, a.frame_u) * v1;
      t_l = a.tangent - (2.0 / c1) * glm::dot(v1, a.tangent) * v1;
    }
    const glm::dvec3 v2 = b.tangent - t_l;
    const double c2 = glm::dot(v2, v2);
    glm::dvec3 r = c2 > 0.0 ? r_l - (2.0 / c2) * glm::dot(v2, r_l) * v2 : r_l;
    b.frame_u = perpendicular_unit(r, b.tangent);
  }
  for (CenterlineSample& c : samples_) c.frame_v = glm::cross(c.tangent, c.frame_u);
}

CenterlineSample CenterlineCurve::at_segment(std::size_t segment, double t) const {
  DCHECK(segment + 1 < samples_.size());
  const CenterlineSample& a = samples_[segment];
  const CenterlineSample& b = samples_[segment + 1];
  CenterlineSample o;
  o.position = a.position + t * (b.position - a.position);
  o.tangent = glm::normalize(a.tangent + t * (b.tangent - a.tangent));
  o.frame_u = perpendicular_unit(a.frame_u + t * (b.frame_u - a.frame_u), o.tangent);
  o.frame_v = glm::cross(o.tangent, o.frame_u);
  o.curvature = a.curvature + t * (b.curvature - a.curvature);
  o.arc_length_mm = a.arc_length_mm + t * (b.arc_length_mm - a.arc_length_mm);
  o.radius_mm = a.radius_mm + t * (b.radius_mm - a.radius_mm);
  o.radius_slope = a.radius_slope + t * (b.radius_slope - a.radius_slope);
  return o;
}

CenterlineSample CenterlineCurve::at(double s) const {
  CHECK(samples_.size() >= 2, "empty centerline");
  s = std::clamp(s, 0.0, length_mm());
  const auto it =
      std::upper_bound(samples_.begin(), samples_.end(), s,
                       [](double v, const CenterlineSample& c) { return v < c.arc_length_mm; });
  std::size_t seg = static_cast<std::size_t>(it - samples_.begin());
  seg = std::clamp<std::size_t>(seg, 1, samples_.size() - 1) - 1;
  const double len = samples_[seg + 1].arc_length_mm - samples_[seg].arc_length_mm;
  const double t = len > 0.0 ? std::clamp((s - samples_[seg].arc_length_mm) / len, 0.0, 1.0) : 0.0;
  return at_segment(seg, t);
}

CenterlineProjection CenterlineCurve::project(const glm::dvec3& p) const {
  CHECK(samples_.size() >= 2, "empty centerline");
  CenterlineProjection best;
  best.distance_sq = std::numeric_limits<double>::infinity();
  for (std::size_t n = 0; n + 1 < samples_.size(); ++n) {
    const CenterlineProjection c = project_segment(p, n);
    if (c.distance_sq < best.distance_sq) best = c;
  }
  return best;
}

glm::dvec3 CenterlineCurve::direction(double s, double theta) const {
  const CenterlineSample c = at(s);
  return std::cos(theta) * c.frame_u + std::sin(theta) * c.frame_v;
}

double CenterlineCurve::angle_of(double s, const glm::dvec3& v) const {
  const CenterlineSample c = at(s);
  return std::atan2(glm::dot(v, c.frame_v), glm::dot(v, c.frame_u));
}

double CenterlineCurve::min_curvature_radius_mm() const {
  double k = 0.0;
  for (const CenterlineSample& c : samples_) k = std::max(k, glm::length(c.curvature));
  return k > 0.0 ? 1.0 / k : std::numeric_limits<double>::infinity();
}

}  // namespace colonray
