// The pipeline: from a scene to the data it needs, computing only that.
//
// Each accessor is a stage that declares its inputs (other stages) and parameters in
// its cache key (stage_cache.h): asking for the mesh tracer pulls the mesh, which pulls
// the volume; nothing else runs. A render pulls only what its path, shading, camera and
// outputs need, and re-uses any stage whose inputs and parameters are unchanged.
#pragma once

#include <memory>
#include <string>

#include "meshing/marching_cubes.h"
#include "meshing/surface_mesh.h"
#include "features/centerline.h"
#include "render/camera.h"
#include "render/camera_path.h"
#include "render/film.h"
#include "render/integrator.h"
#include "render/shading.h"
#include "render/tracer.h"
#include "src/core/progress.h"
#include "src/core/volume.h"
#include "src/phantom/phantom.h"
#include "src/pipeline/stage_cache.h"
#include "src/scene/scene.h"

namespace colonray {

// What the volume stage produces: the HU volume, and its ground truth for a phantom.
struct VolumeStage {
  std::shared_ptr<const Volume> volume;
  std::shared_ptr<const PhantomTruth> truth;  // null unless the volume is a phantom
};

// Stage names as they appear in timing summaries and StageCache::runs().
namespace stage {
inline constexpr std::string_view kVolume = "volume";
inline constexpr std::string_view kMarchingCubes = "marching cubes";
inline constexpr std::string_view kMeshBuild = "mesh build";
inline constexpr std::string_view kBvh = "bvh build";
inline constexpr std::string_view kBricks = "min/max bricks";
inline constexpr std::string_view kAnnotate = "mesh attributes";
inline constexpr std::string_view kCenterline = "centerline";
inline constexpr std::string_view kRender = "trace + shade";
}  // namespace stage

class Pipeline {
 public:
  // `cache` and `timings` outlive the pipeline; several pipelines (a sweep, a
  // fly-through) may share one cache.
  Pipeline(Scene scene, StageCache& cache, Timings& timings);

  const Scene& scene() const { return scene_; }
  // Whether stages draw progress lines (on by default; a fly-through turns them off and
  // draws its own).
  void set_progress_lines(bool on) { progress_lines_ = on; }

  // The HU volume: the phantom of [volume.phantom] or the file of [volume.path].
  std::shared_ptr<const Volume> volume();
  // Ground truth when the volume is a phantom, else null.
  std::shared_ptr<const PhantomTruth> phantom_truth();
  // Marching cubes at [surface] iso on the volume.
  std::shared_ptr<const IsoSurface> iso_surface();
  // The OpenMesh surface (throws InternalError if marching cubes produced faces
  // OpenMesh refuses; they are counted in the message).
  std::shared_ptr<const SurfaceMesh> surface_mesh();
  // The surface mesh with the named vertex properties (meshing/surface_mesh.h names:
  // shape_index, curvedness, k1, k2, k1_direction, k2_direction, ...) computed by the
  // stages that produce them; the plain mesh when `properties` is empty. Throws
  // InvalidInput naming an unknown property.
  std::shared_ptr<const SurfaceMesh> annotated_mesh(std::vector<std::string> properties);

  // The tracer of a ray path whose hits carry the attributes in `attribute_mask`
  // (bits of Attribute, as Shader::required_attributes()): an Embree BVH over the
  // (annotated) mesh for RenderPath::kMesh; the iso-surface caster with its min/max
  // bricks (no mesh, no BVH) for kImplicit, with attributes evaluated at each hit.
  std::shared_ptr<const SurfaceTracer> tracer(RenderPath path, std::uint32_t attribute_mask = 0);

  // The lumen centerline: read from [centerline] path, or extracted from the volume.
  std::shared_ptr<const Centerline> centerline();
  // A camera path along the centerline, up seeded by [camera] up, look-ahead from
  // [flythrough].
  CameraPath camera_path();

  // The scene's camera ([camera] type): a pinhole or an unfolded cube at [camera]
  // position/look_at (SceneError if the scene gives none), or the flattened wall along
  // the centerline.
  std::unique_ptr<Camera> make_camera();
  std::unique_ptr<Shader> make_shader() const;
  // The same for an image of width × height pixels (a screen-space magic lens centres on
  // it); make_shader() uses the [camera] size.
  std::unique_ptr<Shader> make_shader(int width, int height) const;

  // Renders the scene's camera with the scene's path and shading; the film holds the
  // AOV channels listed in [output] aovs.
  Film render();
  // `stats`, if given, receives the trace/shade split of the frame.
  Film render(RenderPath path, RenderStats* stats = nullptr);
  // The same through another camera (a fly-through frame).
  Film render(const Camera& camera, RenderPath path, RenderStats* stats = nullptr);

 private:
  std::shared_ptr<const VolumeStage> volume_stage();
  std::string volume_key() const;
  std::string mesh_key() const;
  std::string implicit_key() const;
  std::string curvature_key() const;
  std::string centerline_key() const;

  Scene scene_;
  bool progress_lines_ = true;
  StageCache& cache_;
  Timings& timings_;
};

}  // namespace colonray
