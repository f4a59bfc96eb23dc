#include "render/camera_path.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/geometry.h"

namespace colonray {

namespace {

constexpr double kDuplicateMm = 1e-9;

// `v` without its component along unit `t`, normalised; `fallback` (also made
// perpendicular) when v is (nearly) parallel to t.
glm::dvec3 perpendicular(const glm::dvec3& v, const glm::dvec3& t, const glm::dvec3& fallback) {
  glm::dvec3 p = v - glm::dot(v, t) * t;
  double len = glm::length(p);
  if (len > 1e-12) return p / len;
  p = fallback - glm::dot(fallback, t) * t;
  len = glm::length(p);
  if (len > 1e-12) return p / len;
  p = std::abs(t.x) < 0.9 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, 1, 0);
  return glm::normalize(p - glm::dot(p, t) * t);
}

// Rodrigues: `v` rotated by the smallest rotation that takes unit `from` to unit `to`.
// `from` and `to` are never opposite here (the view direction stays within 90° of the
// tangent).
glm::dvec3 rotate_between(const glm::dvec3& v, const glm::dvec3& from, const glm::dvec3& to) {
  const glm::dvec3 axis = glm::cross(from, to);
  const double s = glm::length(axis);
  const double c = glm::dot(from, to);
  if (s < 1e-15) return v;
  const glm::dvec3 k = axis / s;
  return v * c + glm::cross(k, v) * s + k * glm::dot(k, v) * (1.0 - c);
}

}  // namespace

