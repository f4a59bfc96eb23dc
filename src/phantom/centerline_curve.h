// A smooth 3D centerline with a radius, sampled densely by arc length, carrying a
// rotation-minimising frame.
//
// The curve is a uniform cubic B-spline (C2) over knot positions, with reflected end
// points so it starts exactly at the first knot and ends at the last one; the radius is
// a B-spline over the knot radii with repeated ends, so it stays within their range.
// The frame is propagated by the double-reflection method of Wang, Jüttler, Zheng and
// Liu, "Computation of rotation minimizing frames" (ACM TOG 27(1), 2008). The dense
// samples define the curve from then on: arc length is the length of the polyline and
// every query interpolates between neighbouring samples.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "src/core/geometry.h"

namespace colonray {

struct CenterlineKnot {
  glm::dvec3 position{0.0};  // world mm
  double radius_mm = 0.0;
};

struct CenterlineSample {
  glm::dvec3 position{0.0};   // world mm
  glm::dvec3 tangent{0.0};    // unit
  glm::dvec3 frame_u{0.0};    // unit, perpendicular to the tangent (angle 0)
  glm::dvec3 frame_v{0.0};    // tangent × frame_u (angle 90°)
  glm::dvec3 curvature{0.0};  // curvature vector dT/ds, 1/mm
  double arc_length_mm = 0.0;
  double radius_mm = 0.0;
  double radius_slope = 0.0;  // d radius / d arc length (mm/mm)
};

// The closest point of one segment (or of the whole polyline) to a query point.
struct CenterlineProjection {
  std::size_t segment = 0;   // between samples [segment] and [segment + 1]
  double t = 0.0;            // position on the segment in [0, 1]
  double distance_sq = 0.0;  // squared distance to the query point, mm²
  glm::dvec3 closest{0.0};   // world mm
};

class CenterlineCurve {
 public:
  CenterlineCurve() = default;
  // At least two knots, consecutive knots distinct, radii > 0; `step_mm` > 0 is the
  // spacing of the dense samples along the spline from its start (the last segment is
  // 0.25 to 1.25 steps); frame_u at the start is `up` made perpendicular to the first
  // tangent. Throws InvalidInput otherwise.
  CenterlineCurve(std::span<const CenterlineKnot> knots, double step_mm, const glm::dvec3& up);

  const std::vector<CenterlineSample>& samples() const { return samples_; }
  std::size_t segment_count() const { return samples_.empty() ? 0 : samples_.size() - 1; }
  double length_mm() const { return samples_.empty() ? 0.0 : samples_.back().arc_length_mm; }

  // The sample interpolated at arc length `s` (clamped to [0, length]); the frame is
  // re-orthonormalised.
  CenterlineSample at(double s) const;
  // The sample interpolated at a point of segment `segment`, parameter t in [0, 1].
  CenterlineSample at_segment(std::size_t segment, double t) const;
  double arc_length_at(std::size_t segment, double t) const {
    return samples_[segment].arc_length_mm +
           t * (samples_[segment + 1].arc_length_mm - samples_[segment].arc_length_mm);
  }

  // Closest point of segment `segment` to `p`.
  CenterlineProjection project_segment(const glm::dvec3& p, std::size_t segment) const {
    const glm::dvec3& a = samples_[segment].position;
    const glm::dvec3 ab = samples_[segment + 1].position - a;
    const double t = closest_segment_parameter(p, a, ab);
    CenterlineProjection out;
    out.segment = segment;
    out.t = t;
    out.closest = a + t * ab;
    const glm::dvec3 r = p - out.closest;
    out.distance_sq = glm::dot(r, r);
    return out;
  }
  // Closest point of the whole polyline, by brute force over all segments (O(n)); for
  // ground truth and checks. Ties go to the lower segment.
  CenterlineProjection project(const glm::dvec3& p) const;

  // Unit direction of angle `theta` (radians) around the centerline at arc length s.
  glm::dvec3 direction(double s, double theta) const;
  // Angle (radians, in (-π, π]) of the component of `v` perpendicular to the tangent at s.
  double angle_of(double s, const glm::dvec3& v) const;

  // Smallest radius of curvature over the samples, mm.
  double min_curvature_radius_mm() const;

 private:
  std::vector<CenterlineSample> samples_;
};

}  // namespace colonray
