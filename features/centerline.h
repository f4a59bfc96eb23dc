// The colon centerline: a smooth path through the lumen, as far from the wall as it can
// keep, with the lumen radius along it.
//
// Steps (docs/navigation.md has the details and the measured accuracy):
//  1. lumen mask (features/lumen_mask.h): air below the threshold, not connected to the
//     volume border, the seed's or the largest component;
//  2. exact Euclidean distance transform of the mask in mm, anisotropic spacing honoured
//     (features/distance_transform.h): D(v) = distance from voxel v to the nearest
//     non-lumen voxel centre;
//  3. end points: the two mutually farthest lumen voxels by geodesic distance (Dijkstra on
//     the 26-neighbour grid with physical step lengths), found by the double sweep: from
//     the deepest voxel (largest D) to the farthest end A, from A to the farthest end B.
//     An end is the deepest voxel (largest D) among those within `end_inset_mm` of the
//     sweep's largest geodesic distance: the farthest voxel itself sits on the wall of
//     the blind end and off its axis, the end is on the axis `end_inset_mm` inside the
//     blind end's pole;
//  4. the minimal path from A to B under the wall-penalised step cost
//       cost(a → b) = |b − a|_mm · (w(a) + w(b)) / 2,   w(v) = ((ε + D_max) / (ε + D(v)))^p,
//     the trapezoid rule for the integral of w along the step: the geodesic length in
//     the middle of the widest lumen, growing as the path nears the wall, so the path
//     follows the medial axis (a discrete form of the minimal paths of Deschamps & Cohen
//     2001, used for virtual colonoscopy by Wan et al. 2002);
//  5. smoothing: a Gaussian along arc length with twicing, 2·G(p) − G(G(p)), which keeps
//     bends from shrinking (σ in mm; beyond the ends the path is continued by its point
//     reflection through the end point, so the ends stay), each smoothed point pulled back towards its raw point until
//     it keeps at least `min_clearance_fraction` of the raw point's wall distance, so
//     the path stays inside the lumen;
//  5a. centring, `centering_iterations` times: each point moves to the centroid of the
//     lumen's cross-section orthogonal to the path (outlined by `centering_rays` rays
//     to the mask boundary), then step 5 again. The medial axis of step 4 is pushed
//     aside by every polyp, fold and fluid level (by 2-3 mm next to a 10 mm polyp); the
//     centroid moves only by the obstacle's share of the cross-section's area;
//  6. resampling at a fixed arc-length step from A, with the radius at each point.
// The result runs from A to B (A is the end found first, which for a tube is the end
// farther from the deepest voxel). Deterministic: the same input gives the same path on
// any number of threads (each Dijkstra runs sequentially).
#pragma once

#include <cstddef>
#include <filesystem>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "features/lumen_mask.h"
#include "src/core/progress.h"
#include "src/core/volume.h"

namespace colonray {

// One point of an extracted centerline.
struct CenterlineNode {
  glm::dvec3 position{0.0};  // world LPS mm
  double radius_mm = 0.0;    // lumen radius at the point (see CenterlineOptions)
  double arc_length_mm = 0.0;
};

struct Centerline {
  std::vector<CenterlineNode> points;  // by increasing arc length, first at 0

  double length_mm() const { return points.empty() ? 0.0 : points.back().arc_length_mm; }
  std::vector<glm::dvec3> positions() const;
};

struct CenterlineOptions {
  LumenMaskOptions lumen;  // threshold (−650 HU), optional seed (world mm), connectivity
  // Step 3: how far inside the blind ends the path starts and stops, mm (>= 0).
  double end_inset_mm = 5.0;
  // Wall penalty of step 4: ε (mm, > 0) keeps the cost finite at the wall; the power p
  // (>= 0; 0 is the plain shortest path) sets how hard the path is pushed to the middle.
  double wall_epsilon_mm = 1.0;
  double wall_power = 4.0;
  // Step 5: Gaussian σ along arc length, mm (>= 0; 0 keeps the voxel path), and the
  // fraction (in [0, 1]) of the raw path's wall distance each smoothed point keeps.
  double smoothing_sigma_mm = 10.0;
  double min_clearance_fraction = 0.5;
  // Step 5a: rounds of cross-section centring (0 keeps the smoothed medial path), each
  // followed by the smoothing again, and the rays (8 to 1024) that outline a cross-section.
  int centering_iterations = 2;
  int centering_rays = 64;
  // Step 6: output spacing along arc length, mm (> 0; the last step may be shorter).
  double step_mm = 1.0;
};

// What the extraction found, for reports and the benchmark.
struct CenterlineStats {
  std::size_t lumen_voxels = 0;
  std::size_t air_components = 0;   // inside-air components (the lumen is one of them)
  glm::ivec3 mask_dims{0};          // cropped box the work ran on
  double max_distance_mm = 0.0;     // D_max
  glm::dvec3 end_a{0.0}, end_b{0.0};  // world mm
  double geodesic_length_mm = 0.0;  // A to B, plain step lengths
  std::size_t path_voxels = 0;      // voxels on the minimal path
  std::size_t clamped_points = 0;   // smoothed points pulled back by the clearance rule
};

// Steps 1-6 on a CT volume. `timings`, if given, receives the stages "lumen mask",
// "distance transform", "centerline end points", "centerline path" and "centerline
// smoothing". Throws InvalidInput for invalid options (naming the option) and whatever
// extract_lumen_mask throws (no lumen, a seed outside the lumen).
Centerline extract_centerline(const Volume& volume, const CenterlineOptions& options = {},
                              Timings* timings = nullptr, CenterlineStats* stats = nullptr);

// Steps 2-6 on a mask from extract_lumen_mask (options.lumen is not used). Throws
// InvalidInput for invalid options or an empty mask.
Centerline extract_centerline(const LumenMask& mask, const CenterlineOptions& options = {},
                              Timings* timings = nullptr, CenterlineStats* stats = nullptr);

// How far a centerline is from a reference polyline (e.g. a phantom's truth), mm:
//  - centerline → reference: every point of `centerline` is projected onto the
//    reference polyline; those whose projection lies at least `end_margin_mm` of arc
//    length from both reference ends count, with their distance to the polyline;
//  - reference → centerline: every reference point at least `end_margin_mm` from both
//    reference ends counts, with its distance to the centerline polyline.
// The margin leaves out the ends, where an extracted path runs on into the blind end's
// cap beyond the reference. Brute force, O(n·m). Throws InvalidInput if either has fewer
// than two points or the margin is negative.
struct PolylineDeviation {
  double rms_to_reference = 0.0, max_to_reference = 0.0;
  double rms_to_centerline = 0.0, max_to_centerline = 0.0;
  std::size_t counted_points = 0, counted_reference_points = 0;
};
PolylineDeviation centerline_deviation(std::span<const glm::dvec3> centerline,
                                       std::span<const glm::dvec3> reference,
                                       double end_margin_mm);

}  // namespace colonray
