// A camera that flies along a centerline polyline (world LPS mm).
//
// The path carries a rotation-minimising frame computed by the double-reflection method
// of Wang, Jüttler, Zheng and Liu, "Computation of rotation minimizing frames" (ACM TOG
// 27(1), 2008, algorithm 1) at the polyline's vertices, seeded from a given initial up
// (made perpendicular to the first tangent). Such a frame has no twist about the
// tangent: unlike the Frenet frame it never flips at inflections and does not spin on
// straight stretches. Vertex tangents are second-order differences (the parabola
// through the vertex and its neighbours, also at the ends);
// between vertices the position is linear in arc length and the tangent and frame are
// blended and re-orthonormalised, so everything is continuous in s.
//
// The camera at arc length s sits on the path and looks at the point `look_ahead_mm`
// further along it (beyond the end, along the end tangent), the view direction kept
// within `max_look_angle_deg` of the tangent so a hairpin bend cannot turn it round. Its
// up is the frame's reference vector carried from the tangent to the view direction by
// the smallest rotation between the two, so it is exactly orthogonal to the view
// direction and as continuous as the frame.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "render/camera.h"

namespace colonray {

struct CameraPathOptions {
  double look_ahead_mm = 10.0;       // > 0
  double max_look_angle_deg = 60.0;  // in (0, 90]
};

// The camera's frame at one arc length. right = forward × up (DESIGN.md).
struct CameraFrame {
  double arc_length_mm = 0.0;
  glm::dvec3 position{0.0};  // world mm, on the path
  glm::dvec3 tangent{0.0};   // unit, direction of increasing arc length
  glm::dvec3 frame_u{0.0};   // unit, rotation-minimising reference vector, ⊥ tangent
  glm::dvec3 forward{0.0};   // unit view direction
  glm::dvec3 up{0.0};        // unit, ⊥ forward
  glm::dvec3 right{0.0};     // unit
};

class CameraPath {
 public:
  // `polyline`: at least two points, finite; consecutive duplicates (closer than 1e-9
  // mm) are dropped. `initial_up` must not be parallel to the first tangent (the sine of
  // their angle above 1e-6). Throws InvalidInput naming the problem otherwise (fewer
  // than two distinct points, a non-finite point, invalid options).
  CameraPath(std::span<const glm::dvec3> polyline, const glm::dvec3& initial_up,
             const CameraPathOptions& options = {});

  double length_mm() const { return arc_.back(); }
  std::size_t vertex_count() const { return points_.size(); }
  const std::vector<glm::dvec3>& vertices() const { return points_; }
  const std::vector<double>& vertex_arc_lengths() const { return arc_; }
  // The frame's reference vector at vertex i (the double-reflection output).
  const glm::dvec3& vertex_frame_u(std::size_t i) const { return frame_u_[i]; }
  const CameraPathOptions& options() const { return options_; }

  // s is clamped to [0, length] for the position and frame; the look-ahead point may
  // lie beyond the end (along the end tangent).
  glm::dvec3 position_at(double s) const;
  glm::dvec3 tangent_at(double s) const;
  glm::dvec3 frame_u_at(double s) const;
  CameraFrame frame_at(double s) const;

  // A pinhole camera at frame_at(s): position, look_at = position + look_ahead · forward,
  // up. Throws InvalidInput (from PinholeCamera's rules) for a bad fov or size when the
  // camera is built; this only fills the parameters.
  PinholeCameraParams camera_at(double s, double fov_degrees, int width, int height) const;

 private:
  // Segment and parameter of arc length s (clamped).
  std::pair<std::size_t, double> locate(double s) const;

  CameraPathOptions options_;
  std::vector<glm::dvec3> points_;
  std::vector<double> arc_;
  std::vector<glm::dvec3> tangent_;
  std::vector<glm::dvec3> frame_u_;
};

// Arc lengths of the frames of a fly-through over a path of length `length_mm`:
// `frames` stations evenly spaced from 0 to the end inclusive (one frame: s = 0). Throws
// InvalidInput unless frames >= 1 and the length is finite and >= 0.
std::vector<double> flythrough_stations_by_count(double length_mm, int frames);
// Stations 0, step, 2·step, ... up to the end (the end itself only if it is a multiple
// of the step, to 1e-9 mm). Throws InvalidInput unless step_mm > 0 and finite and the
// length is finite and >= 0, or if that would be more than 10^7 frames.
std::vector<double> flythrough_stations_by_step(double length_mm, double step_mm);

}  // namespace colonray
