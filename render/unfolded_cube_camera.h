// The unfolded cube camera (thesis §3.3.1, after Serlie et al. 2001): six 90° pinhole
// faces around one camera position, forward, back, left, right, up and down in the
// camera's frame, unfolded into one image so the reviewer sees every direction at once.
//
// Layout: a horizontal cross of F × F faces (F = face_size), image 4F wide and 3F tall,
//
//          +-------+
//          |  up   |
//   +------+-------+-------+-------+
//   | left |forward| right | back  |
//   +------+-------+-------+-------+
//          | down  |
//          +-------+
//
// folded so that neighbouring squares share their edge on the cube: the middle row is
// the horizon seen turning right (left → forward → right → back, all with the camera's
// up at the top), the up face is seen with the forward direction at its bottom edge and
// the down face with the forward direction at its top edge. Each face is a pinhole with
// a 90° field of view through the pixel centres; the six squares of the image outside
// the cross have no rays (generate_ray returns false). Every direction belongs to exactly
// one face (a direction on a cube edge to the first of forward, back, right, left, up,
// down), so the mapping direction ↔ image position is a bijection between the sphere and
// the cross.
//
// Distortion: a face is a plane projection, so solid angle per pixel falls as cos³ of
// the angle from the face's axis (a pixel at a face corner covers 1/(3√3) ≈ 0.19 of the
// solid angle of one at its centre), and straight lines bend where they cross from one
// face to the next.
#pragma once

#include <optional>

#include <glm/glm.hpp>

#include "render/camera.h"

namespace colonray {

enum class CubeFace { kForward = 0, kBack, kLeft, kRight, kUp, kDown };
inline constexpr int kCubeFaceCount = 6;
const char* cube_face_name(CubeFace face);  // "forward", "back", ...

struct UnfoldedCubeCameraParams {
  glm::dvec3 position{0.0};           // world LPS mm
  glm::dvec3 look_at{0.0, 0.0, 1.0};  // world LPS mm: the forward face's axis
  glm::dvec3 up{0.0, -1.0, 0.0};      // world direction, need not be unit
  int face_size = 256;                // pixels per face side; image 4F x 3F
};

// A face's orientation in world space: screen right and up of the face's pinhole.
struct CubeFaceBasis {
  glm::dvec3 axis{0.0}, right{0.0}, up{0.0};  // unit; right = axis × up
};

class UnfoldedCubeCamera final : public Camera {
 public:
  // Throws InvalidInput if a vector is not finite, look_at equals position, up is parallel
  // to the view direction or face_size is not in [1, 4096].
  explicit UnfoldedCubeCamera(const UnfoldedCubeCameraParams& params);

  int width() const override { return 4 * params_.face_size; }
  int height() const override { return 3 * params_.face_size; }
  // False outside the cross (and outside the image).
  bool generate_ray(double x, double y, Ray& ray) const override;
  // The axis of the face that `ray.direction` falls into.
  glm::dvec3 view_plane_normal(const Ray& ray) const override;

  // The face at image position (x, y), none outside the cross.
  std::optional<CubeFace> face_at(double x, double y) const;
  // The face a (non-zero) direction falls into.
  CubeFace face_of(const glm::dvec3& direction) const;
  // The image position (pixels, continuous) where `direction` (non-zero) is seen; the
  // inverse of generate_ray.
  glm::dvec2 image_position(const glm::dvec3& direction) const;
  // Top-left corner of a face's square in the image, pixels.
  glm::ivec2 face_origin(CubeFace face) const;
  const CubeFaceBasis& basis(CubeFace face) const { return basis_[static_cast<int>(face)]; }
  const UnfoldedCubeCameraParams& params() const { return params_; }

 private:
  UnfoldedCubeCameraParams params_;
  CubeFaceBasis basis_[kCubeFaceCount];
};

}  // namespace colonray
