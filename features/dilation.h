// Flat-lesion dilation (thesis §6.4.2, "Dilating the flat lesion candidates", figures
// 6.9-6.10 and 6.14): raise the HU values around suspicious wall voxels by adding a
// Gaussian centred on each of them, so the −650 HU iso-surface extracted afterwards bulges
// into the lumen there, and measure how far every vertex of that surface moved.
//
// The Gaussian is added, not convolved: every seed voxel s adds
//   peak_hu · exp(-|v - s|² / (2 σ²))
// to every sample v of the box around it, |v - s| in mm. The thesis's kernel is 9 x 9 x 9
// voxels with σ 2.3 voxels at its 0.78 mm; here it is that box and σ in mm (7.03 mm and
// 1.80 mm), converted per axis with the spacing, so an anisotropic grid gets a box of the
// same millimetres with fewer samples along its coarse axis. The thesis multiplies "the
// normalised kernel by 1000" and quotes "values of 450 near the centre"; a 9³ kernel with
// σ 2.3 normalised to sum 1 has a centre of 0.006, so the two statements disagree. We take
// the quoted 450 HU as the value a single seed adds at its own centre (peak_hu); a plane
// of seeds then adds peak_hu · S² · exp(-d² / 2σ²) at depth d (S = the 1D kernel sum in
// samples, 5.485 for the defaults at 0.78 mm), which saturates the box: the surface moves
// to about half a box beyond the outermost seeds. The amount is per seed, so it grows with
// the seed density (a finer grid has more seeds on the same film); the contrast-weighted
// dilation below does not.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include "features/masked_filter.h"
#include "features/wall_masks.h"
#include "meshing/surface_mesh.h"
#include "src/core/volume.h"