CameraPath::CameraPath(std::span<const glm::dvec3> polyline, const glm::dvec3& initial_up,
                       const CameraPathOptions& options)
    : options_(options) {
  if (!(options.look_ahead_mm > 0.0) || !std::isfinite(options.look_ahead_mm)) {
    throw InvalidInput(concat("camera path: look_ahead_mm = ", options.look_ahead_mm,
                              "; expected a finite distance > 0 mm"));
  }
  if (!(options.max_look_angle_deg > 0.0 && options.max_look_angle_deg <= 90.0)) {
    throw InvalidInput(concat("camera path: max_look_angle_deg = ", options.max_look_angle_deg,
                              "; expected an angle in (0, 90] degrees"));
  }
  for (std::size_t i = 0; i < polyline.size(); ++i) {
    if (!finite3(polyline[i])) {
      throw InvalidInput(concat("camera path: point ", i, " is not finite; expected world LPS mm"));
    }
    if (points_.empty() || glm::length(polyline[i] - points_.back()) > kDuplicateMm) {
      points_.push_back(polyline[i]);
    }
  }
  if (points_.size() < 2) {
    throw InvalidInput(concat("camera path: ", points_.size(), " distinct point(s) in a polyline of ",
                              polyline.size(), "; expected at least 2"));
  }
  if (!finite3(initial_up)) throw InvalidInput("camera path: the initial up is not finite");
  const std::size_t n = points_.size();
  arc_.assign(n, 0.0);
  for (std::size_t i = 1; i < n; ++i) arc_[i] = arc_[i - 1] + glm::length(points_[i] - points_[i - 1]);
  // Vertex tangents: the derivative of the parabola through the vertex and its two
  // neighbours (by chord length), second-order accurate for uneven spacing too; at the
  // ends the same parabola's derivative at its first or last point (a one-sided
  // difference would tilt the end tangents by κh/2 towards the curvature). Two points:
  // the chord. A parabola that degenerates (a reversal) falls back to the chord.
  tangent_.resize(n);
  auto parabola = [&](std::size_t a, std::size_t at) {
    const glm::dvec3 &p0 = points_[a], &p1 = points_[a + 1], &p2 = points_[a + 2];
    const double h1 = glm::length(p1 - p0), h2 = glm::length(p2 - p1);
    if (at == 0) {
      return -(2.0 * h1 + h2) / (h1 * (h1 + h2)) * p0 + (h1 + h2) / (h1 * h2) * p1 -
             h1 / (h2 * (h1 + h2)) * p2;
    }
    if (at == 1) {
      return -h2 / (h1 * (h1 + h2)) * p0 + (h2 - h1) / (h1 * h2) * p1 + h1 / (h2 * (h1 + h2)) * p2;
    }
    return h2 / (h1 * (h1 + h2)) * p0 - (h1 + h2) / (h1 * h2) * p1 +
           (2.0 * h2 + h1) / (h2 * (h1 + h2)) * p2;
  };
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t seg = i == 0 ? 0 : i - 1;
    const glm::dvec3 chord = glm::normalize(points_[std::min(seg + 1, n - 1)] - points_[seg]);
    glm::dvec3 d(0.0);
    if (n >= 3) {
      const std::size_t a = i == 0 ? 0 : (i + 1 == n ? n - 3 : i - 1);
      d = parabola(a, i - a);
    }
    const double len = glm::length(d);
    tangent_[i] = len > 0.0 && glm::dot(d / len, chord) > 0.0 ? d / len : chord;
  }
  const double up_len = glm::length(initial_up);
  const double sine = up_len > 0.0 ? glm::length(glm::cross(initial_up / up_len, tangent_[0])) : 0.0;
  if (!(sine > 1e-6)) {
    throw InvalidInput(concat("camera path: the initial up (", initial_up.x, ", ", initial_up.y, ", ",
                              initial_up.z, ") is parallel to the first tangent (", tangent_[0].x,
                              ", ", tangent_[0].y, ", ", tangent_[0].z,
                              "); expected a direction across the path"));
  }
  // Double reflection (Wang et al. 2008, algorithm 1): reflect the frame in the plane
  // bisecting x_i and x_{i+1}, then in the plane that takes the reflected tangent onto
  // t_{i+1}. With exact tangents its global error is of fourth order in the step (Wang
  // et al. 2008); with the difference tangents here it is of second order (0.07° over
  // 200 mm of a helix sampled every 0.5 mm, test_camera_path).
  frame_u_.resize(n);
  frame_u_[0] = perpendicular(initial_up, tangent_[0], initial_up);
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const glm::dvec3 v1 = points_[i + 1] - points_[i];
    const double c1 = glm::dot(v1, v1);
    const glm::dvec3 r_l = frame_u_[i] - (2.0 / c1) * glm::dot(v1, frame_u_[i]) * v1;
    const glm::dvec3 t_l = tangent_[i] - (2.0 / c1) * glm::dot(v1, tangent_[i]) * v1;
    const glm::dvec3 v2 = tangent_[i + 1] - t_l;
    const double c2 = glm::dot(v2, v2);
    const glm::dvec3 r = c2 > 1e-30 ? r_l - (2.0 / c2) * glm::dot(v2, r_l) * v2 : r_l;
    frame_u_[i + 1] = perpendicular(r, tangent_[i + 1], frame_u_[i]);
  }
}

std::pair<std::size_t, double> CameraPath::locate(double s) const {
  s = std::clamp(s, 0.0, length_mm());
  const auto it = std::upper_bound(arc_.begin(), arc_.end(), s);
  std::size_t seg = static_cast<std::size_t>(it - arc_.begin());
  seg = std::clamp<std::size_t>(seg, 1, arc_.size() - 1) - 1;
  const double len = arc_[seg + 1] - arc_[seg];
  return {seg, len > 0.0 ? std::clamp((s - arc_[seg]) / len, 0.0, 1.0) : 0.0};
}

glm::dvec3 CameraPath::position_at(double s) const {
  const auto [seg, t] = locate(s);
  return points_[seg] + t * (points_[seg + 1] - points_[seg]);
}

glm::dvec3 CameraPath::tangent_at(double s) const {
  const auto [seg, t] = locate(s);
  const glm::dvec3 blend = tangent_[seg] + t * (tangent_[seg + 1] - tangent_[seg]);
  const double len = glm::length(blend);
  return len > 1e-9 ? blend / len : glm::normalize(points_[seg + 1] - points_[seg]);
}

