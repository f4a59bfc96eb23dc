// The pipeline: from a scene to the data it needs, computing only that.
//
// Each accessor is a stage that declares its inputs (other stages) and parameters in
// its cache key (stage_cache.h): asking for the mesh tracer pulls the mesh, which pulls
// the volume; nothing else runs. A render pulls only what its path, shading, camera and
// outputs need, and re-uses any stage whose inputs and parameters are unchanged.
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "meshing/marching_cubes.h"
#include "meshing/surface_mesh.h"
#include "features/candidates.h"
#include "features/centerline.h"
#include "features/contrast_clusters.h"
#include "features/wall_masks.h"
#include "render/camera.h"
#include "render/camera_path.h"
#include "render/film.h"
#include "render/polyline_nearest.h"
#include "render/integrator.h"
#include "render/shading.h"
#include "render/tracer.h"
#include "src/core/cancel.h"
#include "src/core/progress.h"
#include "src/core/volume.h"
#include "src/phantom/phantom.h"
#include "src/pipeline/stage_cache.h"
#include "src/scene/scene.h"

namespace colonray {

class MeshBvh;

// What the volume stage produces: the HU volume, and its ground truth for a phantom.
struct VolumeStage {
  std::shared_ptr<const Volume> volume;
  std::shared_ptr<const PhantomTruth> truth;  // null unless the volume is a phantom
};

// Stage names as they appear in timing summaries and StageCache::runs().
namespace stage {
inline constexpr std::string_view kVolume = "volume";
inline constexpr std::string_view kPrefilter = "prefilter";  // [volume.prefilter]
inline constexpr std::string_view kMarchingCubes = "marching cubes";
inline constexpr std::string_view kMeshBuild = "mesh build";
inline constexpr std::string_view kDecimate = "decimate";
inline constexpr std::string_view kBvh = "bvh build";
// The hit attributes a shading reads, bound onto the BVH of the surface.
inline constexpr std::string_view kHitAttributes = "hit attributes";
inline constexpr std::string_view kBricks = "min/max bricks";
inline constexpr std::string_view kAnnotate = "mesh attributes";
inline constexpr std::string_view kCenterline = "centerline";
inline constexpr std::string_view kRender = "trace + shade";
// lesions
inline constexpr std::string_view kWallMasks = "wall masks";
inline constexpr std::string_view kWallFilter = "wall filter";
inline constexpr std::string_view kContrastClusters = "contrast clusters";
inline constexpr std::string_view kDilatedVolume = "dilated volume";
inline constexpr std::string_view kDilatedSurface = "dilated surface";  // marching cubes on it
inline constexpr std::string_view kCandidates = "candidates";
inline constexpr std::string_view kAoBake = "ao bake";                 // lighting_stage.cpp
inline constexpr std::string_view kCenterlineIndex = "centerline index";  // lighting_stage.cpp
}  // namespace stage

class Pipeline {
 public:
  // `cache` and `timings` outlive the pipeline; several pipelines (a sweep, a
  // fly-through) may share one cache. The phantom of [volume.phantom] is cached on disk
  // in `phantom_cache_dir` (src/phantom/phantom_cache.h); empty, the default, turns the
  // disk cache off. The front ends that own the environment pass
  // default_phantom_cache_dir(); the pipeline reads no environment itself.
  Pipeline(Scene scene, StageCache& cache, Timings& timings, std::filesystem::path phantom_cache_dir = {});

  const Scene& scene() const { return scene_; }
  // Whether stages draw progress lines (on by default; a fly-through turns them off and
  // draws its own).
  void set_progress_lines(bool on) { progress_lines_ = on; }
  // Whether the pipeline serves one frame of the scene's camera (a `colonray render`):
  // then the mesh path's BVH holds only the triangles that frame's rays can reach
  // (render/ray_reach.h; exact, the same image) and [render] bvh_quality "auto" builds it
  // at low quality. Off by default: a fly-through, the viewer and a Python session
  // reuse one BVH for every camera.
  void set_single_view(bool on) { single_view_ = on; }
  // [render] bvh_quality, "auto" resolved as set_single_view says.
  BvhQuality bvh_quality() const;
  // Renders poll `flag` once a tile and stop with Interrupted when it is requested (the
  // Python module's Ctrl-C); null (the default) renders to the end.
  void set_cancel_flag(const CancelFlag* flag) { cancel_ = flag; }
  // Renders trace and shade only the pixels whose entry is non-zero, the others are
  // misses (RenderSettings::pixel_mask); null: every pixel. The mask must outlive the
  // renders and have the camera's width × height entries.
  void set_pixel_mask(const std::vector<std::uint8_t>* mask) { pixel_mask_ = mask; }

