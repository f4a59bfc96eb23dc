#include "src/scene/scene.h"

#include <fstream>
#include <span>
#include <sstream>

#include "src/core/errors.h"
#include "src/core/hash.h"
#include "src/scene/lighting_scene.h"
#include "src/scene/table_reader.h"
#include "src/scene/lesion_scene.h"
#include "src/scene/behind_wall_scene.h"

namespace colonray {

namespace fs = std::filesystem;
using scene_detail::Range;
using scene_detail::TableReader;

std::string memory_volume_id(const Volume& volume) {
  const VolumeGeometry& g = volume.geometry();
  const std::uint64_t sum = checksum_64(std::as_bytes(volume.samples()));
  std::ostringstream id;
  id.precision(17);
  id << "samples=" << std::hex << sum << std::dec << " dims=" << g.dims.x << ',' << g.dims.y << ',' << g.dims.z
     << " spacing=" << g.spacing.x << ',' << g.spacing.y << ',' << g.spacing.z << " origin=" << g.origin.x << ','
     << g.origin.y << ',' << g.origin.z << " direction=";
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) id << g.direction[c][r] << (c == 2 && r == 2 ? "" : ",");
  return id.str();
}

std::string SourceLocation::str() const {
  if (line <= 0) return file;
  return concat(file, ":", line, ":", column);
}

std::string_view to_string(CameraType type) {
  switch (type) {
    case CameraType::kPinhole: return "pinhole";
    case CameraType::kUnfoldedCube: return "unfolded_cube";
    case CameraType::kFlattenedWall: return "flattened_wall";
  }
  return "?";
}

std::string_view to_string(RenderPath path) {
  switch (path) {
    case RenderPath::kMesh: return "mesh";
    case RenderPath::kImplicit: return "implicit";
  }
  return "?";
}

SourceLocation Scene::where(std::string_view key) const {
  const auto it = locations.find(std::string(key));
  if (it != locations.end()) return it->second;
  return SourceLocation{name, 0, 0};
}

