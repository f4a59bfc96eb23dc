// The flattened colon wall (thesis §3.3.2, after Vilanova Bartrolí et al. 2001): the
// whole wall unrolled into one strip along the centerline.
//
// Image: column c is the angle θ_c = angle_offset + 360° · c / columns around the
// centerline, row r the arc length s_r = s_begin + r · row_step; pixel (c, r) is the ray
// from the centerline point at s_r, in the plane orthogonal to the path's tangent there,
// in the direction cos θ · u(s) + sin θ · (t(s) × u(s)), with t the tangent and u the
// rotation-minimising frame of the CameraPath (render/camera_path.h). This is the angle
// convention of the phantom's truth (src/phantom/phantom_truth.h), so a camera built on
// the truth centerline with the truth's first frame_u as initial up shows a lesion of
// arc length s and angle θ at row (s − s_begin) / row_step and column θ / 360° · columns.
// Row 0 is the top of the image; continuous image position (x, y) maps to
// θ = angle_offset + 360° · (x − ½) / columns and s = s_begin + (y − ½) · row_step, so
// pixel centres land exactly on θ_c and s_r.
//
// Rays (FlattenedWallRays):
//  - kBent, the thesis's (after Vilanova): a ray leaves the path in the plane orthogonal
//    to it and then follows the gradient of D, the distance to the path, so it "moves as
//    much as possible away from the path" (§3.3.2). D is the exact distance to the path
//    polyline (render/polyline_nearest.h), the continuous form of the sampled distance
//    map the thesis describes; ∇D = (p − q(p)) / D with q(p) the nearest path point.
//    (The text says "the negative gradient direction of the distance map"; with D the
//    distance to the path, moving away from it is +∇D — the effect the text states.)
//    Within the reach of the path (D below the local radius of curvature) ∇D is the
//    ray's own direction, so the ray is straight; where rays of neighbouring rows would
//    cross (the inside of a bend) they meet the ridge of D and follow it instead (a Heun
//    step averages ∇D on both sides). The ray is marched in steps of half the smallest
//    voxel spacing until the trilinear HU reaches the iso-value; the camera ray handed
//    to the tracer starts at the last lumen-side point, along the last step, so both
//    ray paths find the exact surface there. Depth AOVs are measured from that point.
//  - kStraight: straight rays from the path point (the previous behaviour). On the
//    inside of a bend of radius of curvature ρ the planes of neighbouring rows meet at
//    distance ρ from the path (wall sampled more than once), on the outside the rows
//    sample the wall (1 + r/ρ) · row_step apart.
// Area scaling (area_scaling, the thesis's "2D scaling of the grid"): without it the
// horizontal scale is the local circumference / columns and the vertical one the arc
// length of the path, so a round polyp appears wider than tall where the lumen is wide.
// With it, the grid nodes (one per column and row) are moved in 2D so that distances
// between neighbouring nodes are the 3D distances of their wall points W: node (c, r)
// goes to x = Σ_{k≤c} |W(k, r) − W(k−1, r)| − (the same up to the middle column) and
// y = Σ_{k≤r} median_c |W(c, k) − W(c, k−1)| — one pass of the adjustment Vilanova
// iterates, exact across each row and exact along the path for the row's typical
// column (per-column y sums shear the image apart at folds seen edge-on); the output
// image has square pixels of `pixel_mm` of wall (default: the geometric mean of the
// median node spacings across and along the path), and each output pixel's ray is that of
// its continuous grid position (barycentric in the node triangles). Rows then have their
// own widths (the image outline follows the lumen's circumference) and wall hidden
// behind a fold leaves a gap rather than being squeezed. Both options need the volume.
// wall_area_per_pixel() measures the area distortion of any of these cameras.
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include <glm/glm.hpp>

#include "render/camera.h"
#include "render/camera_path.h"
#include "render/polyline_nearest.h"
#include "render/tracer.h"
#include "src/core/volume.h"

