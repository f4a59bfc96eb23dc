#include "render/polyline_nearest.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "src/core/errors.h"
#include "src/core/geometry.h"

namespace colonray {

namespace {

constexpr std::uint32_t kLeafSize = 4;

double box_distance2(const glm::dvec3& q, const glm::dvec3& lo, const glm::dvec3& hi) {
  const glm::dvec3 d = glm::max(glm::max(lo - q, q - hi), glm::dvec3(0.0));
  return glm::dot(d, d);
}

}  // namespace

PolylineNearest::PolylineNearest(std::span<const glm::dvec3> points) : points_(points.begin(), points.end()) {
  if (points_.empty()) throw InvalidInput("polyline nearest point: the polyline has no points");
  arc_.assign(points_.size(), 0.0);
  for (std::size_t i = 0; i < points_.size(); ++i) {
    const glm::dvec3& p = points_[i];
    if (!finite3(p)) {
      throw InvalidInput(concat("polyline nearest point: point ", i, " is not finite"));
    }
    if (i > 0) arc_[i] = arc_[i - 1] + glm::length(p - points_[i - 1]);
  }
  if (points_.size() == 1) {  // one degenerate segment
    points_.assign(2, points[0]);
    arc_.assign(2, 0.0);
  }
  const auto segments = static_cast<std::uint32_t>(points_.size() - 1);
  order_.resize(segments);
  for (std::uint32_t i = 0; i < segments; ++i) order_[i] = i;
  nodes_.reserve(2 * segments / kLeafSize + 2);
  build(0, segments);
}

std::uint32_t PolylineNearest::build(std::uint32_t first, std::uint32_t count) {
  Node node;
  node.lo = glm::dvec3(std::numeric_limits<double>::infinity());
  node.hi = -node.lo;
  for (std::uint32_t i = first; i < first + count; ++i) {
    const glm::dvec3& a = points_[order_[i]];
    const glm::dvec3& b = points_[order_[i] + 1];
    node.lo = glm::min(node.lo, glm::min(a, b));
    node.hi = glm::max(node.hi, glm::max(a, b));
  }
  const auto index = static_cast<std::uint32_t>(nodes_.size());
  nodes_.push_back(node);
  if (count <= kLeafSize) {
    nodes_[index].first = first;
    nodes_[index].count = count;
    return index;
  }
  // 1. Split at the median segment midpoint along the box's longest axis.
  const glm::dvec3 extent = node.hi - node.lo;
  const int axis = extent.x >= extent.y && extent.x >= extent.z ? 0 : (extent.y >= extent.z ? 1 : 2);
  const std::uint32_t half = count / 2;
  auto mid = [&](std::uint32_t s) { return points_[s][axis] + points_[s + 1][axis]; };
  std::nth_element(order_.begin() + first, order_.begin() + first + half, order_.begin() + first + count,
                   [&](std::uint32_t a, std::uint32_t b) { return mid(a) < mid(b); });
  // 2. Children (indices stay valid: nodes_ is reserved, and only indices are kept).
  const std::uint32_t left = build(first, half);
  const std::uint32_t right = build(first + half, count - half);
  nodes_[index].first = left;
  nodes_[index].right = right;
  nodes_[index].count = 0;
  return index;
}

PolylinePoint PolylineNearest::nearest(const glm::dvec3& q) const {
  double best2 = std::numeric_limits<double>::infinity();
  PolylinePoint best;
  double best_t = 0.0;
  std::array<std::uint32_t, 64> stack{};
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    if (box_distance2(q, node.lo, node.hi) > best2) continue;
    if (node.count > 0) {
      for (std::uint32_t i = node.first; i < node.first + node.count; ++i) {
        const std::uint32_t s = order_[i];
        const glm::dvec3& a = points_[s];
        const glm::dvec3 ab = points_[s + 1] - a;
        const double t = closest_segment_parameter(q, a, ab);
        const glm::dvec3 p = a + t * ab;
        const double d2 = glm::dot(q - p, q - p);
        if (d2 < best2 || (d2 == best2 && s < best.segment)) {
          best2 = d2;
          best.position = p;
          best.segment = s;
          best_t = t;
        }
      }
      continue;
    }
    // Push the farther child first so the nearer one is searched first.
    const Node& l = nodes_[node.first];
    const Node& r = nodes_[node.right];
    const bool left_nearer = box_distance2(q, l.lo, l.hi) <= box_distance2(q, r.lo, r.hi);
    if (top + 2 > static_cast<int>(stack.size())) throw InternalError("polyline BVH deeper than its stack");
    stack[top++] = left_nearer ? node.right : node.first;
    stack[top++] = left_nearer ? node.first : node.right;
  }
  best.distance_mm = std::sqrt(best2);
  best.arc_length_mm = arc_[best.segment] + best_t * (arc_[best.segment + 1] - arc_[best.segment]);
  return best;
}

std::size_t PolylineNearest::segment_at(double s) const {
  const auto it = std::upper_bound(arc_.begin(), arc_.end(), s);
  const std::size_t i = it == arc_.begin() ? 0 : static_cast<std::size_t>(it - arc_.begin()) - 1;
  return std::min(i, points_.size() - 2);
}

glm::dvec3 PolylineNearest::position_at(double s) const {
  s = std::clamp(s, 0.0, length_mm());
  const std::size_t i = segment_at(s);
  const double len = arc_[i + 1] - arc_[i];
  const double t = len > 0.0 ? std::clamp((s - arc_[i]) / len, 0.0, 1.0) : 0.0;
  return points_[i] + t * (points_[i + 1] - points_[i]);
}

glm::dvec3 PolylineNearest::tangent_at(double s) const {
  std::size_t i = segment_at(std::clamp(s, 0.0, length_mm()));
  // Skip zero-length segments (repeated points) to the nearest real one.
  for (std::size_t k = i; k + 1 < points_.size(); ++k) {
    const glm::dvec3 d = points_[k + 1] - points_[k];
    if (glm::dot(d, d) > 0.0) return glm::normalize(d);
  }
  for (std::size_t k = i; k-- > 0;) {
    const glm::dvec3 d = points_[k + 1] - points_[k];
    if (glm::dot(d, d) > 0.0) return glm::normalize(d);
  }
  return glm::dvec3(0.0, 0.0, 1.0);
}

}  // namespace colonray
