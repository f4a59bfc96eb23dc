// Flat-lesion candidates from contrast clusters (thesis §6.5), and the same clusters with
// the shape evidence the thesis proposes as future work (§8.3): "typical flat lesions are
// 6-10 mm and are protruding about 2-4 mm from the surface ... a number of false positives
// were pools of contrast that clearly do not elevate from the surface".
//
// Two kinds of candidate, one per kept contrast cluster (features/contrast_clusters.h):
//  - "contrast-cluster": every cluster of the thesis's 20-100 voxel window. Score: how well
//    its peak matches a film on a flat lesion (Appendix A: maxima of 100-400 HU): 1 up to
//    400 HU, falling linearly to 0 at 800 HU (solid tagged stool and fluid reach the
//    nominal 450-800 HU of contrast material).
//  - "contrast-elevated": the clusters whose surroundings show a lesion. At the cluster
//    centroid c the lumen direction n is the mean offset from c to the lumen voxels within
//    lumen_radius_mm. The wall under c is what a ball of radius ball_radius_mm rolling on
//    the tissue side can touch: the morphological opening of the tissue (samples >= −650
//    HU, contrast included) by that ball, computed in a box around c by two exact
//    Euclidean distance transforms (erosion: distance to the lumen > radius; dilation of
//    the eroded set: distance to it <= radius; features/distance_transform.h). The ball is
//    larger than half a flat lesion (6-10 mm) and than folds and stool, so the opening
//    removes them, while the tube wall (concave from the lumen), pools (wide and flat)
//    and gentle bends stay. Along probes parallel to n through c and through 6 points
//    top_disc_radius_mm around it (medians), two heights above the opened surface:
//      elevation_mm: of the −650 HU surface (the lesion and its film);
//      tissue_elevation_mm: of the tissue under the contrast (going down from the surface,
//        the first point back at or below tissue_threshold_hu after the contrast) — a
//        film on a lesion sits on tissue that rises 2-4 mm, while tagged stool and pools
//        have contrast down to the wall or below its level.
//    Both are corrected by the median of the same surface height on a ring
//    ring_radius_mm around c (the bare wall, where it should be 0: this removes the bias
//    of the voxel-centred distance transforms, about half a voxel). A gravity-levelled
//    fluid surface is rejected outright: n within level_angle_deg of −gravity and
//    elevation below min_elevation_mm (a lesion on the dependent wall faces −gravity too,
//    but rises). Score =
//      ramp(tissue_elevation; min_tissue_elevation_mm, full_tissue_elevation_mm)
//      · ramp(elevation; min_elevation_mm, full_elevation_mm)
//      · (1 − ramp(elevation; max_elevation_mm, max_elevation_mm + 4)),
//    ramp(x; a, b) = clamp((x − a) / (b − a), 0, 1); a cluster becomes a contrast-elevated
//    candidate when its score is at least min_score.
//
// The distance transforms assume an orthonormal direction matrix (world distance =
// index distance scaled by the spacing), as DICOM volumes have.
#pragma once

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>

#include "features/contrast_clusters.h"
#include "features/wall_masks.h"
#include "src/core/volume.h"

