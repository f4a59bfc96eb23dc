#include "render/unfolded_cube_camera.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/geometry.h"

namespace colonray {

namespace {

constexpr int kMaxFaceSize = 4096;

// (column, row) of each face's square in the 4 x 3 cross, in CubeFace order.
constexpr int kFaceCell[kCubeFaceCount][2] = {
    {1, 1},  // forward
    {3, 1},  // back
    {0, 1},  // left
    {2, 1},  // right
    {1, 0},  // up
    {1, 2},  // down
};

}  // namespace

const char* cube_face_name(CubeFace face) {
  switch (face) {
    case CubeFace::kForward: return "forward";
    case CubeFace::kBack: return "back";
    case CubeFace::kLeft: return "left";
    case CubeFace::kRight: return "right";
    case CubeFace::kUp: return "up";
    case CubeFace::kDown: return "down";
  }
  return "?";
}

UnfoldedCubeCamera::UnfoldedCubeCamera(const UnfoldedCubeCameraParams& params) : params_(params) {
  if (!finite3(params.position) || !finite3(params.look_at) || !finite3(params.up)) {
    throw InvalidInput("unfolded cube camera: position, look_at and up must be finite (world LPS mm)");
  }
  const glm::dvec3 view = params.look_at - params.position;
  if (!(glm::length(view) > 0.0)) {
    throw InvalidInput(concat("unfolded cube camera: look_at equals position (", params.position.x,
                              ", ", params.position.y, ", ", params.position.z,
                              "); expected a point to look at away from the camera"));
  }
  if (!(glm::length(params.up) > 0.0)) {
    throw InvalidInput("unfolded cube camera: up is the zero vector; expected a world direction");
  }
  const glm::dvec3 f = glm::normalize(view);
  const glm::dvec3 side = glm::cross(f, glm::normalize(params.up));
  if (!(glm::length(side) > 1e-6)) {
    throw InvalidInput(concat("unfolded cube camera: up (", params.up.x, ", ", params.up.y, ", ",
                              params.up.z, ") is parallel to the view direction; expected an up "
                              "vector across the view"));
  }
  if (params.face_size < 1 || params.face_size > kMaxFaceSize) {
    throw InvalidInput(concat("unfolded cube camera: face_size ", params.face_size,
                              " is outside [1, ", kMaxFaceSize, "] pixels"));
  }
  const glm::dvec3 r = glm::normalize(side);  // right = forward × up
  const glm::dvec3 u = glm::cross(r, f);
  // Each face: right = axis × up, and the shared edges of the cross coincide on the cube
  // (e.g. forward's right edge f + r is right's left edge r − (−f)).
  basis_[static_cast<int>(CubeFace::kForward)] = {f, r, u};
  basis_[static_cast<int>(CubeFace::kRight)] = {r, -f, u};
  basis_[static_cast<int>(CubeFace::kBack)] = {-f, -r, u};
  basis_[static_cast<int>(CubeFace::kLeft)] = {-r, f, u};
  basis_[static_cast<int>(CubeFace::kUp)] = {u, r, -f};
  basis_[static_cast<int>(CubeFace::kDown)] = {-u, r, f};
}

glm::ivec2 UnfoldedCubeCamera::face_origin(CubeFace face) const {
  const int i = static_cast<int>(face);
  return {kFaceCell[i][0] * params_.face_size, kFaceCell[i][1] * params_.face_size};
}

std::optional<CubeFace> UnfoldedCubeCamera::face_at(double x, double y) const {
  if (!(x >= 0.0 && y >= 0.0 && x < width() && y < height())) return std::nullopt;
  const int col = static_cast<int>(x / params_.face_size);
  const int row = static_cast<int>(y / params_.face_size);
  for (int i = 0; i < kCubeFaceCount; ++i) {
    if (kFaceCell[i][0] == col && kFaceCell[i][1] == row) return static_cast<CubeFace>(i);
  }
  return std::nullopt;
}

bool UnfoldedCubeCamera::generate_ray(double x, double y, Ray& ray) const {
  const std::optional<CubeFace> face = face_at(x, y);
  if (!face) return false;
  const CubeFaceBasis& b = basis(*face);
  const glm::ivec2 o = face_origin(*face);
  const double f = params_.face_size;
  const double sx = 2.0 * (x - o.x) / f - 1.0;
  const double sy = 1.0 - 2.0 * (y - o.y) / f;
  ray.origin = params_.position;
  ray.direction = glm::normalize(b.axis + sx * b.right + sy * b.up);
  ray.tnear = 0.0;
  ray.tfar = std::numeric_limits<double>::infinity();
  return true;
}

CubeFace UnfoldedCubeCamera::face_of(const glm::dvec3& d) const {
  // Components along forward, right and up; the largest magnitude picks the axis, ties
  // going to forward/back, then right/left, then up/down.
  const CubeFaceBasis& fw = basis(CubeFace::kForward);
  const double c[3] = {glm::dot(d, fw.axis), glm::dot(d, fw.right), glm::dot(d, fw.up)};
  int axis = 0;
  if (std::abs(c[1]) > std::abs(c[axis])) axis = 1;
  if (std::abs(c[2]) > std::abs(c[axis])) axis = 2;
  switch (axis) {
    case 0: return c[0] >= 0.0 ? CubeFace::kForward : CubeFace::kBack;
    case 1: return c[1] >= 0.0 ? CubeFace::kRight : CubeFace::kLeft;
    default: return c[2] >= 0.0 ? CubeFace::kUp : CubeFace::kDown;
  }
}

glm::dvec2 UnfoldedCubeCamera::image_position(const glm::dvec3& direction) const {
  const CubeFace face = face_of(direction);
  const CubeFaceBasis& b = basis(face);
  const double a = glm::dot(direction, b.axis);
  CHECK(a > 0.0, "direction (", direction.x, ", ", direction.y, ", ", direction.z,
        ") has no positive component on its face axis");
  const double sx = glm::dot(direction, b.right) / a;
  const double sy = glm::dot(direction, b.up) / a;
  const glm::ivec2 o = face_origin(face);
  const double f = params_.face_size;
  // A direction on the face's far edge (sx or sy exactly ±1) stays in this face's
  // square, so that every direction lands on a pixel of its own face.
  const double far = f * (1.0 - 1e-12);
  return {o.x + std::min(0.5 * f * (sx + 1.0), far), o.y + std::min(0.5 * f * (1.0 - sy), far)};
}

glm::dvec3 UnfoldedCubeCamera::view_plane_normal(const Ray& ray) const {
  return basis(face_of(ray.direction)).axis;
}

}  // namespace colonray
