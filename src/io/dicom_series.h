// DICOM series: listing the series of a folder and writing a volume as a CT series.
//
// Reading a series goes through read_volume() (volume_io.h), which sorts the slices by
// position along the slice normal, applies RescaleSlope/RescaleIntercept and takes the
// slice spacing from ImagePositionPatient; docs/volume-input.md describes the rules.
//
// Every file is walked element by element (lengths checked against the file size)
// before GDCM sees it: Debian's GDCM aborts the whole process on some truncated files
// and reads truncated pixel data as zeros, so a damaged file becomes an IoError here.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "src/core/volume.h"

namespace colonray {

// One series found in a folder.
struct DicomSeriesInfo {
  std::string uid;          // SeriesInstanceUID
  std::string description;  // SeriesDescription (may be empty)
  std::string modality;     // Modality, e.g. "CT", "MR"
  std::size_t files = 0;    // image files of this series in the folder
};

// The series of the DICOM image files directly in `dir`, ordered by UID. Subfolders are
// not searched and a DICOMDIR is not followed. Each file is parsed on its own: files
// with the "DICM" marker and ACR-NEMA style files (no preamble, implicit or explicit VR)
// that carry Rows, Columns and pixel data are images; non-DICOM files, non-image
// objects (reports, presentation states, DICOMDIR) and files damaged before their
// SeriesInstanceUID are skipped (read_volume warns about each). A damaged file whose
// series is known stays in that series, which read_volume then refuses naming it.
// Throws IoError only if `dir` is not a readable folder.
std::vector<DicomSeriesInfo> list_dicom_series(const std::filesystem::path& dir);

struct DicomWriteOptions {
  std::string series_uid;  // SeriesInstanceUID; empty: a new UID
  std::string study_uid;   // StudyInstanceUID; empty: a new UID
  std::string description = "colonray volume";  // SeriesDescription
  std::string modality = "CT";                   // Modality (the SOP class is always CT Image Storage)
  // Stored value = round((HU - intercept) / slope), clamped to int16.
  double rescale_slope = 1.0;
  double rescale_intercept = 0.0;
  // SliceThickness written to every file; default: the z spacing. Readers must not use
  // it for geometry (colonray does not), so tests can set it to something else.
  std::optional<double> slice_thickness;
  // Files are named <file_prefix><NNNN>.dcm, NNNN = slice index from 0 in z order.
  std::string file_prefix = "slice";
  // Name the files (and number InstanceNumber) in a seeded random permutation of z, so
  // only ImagePositionPatient tells the slice order.
  bool shuffle_file_names = false;
  std::uint64_t shuffle_seed = 1;
};

// Writes `volume` as a series of int16 CT slices (one file per z index, Explicit VR
// Little Endian) into `dir`, created if needed; files of the same names are replaced,
// others are left alone (so two series can share a folder). ImagePositionPatient is
// world_from_voxel(0, 0, k), ImageOrientationPatient the x and y directions, and
// PixelSpacing the x and y spacing. The files are written into a temporary folder
// beside `dir` and moved in only when all were written.
// Throws InvalidInput if the x and y directions are not orthonormal, the z direction
// is not along ±(x × y) (a DICOM stack cannot express shear), a dimension exceeds
// 65535 (x, y) or 99999 (z), a sample is not finite, or the slope is not positive and
// finite; IoError if the files cannot be written.
void write_dicom_series(const Volume& volume, const std::filesystem::path& dir,
                        const DicomWriteOptions& options = {});

// A new DICOM UID (GDCM's generator, under its root).
std::string new_dicom_uid();

}  // namespace colonray
