// Parsing of the behind-the-wall sections (src/scene/behind_wall_spec.h).
#include "src/scene/behind_wall_scene.h"

#include "src/core/errors.h"

namespace colonray {

namespace fs = std::filesystem;
using scene_detail::Range;
using scene_detail::TableReader;

namespace scene_detail {
namespace {

void read_threshold_projection(TableReader& t, ThresholdProjectionParams& p) {
  p.threshold_hu = t.number("threshold", p.threshold_hu, Range::closed(-1e5, 1e5));
  p.max_depth_mm = t.number("max_depth", p.max_depth_mm, Range{0.0, 1000.0, true, false});
  p.step_mm = t.number("step", p.step_mm, Range{0.0, 100.0, true, false});
  p.strength = static_cast<float>(t.number("strength", p.strength, Range::closed(0.0, 1.0)));
  if (p.max_depth_mm / p.step_mm > 1e6) t.fail("step", "too small for max_depth (more than 10^6 samples a ray)");
  t.finish({"threshold", "max_depth", "step", "strength"});
}

void read_wall_thickness(TableReader& t, WallThicknessParams& p) {
  p.threshold_hu = t.number("threshold", p.threshold_hu, Range::closed(-1e5, 1e5));
  p.max_depth_mm = t.number("max_depth", p.max_depth_mm, Range{0.0, 1000.0, true, false});
  p.step_mm = t.number("step", p.step_mm, Range{0.0, 100.0, true, false});
  p.colormap_max_mm = t.number("colormap_max", p.colormap_max_mm, Range{0.0, 1000.0, true, false});
  p.strength = static_cast<float>(t.number("strength", p.strength, Range::closed(0.0, 1.0)));
  if (p.max_depth_mm / p.step_mm > 1e6) t.fail("step", "too small for max_depth (more than 10^6 samples a ray)");
  t.finish({"threshold", "max_depth", "step", "colormap_max", "strength"});
}

void read_transparency(TableReader& t, TransparencySpec& spec) {
  MarchParams& m = spec.params.march;
  if (t.has("step") && t.has("step_vox")) t.fail("step_vox", "give transparency.step (mm) or step_vox, not both");
  if (t.has("falloff") && t.has("falloff_vox")) {
    t.fail("falloff_vox", "give transparency.falloff (mm) or falloff_vox, not both");
  }
  m.step_mm = t.number("step", m.step_mm, Range{0.0, 100.0, true, false});
  m.step_vox = t.number("step_vox", 0.0, Range{0.0, 100.0, true, false});
  m.max_depth_mm = t.number("max_depth", m.max_depth_mm, Range{0.0, 1000.0, true, false});
  m.falloff_mm = t.number("falloff", m.falloff_mm, Range::closed(0.0, 1000.0));
  m.falloff_vox = t.number("falloff_vox", 0.0, Range::closed(0.0, 1000.0));
  m.termination_opacity = t.number("termination", m.termination_opacity, Range{0.0, 1.0, true, false});
  const std::string filter = t.string("filter", "none", {"none", "mean3", "gaussian5"});
  m.filter = filter == "mean3" ? WallFilter::kMean3 : filter == "gaussian5" ? WallFilter::kGaussian5 : WallFilter::kNone;
  m.filter_spacing_mm = t.number("filter_spacing", m.filter_spacing_mm, Range::closed(0.0, 100.0));
  m.filter_sigma = t.number("filter_sigma", m.filter_sigma, Range{0.0, 100.0, true, false});
  spec.params.behind_color = t.color("behind_color", spec.params.behind_color);
  try {
    check_march_params(m);
  } catch (const InvalidInput& e) {
    t.fail(t.has("step_vox") ? "step_vox" : "step", e.what());
  }
  if (t.has("transfer")) {
    std::vector<TableReader> rows = t.table_list("transfer");
    if (rows.empty()) t.fail("transfer", "expected at least one range {hu = [low, high], color = [r, g, b], opacity = x}");
    spec.transfer.clear();
    for (TableReader& r : rows) {
      TransferRange range;
      r.require("hu");
      const std::vector<double> hu = r.number_list("hu", {}, Range::closed(-1e5, 1e5));
      if (hu.size() != 2 || !(hu[0] < hu[1])) r.fail("hu", "expected [low, high] HU with low < high");
      range.hu_lo = hu[0];
      range.hu_hi = hu[1];
      r.require("color");
      range.color = r.color("color", glm::vec3(0.0f));
      r.require("opacity");
      range.opacity = r.number("opacity", 0.0, Range::closed(0.0, 1.0));
      r.finish({"hu", "color", "opacity"});
      if (!spec.transfer.empty() && range.hu_lo < spec.transfer.back().hu_hi) {
        r.fail("hu", concat("ranges must be sorted by HU and must not overlap (the previous one ends at ",
                            spec.transfer.back().hu_hi, " HU)"));
      }
      spec.transfer.push_back(range);
    }
  }
  t.finish({"step", "step_vox", "max_depth", "falloff", "falloff_vox", "termination", "filter", "filter_spacing",
            "filter_sigma", "behind_color", "transfer"});
}

void read_magic_lens(TableReader& t, MagicLensSpec& spec) {
  spec.enabled = true;
  MagicLensParams& p = spec.params;
  const std::string shape = t.string("shape", "disc", {"disc", "sphere"});
  p.shape = shape == "sphere" ? MagicLensParams::Shape::kSphere : MagicLensParams::Shape::kDisc;
  if (t.has("center_px")) {
    const std::vector<double> c = t.number_list("center_px", {}, Range::closed(-1e6, 1e6));
    if (c.size() != 2) t.fail("center_px", "expected [x, y] in pixels");
    p.center_px = {c[0], c[1]};
    spec.center_px_given = true;
  }
  p.radius_px = t.number("radius_px", p.radius_px, Range{0.0, 1e6, true, false});
  if (p.shape == MagicLensParams::Shape::kSphere) t.require("center");
  p.center = t.vec3("center", p.center);
  p.radius_mm = t.number("radius", p.radius_mm, Range{0.0, 1e5, true, false});
  const bool disc = p.shape == MagicLensParams::Shape::kDisc;
  for (const char* key : {"center_px", "radius_px"}) {
    if (!disc && t.has(key)) t.fail(key, "applies only to magic_lens.shape = \"disc\"");
  }
  for (const char* key : {"center", "radius"}) {
    if (disc && t.has(key)) t.fail(key, "applies only to magic_lens.shape = \"sphere\"");
  }
  t.finish({"shape", "center_px", "radius_px", "center", "radius"});
}

void read_candidates(TableReader& t, const fs::path& directory, CandidateVisualSpec& spec) {
  spec.enabled = true;
  t.require("path");
  const std::string path = t.string("path", "");
  if (path.empty()) t.fail("path", "expected a candidates JSON file (colonray candidates output)");
  spec.path = fs::path(path).is_absolute() ? fs::path(path) : directory / path;
  CandidateVisualParams& p = spec.params;
  const std::string style = t.string("style", "veins", {"veins", "meta", "lighting"});
  p.style = style == "meta" ? CandidateStyle::kMeta : style == "lighting" ? CandidateStyle::kLighting : CandidateStyle::kVeins;
  p.radius_mm = t.number("radius", p.radius_mm, Range{0.0, 1000.0, true, false});
  p.edge_mm = t.number("edge", std::min(p.edge_mm, p.radius_mm), Range{0.0, 1000.0, true, false});
  if (p.edge_mm > p.radius_mm) t.fail("edge", concat("must not exceed candidates.radius (", p.radius_mm, " mm)"));
  p.min_score = t.number("min_score", p.min_score, Range::closed(0.0, 1.0));
  p.strength = static_cast<float>(t.number("strength", p.strength, Range::closed(0.0, 1.0)));
  p.polyp_color = t.color("polyp_color", p.polyp_color);
  p.vein_color = t.color("vein_color", p.vein_color);
  p.meta_color = t.color("meta_color", p.meta_color);
  p.lighting_gain = static_cast<float>(t.number("lighting_gain", p.lighting_gain, Range::closed(0.0, 10.0)));
  p.octaves = t.integer("octaves", p.octaves, 1, 16);
  p.frequency = t.number("frequency", p.frequency, Range{0.0, 100.0, true, false});
  p.vein_sharpness = t.number("vein_sharpness", p.vein_sharpness, Range::closed(1.0, 64.0));
  p.seed = static_cast<std::uint64_t>(t.integer64("seed", static_cast<std::int64_t>(p.seed), 0,
                                                  std::numeric_limits<std::int64_t>::max()));
  t.finish({"path", "style", "radius", "edge", "min_score", "strength", "polyp_color", "vein_color", "meta_color",
            "lighting_gain", "octaves", "frequency", "vein_sharpness", "seed"});
}

}  // namespace

void read_behind_wall_sections(TableReader& root, const fs::path& directory, ShadingModel model,
                               BehindWallSpec& spec) {
  if (std::optional<TableReader> t = root.table("threshold_projection")) read_threshold_projection(*t, spec.threshold_projection);
  if (std::optional<TableReader> t = root.table("transparency")) read_transparency(*t, spec.transparency);
  if (std::optional<TableReader> t = root.table("wall_thickness")) read_wall_thickness(*t, spec.wall_thickness);
  if (std::optional<TableReader> t = root.table("magic_lens")) {
    read_magic_lens(*t, spec.magic_lens);
    if (!is_behind_wall_model(model)) {
      t->fail("shape", concat("[magic_lens] shows a behind-the-wall shading inside the lens; set shading.model to one of "
                              "threshold_projection, transparency, transparency_color, wall_thickness (got \"",
                              to_string(model), "\")"));
    }
  }
  if (std::optional<TableReader> t = root.table("candidates")) {
    read_candidates(*t, directory, spec.candidates);
    if (model != ShadingModel::kViewForum && model != ShadingModel::kThresholdProjection &&
        model != ShadingModel::kWallThickness && model != ShadingModel::kTransparencyColor) {
      t->fail("path", concat("[candidates] tints the wall colour: it combines with shading.model viewforum, "
                             "threshold_projection, wall_thickness or transparency_color, not \"", to_string(model),
                             "\""));
    }
  }
  spec.transparency.params.mode =
      model == ShadingModel::kTransparencyColor ? TransparencyMode::kColorMapping : TransparencyMode::kTransparent;
}

}  // namespace scene_detail
}  // namespace colonray
