// Scene description: what to load, which surface, which camera, how to shade, what
// to write. Scenes are TOML files (docs/scene-reference.md lists every key with its
// default and unit) parsed into the typed structs below; every value remembers where
// it was set, and an unknown, mistyped or out-of-range key is a SceneError naming
// "file:line:column: section.key" and what was expected.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "features/mesh_curvature.h"
#include "features/shape_index.h"
#include "features/centerline.h"
#include "render/camera.h"
#include "render/camera_path.h"
#include "render/flattened_wall_camera.h"
#include "render/curvature_shader.h"
#include "render/embree_device.h"
#include "render/implicit_tracer.h"
#include "render/lights.h"
#include "render/phong_shader.h"
#include "render/lesion_shader.h"
#include "src/scene/lesion_spec.h"
#include "render/ambient_occlusion.h"
#include "src/phantom/phantom.h"
#include "src/prefilter/anisotropic_diffusion.h"
#include "src/scene/behind_wall_spec.h"

namespace colonray {

struct SourceLocation {
  std::string file;  // scene file, "<built-in default scene>" or "--set key=value"
  int line = 0;      // 1-based; 0 when unknown (command-line overrides)
  int column = 0;
  // "file:line:column", or just "file" when the line is unknown.
  std::string str() const;
};

// [volume]: where the HU volume comes from.
struct VolumeSpec {
  std::filesystem::path path;            // resolved against the scene's folder; empty for a phantom
  std::optional<PhantomParams> phantom;  // [volume.phantom]
  std::string series;                    // DICOM: series UID when the folder holds several
  bool resample_uneven_slices = false;   // DICOM: resample missing/uneven slices instead of refusing
  std::optional<float> replace_non_finite;  // HU written over NaN/inf voxels instead of refusing
  // [volume.prefilter]: anisotropic diffusion of the HU volume before every stage that
  // reads it (§2.2.2); unset: none.
  std::optional<AnisotropicDiffusionParams> prefilter;
  std::uint64_t max_memory_mib = 0;      // refuse volumes needing more to read; 0: half the physical memory
  // A volume handed over in memory (the Python module's Session(volume=...)): used
  // instead of the phantom or the file; `memory_id` identifies its samples and geometry
  // in the stage keys (memory_volume_id()).
  std::shared_ptr<const Volume> memory;
  std::string memory_id;
};

// What identifies an in-memory volume in stage keys: a checksum of its samples and its
// exact geometry.
std::string memory_volume_id(const Volume& volume);

// [surface]: the iso-surface both ray paths render.
struct SurfaceSpec {
  float iso = -650.0f;  // HU
  SurfaceSource source = SurfaceSource::kOriginal;  // the original or a dilated volume ([lesions])
  // The mesh path's resolution knobs (meshing/mesh_resolution.h): marching cubes on
  // every step-th sample (voxels, >= 1), then decimation to this fraction of the faces
  // ((0, 1], 1 = none).
  int step = 1;
  double decimate = 1.0;
};

enum class RenderPath { kMesh, kImplicit };
std::string_view to_string(RenderPath path);

// [camera]
enum class CameraType { kPinhole, kUnfoldedCube, kFlattenedWall };
std::string_view to_string(CameraType type);
struct CameraSpec {
  CameraType type = CameraType::kPinhole;
  // position, look_at, up, fov, width, height. A fly-through sets position and look_at
  // from the centerline at every frame; otherwise pinhole and unfolded_cube need them.
  PinholeCameraParams pinhole;
  bool has_pose = false;  // position and look_at were given
  int face_size = 256;    // unfolded_cube: pixels per cube face (image 4F x 3F)
  FlattenedWallCameraParams flattened;  // flattened_wall: columns, row step, arc range
};

// [centerline]: the lumen centerline (features/centerline.h), extracted from the volume
// or read from a JSON file written by `colonray centerline`.
struct CenterlineSpec {
  std::filesystem::path path;  // resolved against the scene's folder; empty: extract
  CenterlineOptions options;   // threshold defaults to [surface] iso
};

// [flythrough]: camera stations along the centerline for `colonray flythrough`.
struct FlythroughSpec {
  std::optional<int> frames;      // a frame count, or
  double step_mm = 2.0;           // the arc-length step between frames
  CameraPathOptions path;         // look_ahead_mm, max_look_angle_deg
  double fps = 25.0;              // of the MP4
};

// [implicit]: the reference caster's root finding (render/implicit_tracer.h).
using ImplicitSpec = ImplicitOptions;

// [render]
struct RenderSpec {
  RenderPath path = RenderPath::kMesh;
  int threads = 0;         // 0: all hardware threads
  std::uint64_t seed = 1;  // per-pixel sampling seed
  // Embree build quality of the mesh path's BVH: kLow builds about 4x faster than
  // kMedium for quick previews and traces somewhat slower; kHigh the reverse. Empty
  // ("auto"): kLow for a BVH that serves one frame (Pipeline::set_single_view), else
  // kMedium.
  std::optional<BvhQuality> bvh_quality;
};

// [curvature]: how shape index and curvedness are estimated when a shading or an
// export needs them.
enum class CurvatureMethod { kVolume, kMesh };
struct CurvatureSpec {
  CurvatureMethod method = CurvatureMethod::kVolume;  // Yoshida's volumetric estimate, or CGAL jet fitting
  VolumetricCurvatureOptions volume;                  // sigma (mm)
  MeshCurvatureOptions mesh;                          // rings, degree
};

// [shading]
struct ShadingSpec {
  ShadingModel model = ShadingModel::kViewForum;
  ViewForumParams viewforum;
  CurvatureShaderParams curvature;  // model = "curvature"
  LesionShaderParams lesion;        // model = "dilation" | "contrast"
};

// [lighting], [lighting.rim], [shadows], [ao]: lighting models, hard shadows and ambient
// occlusion (thesis §5.1, §5.2; docs/lighting.md). Parsed in lighting_scene.cpp.
enum class LightingModel { kViewForum, kPoint, kDirectional, kTube, kThreePoint };
std::string_view to_string(LightingModel model);
struct LightingSpec {
  LightingModel model = LightingModel::kViewForum;
  std::optional<glm::vec3> color;        // unset: shading.light_color
  std::optional<float> intensity;        // unset: shading.light_intensity
  std::optional<double> shininess;       // unset: shading.shininess
  std::optional<glm::dvec3> direction;   // directional; unset: the view plane normal
  std::optional<glm::dvec3> position;    // point; unset: at the camera
  double falloff_distance_mm = 0.0;      // point, tube: 0 = no falloff
  double wall_distance_fraction = 0.25;  // three_point: key/fill distance / lumen radius
  std::optional<double> light_distance_mm;  // three_point: explicit key/fill distance
  double key_share = 0.6, fill_share = 0.4;  // three_point: split of the intensity (key + fill = 1)
  double back_intensity = 0.2;               // three_point: back light, × the intensity
  BackLight back_light = BackLight::kDirectional;  // three_point
  std::optional<double> back_distance_mm;    // three_point, point back light; unset: 4 × key distance
  RimParams rim;                         // [lighting.rim]
};
struct ShadowSpec {
  bool enabled = false;
  double distance_ahead_mm = 25.0;  // the light's arc length ahead of the camera
  bool model_lights = false;        // light = "model": the model's lights cast the shadows
};
using AoSpec = AoParams;

// [output]: files a render writes. Relative paths are relative to the current folder.
struct OutputSpec {
  std::filesystem::path image = "out/render.png";
  std::vector<std::string> aovs;  // any of "depth", "normal", "position", "ao"
  std::filesystem::path legend;   // colour-map legend PNG; empty: <image stem>.legend.png
  std::filesystem::path ao_image;  // greyscale PNG of the AO factor; empty: none
};

struct Scene {
  std::string name;                 // the scene file, or "<built-in default scene>"
  std::filesystem::path directory;  // relative volume paths resolve against this
  VolumeSpec volume;
  SurfaceSpec surface;
  CameraSpec camera;
  ShadingSpec shading;
  CurvatureSpec curvature;
  RenderSpec render;
  ImplicitSpec implicit;
  CenterlineSpec centerline;
  FlythroughSpec flythrough;
  LesionSpec lesions;               // [lesions]
  LightingSpec lighting;
  ShadowSpec shadows;
  AoSpec ao;
  OutputSpec output;
  BehindWallSpec behind_wall;  // [threshold_projection] [transparency] [wall_thickness] [magic_lens] [candidates]
  // "section.key" -> where its value was set; keys left at their default are absent.
  std::map<std::string, SourceLocation> locations;

  // Where `key` was set, or the scene itself when it kept its default.
  SourceLocation where(std::string_view key) const;
};

// Parses a scene file, then applies "--set section.key=value" overrides (in order).
// Throws SceneError (syntax, unknown key, wrong type, out-of-range value, missing
// required key) or IoError (file cannot be read).
Scene load_scene(const std::filesystem::path& file, const std::vector<std::string>& overrides = {});

// Parses scene text; `name` is used in messages, `directory` resolves relative paths.
Scene parse_scene(std::string_view text, const std::string& name, const std::filesystem::path& directory,
                  const std::vector<std::string>& overrides = {});

// The built-in default scene (scenes/default.toml compiled into the program): the
// default phantom seen from inside the colon, looking at a contrast-covered flat
// lesion between two folds, like figure 4.2 of the thesis.
Scene default_scene(const std::vector<std::string>& overrides = {});
std::string_view default_scene_text();

}  // namespace colonray