  // The HU volume: the phantom of [volume.phantom] or the file of [volume.path], after
  // the [volume.prefilter] when the scene has one.
  std::shared_ptr<const Volume> volume();
  // Ground truth when the volume is a phantom, else null.
  std::shared_ptr<const PhantomTruth> phantom_truth();
  // Marching cubes at [surface] iso on every [surface] step-th sample of
  // surface_volume() (the volume itself unless [surface] source names a dilated one).
  std::shared_ptr<const IsoSurface> iso_surface();
  // The OpenMesh surface, decimated to [surface] decimate of its faces (throws
  // InternalError if marching cubes produced faces OpenMesh refuses; they are counted in
  // the message).
  std::shared_ptr<const SurfaceMesh> surface_mesh();
  // The surface mesh with the named vertex properties (meshing/surface_mesh.h names:
  // shape_index, curvedness, k1, k2, k1_direction, k2_direction; displacement against
  // the original volume, contrast and contrast_peak_hu from the contrast clusters)
  // computed by the stages that produce them; the plain mesh when `properties` is empty.
  // Throws InvalidInput naming an unknown property.
  std::shared_ptr<const SurfaceMesh> annotated_mesh(std::vector<std::string> properties);

  // The tracer of a ray path whose hits carry the attributes in `attribute_mask`
  // (as Shader::required_attributes()): an Embree BVH over the
  // (annotated) mesh for RenderPath::kMesh; the iso-surface caster with its min/max
  // bricks (no mesh, no BVH) for kImplicit, with attributes evaluated at each hit.
  // With a `reach`, the mesh path's BVH holds only the triangles it does not exclude
  // (mesh_bvh).
  std::shared_ptr<const SurfaceTracer> tracer(RenderPath path, AttributeMask attribute_mask = {},
                                              const RayReach* reach = nullptr);
  // The Embree BVH of the mesh path at [render] bvh_quality. It depends on the surface
  // alone (never on shading or attributes); without decimation it is built straight
  // from the marching-cubes output, so a plain render builds no OpenMesh surface.
  // With a `reach` (no decimation), over only the triangles the reach does not exclude;
  // such a BVH is cached under the reach.
  // A single view (set_single_view) whose hits carry only `attributes` that each
  // vertex determines alone (no mesh neighbourhood, no baked AO) runs marching cubes
  // over the cells the reach may hold only (marching_cubes_within): the same BVH.
  std::shared_ptr<const MeshBvh> mesh_bvh(const RayReach* reach = nullptr, AttributeMask attributes = {});

  // The lumen centerline: read from [centerline] path, or extracted from the volume.
  std::shared_ptr<const Centerline> centerline();
  // A camera path along the centerline, up seeded by [camera] up, look-ahead from
  // [flythrough].
  CameraPath camera_path();

  // Lesion stages ([lesions], docs/lesions.md), each computed only when asked for:
  // the layered wall masks of the volume;
  std::shared_ptr<const WallMasks> wall_masks();
  // the masked wall filter's values (masked_wall_filter_values order; empty with
  // lesions.filter = "none");
  std::shared_ptr<const std::vector<float>> wall_filter();
  // the contrast clusters;
  std::shared_ptr<const ContrastClusters> contrast_clusters();
  // the volume the surface is extracted from ([surface] source): the volume itself or
  // the dilated one;
  std::shared_ptr<const Volume> surface_volume();
  // the candidates of both kinds (contrast-cluster, then contrast-elevated).
  std::shared_ptr<const std::vector<Candidate>> candidates();

  // The scene's camera ([camera] type): a pinhole or an unfolded cube at [camera]
  // position/look_at (SceneError if the scene gives none), or the flattened wall along
  // the centerline.
  std::unique_ptr<Camera> make_camera();
  // The legend of the wall colour map when the shading colours the wall by a value
  // (curvature, lesion, threshold-projection and wall-thickness models), else empty;
  // read from the scene's description of the colour map, no shader is built.
  std::optional<ShaderLegend> legend() const;

