#include "src/scene/lesion_scene.h"

#include <limits>

#include "src/core/errors.h"

namespace colonray {

std::string_view to_string(SurfaceSource source) {
  switch (source) {
    case SurfaceSource::kOriginal: return "original";
    case SurfaceSource::kDilatedLesions: return "dilated_lesions";
    case SurfaceSource::kDilatedClusters: return "dilated_clusters";
  }
  return "?";
}

CandidateParams LesionSpec::candidate_params(float iso_hu) const {
  CandidateParams p;
  p.masks = masks;
  p.clusters = clusters;
  p.elevation.gravity = gravity;
  p.iso_hu = iso_hu;
  p.min_score = min_score;
  return p;
}

namespace scene_detail {

namespace {

}  // namespace

void read_lesions(TableReader& t, float iso, LesionSpec& s) {
  s.masks.lumen_threshold_hu = iso;
  const std::string metric = t.string("wall_metric", "distance", {"distance", "voxel_steps"});
  s.masks.metric = metric == "voxel_steps" ? WallMetric::kVoxelSteps : WallMetric::kDistance;
  if (s.masks.metric == WallMetric::kDistance) {
    if (t.has("wall_layers")) {
      t.fail("wall_layers", "applies only to lesions.wall_metric = \"voxel_steps\"; the wall is a distance now: "
                            "lesions.wall_depth and lesions.wall_layer_thickness (mm)");
    }
    s.masks.depth_mm = t.number("wall_depth", s.masks.depth_mm, Range{0.0, 200.0, true, false});
    s.masks.layer_mm = t.number("wall_layer_thickness", s.masks.layer_mm, Range{0.0, 200.0, true, false});
    if (s.masks.depth_mm / s.masks.layer_mm > 255.0 + 1e-9) {
      t.fail(t.has("wall_layer_thickness") ? "wall_layer_thickness" : "wall_depth",
             concat("lesions.wall_depth / lesions.wall_layer_thickness makes more than 255 layers (",
                    s.masks.depth_mm, " / ", s.masks.layer_mm, " mm)"));
    }
  } else {
    for (const char* key : {"wall_depth", "wall_layer_thickness"}) {
      if (t.has(key)) t.fail(key, "applies only to lesions.wall_metric = \"distance\"");
    }
    s.masks.layers = t.integer("wall_layers", s.masks.layers, 1, 255);
  }
  s.masks.exclude_border_air = t.boolean("exclude_border_air", s.masks.exclude_border_air);

  DilationParams& d = s.dilation;
  const std::string filter = t.string("filter", "mean", {"mean", "gaussian", "none"});
  d.filter_wall = filter != "none";
  d.filter.kind = filter == "gaussian" ? MaskedFilterKind::kGaussian : MaskedFilterKind::kMean;
  for (const char* old : {"filter_size", "filter_sigma"}) {
    if (t.has(old)) {
      t.fail(old, "the wall filter is physical now: use lesions.filter_width_mm and lesions.filter_sigma_mm (mm)");
    }
  }
  d.filter.width_mm = t.number("filter_width_mm", d.filter.width_mm, Range{0.0, 100.0, true, false});
  d.filter.sigma_mm = t.number("filter_sigma_mm", d.filter.sigma_mm, Range{0.0, 100.0, true, false});
  if (filter != "gaussian" && t.has("filter_sigma_mm")) {
    t.fail("filter_sigma_mm", "applies only to lesions.filter = \"gaussian\"");
  }
  if (filter == "none" && t.has("filter_width_mm")) t.fail("filter_width_mm", "does not apply to lesions.filter = \"none\"");
  d.threshold_hu = static_cast<float>(t.number("threshold", d.threshold_hu, Range::closed(-1e5, 1e5)));
  const std::string amplitude = t.string("dilation", "contrast", {"contrast", "per_seed"});
  d.amplitude = amplitude == "per_seed" ? DilationAmplitude::kPerSeed : DilationAmplitude::kContrast;
  for (const char* old : {"gaussian_size", "gaussian_sigma"}) {
    if (t.has(old)) {
      t.fail(old, "the per-seed Gaussian is physical now: use lesions.gaussian_box_mm and lesions.gaussian_sigma_mm (mm)");
    }
  }
  // One σ key for both dilations: it is the same kernel's width, in mm, either way.
  double& sigma_mm = d.amplitude == DilationAmplitude::kPerSeed ? d.splat.sigma_mm : d.contrast.sigma_mm;
  sigma_mm = t.number("gaussian_sigma_mm", sigma_mm, Range{0.0, 50.0, true, false});
  d.splat.box_mm = t.number("gaussian_box_mm", d.splat.box_mm, Range{0.0, 100.0, true, false});
  d.splat.peak_hu = t.number("gaussian_peak", d.splat.peak_hu, Range::closed(-1e5, 1e5));
  d.contrast.reach_sigmas = t.number("gaussian_reach", d.contrast.reach_sigmas, Range::closed(1.0, 6.0));
  d.contrast.gain = t.number("gaussian_gain", d.contrast.gain, Range::closed(0.0, 1e4));
  for (const char* key : {"gaussian_box_mm", "gaussian_peak"}) {
    if (d.amplitude != DilationAmplitude::kPerSeed && t.has(key)) {
      t.fail(key, "applies only to lesions.dilation = \"per_seed\"");
    }
  }
  for (const char* key : {"gaussian_reach", "gaussian_gain"}) {
    if (d.amplitude != DilationAmplitude::kContrast && t.has(key)) {
      t.fail(key, "applies only to lesions.dilation = \"contrast\"");
    }
  }

  PhysicalClusterParams& c = s.clusters;
  c.threshold_hu = static_cast<float>(t.number("cluster_threshold", c.threshold_hu, Range::closed(-1e5, 1e5)));
  for (const char* old : {"cluster_layers", "cluster_min_voxels", "cluster_max_voxels"}) {
    if (t.has(old)) {
      t.fail(old, "sizes are physical now: use lesions.cluster_depth (mm), lesions.cluster_min_volume and "
                  "lesions.cluster_max_volume (mm³)");
    }
  }
  c.wall_depth_mm = t.number("cluster_depth", c.wall_depth_mm, Range{0.0, 100.0, true, false});
  c.min_volume_mm3 = t.number("cluster_min_volume", c.min_volume_mm3, Range::closed(0.0, 1e9));
  c.max_volume_mm3 = t.number("cluster_max_volume", c.max_volume_mm3, Range{0.0, 1e9, true, false});
  c.ceiling_mm3 = t.number("cluster_ceiling", c.ceiling_mm3, Range{0.0, 1e9, true, false});
  if (c.min_volume_mm3 > c.max_volume_mm3) {
    t.fail(t.has("cluster_max_volume") ? "cluster_max_volume" : "cluster_min_volume",
           concat("expected lesions.cluster_min_volume (", c.min_volume_mm3, ") <= lesions.cluster_max_volume (",
                  c.max_volume_mm3, ")"));
  }
  c.min_voxels_floor = static_cast<std::size_t>(
      t.integer("cluster_min_voxel_count", static_cast<int>(c.min_voxels_floor), 1, 1000000));
  c.floor_bright_sigmas = t.number("cluster_bright_sigmas", c.floor_bright_sigmas, Range::closed(0.0, 100.0));
  c.keep_large = t.boolean("keep_large", c.keep_large);
  if (c.keep_large && c.max_volume_mm3 > c.ceiling_mm3) {
    t.fail(t.has("cluster_ceiling") ? "cluster_ceiling" : "cluster_max_volume",
           concat("expected lesions.cluster_max_volume (", c.max_volume_mm3, ") <= lesions.cluster_ceiling (",
                  c.ceiling_mm3, ")"));
  }
  if (!c.keep_large) c.ceiling_mm3 = std::max(c.ceiling_mm3, c.max_volume_mm3);
  const int connectivity = t.integer("cluster_connectivity", 26, 6, 26);
  if (connectivity != 6 && connectivity != 26) t.fail("cluster_connectivity", "expected 6 or 26");
  c.connectivity = connectivity == 6 ? Connectivity::k6 : Connectivity::k26;

  s.contrast_radius_mm = t.number("contrast_radius", s.contrast_radius_mm, Range{0.0, 100.0, true, false});
  s.displacement.max_distance_mm =
      t.number("displacement_max", s.displacement.max_distance_mm, Range{0.0, 1000.0, true, false});
  s.gravity = t.vec3("gravity", s.gravity);
  if (glm::length(s.gravity) == 0.0) t.fail("gravity", "must not be zero");
  s.min_score = t.number("min_score", s.min_score, Range::closed(0.0, 1.0));
  t.finish({"wall_metric", "wall_depth", "wall_layer_thickness", "wall_layers", "exclude_border_air", "filter", "filter_size", "filter_sigma", "filter_width_mm",
            "filter_sigma_mm", "threshold",
            "dilation", "gaussian_size", "gaussian_sigma", "gaussian_box_mm", "gaussian_peak", "gaussian_sigma_mm", "gaussian_reach",
            "gaussian_gain", "cluster_threshold", "cluster_layers",
            "cluster_min_voxels", "cluster_max_voxels", "cluster_depth", "cluster_min_volume",
            "cluster_max_volume", "cluster_ceiling", "cluster_min_voxel_count", "cluster_bright_sigmas", "keep_large", "cluster_connectivity",
            "contrast_radius", "displacement_max", "gravity", "min_score"});
}

SurfaceSource read_surface_source(TableReader& t) {
  const std::string s = t.string("source", "original", {"original", "dilated_lesions", "dilated_clusters"});
  return s == "dilated_lesions"    ? SurfaceSource::kDilatedLesions
         : s == "dilated_clusters" ? SurfaceSource::kDilatedClusters
                                   : SurfaceSource::kOriginal;
}

void read_lesion_shading(TableReader& t, ShadingModel model, LesionShaderParams& p) {
  p.coloring = model == ShadingModel::kContrast ? LesionColoring::kContrast : LesionColoring::kDilation;
  p.dilation_max_mm = t.number("dilation_max", p.dilation_max_mm, Range{0.0, 1000.0, true, false});
  p.contrast_strength = static_cast<float>(t.number("contrast_strength", p.contrast_strength, Range::closed(0.0, 1.0)));
  if (t.has("contrast_hu")) {
    const std::vector<double> v = t.number_list("contrast_hu", {}, Range::closed(-1e5, 1e5));
    if (v.size() != 2 || !(v[0] < v[1])) t.fail("contrast_hu", "expected [low, high] HU with low < high");
    p.contrast_hu_min = v[0];
    p.contrast_hu_max = v[1];
  }
  const bool dilation = model == ShadingModel::kDilation, contrast = model == ShadingModel::kContrast;
  if (!dilation && t.has("dilation_max")) t.fail("dilation_max", "applies only to shading.model = \"dilation\"");
  for (const char* key : {"contrast_strength", "contrast_hu"}) {
    if (!contrast && t.has(key)) t.fail(key, "applies only to shading.model = \"contrast\"");
  }
}

}  // namespace scene_detail
}  // namespace colonray
