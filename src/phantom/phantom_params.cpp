#include "src/phantom/phantom_params.h"

#include <algorithm>
#include <cmath>

#include "src/core/errors.h"
#include "src/core/random.h"

namespace colonray {

PhantomSize parse_phantom_size(std::string_view text) {
  if (text == "small") return PhantomSize::kSmall;
  if (text == "default") return PhantomSize::kDefault;
  if (text == "full") return PhantomSize::kFull;
  throw InvalidInput(
      concat("phantom size \"", text, "\" is not known; expected small, default or full"));
}

std::string_view phantom_size_name(PhantomSize size) {
  switch (size) {
    case PhantomSize::kSmall:
      return "small";
    case PhantomSize::kDefault:
      return "default";
    case PhantomSize::kFull:
      return "full";
  }
  throw InvalidInput(concat("phantom size has the invalid value ", static_cast<int>(size)));
}

PatientPosition parse_patient_position(std::string_view text) {
  if (text == "supine") return PatientPosition::kSupine;
  if (text == "prone") return PatientPosition::kProne;
  throw InvalidInput(
      concat("patient position \"", text, "\" is not known; expected supine or prone"));
}

std::string_view patient_position_name(PatientPosition position) {
  switch (position) {
    case PatientPosition::kSupine:
      return "supine";
    case PatientPosition::kProne:
      return "prone";
  }
  throw InvalidInput(concat("patient position has the invalid value ", static_cast<int>(position)));
}

glm::dvec3 phantom_field_of_view_mm(PhantomSize size) {
  glm::dvec3 dims;
  switch (size) {
    case PhantomSize::kSmall:
      dims = {128, 128, 110};
      break;
    case PhantomSize::kDefault:
      dims = {256, 256, 200};
      break;
    case PhantomSize::kFull:
      dims = {512, 512, 450};
      break;
    default:
      throw InvalidInput(concat("phantom size has the invalid value ", static_cast<int>(size)));
  }
  return dims * kPhantomDefaultSpacing;
}

PhantomFamilyImaging phantom_family_imaging(std::uint64_t seed) {
  constexpr std::uint64_t kStreamImaging = 0x2001;
  Rng rng(seed, kStreamImaging, 0);
  PhantomFamilyImaging out;
  out.noise_sigma_hu = rng.uniform(10.0, 40.0);
  out.blur_sigma_mm = rng.uniform(0.4, 1.0);
  return out;
}

PhantomParams effective_phantom_params(const PhantomParams& params) {
  PhantomParams out = params;
  if (params.family) {
    const PhantomFamilyImaging imaging = phantom_family_imaging(params.seed);
    out.noise_sigma_hu = imaging.noise_sigma_hu;
    out.blur_sigma_mm = imaging.blur_sigma_mm;
  }
  return out;
}

glm::dvec3 gravity_direction(PatientPosition position) {
  return position == PatientPosition::kProne ? glm::dvec3(0.0, -1.0, 0.0)
                                             : glm::dvec3(0.0, 1.0, 0.0);
}

namespace {

glm::ivec3 dims_for(const PhantomParams& params) {
  const glm::dvec3 fov = phantom_field_of_view_mm(params.size);
  glm::ivec3 dims;
  for (int a = 0; a < 3; ++a) {
    const double n = std::round(fov[a] / params.spacing[a]);
    if (!(n <= kPhantomMaxSamplesPerAxis)) {
      throw InvalidInput(concat("phantom spacing ", params.spacing[a], " mm along ", "xyz"[a],
                                " gives ", n, " samples over the ", fov[a],
                                " mm field of view of size ", phantom_size_name(params.size),
                                "; expected at most ", kPhantomMaxSamplesPerAxis,
                                " (use a coarser spacing)"));
    }
    dims[a] = std::max(1, static_cast<int>(n));
  }
  return dims;
}

}  // namespace

void validate_phantom_params(const PhantomParams& params) {
  phantom_size_name(params.size);          // throws on an invalid enum value
  patient_position_name(params.position);  // likewise
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(params.spacing[a]) || !(params.spacing[a] > 0.0)) {
      throw InvalidInput(concat("phantom spacing along ", "xyz"[a], " is ", params.spacing[a],
                                " mm; expected a positive, finite value"));
    }
  }
  if (!std::isfinite(params.noise_sigma_hu) || !(params.noise_sigma_hu >= 0.0)) {
    throw InvalidInput(concat("phantom noise sigma is ", params.noise_sigma_hu,
                              " HU; expected a finite value >= 0"));
  }
  if (!std::isfinite(params.blur_sigma_mm) || !(params.blur_sigma_mm >= 0.0)) {
    throw InvalidInput(concat("phantom blur sigma is ", params.blur_sigma_mm,
                              " mm; expected a finite value >= 0"));
  }
  dims_for(params);
}

VolumeGeometry phantom_geometry(const PhantomParams& params) {
  validate_phantom_params(params);
  VolumeGeometry g;
  g.dims = dims_for(params);
  g.spacing = params.spacing;
  g.direction = glm::dmat3(1.0);
  g.origin = -(glm::dvec3(g.dims - 1) * params.spacing) * 0.5;
  return g;
}

}  // namespace colonray