glm::dvec3 CameraPath::frame_u_at(double s) const {
  const auto [seg, t] = locate(s);
  const glm::dvec3 tangent = tangent_at(s);
  return perpendicular(frame_u_[seg] + t * (frame_u_[seg + 1] - frame_u_[seg]), tangent,
                       frame_u_[seg]);
}

CameraFrame CameraPath::frame_at(double s) const {
  CameraFrame f;
  f.arc_length_mm = std::clamp(s, 0.0, length_mm());
  f.position = position_at(f.arc_length_mm);
  f.tangent = tangent_at(f.arc_length_mm);
  f.frame_u = frame_u_at(f.arc_length_mm);
  const double ahead = f.arc_length_mm + options_.look_ahead_mm;
  const glm::dvec3 target = ahead <= length_mm()
                                ? position_at(ahead)
                                : points_.back() + (ahead - length_mm()) * tangent_.back();
  const glm::dvec3 chord = target - f.position;
  const double chord_len = glm::length(chord);
  f.forward = chord_len > 1e-9 ? chord / chord_len : f.tangent;
  // Keep the view within the maximum angle of the tangent (slerp towards it).
  const double max_angle = options_.max_look_angle_deg * std::numbers::pi / 180.0;
  const double angle = std::acos(std::clamp(glm::dot(f.forward, f.tangent), -1.0, 1.0));
  if (angle > max_angle) {
    const glm::dvec3 side = perpendicular(f.forward, f.tangent, f.frame_u);
    f.forward = std::cos(max_angle) * f.tangent + std::sin(max_angle) * side;
  }
  f.up = perpendicular(rotate_between(f.frame_u, f.tangent, f.forward), f.forward, f.frame_u);
  f.right = glm::cross(f.forward, f.up);
  return f;
}

PinholeCameraParams CameraPath::camera_at(double s, double fov_degrees, int width, int height) const {
  const CameraFrame f = frame_at(s);
  PinholeCameraParams p;
  p.position = f.position;
  p.look_at = f.position + options_.look_ahead_mm * f.forward;
  p.up = f.up;
  p.fov_degrees = fov_degrees;
  p.width = width;
  p.height = height;
  return p;
}

std::vector<double> flythrough_stations_by_count(double length_mm, int frames) {
  if (!(length_mm >= 0.0) || !std::isfinite(length_mm)) {
    throw InvalidInput(concat("fly-through: path length ", length_mm, " mm; expected a finite value >= 0"));
  }
  if (frames < 1) {
    throw InvalidInput(concat("fly-through: --frames ", frames, "; expected at least 1 frame"));
  }
  std::vector<double> s(static_cast<std::size_t>(frames), 0.0);
  for (int i = 1; i < frames; ++i) {
    s[static_cast<std::size_t>(i)] = length_mm * static_cast<double>(i) / static_cast<double>(frames - 1);
  }
  return s;
}

std::vector<double> flythrough_stations_by_step(double length_mm, double step_mm) {
  if (!(length_mm >= 0.0) || !std::isfinite(length_mm)) {
    throw InvalidInput(concat("fly-through: path length ", length_mm, " mm; expected a finite value >= 0"));
  }
  if (!(step_mm > 0.0) || !std::isfinite(step_mm)) {
    throw InvalidInput(concat("fly-through: --step ", step_mm, " mm; expected a finite step > 0 mm"));
  }
  const double count = std::floor(length_mm / step_mm + 1e-9 / step_mm) + 1.0;
  if (count > 1e7) {
    throw InvalidInput(concat("fly-through: --step ", step_mm, " mm over ", length_mm, " mm gives ",
                              count, " frames; expected at most 10^7"));
  }
  std::vector<double> s(static_cast<std::size_t>(count));
  for (std::size_t i = 0; i < s.size(); ++i) s[i] = std::min(length_mm, static_cast<double>(i) * step_mm);
  return s;
}

}  // namespace colonray