namespace {

constexpr const char* kDefaultSceneName = "<built-in default scene>";

void read_volume(TableReader& t, const fs::path& directory, VolumeSpec& out) {
  const bool has_path = t.has("path");
  const bool has_phantom = t.has("phantom");
  if (has_path == has_phantom) {
    t.fail(has_path ? "phantom" : "path", "give exactly one of volume.path or volume.phantom");
  }
  if (has_path) {
    const std::string p = t.string("path", "");
    if (p.empty()) t.fail("path", "expected a file or folder name, got an empty string");
    out.path = fs::path(p).is_absolute() ? fs::path(p) : directory / p;
    out.series = t.string("series", "");
    out.resample_uneven_slices = t.boolean("resample_uneven_slices", false);
    if (t.has("replace_non_finite")) {
      out.replace_non_finite = static_cast<float>(t.number("replace_non_finite", 0.0, Range::closed(-1e5, 1e5)));
    }
    out.max_memory_mib = static_cast<std::uint64_t>(t.integer64("max_memory_mib", 0, 0, std::int64_t{1} << 40));
  }
  if (std::optional<TableReader> ph = t.table("phantom")) {
    PhantomParams params;
    const std::string size = ph->string("size", "default", {"small", "default", "full"});
    params.size = parse_phantom_size(size);
    params.seed = static_cast<std::uint64_t>(ph->integer64("seed", 1, 0, std::numeric_limits<std::int64_t>::max()));
    params.noise_sigma_hu = ph->number("noise", params.noise_sigma_hu, Range::closed(0.0, 1000.0));
    params.blur_sigma_mm = ph->number("blur", params.blur_sigma_mm, Range::closed(0.0, 10.0));
    params.spacing = ph->vec3("spacing", params.spacing, Range{0.05, 10.0, false, false});
    const std::string position = ph->string("position", "supine", {"supine", "prone"});
    params.position = position == "prone" ? PatientPosition::kProne : PatientPosition::kSupine;
    params.family = ph->boolean("family", false);
    for (const char* key : {"noise", "blur"}) {
      if (params.family && ph->has(key)) ph->fail(key, "is drawn per seed by volume.phantom.family = true");
    }
    ph->finish({"size", "seed", "noise", "blur", "spacing", "position", "family"});
    out.phantom = params;
  }
  if (std::optional<TableReader> f = t.table("prefilter")) {
    AnisotropicDiffusionParams d;
    // The method names of to_string(DiffusionMethod), spelled out: src/scene does not
    // link the ITK-based src/prefilter (it only needs the parameter struct).
    const std::string method = f->string("method", "gradient_anisotropic", {"gradient_anisotropic", "curvature_anisotropic"});
    d.method = method == "curvature_anisotropic" ? DiffusionMethod::kCurvature : DiffusionMethod::kGradient;
    d.iterations = f->integer("iterations", d.iterations, 1, 1000);
    d.conductance = f->number("conductance", d.conductance, Range{0.0, 100.0, true, false});
    d.time_step_mm = f->number("time_step", d.time_step_mm, Range::closed(0.0, 10.0));
    f->finish({"method", "iterations", "conductance", "time_step"});
    out.prefilter = d;
  }
  for (const char* key : {"series", "resample_uneven_slices", "replace_non_finite", "max_memory_mib"}) {
    if (!has_path && t.has(key)) t.fail(key, "applies only to a volume read from volume.path");
  }
  t.finish({"path", "phantom", "series", "resample_uneven_slices", "replace_non_finite", "max_memory_mib", "prefilter"});
}

void read_camera(TableReader& t, CameraSpec& spec) {
  const std::string type = t.string("type", "pinhole", {"pinhole", "unfolded_cube", "flattened_wall"});
  spec.type = type == "unfolded_cube"    ? CameraType::kUnfoldedCube
              : type == "flattened_wall" ? CameraType::kFlattenedWall
                                         : CameraType::kPinhole;
  PinholeCameraParams& c = spec.pinhole;
  if (t.has("position") != t.has("look_at")) t.require(t.has("position") ? "look_at" : "position");
  spec.has_pose = t.has("position");
  c.position = t.vec3("position", c.position);
  c.look_at = t.vec3("look_at", c.look_at);
  c.up = t.vec3("up", c.up);
  c.fov_degrees = t.number("fov", c.fov_degrees, Range::open(0.0, 180.0));
  c.width = t.integer("width", c.width, 1, 16384);
  c.height = t.integer("height", c.height, 1, 16384);
  if (spec.has_pose && c.position == c.look_at) t.fail("look_at", "must differ from camera.position");
  if (glm::length(c.up) == 0.0) t.fail("up", "must not be zero");
  if (spec.has_pose && glm::length(glm::cross(glm::normalize(c.look_at - c.position), glm::normalize(c.up))) < 1e-6) {
    t.fail("up", "must not be zero or parallel to the viewing direction (look_at - position)");
  }
  spec.face_size = t.integer("face_size", spec.face_size, 1, 4096);
  FlattenedWallCameraParams& f = spec.flattened;
  f.columns = t.integer("columns", f.columns, 1, 16384);
  f.row_step_mm = t.number("row_step", f.row_step_mm, Range::positive());
  f.s_begin_mm = t.number("arc_begin", f.s_begin_mm, Range::non_negative());
  if (t.has("arc_end")) f.s_end_mm = t.number("arc_end", 0.0, Range::non_negative());
  f.angle_offset_deg = t.number("angle_offset", f.angle_offset_deg, Range::closed(-360.0, 360.0));
  // The thesis's flattening by default: bent rays and the 2D area scaling (§3.3.2).
  f.bent_rays = t.string("rays", "bent", {"bent", "straight"}) == "bent";
  f.area_scaling = t.boolean("area_scaling", true);
  f.pixel_mm = t.number("pixel_size", f.pixel_mm, Range::closed(0.0, 100.0));
  if (f.pixel_mm > 0.0 && !f.area_scaling) t.fail("pixel_size", "applies only to camera.area_scaling = true");
  t.finish({"type", "position", "look_at", "up", "fov", "width", "height", "face_size", "columns", "row_step",
            "arc_begin", "arc_end", "angle_offset", "rays", "area_scaling", "pixel_size"});
}

void read_centerline(TableReader& t, const fs::path& directory, CenterlineSpec& c) {
  if (t.has("path")) {
    const std::string p = t.string("path", "");
    if (p.empty()) t.fail("path", "expected a JSON file name, got an empty string");
    c.path = fs::path(p).is_absolute() ? fs::path(p) : directory / p;
  }
  CenterlineOptions& o = c.options;
  o.lumen.threshold_hu = static_cast<float>(t.number("threshold", o.lumen.threshold_hu, Range::closed(-1e5, 1e5)));
  if (t.has("seed")) o.lumen.seed_world = t.vec3("seed", glm::dvec3(0.0));
  const int connectivity = t.integer("connectivity", 6, 6, 26);
  if (connectivity != 6 && connectivity != 26) t.fail("connectivity", "expected 6 or 26");
  o.lumen.connectivity = connectivity == 26 ? VoxelConnectivity::k26 : VoxelConnectivity::k6;
  o.end_inset_mm = t.number("end_inset", o.end_inset_mm, Range::non_negative());
  o.wall_power = t.number("wall_power", o.wall_power, Range::closed(0.0, 16.0));
  o.smoothing_sigma_mm = t.number("smoothing", o.smoothing_sigma_mm, Range::closed(0.0, 200.0));
  o.centering_iterations = t.integer("centering_iterations", o.centering_iterations, 0, 10);
  o.step_mm = t.number("step", o.step_mm, Range{0.0, 100.0, true, false});
  t.finish({"path", "threshold", "seed", "connectivity", "end_inset", "wall_power", "smoothing",
            "centering_iterations", "step"});
}

void read_flythrough(TableReader& t, FlythroughSpec& f) {
  if (t.has("frames") && t.has("step")) t.fail("step", "give flythrough.frames or flythrough.step, not both");
  if (t.has("frames")) f.frames = t.integer("frames", 1, 1, 100000);
  f.step_mm = t.number("step", f.step_mm, Range{0.0, 1000.0, true, false});
  f.path.look_ahead_mm = t.number("look_ahead", f.path.look_ahead_mm, Range{0.0, 1000.0, true, false});
  f.path.max_look_angle_deg = t.number("max_look_angle", f.path.max_look_angle_deg, Range{0.0, 90.0, true, false});
  f.fps = t.number("fps", f.fps, Range{0.0, 240.0, true, false});
  t.finish({"frames", "step", "look_ahead", "max_look_angle", "fps"});
}

void read_curvature(TableReader& t, CurvatureSpec& c) {
  c.method = t.string("method", "volume", {"volume", "mesh"}) == "mesh" ? CurvatureMethod::kMesh
                                                                       : CurvatureMethod::kVolume;
  c.volume.sigma_mm = t.number("sigma", c.volume.sigma_mm, Range{0.0, 100.0, true, false});
  c.mesh.rings = t.integer("rings", c.mesh.rings, 1, 8);
  c.mesh.fitting_degree = t.integer("degree", c.mesh.fitting_degree, 2, 4);
  t.finish({"method", "sigma", "rings", "degree"});
}

void read_range(TableReader& t, std::string_view key, double& lo, double& hi) {
  if (!t.has(key)) return;
  const std::vector<double> v = t.number_list(key, {}, Range{});
  if (v.size() != 2 || !(v[0] <= v[1])) t.fail(key, "expected [low, high] with low <= high");
  lo = v[0];
  hi = v[1];
}

void read_shading(TableReader& t, ShadingSpec& s) {
  std::vector<std::string_view> names;
  for (ShadingModel m : kShadingModels) names.push_back(to_string(m));
  const std::string model = t.string("model", std::string(to_string(s.model)), names);
  for (ShadingModel m : kShadingModels) {
    if (model == to_string(m)) s.model = m;
  }
  scene_detail::read_lesion_shading(t, s.model, s.lesion);
  CurvatureShaderParams& c = s.curvature;
  const std::string coloring = t.string("coloring", "shape_index", {"shape_index", "curvedness", "polyp"});
  c.coloring = coloring == "curvedness" ? CurvatureColoring::kCurvedness
               : coloring == "polyp"    ? CurvatureColoring::kPolypHighlight
                                        : CurvatureColoring::kShapeIndex;
  c.curvedness_max = t.number("curvedness_max", c.curvedness_max, Range::positive());
  read_range(t, "polyp_shape_index", c.highlight.si_min, c.highlight.si_max);
  read_range(t, "polyp_curvedness", c.highlight.cv_min, c.highlight.cv_max);
  c.highlight.color = t.color("polyp_color", c.highlight.color);
  c.highlight.strength = static_cast<float>(t.number("polyp_strength", c.highlight.strength, Range::closed(0.0, 1.0)));
  if (s.model != ShadingModel::kCurvature) {
    for (const char* key : {"coloring", "curvedness_max", "polyp_shape_index", "polyp_curvedness", "polyp_color",
                            "polyp_strength"}) {
      if (t.has(key)) t.fail(key, "applies only to shading.model = \"curvature\"");
    }
  }
  ViewForumParams& v = s.viewforum;
  v.ambient_light = t.color("ambient_light", v.ambient_light);
  v.light_color = t.color("light_color", v.light_color);
  v.light_intensity = static_cast<float>(t.number("light_intensity", v.light_intensity, Range::non_negative()));
  v.wall_color = t.color("wall_color", v.wall_color);
  v.ka = static_cast<float>(t.number("ka", v.ka, Range::non_negative()));
  v.kd = static_cast<float>(t.number("kd", v.kd, Range::non_negative()));
  v.ks = static_cast<float>(t.number("ks", v.ks, Range::non_negative()));
  v.shininess = t.number("shininess", v.shininess, Range{0.0, 10000.0, true, false});
  v.background = t.color("background", v.background);
  t.finish({"model", "ambient_light", "light_color", "light_intensity", "wall_color", "ka", "kd", "ks",
            "shininess", "background", "coloring", "curvedness_max", "polyp_shape_index", "polyp_curvedness",
            "polyp_color", "polyp_strength", "dilation_max", "contrast_strength", "contrast_hu"});
}

void read_render(TableReader& t, RenderSpec& r) {
  const std::string path = t.string("path", std::string(to_string(r.path)), {"mesh", "implicit"});
  r.path = path == "implicit" ? RenderPath::kImplicit : RenderPath::kMesh;
  r.threads = t.integer("threads", r.threads, 0, 1024);
  r.seed = static_cast<std::uint64_t>(t.integer64("seed", static_cast<std::int64_t>(r.seed), 0,
                                                  std::numeric_limits<std::int64_t>::max()));
  const std::string quality = t.string("bvh_quality", r.bvh_quality ? std::string(to_string(*r.bvh_quality)) : "auto",
                                       {"auto", "low", "medium", "high"});
  if (quality == "auto") {
    r.bvh_quality.reset();
  } else {
    r.bvh_quality = quality == "low" ? BvhQuality::kLow : quality == "high" ? BvhQuality::kHigh : BvhQuality::kMedium;
  }
  t.finish({"path", "threads", "seed", "bvh_quality"});
}

void read_implicit(TableReader& t, ImplicitSpec& im) {
  im.mode = parse_root_mode(t.string("mode", std::string(root_mode_name(im.mode)),
                                     {"exact", "isvr", "midpoint", "linear"}));
  im.isvr_subdivisions = t.integer("isvr_subdivisions", im.isvr_subdivisions, 0, 30);
  im.regula_falsi_iterations = t.integer("regula_falsi_iterations", im.regula_falsi_iterations, 0, 100);
  im.tolerance_vox = t.number("tolerance_vox", im.tolerance_vox, Range{0.0, 0.5, true, false});
  im.brick_cells = t.integer("brick_cells", im.brick_cells, 1, 1024);
  im.empty_space_skipping = t.boolean("empty_space_skipping", im.empty_space_skipping);
  t.finish({"mode", "isvr_subdivisions", "regula_falsi_iterations", "tolerance_vox", "brick_cells",
            "empty_space_skipping"});
}

void read_output(TableReader& t, OutputSpec& o) {
  const std::string image = t.string("image", o.image.string());
  if (image.empty()) t.fail("image", "expected a file name, got an empty string");
  o.image = image;
  o.aovs = t.string_list("aovs", o.aovs, {"depth", "normal", "position", "ao", "shadow", "probe_depth"});
  if (t.has("legend")) {
    const std::string legend = t.string("legend", "");
    if (legend.empty()) t.fail("legend", "expected a file name, got an empty string");
    o.legend = legend;
  }
  if (t.has("ao_image")) {
    const std::string ao = t.string("ao_image", "");
    if (ao.empty()) t.fail("ao_image", "expected a file name, got an empty string");
    o.ao_image = ao;
  }
  t.finish({"image", "aovs", "legend", "ao_image"});
}

Scene build_scene(const toml::table& doc, const std::string& name, const fs::path& directory,
                  const std::map<std::string, std::string>& overrides) {
  Scene scene;
  scene.name = name;
  scene.directory = directory;
  TableReader root(doc, "", name, &scene.locations, &overrides);
  if (std::optional<TableReader> t = root.table("volume")) {
    read_volume(*t, directory, scene.volume);
  } else {
    throw SceneError(concat(name, ": [volume] is required (volume.path or volume.phantom)"));
  }
  if (std::optional<TableReader> t = root.table("surface")) {
    scene.surface.iso = static_cast<float>(t->number("iso", scene.surface.iso, Range::closed(-1e6, 1e6)));
    scene.surface.source = scene_detail::read_surface_source(*t);
    scene.surface.step = t->integer("step", scene.surface.step, 1, 64);
    scene.surface.decimate = t->number("decimate", scene.surface.decimate, Range{0.0, 1.0, true, false});
    t->finish({"iso", "source", "step", "decimate"});
  }
  if (std::optional<TableReader> t = root.table("camera")) read_camera(*t, scene.camera);
  if (std::optional<TableReader> t = root.table("shading")) read_shading(*t, scene.shading);
  if (std::optional<TableReader> t = root.table("curvature")) read_curvature(*t, scene.curvature);
  if (std::optional<TableReader> t = root.table("render")) read_render(*t, scene.render);
  scene.centerline.options.lumen.threshold_hu = scene.surface.iso;
  if (std::optional<TableReader> t = root.table("centerline")) read_centerline(*t, directory, scene.centerline);
  if (std::optional<TableReader> t = root.table("flythrough")) read_flythrough(*t, scene.flythrough);
  if (std::optional<TableReader> t = root.table("implicit")) read_implicit(*t, scene.implicit);
  if (std::optional<TableReader> t = root.table("output")) read_output(*t, scene.output);
  scene.lesions.masks.lumen_threshold_hu = scene.surface.iso;
  // Gravity follows a phantom's patient position unless lesions.gravity says otherwise.
  if (scene.volume.phantom && scene.volume.phantom->position == PatientPosition::kProne) {
    scene.lesions.gravity = glm::dvec3(0.0, -1.0, 0.0);
  }
  if (std::optional<TableReader> t = root.table("lesions")) scene_detail::read_lesions(*t, scene.surface.iso, scene.lesions);
  read_lighting_sections(root, scene);
  scene_detail::read_behind_wall_sections(root, directory, scene.shading.model, scene.behind_wall);
  root.finish({"volume", "surface", "camera", "shading", "curvature", "render", "implicit", "centerline",
               "flythrough", "output", "lesions", "lighting", "shadows", "ao", "threshold_projection",
               "transparency", "wall_thickness", "magic_lens", "candidates"});
  return scene;
}

}  // namespace

Scene parse_scene(std::string_view text, const std::string& name, const fs::path& directory,
                  const std::vector<std::string>& overrides) {
  toml::table doc;
  try {
    doc = toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    const auto& begin = e.source().begin;
    throw SceneError(concat(name, ":", begin.line, ":", begin.column, ": ", e.description()));
  }
  const std::map<std::string, std::string> sources = scene_detail::apply_overrides(doc, overrides);
  return build_scene(doc, name, directory, sources);
}

Scene load_scene(const fs::path& file, const std::vector<std::string>& overrides) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw IoError(concat(file.string(), ": cannot open the scene file"));
  std::ostringstream text;
  text << in.rdbuf();
  const fs::path directory = file.has_parent_path() ? file.parent_path() : fs::path(".");
  return parse_scene(text.str(), file.string(), directory, overrides);
}

Scene default_scene(const std::vector<std::string>& overrides) {
  return parse_scene(default_scene_text(), kDefaultSceneName, fs::current_path(), overrides);
}

}  // namespace colonray
