#include "meshing/mesh_resolution.h"

#include <algorithm>
#include <cmath>

#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>
#include <OpenMesh/Tools/Decimater/Observer.hh>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/progress.h"

namespace colonray {

namespace {

// −g/|g| of the full-resolution gradient at a world point, or `fallback` where it
// vanishes. The threshold is relative to nothing on purpose: HU gradients at the colon
// wall are tens to hundreds of HU/mm, a vanishing one is a flat field.
glm::vec3 gradient_normal(const Volume& volume, const glm::dvec3& world, const glm::vec3& fallback) {
  const glm::dvec3 g = volume.gradient_trilinear(volume.geometry().voxel_from_world(world));
  const double len = glm::length(g);
  if (!std::isfinite(len) || len <= 1e-12) return fallback;
  return glm::vec3(-g / len);
}

// Forwards the decimater's collapse count to a Progress every 1000 collapses.
class ProgressObserver final : public OpenMesh::Decimater::Observer {
 public:
  explicit ProgressObserver(Progress* progress) : Observer(1000), progress_(progress) {}
  void notify(std::size_t step) override {
    if (progress_ && step > reported_) progress_->advance(step - reported_);
    reported_ = std::max(reported_, step);
  }

 private:
  Progress* progress_;
  std::size_t reported_ = 0;
};

}  // namespace

IsoSurface marching_cubes_stepped(const Volume& volume, const MarchingCubesOptions& options, int step,
                                  Progress* progress) {
  if (step < 1) throw InvalidInput(concat("surface.step: expected an integer >= 1, got ", step));
  if (step == 1) return marching_cubes(volume, options, progress);
  const VolumeGeometry& g = volume.geometry();
  VolumeGeometry coarse = g;
  for (int a = 0; a < 3; ++a) {
    coarse.dims[a] = (g.dims[a] - 1) / step + 1;
    coarse.spacing[a] = g.spacing[a] * step;
    if (coarse.dims[a] < 2) {
      throw InvalidInput(concat("surface.step = ", step, " leaves ", coarse.dims[a], " sample(s) on axis ", a,
                                " of a volume with ", g.dims[a], "; marching cubes needs at least 2"));
    }
  }
  std::vector<float> samples(coarse.voxel_count());
  std::size_t n = 0;
  for (int k = 0; k < coarse.dims.z; ++k) {
    for (int j = 0; j < coarse.dims.y; ++j) {
      for (int i = 0; i < coarse.dims.x; ++i) samples[n++] = volume.at(i * step, j * step, k * step);
    }
  }
  const Volume coarse_volume(coarse, std::move(samples));
  IsoSurface surface = marching_cubes(coarse_volume, options, progress);
  for (std::size_t v = 0; v < surface.positions.size(); ++v) {
    surface.normals[v] = gradient_normal(volume, surface.positions[v], surface.normals[v]);
  }
  return surface;
}

void set_normals_from_volume(SurfaceMesh& mesh, const Volume& volume) {
  for (const auto vh : mesh.vertices()) {
    const SurfaceMesh::Point& p = mesh.point(vh);
    const SurfaceMesh::Normal& old = mesh.normal(vh);
    const glm::vec3 n = gradient_normal(volume, glm::dvec3(p[0], p[1], p[2]), glm::vec3(old[0], old[1], old[2]));
    mesh.set_normal(vh, SurfaceMesh::Normal(n.x, n.y, n.z));
  }
}

std::size_t decimation_work_units(std::size_t faces, double keep_fraction) {
  const double target = std::max(1.0, std::round(keep_fraction * static_cast<double>(faces)));
  return static_cast<std::size_t>(std::max(0.0, (static_cast<double>(faces) - target) / 2.0));
}

DecimationReport decimate_mesh(SurfaceMesh& mesh, const Volume& volume, double keep_fraction, Progress* progress) {
  if (!(keep_fraction > 0.0 && keep_fraction <= 1.0)) {
    throw InvalidInput(concat("surface.decimate: expected a fraction of faces to keep in (0, 1], got ", keep_fraction));
  }
  DecimationReport report;
  report.faces_before = mesh.n_faces();
  if (keep_fraction == 1.0 || mesh.n_faces() == 0) {
    report.faces_after = mesh.n_faces();
    return report;
  }
  // The normal-flipping module reads face normals; they live only while decimating.
  mesh.request_face_normals();
  mesh.update_face_normals();
  {
    using Decimater = OpenMesh::Decimater::DecimaterT<SurfaceMesh>;
    using Quadric = OpenMesh::Decimater::ModQuadricT<SurfaceMesh>::Handle;
    using NormalFlipping = OpenMesh::Decimater::ModNormalFlippingT<SurfaceMesh>::Handle;
    Decimater decimater(mesh);
    Quadric quadric;
    NormalFlipping flipping;
    decimater.add(quadric);
    decimater.add(flipping);
    decimater.module(quadric).unset_max_err();
    decimater.module(flipping).set_max_normal_deviation(90.0);
    CHECK(decimater.initialize(), "the OpenMesh decimater refused its modules");
    ProgressObserver observer(progress);
    if (progress) decimater.set_observer(&observer);
    const auto target = static_cast<std::size_t>(
        std::max<double>(1.0, std::round(keep_fraction * static_cast<double>(report.faces_before))));
    decimater.decimate_to_faces(0, target);
    // Before the decimater goes: it releases the status flags that mark what it deleted.
    mesh.garbage_collection();
  }
  mesh.release_face_normals();
  set_normals_from_volume(mesh, volume);
  report.faces_after = mesh.n_faces();
  return report;
}

}  // namespace colonray
