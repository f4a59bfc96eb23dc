#include "render/flattened_wall_camera.h"

#include <cmath>
#include <limits>

#include "src/core/errors.h"

namespace colonray {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kMaxSide = 16384;

}  // namespace

FlattenedWallCamera::FlattenedWallCamera(const CameraPath& path, const FlattenedWallCameraParams& params)
    : path_(path), params_(params) {
  const double length = path.length_mm();
  const double end = params.s_end_mm.value_or(length);
  if (!(params.row_step_mm > 0.0) || !std::isfinite(params.row_step_mm)) {
    throw InvalidInput(concat("flattened wall camera: row_step_mm = ", params.row_step_mm,
                              "; expected a finite step > 0 mm"));
  }
  if (!(params.s_begin_mm >= 0.0 && params.s_begin_mm <= end && end <= length)) {
    throw InvalidInput(concat("flattened wall camera: arc lengths [", params.s_begin_mm, ", ", end,
                              "] mm; expected 0 <= s_begin <= s_end <= the path length ", length,
                              " mm"));
  }
  if (params.columns < 1 || params.columns > kMaxSide) {
    throw InvalidInput(concat("flattened wall camera: columns = ", params.columns,
                              "; expected 1 to ", kMaxSide));
  }
  if (!std::isfinite(params.angle_offset_deg)) {
    throw InvalidInput("flattened wall camera: angle_offset_deg is not finite");
  }
  const double rows = std::floor((end - params.s_begin_mm) / params.row_step_mm + 1e-9) + 1.0;
  if (rows > kMaxSide) {
    throw InvalidInput(concat("flattened wall camera: ", rows, " rows of ", params.row_step_mm,
                              " mm over [", params.s_begin_mm, ", ", end, "] mm; expected at most ",
                              kMaxSide, " (use a larger row step or a shorter range)"));
  }
  rows_ = static_cast<int>(rows);
}

double FlattenedWallCamera::x_of_angle(double angle_deg) const {
  double x = (angle_deg - params_.angle_offset_deg) / 360.0 * params_.columns + 0.5;
  x = std::fmod(x, static_cast<double>(params_.columns));
  if (x < 0.0) x += params_.columns;
  return x;
}

bool FlattenedWallCamera::generate_ray(double x, double y, Ray& ray) const {
  if (!(x >= 0.0 && y >= 0.0 && x < width() && y < height())) return false;
  const double s = arc_length_at(y);
  const double theta = angle_deg_at(x) * kPi / 180.0;
  const glm::dvec3 t = path_.tangent_at(s);
  const glm::dvec3 u = path_.frame_u_at(s);
  ray.origin = path_.position_at(s);
  ray.direction = glm::normalize(std::cos(theta) * u + std::sin(theta) * glm::cross(t, u));
  ray.tnear = 0.0;
  ray.tfar = std::numeric_limits<double>::infinity();
  return true;
}

}  // namespace colonray
