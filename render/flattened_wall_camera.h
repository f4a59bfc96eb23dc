// The flattened colon wall (thesis §3.3.2, after Vilanova Bartrolí et al. 2001): the
// whole wall unrolled into one strip along the centerline.
//
// Image: column c is the angle θ_c = angle_offset + 360° · c / columns around the
// centerline, row r the arc length s_r = s_begin + r · row_step; pixel (c, r) is the ray
// from the centerline point at s_r, in the plane orthogonal to the path's tangent there,
// in the direction cos θ · u(s) + sin θ · (t(s) × u(s)), with t the tangent and u the
// rotation-minimising frame of the CameraPath (render/camera_path.h). This is the angle
// convention of the phantom's truth (src/phantom/phantom_truth.h), so a camera built on
// the truth centerline with the truth's first frame_u as initial up shows a lesion of
// arc length s and angle θ at row (s − s_begin) / row_step and column θ / 360° · columns.
// Row 0 is the top of the image; continuous image position (x, y) maps to
// θ = angle_offset + 360° · (x − ½) / columns and s = s_begin + (y − ½) · row_step, so
// pixel centres land exactly on θ_c and s_r.
//
// Simplifications against the thesis, and the distortion they leave:
//  - rays are straight; Vilanova's rays follow the negative gradient of the distance to
//    the centerline, which bends them away from the path so that the rays of
//    neighbouring planes do not cross. Here, on the inside of a bend of radius of
//    curvature ρ, the planes of neighbouring rows meet at distance ρ from the path:
//    wall there is sampled more than once (compressed, or seen twice, when the lumen
//    radius approaches ρ), and on the outside of the bend it is stretched (rows sample
//    the wall (1 + r/ρ) · row_step apart instead of row_step);
//  - no 2D scaling correction of the grid: horizontal scale is proportional to the
//    local radius (a column spans 2π·r/columns mm of wall), vertical scale to arc
//    length along the centerline, so a round polyp appears wider than tall where the
//    lumen is wide, and folds crossing the path obliquely appear as slanted bands.
// It only generates rays, so it works on both ray paths (mesh and implicit).
#pragma once

#include <optional>

#include <glm/glm.hpp>

#include "render/camera.h"
#include "render/camera_path.h"

namespace colonray {

struct FlattenedWallCameraParams {
  double s_begin_mm = 0.0;            // arc length of row 0, in [0, path length]
  std::optional<double> s_end_mm;     // last row at or before this; empty: the path's end
  double row_step_mm = 1.0;           // > 0
  int columns = 360;                  // angle samples over 360°, in [1, 16384]
  double angle_offset_deg = 0.0;      // angle of column 0
};

class FlattenedWallCamera final : public Camera {
 public:
  // Copies the path. Throws InvalidInput unless s_begin <= s_end lie in
  // [0, path length], the row step is positive and finite, the columns are in range and
  // there are at most 16384 rows.
  FlattenedWallCamera(const CameraPath& path, const FlattenedWallCameraParams& params);

  int width() const override { return params_.columns; }
  int height() const override { return rows_; }
  // False outside the image.
  bool generate_ray(double x, double y, Ray& ray) const override;
  // The ray's own direction: every column looks straight at the wall.
  glm::dvec3 view_plane_normal(const Ray& ray) const override { return ray.direction; }

  double arc_length_at(double y) const { return params_.s_begin_mm + (y - 0.5) * params_.row_step_mm; }
  double angle_deg_at(double x) const { return params_.angle_offset_deg + 360.0 * (x - 0.5) / params_.columns; }
  // Continuous image position (pixel centre units) of an arc length and an angle (any
  // angle; wrapped into [0, columns)).
  double y_of_arc_length(double s) const { return (s - params_.s_begin_mm) / params_.row_step_mm + 0.5; }
  double x_of_angle(double angle_deg) const;
  const CameraPath& path() const { return path_; }
  const FlattenedWallCameraParams& params() const { return params_; }

 private:
  CameraPath path_;
  FlattenedWallCameraParams params_;
  int rows_ = 0;
};

}  // namespace colonray
