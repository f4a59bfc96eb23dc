// Internal to src/pipeline: the field list (src/core/fields.h) of every parameter struct
// a stage key is built from (stage_key.h). Each list names every member of its struct, in
// declaration order; a member added to a struct must be added here (the key code fails to
// compile until it is, tests/test_stage_key.cpp checks each list), and is then part of
// every key built from the struct. Unkeyed: a member that cannot change a result.
//
// The lists live here, beside the keys, rather than in the headers of features/, render/
// and src/io, which know nothing of the pipeline.
#pragma once

#include <tuple>
#include <type_traits>

#include "features/candidates.h"
#include "features/centerline.h"
#include "features/contrast_clusters.h"
#include "features/dilation.h"
#include "features/lumen_mask.h"
#include "features/masked_filter.h"
#include "features/mesh_curvature.h"
#include "features/shape_index.h"
#include "features/wall_masks.h"
#include "render/ambient_occlusion.h"
#include "render/depth_shaders.h"
#include "render/implicit_tracer.h"
#include "src/core/fields.h"
#include "src/io/volume_io.h"
#include "src/phantom/phantom_params.h"
#include "src/prefilter/anisotropic_diffusion.h"

namespace colonray {

constexpr auto describe_fields(std::type_identity<PhantomParams>) {
  using P = PhantomParams;
  return std::tuple{Field{"size", &P::size},
                    Field{"seed", &P::seed},
                    Field{"noise_sigma_hu", &P::noise_sigma_hu},
                    Field{"blur_sigma_mm", &P::blur_sigma_mm},
                    Field{"spacing", &P::spacing},
                    Field{"position", &P::position},
                    Field{"family", &P::family}};
}

constexpr auto describe_fields(std::type_identity<AnisotropicDiffusionParams>) {
  using P = AnisotropicDiffusionParams;
  return std::tuple{Field{"method", &P::method}, Field{"iterations", &P::iterations},
                    Field{"conductance", &P::conductance}, Field{"time_step_mm", &P::time_step_mm}};
}

constexpr auto describe_fields(std::type_identity<ImplicitOptions>) {
  using P = ImplicitOptions;
  return std::tuple{Field{"mode", &P::mode},
                    Field{"isvr_subdivisions", &P::isvr_subdivisions},
                    Field{"regula_falsi_iterations", &P::regula_falsi_iterations},
                    Field{"tolerance_vox", &P::tolerance_vox},
                    Field{"brick_cells", &P::brick_cells},
                    Field{"empty_space_skipping", &P::empty_space_skipping}};
}

constexpr auto describe_fields(std::type_identity<MeshCurvatureOptions>) {
  using P = MeshCurvatureOptions;
  return std::tuple{Field{"rings", &P::rings}, Field{"fitting_degree", &P::fitting_degree},
                    Field{"write_principal_curvatures", &P::write_principal_curvatures},
                    Field{"write_principal_directions", &P::write_principal_directions},
                    Field{"property_suffix", &P::property_suffix}};
}

constexpr auto describe_fields(std::type_identity<VolumetricCurvatureOptions>) {
  using P = VolumetricCurvatureOptions;
  return std::tuple{Field{"sigma_mm", &P::sigma_mm},
                    Field{"write_principal_curvatures", &P::write_principal_curvatures},
                    Field{"write_principal_directions", &P::write_principal_directions},
                    Field{"property_suffix", &P::property_suffix}};
}

constexpr auto describe_fields(std::type_identity<WallMaskParams>) {
  using P = WallMaskParams;
  return std::tuple{Field{"lumen_threshold_hu", &P::lumen_threshold_hu},
                    Field{"exclude_border_air", &P::exclude_border_air},
                    Field{"metric", &P::metric},
                    Field{"depth_mm", &P::depth_mm},
                    Field{"layer_mm", &P::layer_mm},
                    Field{"layers", &P::layers},
                    Field{"first_connectivity", &P::first_connectivity}};
}

constexpr auto describe_fields(std::type_identity<MaskedFilterParams>) {
  using P = MaskedFilterParams;
  return std::tuple{Field{"kind", &P::kind}, Field{"width_mm", &P::width_mm},
                    Field{"sigma_mm", &P::sigma_mm}};
}

constexpr auto describe_fields(std::type_identity<PhysicalClusterParams>) {
  using P = PhysicalClusterParams;
  return std::tuple{
      Field{"threshold_hu", &P::threshold_hu},     Field{"wall_depth_mm", &P::wall_depth_mm},
      Field{"min_volume_mm3", &P::min_volume_mm3}, Field{"max_volume_mm3", &P::max_volume_mm3},
      Field{"keep_large", &P::keep_large},         Field{"ceiling_mm3", &P::ceiling_mm3},
      Field{"connectivity", &P::connectivity},     Field{"min_voxels_floor", &P::min_voxels_floor},
      Field{"floor_bright_sigmas", &P::floor_bright_sigmas}};
}

constexpr auto describe_fields(std::type_identity<GaussianSplatParams>) {
  using P = GaussianSplatParams;
  return std::tuple{Field{"box_mm", &P::box_mm}, Field{"sigma_mm", &P::sigma_mm},
                    Field{"peak_hu", &P::peak_hu}};
}

constexpr auto describe_fields(std::type_identity<ContrastSplatParams>) {
  using P = ContrastSplatParams;
  return std::tuple{Field{"sigma_mm", &P::sigma_mm}, Field{"reach_sigmas", &P::reach_sigmas},
                    Field{"gain", &P::gain}};
}

constexpr auto describe_fields(std::type_identity<DilationParams>) {
  using P = DilationParams;
  return std::tuple{Field{"filter_wall", &P::filter_wall},
                    Field{"filter", &P::filter},
                    Field{"threshold_hu", &P::threshold_hu},
                    Field{"amplitude", &P::amplitude},
                    Field{"splat", &P::splat},
                    Field{"contrast", &P::contrast}};
}

constexpr auto describe_fields(std::type_identity<DisplacementParams>) {
  using P = DisplacementParams;
  return std::tuple{Field{"max_distance_mm", &P::max_distance_mm}, Field{"step_mm", &P::step_mm}};
}

constexpr auto describe_fields(std::type_identity<ElevationParams>) {
  using P = ElevationParams;
  return std::tuple{Field{"lumen_radius_mm", &P::lumen_radius_mm},
                    Field{"ball_radius_mm", &P::ball_radius_mm},
                    Field{"ring_inner_mm", &P::ring_inner_mm},
                    Field{"ring_outer_mm", &P::ring_outer_mm},
                    Field{"ring_angles", &P::ring_angles},
                    Field{"ring_radii", &P::ring_radii},
                    Field{"min_ring_inliers", &P::min_ring_inliers},
                    Field{"probe_range_mm", &P::probe_range_mm},
                    Field{"top_disc_radius_mm", &P::top_disc_radius_mm},
                    Field{"step_mm", &P::step_mm},
                    Field{"tissue_threshold_hu", &P::tissue_threshold_hu},
                    Field{"contrast_entry_mm", &P::contrast_entry_mm},
                    Field{"half_max_tissue_hu", &P::half_max_tissue_hu},
                    Field{"min_elevation_mm", &P::min_elevation_mm},
                    Field{"full_elevation_mm", &P::full_elevation_mm},
                    Field{"max_elevation_mm", &P::max_elevation_mm},
                    Field{"min_tissue_elevation_mm", &P::min_tissue_elevation_mm},
                    Field{"full_tissue_elevation_mm", &P::full_tissue_elevation_mm},
                    Field{"min_contrast_depth_mm", &P::min_contrast_depth_mm},
                    Field{"max_contrast_depth_mm", &P::max_contrast_depth_mm},
                    Field{"elevated_peak_lo_hu", &P::elevated_peak_lo_hu},
                    Field{"elevated_peak_hi_hu", &P::elevated_peak_hi_hu},
                    Field{"level_angle_deg", &P::level_angle_deg},
                    Field{"level_tissue_elevation_mm", &P::level_tissue_elevation_mm},
                    Field{"gravity", &P::gravity},
                    Field{"adaptive_scale", &P::adaptive_scale},
                    Field{"extent_margin_mm", &P::extent_margin_mm},
                    Field{"max_scale_mm", &P::max_scale_mm},
                    Field{"rescale_factor", &P::rescale_factor}};
}

constexpr auto describe_fields(std::type_identity<CandidateParams>) {
  using P = CandidateParams;
  return std::tuple{Field{"masks", &P::masks}, Field{"clusters", &P::clusters},
                    Field{"elevation", &P::elevation}, Field{"iso_hu", &P::iso_hu},
                    Field{"min_score", &P::min_score}};
}

constexpr auto describe_fields(std::type_identity<LumenMaskOptions>) {
  using P = LumenMaskOptions;
  return std::tuple{Field{"threshold_hu", &P::threshold_hu}, Field{"seed_world", &P::seed_world},
                    Field{"connectivity", &P::connectivity}};
}

constexpr auto describe_fields(std::type_identity<CenterlineOptions>) {
  using P = CenterlineOptions;
  return std::tuple{Field{"lumen", &P::lumen},
                    Field{"end_inset_mm", &P::end_inset_mm},
                    Field{"wall_epsilon_mm", &P::wall_epsilon_mm},
                    Field{"wall_power", &P::wall_power},
                    Field{"smoothing_sigma_mm", &P::smoothing_sigma_mm},
                    Field{"min_clearance_fraction", &P::min_clearance_fraction},
                    Field{"centering_iterations", &P::centering_iterations},
                    Field{"centering_rays", &P::centering_rays},
                    Field{"step_mm", &P::step_mm}};
}

constexpr auto describe_fields(std::type_identity<AoParams>) {
  using P = AoParams;
  return std::tuple{Field{"enabled", &P::enabled},
                    Field{"mode", &P::mode},
                    Field{"samples", &P::samples},
                    Field{"first_sample", &P::first_sample},
                    Field{"max_distance", &P::max_distance},
                    Field{"unit", &P::unit},
                    Field{"distribution", &P::distribution},
                    Field{"cone_angle_deg", &P::cone_angle_deg},
                    Field{"compensate", &P::compensate},
                    Field{"sequence", &P::sequence},
                    Field{"strength", &P::strength}};
}

constexpr auto describe_fields(std::type_identity<WallThicknessParams>) {
  using P = WallThicknessParams;
  return std::tuple{Field{"threshold_hu", &P::threshold_hu},
                    Field{"max_depth_mm", &P::max_depth_mm}, Field{"step_mm", &P::step_mm},
                    Field{"colormap_max_mm", &P::colormap_max_mm}, Field{"strength", &P::strength}};
}

constexpr auto describe_fields(std::type_identity<VolumeReadOptions>) {
  using P = VolumeReadOptions;
  return std::tuple{Field{"max_bytes", &P::max_bytes},
                    Field{"replace_non_finite", &P::replace_non_finite},
                    Field{"series_uid", &P::series_uid},
                    Field{"resample_uneven_slices", &P::resample_uneven_slices},
                    Field{"slice_gap_tolerance", &P::slice_gap_tolerance},
                    Unkeyed{"warn", &P::warn}};
}

}  // namespace colonray
