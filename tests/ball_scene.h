// An analytic scene for compare and experiment tests: an air ball in tissue seen from
// its centre (every ray hits at depth R), written to a volume file the scene reads.
#pragma once

#include <algorithm>
#include <filesystem>
#include <sstream>
#include <string>

#include "src/core/volume.h"
#include "src/io/volume_io.h"

namespace colonray {

const glm::dvec3 kCentre(0.2, -0.3, 0.1);  // off the grid's symmetry, mm
constexpr double kRadius = 12.0;           // mm
constexpr double kSpacing = 1.0;           // mm, isotropic: a voxel is 1 mm

// The ball: -650 HU at radius R, 175 HU/mm (a CT-like wall), clamped to [-1000, 300].
inline std::filesystem::path write_ball(const std::filesystem::path& dir) {
  VolumeGeometry g;
  g.dims = {33, 33, 33};
  g.spacing = glm::dvec3(kSpacing);
  g.origin = glm::dvec3(-16.0 * kSpacing);
  Volume v(g, 0.0f);
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i) {
        const double d = glm::length(g.world_from_voxel(glm::dvec3(i, j, k)) - kCentre);
        v.at(i, j, k) = static_cast<float>(std::clamp(-650.0 + 175.0 * (d - kRadius), -1000.0, 300.0));
      }
  const std::filesystem::path file = dir / "ball.nrrd";
  write_volume(v, file);
  return file;
}

inline std::string ball_scene(const std::filesystem::path& volume) {
  std::ostringstream s;
  s << "[volume]\npath = \"" << volume.string() << "\"\n[surface]\niso = -650.0\n"
    << "[camera]\nposition = [" << kCentre.x << ", " << kCentre.y << ", " << kCentre.z << "]\n"
    << "look_at = [" << kCentre.x + 10.0 << ", " << kCentre.y + 3.0 << ", " << kCentre.z + 2.0 << "]\n"
    << "fov = 70.0\nwidth = 40\nheight = 32\n";
  return s.str();
}

}  // namespace colonray
