// Nearest point on a polyline (the lumen centerline) for the tube light (thesis §5.1.3)
// and for placing lights along the centerline (the shadow light of §5.2.1).
//
// A bounding-volume hierarchy over the segments (median split on the longest axis,
// leaves of up to 4 segments), searched depth-first, nearer child first, pruning boxes
// farther than the best distance so far: O(log n) per query instead of a linear scan
// over every segment per pixel. Hand-written because the libraries at hand that have
// closest-point queries on segments (CGAL's AABB tree) would bring CGAL into the render
// library (LIBS.md: it adds -frounding-math and heavy compile times to its users), and
// a centerline has only hundreds to thousands of segments.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include <glm/glm.hpp>

namespace colonray {

struct PolylinePoint {
  glm::dvec3 position{0.0};  // world mm, on the polyline
  double distance_mm = 0.0;  // from the query point
  double arc_length_mm = 0.0;  // of `position` along the polyline from its first point
  std::size_t segment = 0;   // segment i joins points i and i + 1
};

class PolylineNearest {
 public:
  // At least one point, all finite (InvalidInput otherwise). One point: a point light.
  explicit PolylineNearest(std::span<const glm::dvec3> points);

  // The point of the polyline closest to `query` (ties: the lowest segment). Thread-safe.
  PolylinePoint nearest(const glm::dvec3& query) const;
  // The point at arc length s, clamped to [0, length].
  glm::dvec3 position_at(double arc_length_mm) const;
  // The unit tangent of the segment holding arc length s (clamped).
  glm::dvec3 tangent_at(double arc_length_mm) const;
  double length_mm() const { return arc_.back(); }
  const std::vector<glm::dvec3>& points() const { return points_; }

 private:
  struct Node {
    glm::dvec3 lo{0.0}, hi{0.0};
    std::uint32_t first = 0;  // leaf: first index into order_; inner: left child
    std::uint32_t count = 0;  // leaf: segment count; 0 for an inner node
    std::uint32_t right = 0;  // inner: right child
  };
  std::uint32_t build(std::uint32_t first, std::uint32_t count);
  std::size_t segment_at(double s) const;

  std::vector<glm::dvec3> points_;
  std::vector<double> arc_;             // arc length at each point
  std::vector<std::uint32_t> order_;    // segment indices, grouped by leaf
  std::vector<Node> nodes_;
};

}  // namespace colonray
