// Parameters of the built-in colon phantom and the volume geometry they imply.
//
// The field of view is fixed per size (it is the size at the default spacing); a
// custom spacing changes the number of samples, never the anatomy: the same size,
// seed and position give the same colon at any spacing, blur or noise.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include <glm/glm.hpp>

#include "src/core/volume.h"

namespace colonray {

// small: one gently curving (S) segment, 128 x 128 x 110 samples at the default spacing
// (under 2 M voxels, for tests); default: an inverted U (ascending, transverse,
// descending), 256 x 256 x 200; full: a whole colon frame (cecum to rectum), 512 x 512 x 450.
enum class PhantomSize { kSmall, kDefault, kFull };

// Gravity points to +y (posterior, LPS) when supine and to -y when prone. Only what
// gravity moves (the contrast pool, stool) changes with the position; the anatomy and
// the lesions do not.
enum class PatientPosition { kSupine, kProne };

struct PhantomParams {
  PhantomSize size = PhantomSize::kDefault;
  std::uint64_t seed = 1;
  double noise_sigma_hu = 20.0;       // Gaussian white noise, HU (>= 0)
  double blur_sigma_mm = 0.6;         // partial-volume point spread (Gaussian), mm (>= 0)
  glm::dvec3 spacing{0.7, 0.7, 1.0};  // mm; dims = round(field of view / spacing)
  PatientPosition position = PatientPosition::kSupine;
  // The randomized family (docs/volume-input.md, "Phantom family"): besides the layout,
  // the seed draws the noise and blur (overriding the two fields above), the lumen radius,
  // the folds, the flat lesions and their films, the pools and the tagged stool from
  // documented ranges. Off: the built-in phantom, unchanged. The spacing stays the caller's.
  bool family = false;
};

// The noise and blur of the family for a seed (uniform in [10, 40] HU and [0.4, 1.0] mm),
// drawn from their own random stream so they do not depend on the size or the spacing.
struct PhantomFamilyImaging {
  double noise_sigma_hu = 20.0;
  double blur_sigma_mm = 0.6;
};
PhantomFamilyImaging phantom_family_imaging(std::uint64_t seed);
// `params` with the family's noise and blur filled in when params.family; else unchanged.
PhantomParams effective_phantom_params(const PhantomParams& params);

// "small" | "default" | "full"; throws InvalidInput naming the text otherwise.
PhantomSize parse_phantom_size(std::string_view text);
std::string_view phantom_size_name(PhantomSize size);
// "supine" | "prone"; throws InvalidInput naming the text otherwise.
PatientPosition parse_patient_position(std::string_view text);
std::string_view patient_position_name(PatientPosition position);

// The spacing the field of view of every size is defined at, mm.
inline constexpr glm::dvec3 kPhantomDefaultSpacing{0.7, 0.7, 1.0};
// Largest number of samples the phantom accepts along one axis.
inline constexpr int kPhantomMaxSamplesPerAxis = 1024;

// Field of view of a size, mm: its dims at kPhantomDefaultSpacing times that spacing.
glm::dvec3 phantom_field_of_view_mm(PhantomSize size);

// Unit world vector of gravity for a position: (0, +1, 0) supine, (0, -1, 0) prone.
glm::dvec3 gravity_direction(PatientPosition position);

// Throws InvalidInput naming the parameter unless the spacing is positive and finite
// on every axis, noise and blur sigmas are finite and >= 0, the enums hold a listed
// value and no axis would get more than kPhantomMaxSamplesPerAxis samples.
void validate_phantom_params(const PhantomParams& params);

// The volume geometry of a phantom without generating it: dims = round(fov / spacing)
// (at least 1), identity direction, origin = -(dims - 1) * spacing / 2 so the volume
// is centred on the world origin. Validates `params` (throws InvalidInput).
VolumeGeometry phantom_geometry(const PhantomParams& params);

}  // namespace colonray