namespace colonray {

struct FlattenedWallCameraParams {
  double s_begin_mm = 0.0;            // arc length of row 0, in [0, path length]
  std::optional<double> s_end_mm;     // last row at or before this; empty: the path's end
  double row_step_mm = 1.0;           // > 0
  int columns = 360;                  // angle samples over 360°, in [1, 16384]
  double angle_offset_deg = 0.0;      // angle of column 0
  bool bent_rays = false;             // kBent rays (above); needs the volume
  bool area_scaling = false;          // 2D scaling of the grid (above); needs the volume
  double pixel_mm = 0.0;              // area scaling: output pixel size; 0: √(median spacing across × along)
};

// Where the rays end: the HU volume and the iso-value of the surface.
struct FlattenedWallVolume {
  std::shared_ptr<const Volume> volume;
  float iso = -650.0f;
};

class FlattenedWallCamera final : public Camera {
 public:
  // Copies the path. Throws InvalidInput unless s_begin <= s_end lie in
  // [0, path length], the row step is positive and finite, the columns are in range and
  // there are at most 16384 rows.
  FlattenedWallCamera(const CameraPath& path, const FlattenedWallCameraParams& params);
  // Bent rays and/or area scaling march `wall` (InvalidInput without a volume, or when
  // area scaling finds no wall, or the scaled image would exceed 16384 pixels a side).
  FlattenedWallCamera(const CameraPath& path, const FlattenedWallCameraParams& params, FlattenedWallVolume wall);

  int width() const override { return params_.area_scaling ? scaled_width_ : params_.columns; }
  int height() const override { return params_.area_scaling ? scaled_height_ : rows_; }
  // False outside the image.
  bool generate_ray(double x, double y, Ray& ray) const override;
  // The ray's own direction: every column looks straight at the wall.
  glm::dvec3 view_plane_normal(const Ray& ray) const override { return ray.direction; }

  double arc_length_at(double y) const { return params_.s_begin_mm + (y - 0.5) * params_.row_step_mm; }
  double angle_deg_at(double x) const { return params_.angle_offset_deg + 360.0 * (x - 0.5) / params_.columns; }
  // Continuous image position (pixel centre units) of an arc length and an angle (any
  // angle; wrapped into [0, columns)); without area scaling only.
  double y_of_arc_length(double s) const { return (s - params_.s_begin_mm) / params_.row_step_mm + 0.5; }
  double x_of_angle(double angle_deg) const;
  const CameraPath& path() const { return path_; }
  const FlattenedWallCameraParams& params() const { return params_; }
  int grid_rows() const { return rows_; }
  // Area scaling: the output size of one pixel, mm of wall (0 without scaling).
  double pixel_mm() const { return pixel_mm_; }

 private:
  // The ray of continuous grid position (column u, row v; node (c, r) at u = c, v = r)
  // and, if `wall` is given, the wall point it meets (marched; false if none).
  bool grid_ray(double u, double v, Ray& ray, glm::dvec3* wall) const;
  void build_area_scaling();

  CameraPath path_;
  FlattenedWallCameraParams params_;
  int rows_ = 0;
  FlattenedWallVolume wall_;
  std::unique_ptr<PolylineNearest> nearest_;  // bent rays: D and ∇D
  double march_step_mm_ = 0.0;
  int scaled_width_ = 0, scaled_height_ = 0;
  double pixel_mm_ = 0.0;
  std::vector<glm::vec2> grid_of_pixel_;  // area scaling: (u, v) per output pixel, NaN: none
};

// The 3D wall area each pixel of `camera` covers: |(P(x+1, y) − P(x, y)) × (P(x, y+1) −
// P(x, y))| from the hits P of the pixel-centre rays, over the pixels whose three hits
// exist. A camera that keeps areas comparable has the same area everywhere.
struct WallAreaStats {
  std::size_t pixels = 0;            // pixels measured
  double p10_mm2 = 0.0, median_mm2 = 0.0, p90_mm2 = 0.0;
  double spread = 0.0;               // p90 / p10 (1: no distortion)
  double mean_abs_log2 = 0.0;        // mean |log2(area / median)| (0: no distortion)
  double within_factor_1_5 = 0.0;    // fraction of pixels within a factor 1.5 of the median
  // Fraction of pixels whose patch is mirrored against the image's majority orientation
  // (the sign of (P(x+1) − P) × (P(y+1) − P) · N): wall sampled backwards, i.e. seen
  // twice where rays of neighbouring rows or columns cross.
  double folded = 0.0;
};
WallAreaStats wall_area_per_pixel(const Camera& camera, const SurfaceTracer& tracer);

}  // namespace colonray
