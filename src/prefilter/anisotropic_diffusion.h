// Edge-preserving noise reduction of the HU volume before anything reads it (thesis
// §2.2.2: "a noise reduction technique that is based on [...] anisotropic diffusion
// [Schaap et al. 2008] [...] recommended for use in future research", in place of the
// mean and Gaussian filters of §6.4.1, which also blur the wall).
//
// Two classic schemes, both ITK 5.2's tested implementations (the only place colonray
// uses ITK for something other than file IO; no ITK type leaves anisotropic_diffusion.cpp):
//  - kGradient: Perona & Malik 1990, conductance c(|∇f|) = exp(−(|∇f|/K)²)
//    (itk::GradientAnisotropicDiffusionImageFilter);
//  - kCurvature: the modified curvature diffusion of Whitaker & Xue 2001, which keeps
//    edges sharper and does not form the staircases of Perona–Malik
//    (itk::CurvatureAnisotropicDiffusionImageFilter).
// K is `conductance` × the image's mean gradient magnitude (ITK's convention): edges
// much steeper than the average (the −1000/+40 HU lumen wall) diffuse little, the noise
// inside tissue (tens of HU per voxel) diffuses. ITK honours the spacing (its
// UseImageSpacing), so the filter is the same in mm on an anisotropic grid; the explicit
// scheme is stable for time_step ≤ min spacing / 2^(3+1) mm.
#pragma once

#include <cstdint>
#include <string_view>

#include "src/core/volume.h"

namespace colonray {

class Progress;

enum class DiffusionMethod : std::uint8_t { kGradient, kCurvature };
std::string_view to_string(DiffusionMethod method);

struct AnisotropicDiffusionParams {
  DiffusionMethod method = DiffusionMethod::kGradient;
  // Defaults: ITK's usual values, a gentle filter that moves the phantom's curvature
  // little either way (bench/README.md "Volume pre-filter"). Stronger settings (e.g. 10
  // iterations at conductance 3) halve the curvature noise of a noisy sphere
  // (tests/test_prefilter.cpp) but bias the curvature of the blurred phantom wall.
  int iterations = 5;            // [1, 1000]
  double conductance = 1.0;      // K / mean |∇f|, > 0
  double time_step_mm = 0.0;     // 0: min spacing / 16, the largest stable step
};

// The time step the filter uses for `geometry`: params.time_step_mm, or the stable limit
// when that is 0.
double diffusion_time_step(const AnisotropicDiffusionParams& params, const VolumeGeometry& geometry);

// The diffused volume, with the input's geometry. Throws InvalidInput for iterations
// outside [1, 1000], a non-positive or non-finite conductance, a negative or non-finite
// time step, or one above the stable limit (ITK would only warn and diverge). `progress`,
// if given, advances once per iteration.
Volume anisotropic_diffusion(const Volume& volume, const AnisotropicDiffusionParams& params,
                             Progress* progress = nullptr);

}  // namespace colonray