  // --- lighting, shadows, ambient occlusion (lighting_stage.cpp) ---
  // The one shader factory: the model of [shading] lit by [lighting] (model, rim), with
  // [shadows] and [ao], for one frame seen by `camera`: lights fixed to the camera (three-point) or placed ahead
  // of it on the centerline (the shadow light) follow it, so a fly-through moves them.
  // Throws SceneError naming the key when a model needs what the camera or path cannot
  // give (three-point or the shadow light with a flattened-wall camera; baked AO on
  // the implicit path).
  std::unique_ptr<Shader> make_shader(const Camera& camera, RenderPath path);
  // Nearest-point index over the centerline (tube light, shadow light).
  std::shared_ptr<const PolylineNearest> centerline_index();
  // The surface mesh with the baked "ao" vertex property ([ao] sampling keys), cached
  // apart from lights, so lighting changes never re-bake.
  std::shared_ptr<const SurfaceMesh> ao_baked_mesh();
  // [ao] max_distance in mm (voxels: times the mean voxel spacing).
  double ao_max_distance_mm();

  // Renders the scene's camera with the scene's path and shading; the film holds the
  // AOV channels listed in [output] aovs.
  Film render();
  // `stats`, if given, receives the trace/shade split of the frame.
  Film render(RenderPath path, RenderStats* stats = nullptr);
  // The same through another camera (a fly-through frame). `cancel`, if given, stops the
  // frame with RenderCancelled (render/cancellable_shader.h) once it is raised (the
  // viewer: a new input cancels the old view's refinement).
  Film render(const Camera& camera, RenderPath path, RenderStats* stats = nullptr,
              const std::atomic<bool>* cancel = nullptr);

 private:
  std::shared_ptr<const VolumeStage> volume_stage();
  // The volume as read or generated (source), and after [volume.prefilter] (everything
  // downstream is keyed by the latter).
  std::string source_volume_key() const;
  std::string volume_key() const;
  std::string mesh_key() const;
  // mesh_key() plus the decimation: the key of everything built on the surface mesh.
  std::string surface_key() const;
  std::shared_ptr<const SurfaceMesh> undecimated_mesh();
  std::string implicit_key() const;
  std::string curvature_key() const;
  std::string centerline_key() const;
  std::string wall_masks_key() const;
  std::string wall_filter_key() const;
  std::string clusters_key() const;
  std::string surface_volume_key() const;
  // Key part for the lesion vertex properties among `properties` (displacement, contrast).
  std::string lesion_attributes_key(const std::vector<std::string>& properties) const;
  // The AO sampling parameters the bake reads, and the bake's own key.
  std::string ao_key() const;
  std::string ao_bake_key() const;
  std::string bvh_key(const RayReach* reach) const;
  // The key of the stage annotated_mesh(properties) returns (properties sorted, unique).
  std::string annotated_mesh_key(const std::vector<std::string>& properties) const;
  // Computes the named properties (not baked AO) on `mesh`, a copy of the surface's
  // vertices: the body of annotated_mesh.
  void annotate(SurfaceMesh& mesh, const std::vector<std::string>& properties);
  // True if every property among `properties` is a function of one vertex's position
  // and normal alone (no mesh neighbourhood, no baked AO), so computing it for a
  // subset of the vertices gives the same values there.
  bool pointwise_properties(const std::vector<std::string>& properties) const;
  // The named properties for the traced vertices of a reach-limited `bvh` only, as a
  // point set in the BVH's record order (MeshTracer::TracedVertices).
  std::shared_ptr<const SurfaceMesh> traced_annotated_mesh(const MeshBvh& bvh, const RayReach* reach,
                                                           AttributeMask attributes,
                                                           const std::vector<std::string>& properties);
  // True when mesh_bvh(reach, attributes) builds from reached_iso_surface(*reach).
  bool reached_surface_only(const RayReach* reach, AttributeMask attributes) const;
  // Marching cubes over the cells `reach` may hold (cached under the reach).
  std::shared_ptr<const PartialIsoSurface> reached_iso_surface(const RayReach& reach);

  Scene scene_;
  bool progress_lines_ = true;
  bool single_view_ = false;
  std::filesystem::path phantom_cache_dir_;
  const CancelFlag* cancel_ = nullptr;
  const std::vector<std::uint8_t>* pixel_mask_ = nullptr;
  StageCache& cache_;
  Timings& timings_;
};

}  // namespace colonray
