// Writing a volume as a DICOM CT series (write_dicom_series in dicom_series.h) through GDCM.
#include "src/io/dicom_series.h"

#include <gdcmAttribute.h>
#include <gdcmDataElement.h>
#include <gdcmImage.h>
#include <gdcmImageReader.h>
#include <gdcmImageWriter.h>
#include <gdcmMediaStorage.h>
#include <gdcmPixelFormat.h>
#include <gdcmTrace.h>
#include <gdcmUIDGenerator.h>
#include <gdcmUIDs.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <map>
#include <numeric>
#include <optional>
#include <sstream>

#include <glm/glm.hpp>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/random.h"
#include "src/io/volume_io.h"
#include "src/io/volume_io_internal.h"

namespace colonray {

namespace fs = std::filesystem;

std::string new_dicom_uid() {
  gdcm::UIDGenerator generator;
  const char* uid = generator.Generate();
  if (uid == nullptr) throw InternalError("GDCM could not generate a UID");
  return std::string(uid);
}

namespace {

void check_uid(const std::string& uid, const char* what) {
  const bool ok = !uid.empty() && uid.size() <= 64 && uid.front() != '.' && uid.back() != '.' &&
                  std::all_of(uid.begin(), uid.end(), [](char c) { return (c >= '0' && c <= '9') || c == '.'; });
  if (!ok) throw InvalidInput(concat(what, " \"", uid, "\" is not a DICOM UID (digits and dots, at most 64 characters)"));
}

// Replaces (or adds) a string element; DICOM values have even lengths (UI pads with NUL).
void put(gdcm::DataSet& ds, std::uint16_t group, std::uint16_t element, gdcm::VR vr, std::string value) {
  if (value.size() % 2) value += (vr == gdcm::VR::UI) ? '\0' : ' ';
  gdcm::DataElement de(gdcm::Tag(group, element));
  de.SetVR(vr);
  de.SetByteValue(value.data(), static_cast<std::uint32_t>(value.size()));
  ds.Replace(de);
}

std::string decimal(double v) {
  std::ostringstream s;
  s << std::setprecision(10) << v;
  std::string text = s.str();
  if (text.size() > 16) {  // DS holds at most 16 characters
    s.str("");
    s << std::setprecision(8) << v;
    text = s.str();
  }
  return text;
}

}  // namespace

void write_dicom_series(const Volume& volume, const fs::path& dir_in, const DicomWriteOptions& options) {
  fs::path dir = dir_in;
  if (!dir.has_filename()) dir = dir.parent_path();
  if (volume.empty()) throw InvalidInput(concat(dir.string(), ": the volume to write is empty"));
  const VolumeGeometry& g = volume.geometry();
  if (g.dims.x > 65535 || g.dims.y > 65535 || g.dims.z > 99999) {
    throw InvalidInput(concat(dir.string(), ": ", g.dims.x, " x ", g.dims.y, " x ", g.dims.z,
                              " voxels do not fit a DICOM series (at most 65535 x 65535 x 99999)"));
  }
  if (!(options.rescale_slope > 0.0) || !std::isfinite(options.rescale_slope) || !std::isfinite(options.rescale_intercept)) {
    throw InvalidInput(concat(dir.string(), ": rescale slope ", options.rescale_slope, " and intercept ",
                              options.rescale_intercept, "; expected a positive, finite slope and a finite intercept"));
  }
  const glm::dvec3 row = g.direction[0];
  const glm::dvec3 col = g.direction[1];
  const glm::dvec3 normal = glm::cross(row, col);
  if (std::abs(glm::length(row) - 1.0) > 1e-6 || std::abs(glm::length(col) - 1.0) > 1e-6 ||
      std::abs(glm::dot(row, col)) > 1e-6) {
    throw InvalidInput(concat(dir.string(), ": the x and y directions must be orthonormal for DICOM slices"));
  }
  if (std::abs(std::abs(glm::dot(g.direction[2], normal)) - 1.0) > 1e-6) {
    throw InvalidInput(concat(dir.string(), ": the z direction must be along ±(x × y) for a DICOM stack "
                              "(sheared volumes cannot be written as slices)"));
  }
  const std::string series_uid = options.series_uid.empty() ? new_dicom_uid() : options.series_uid;
  const std::string study_uid = options.study_uid.empty() ? new_dicom_uid() : options.study_uid;
  const std::string frame_uid = new_dicom_uid();
  check_uid(series_uid, "series UID");
  check_uid(study_uid, "study UID");
  if (options.file_prefix.find('/') != std::string::npos) {
    throw InvalidInput(concat("file prefix \"", options.file_prefix, "\" must not contain '/'"));
  }

  // Stored values first: a non-finite sample fails before any file exists.
  const std::size_t per_slice = static_cast<std::size_t>(g.dims.x) * static_cast<std::size_t>(g.dims.y);
  std::vector<std::int16_t> stored(volume.size());
  for (std::size_t n = 0; n < stored.size(); ++n) {
    const double v = volume.samples()[n];
    if (!std::isfinite(v)) throw InvalidInput(concat(dir.string(), ": sample ", n, " is ", v, "; DICOM needs finite values"));
    stored[n] = static_cast<std::int16_t>(std::clamp(std::round((v - options.rescale_intercept) / options.rescale_slope),
                                                     -32768.0, 32767.0));
  }

  // File number of each slice: z order, or a seeded permutation (Fisher–Yates).
  std::vector<int> number(static_cast<std::size_t>(g.dims.z));
  std::iota(number.begin(), number.end(), 0);
  if (options.shuffle_file_names) {
    Rng rng(options.shuffle_seed);
    for (std::size_t i = number.size(); i > 1; --i) {
      const std::size_t j = static_cast<std::size_t>(rng.next_u64() % i);
      std::swap(number[i - 1], number[j]);
    }
  }

  io_detail::StagingFolder staging(dir);
  std::vector<std::string> names;
  const double thickness = options.slice_thickness.value_or(g.spacing.z);
  for (int k = 0; k < g.dims.z; ++k) {
    const glm::dvec3 position = g.world_from_voxel(glm::dvec3(0.0, 0.0, static_cast<double>(k)));
    gdcm::ImageWriter writer;
    gdcm::Image& image = writer.GetImage();
    image.SetNumberOfDimensions(2);
    const unsigned int image_dims[2] = {static_cast<unsigned>(g.dims.x), static_cast<unsigned>(g.dims.y)};
    image.SetDimensions(image_dims);
    image.SetPixelFormat(gdcm::PixelFormat::INT16);
    image.SetPhotometricInterpretation(gdcm::PhotometricInterpretation::MONOCHROME2);
    image.SetTransferSyntax(gdcm::TransferSyntax::ExplicitVRLittleEndian);
    for (unsigned a = 0; a < 3; ++a) image.SetOrigin(a, position[static_cast<int>(a)]);
    const double cosines[6] = {row.x, row.y, row.z, col.x, col.y, col.z};
    image.SetDirectionCosines(cosines);
    image.SetSpacing(0, g.spacing.x);
    image.SetSpacing(1, g.spacing.y);
    image.SetSpacing(2, g.spacing.z);
    image.SetIntercept(options.rescale_intercept);
    image.SetSlope(options.rescale_slope);
    gdcm::DataElement pixels(gdcm::Tag(0x7FE0, 0x0010));
    pixels.SetVR(gdcm::VR::OW);
    pixels.SetByteValue(reinterpret_cast<const char*>(stored.data() + static_cast<std::size_t>(k) * per_slice),
                        static_cast<std::uint32_t>(per_slice * sizeof(std::int16_t)));
    image.SetDataElement(pixels);

    gdcm::DataSet& ds = writer.GetFile().GetDataSet();
    put(ds, 0x0008, 0x0016, gdcm::VR::UI, gdcm::MediaStorage::GetMSString(gdcm::MediaStorage::CTImageStorage));
    put(ds, 0x0008, 0x0018, gdcm::VR::UI, new_dicom_uid());
    put(ds, 0x0008, 0x0060, gdcm::VR::CS, options.modality);
    put(ds, 0x0008, 0x103E, gdcm::VR::LO, options.description);
    put(ds, 0x0010, 0x0020, gdcm::VR::LO, "colonray");
    put(ds, 0x0018, 0x0050, gdcm::VR::DS, decimal(thickness));
    put(ds, 0x0020, 0x000D, gdcm::VR::UI, study_uid);
    put(ds, 0x0020, 0x000E, gdcm::VR::UI, series_uid);
    put(ds, 0x0020, 0x0052, gdcm::VR::UI, frame_uid);
    put(ds, 0x0020, 0x0013, gdcm::VR::IS, std::to_string(number[static_cast<std::size_t>(k)] + 1));
    put(ds, 0x0028, 0x0004, gdcm::VR::CS, "MONOCHROME2");
    put(ds, 0x0028, 0x1054, gdcm::VR::LO, "HU");

    std::ostringstream name;
    name << options.file_prefix << std::setw(4) << std::setfill('0') << number[static_cast<std::size_t>(k)] << ".dcm";
    writer.SetFileName((staging.path() / name.str()).c_str());
    if (!writer.Write()) throw IoError(concat((dir / name.str()).string(), ": GDCM cannot write the slice"));
    names.push_back(name.str());
  }
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    throw IoError(concat(dir.string(), ": cannot create the folder", ec ? ": " + ec.message() : std::string()));
  }
  std::sort(names.begin(), names.end());
  staging.commit(names, dir);
}

}  // namespace colonray