namespace colonray {

enum class CandidateKind { kContrastCluster, kContrastElevated };
std::string_view candidate_kind_name(CandidateKind kind);  // "contrast-cluster", "contrast-elevated"
CandidateKind parse_candidate_kind(std::string_view text);  // throws InvalidInput
inline constexpr CandidateKind kCandidateKinds[] = {CandidateKind::kContrastCluster,
                                                    CandidateKind::kContrastElevated};

// Shape measurements around one cluster (all lengths mm, world LPS).
struct CandidateFeatures {
  glm::dvec3 lumen_direction{0.0};            // n, unit (0 if no lumen voxel was near)
  std::optional<double> elevation_mm;         // −650 HU surface above the opened wall
  std::optional<double> tissue_elevation_mm;  // tissue under the contrast above it
  std::optional<glm::dvec3> surface_normal;   // of the fitted wall at c, unit, into the lumen
  std::optional<double> level_angle_deg;      // between surface_normal and −gravity
  std::optional<double> wall_offset_mm;       // −650 HU surface minus opened surface, bare wall
  std::size_t ring_probes = 0;                // ring probes that found both surfaces
  std::size_t ring_inliers = 0;               // of those, kept by the trimmed fit
  std::optional<double> ring_rms_mm;          // RMS residual of the inliers
  bool fluid_level = false;                   // rejected as a gravity-levelled fluid surface
};

struct Candidate {
  CandidateKind kind = CandidateKind::kContrastCluster;
  int cluster = 0;             // ContrastCluster::id
  glm::dvec3 center{0.0};      // world LPS mm: the cluster centroid
  std::size_t voxels = 0;
  double volume_mm3 = 0.0;
  double peak_hu = 0.0;
  double score = 0.0;          // [0, 1]
  CandidateFeatures features;
};

struct ElevationParams {
  double lumen_radius_mm = 8.0;     // lumen voxels within this of c give n
  double ball_radius_mm = 8.0;      // the rolling ball of the opening
  double ring_inner_mm = 8.0;       // the wall ring, clear of a 6-10 mm lesion
  double ring_outer_mm = 12.0;
  int ring_angles = 24;
  int ring_radii = 4;
  std::size_t min_ring_inliers = 24;
  double probe_range_mm = 8.0;      // a probe searches ±this along n
  double top_disc_radius_mm = 1.5;  // the heights are medians of c and 6 probes this far out
  double step_mm = 0.2;             // probe bracketing step
  // Under the surface, contrast is above and tissue at or below this (the cluster
  // threshold); contrast must start within contrast_entry_mm below the surface.
  double tissue_threshold_hu = 100.0;
  double contrast_entry_mm = 3.0;
  // The tissue under the contrast ends at the half-maximum edge between the contrast's
  // largest value and this tissue value (soft tissue); NaN: at tissue_threshold_hu.
  double half_max_tissue_hu = 40.0;
  double min_elevation_mm = 1.0, full_elevation_mm = 2.0, max_elevation_mm = 8.0;
  // The half-maximum edge of a film lies within a few tenths of a millimetre of the lesion
  // top even for 1 mm lesions under a wide blur; stool and pools reach down to the wall.
  double min_tissue_elevation_mm = -0.5, full_tissue_elevation_mm = 0.0;
  // Contrast depth: elevation − tissue_elevation, how far the contrast reaches down from
  // the surface. A film is a layer (at most about 3.7 mm with its blurred edges in the
  // family of phantoms); tagged stool is contrast through its whole height. Scores fall
  // from 1 at min_contrast_depth_mm to 0 at max_contrast_depth_mm.
  double min_contrast_depth_mm = 3.75, max_contrast_depth_mm = 4.5;
  // Peak HU factor of the elevated score: 1 up to elevated_peak_lo_hu, 0 at
  // elevated_peak_hi_hu. Films reach 500 HU apparent plus noise, so the cluster kind's
  // 400-800 HU ramp would cut them.
  double elevated_peak_lo_hu = 700.0, elevated_peak_hi_hu = 1100.0;
  double level_angle_deg = 10.0;
  // Within level_angle_deg of level, a cluster is a fluid level when its surface rises less
  // than min_elevation_mm or the tissue under its contrast less than this.
  double level_tissue_elevation_mm = 0.3;
  glm::dvec3 gravity{0.0, 1.0, 0.0};  // world vector; +y supine, −y prone (LPS)
  // Scale to the cluster: a film wider than the ring would put the ring on the lesion it
  // covers. The ring then starts extent_margin_mm beyond the cluster's extent (the 90th
  // percentile of its voxels' distances from the centroid), the ball grows with it, up to
  // max_scale_mm; when a cluster still scores below min_score the next scale (times
  // rescale_factor, up to max_scale_mm) is tried too, for lesions much wider than their
  // film, and the better score kept. adaptive_scale = false: the fixed ring and ball.
  bool adaptive_scale = true;
  double extent_margin_mm = 3.0;
  double max_scale_mm = 20.0;
  double rescale_factor = 1.6;
};

struct CandidateParams {
  WallMaskParams masks{};               // raised to the layers the cluster depth needs
  PhysicalClusterParams clusters{};     // 100 HU, 4.69 mm deep, from 11 mm³, large ones kept
  ElevationParams elevation{};
  float iso_hu = -650.0f;               // the colon surface the probes look for
  double min_score = 0.5;               // contrast-elevated: clusters scoring at least this
};

struct CandidateReport {
  std::size_t clusters = 0;  // kept contrast clusters
  std::size_t contrast_cluster = 0, contrast_elevated = 0;
  std::size_t fluid_levels = 0;  // clusters rejected as fluid surfaces
  double masks_seconds = 0.0, clusters_seconds = 0.0, features_seconds = 0.0;
};

// The shape features of one cluster (see the file comment); heights stay empty where a
// probe finds no surface. Throws InvalidInput for invalid parameters (non-positive
// lengths, fewer than 3 ring angles, ramps with min >= full, a zero gravity vector) or
// masks of another volume.
CandidateFeatures measure_cluster_shape(const Volume& volume, const WallMasks& masks,
                                        const ContrastCluster& cluster, float iso_hu,
                                        const ElevationParams& params);
// The contrast-elevated score of measured features and the cluster's peak, [0, 1] (0 if
// a height is unknown or the cluster is a fluid level).
double elevated_score(const CandidateFeatures& features, double peak_hu,
                      const ElevationParams& params);
// The contrast-cluster score of a peak value, [0, 1].
double contrast_peak_score(double peak_hu);

// Candidates of both kinds from masks and clusters already computed: first every
// contrast-cluster candidate in cluster order, then the contrast-elevated ones.
std::vector<Candidate> candidates_from_clusters(const Volume& volume, const WallMasks& masks,
                                                const ContrastClusters& clusters,
                                                const CandidateParams& params = {},
                                                CandidateReport* report = nullptr);

// The whole chain on a volume: wall masks, contrast clusters, shape features, candidates.
// Throws InvalidInput as the stages do (no lumen, bad parameters).
std::vector<Candidate> find_candidates(const Volume& volume, const CandidateParams& params = {},
                                       CandidateReport* report = nullptr);

}  // namespace colonray