namespace colonray {

struct GaussianSplatParams {
  // Box edge, mm, on every axis: the thesis's 9 voxels of 0.78 mm (7.03 mm). Along an axis
  // of spacing s the box holds the samples within box_mm / 2 of the seed, 2 floor(box_mm /
  // 2s) + 1 of them (9 at 0.78 mm, 11 at 0.6 mm, 3 at 2.5 mm), at most 31.
  double box_mm = 9.0 * kThesisSpacingMm.x;
  double sigma_mm = 2.3 * kThesisSpacingMm.x;  // mm, (0, 50]
  double peak_hu = 450.0;                      // added at the seed itself, HU
};

// The samples the box reaches from the seed along each axis of a grid with this spacing
// (the box holds 2 r + 1 per axis). Throws InvalidInput for bad parameters (see
// add_gaussians) or a box of more than 31 samples along an axis.
glm::ivec3 splat_reach(const GaussianSplatParams& params, const glm::dvec3& spacing);

// The value one seed adds at an offset of `offset_mm` from it along the grid's axes, HU:
// peak_hu · exp(-|offset|² / 2σ²) inside the box (|offset| <= box_mm / 2 on every axis),
// 0 outside.
double splat_value(const GaussianSplatParams& params, const glm::dvec3& offset_mm);

// Adds the Gaussian of `params` around every seed (linear voxel indices, strictly
// ascending) to `volume` in place; returns the largest total added to one sample, HU.
// Runs in parallel over z slices, each seed's contributions summed in seed order:
// deterministic. Cost: seeds x the box's samples. Throws InvalidInput for a box that is
// not positive and finite or covers more than 31 samples along an axis of the volume, a σ
// outside (0, 50] mm, a peak that is not finite, or seeds that are not ascending or lie
// outside the grid.
double add_gaussians(Volume& volume, std::span<const std::size_t> seeds,
                     const GaussianSplatParams& params);

// The default dilation: each seed adds a Gaussian weighted by its amount of contrast (its
// value minus the threshold), normalised so that the added field is the contrast excess
// convolved with a unit-sum Gaussian of sigma_mm (in mm on every axis, reach_sigmas · σ
// along each axis), times gain. So the displacement follows the amount of contrast: a
// sheet h mm thick with excess E adds gain · E · h / (√(2π) σ) at its centre
// (contrast_splat_centre_hu), and its surface moves out to where that profile, falling as a
// Gaussian, has dropped to what the lumen needs to reach the iso-value (≈ 350 HU) — never
// to the kernel's edge (at 4σ that needs D ≈ 10⁶ HU). σ is the thesis's 2.3 voxels at its
// 0.78 mm (1.80 mm); the gain makes the built-in phantom's hero film (1.2 mm, 240 HU
// apparent) rise about 2 mm at its centre, as the thesis's per-seed dilation lifts it
// (1.8 mm), but falling off towards the film's rim instead of a plateau with a cliff.
struct ContrastSplatParams {
  double sigma_mm = 2.3 * 400.0 / 512.0;
  double reach_sigmas = 4.0;
  double gain = 1000.0;
};

// What a sheet of seeds `sheet_mm` thick with `excess_hu` adds at its centre, HU.
double contrast_splat_centre_hu(const ContrastSplatParams& params, double excess_hu, double sheet_mm);

// Adds the contrast-weighted Gaussians of `params` around the seeds (strictly ascending,
// `excess_hu[n]` the contrast amount of seed n, negative taken as 0) in place; returns the
// largest total added to one sample, HU. Deterministic as add_gaussians. Throws
// InvalidInput for σ outside (0, 50] mm, reach outside 1..6 σ, a negative or non-finite
// gain, a list of another length or bad seeds.
double add_contrast_gaussians(Volume& volume, std::span<const std::size_t> seeds,
                              std::span<const float> excess_hu, const ContrastSplatParams& params);

enum class DilationAmplitude {
  kContrast,  // ContrastSplatParams: follows the amount of contrast (the default)
  kPerSeed,   // GaussianSplatParams: peak_hu per seed (the thesis read literally, its kernel in mm)
};

struct DilationParams {
  // The wall is filtered inside its layers before thresholding (§6.4.2, best with the
  // masked mean over the thesis's 5 x 5 x 5 in mm). filter_wall = false thresholds the raw values.
  bool filter_wall = true;
  MaskedFilterParams filter{};
  // Seeds: wall voxels whose (filtered) value is strictly above this, HU. The thesis
  // thresholds the wall against 100 HU.
  float threshold_hu = 100.0f;
  DilationAmplitude amplitude = DilationAmplitude::kContrast;
  GaussianSplatParams splat{};      // kPerSeed
  ContrastSplatParams contrast{};   // kContrast
};

// The seeds of dilate_lesions: wall voxels (masks.layer != 0), ascending, whose value is
// strictly above threshold_hu — the filtered value when `filtered_wall_values` is given
// (masked_wall_filter_values order: the k-th value for the k-th wall voxel in raster
// order), else the volume's own sample. `wall_voxels` (may be null) receives the number
// of wall voxels tested. Throws InvalidInput for masks of other dimensions, a filtered
// list of the wrong length or a non-finite threshold. Parallel; deterministic.
std::vector<std::size_t> dilation_seeds(const Volume& volume, const WallMasks& masks,
                                        std::span<const float> filtered_wall_values, float threshold_hu,
                                        std::size_t* wall_voxels = nullptr,
                                        std::vector<float>* seed_values = nullptr);

struct DilationReport {
  std::size_t wall_voxels = 0;  // voxels tested against the threshold
  std::size_t seed_voxels = 0;  // voxels over it, each the centre of one Gaussian
  double max_raise_hu = 0.0;    // largest total added to one sample
};

// The volume with a Gaussian added around every wall voxel over the threshold. The masks
// must come from layered_wall_masks on this volume (throws InvalidInput for other
// dimensions), and the parameters must be valid (see add_gaussians and
// masked_wall_filter; a non-finite threshold throws InvalidInput).
Volume dilate_lesions(const Volume& volume, const WallMasks& masks, const DilationParams& params = {},
                      DilationReport* report = nullptr);

struct DisplacementParams {
  double max_distance_mm = 10.0;  // search depth along the normal
  double step_mm = 0.0;           // bracketing step; 0: a quarter of the smallest spacing
};

struct DisplacementReport {
  std::size_t vertices = 0;
  std::size_t displaced = 0;   // vertices moved by more than 0.01 mm
  std::size_t unresolved = 0;  // no original surface within max_distance_mm: set to it
  double max_mm = 0.0;
  double mean_displaced_mm = 0.0;  // mean over the displaced vertices
};

// Writes the vertex property `displacement` (vertex_property::kDisplacement, float, mm):
// for every vertex p with unit normal n (into the lumen) of a surface extracted from a
// dilated volume, the distance t >= 0 back to the original iso-surface along -n, the
// first root of original(p - t n) = iso of the original volume's trilinear interpolant
// (bracketed by steps of step_mm, refined by bisection to 1e-4 mm). Dilation only adds HU,
// so original(p) <= iso on the dilated surface and the root lies behind it; where the
// original value at p is already >= iso the displacement is 0. Chosen over the thesis's HU
// difference of the two volumes because it is a length the user can read off (mm) and does
// not saturate. Throws InvalidInput if iso is not finite, max_distance_mm or step_mm is
// negative or not finite. Runs in parallel over vertices; deterministic.
// The displacement of one point p with normal n (world mm; n need not be unit, a zero or
// non-finite n gives 0), as compute_displacement computes it per vertex: the implicit ray
// path evaluates it at each hit. `unresolved` (may be null) is set when no original
// surface lies within max_distance_mm (the result is then max_distance_mm). The
// parameters are not checked here (compute_displacement checks them).
double displacement_at(const Volume& original, const glm::dvec3& point, const glm::dvec3& normal, float iso,
                       const DisplacementParams& params, bool* unresolved = nullptr);

DisplacementReport compute_displacement(const Volume& original, SurfaceMesh& dilated_surface,
                                        float iso, const DisplacementParams& params = {});

}  // namespace colonray
