// Reading and writing volumes.
//
// Formats are chosen by the path (docs/volume-input.md has the full table):
//   a folder, or a `.dcm` file in one    DICOM series (dicom_series.cpp, GDCM)
//   `.nii`, `.nii.gz`                    NIfTI-1 / NIfTI-2 (volume_io_itk.cpp, ITK)
//   `.nrrd`, `.nhdr`                     NRRD, attached or detached data (ITK)
//   `.mha`, `.mhd`                       MetaImage, local or separate data (ITK)
//   `.json`, `.raw`                      colonray's raw samples with a JSON sidecar
// Whatever the format and the sample type on disk, the result is a float32 HU Volume
// with LPS world geometry: world = origin + direction · (spacing ⊙ index).
//
// Bad input never crashes, hangs or allocates unbounded memory, and never reads as
// silent zeros: headers are checked against the file sizes (and compressed streams are
// decompressed once, in bounded memory, to check their length) and against the memory
// limit before any voxel buffer is allocated. Every error is an IoError (the file is
// unreadable, truncated or malformed) or an InvalidInput (the file is well-formed but
// not a volume colonray accepts) whose message names the file and what was expected.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "src/core/memory_limit.h"
#include "src/core/volume.h"
#include "src/io/dicom_series.h"

namespace colonray {

// Sample types on disk for the raw format (and the sample type written to any format).
enum class SampleType { kUInt8, kInt8, kUInt16, kInt16, kUInt32, kInt32, kFloat32, kFloat64 };
std::string_view to_string(SampleType type);
// Parses "uint8", "int16", "float32", ... (InvalidInput naming the value otherwise).
SampleType parse_sample_type(std::string_view name);
std::size_t sample_size(SampleType type);

enum class VolumeFormat { kRaw, kNifti, kNrrd, kMetaImage, kDicom };
// "raw", "NIfTI", "NRRD", "MetaImage", "DICOM".
std::string_view to_string(VolumeFormat format);

// The format read_volume and write_volume use for `path`: an existing folder or a
// `.dcm` file is DICOM, otherwise the extension decides (`.nii.gz` as one extension).
// Throws InvalidInput naming the path and listing the supported extensions.
VolumeFormat volume_format_of(const std::filesystem::path& path);

// Receives warnings (non-CT modality, resampled slices, assumed spacing, ...).
using WarningSink = std::function<void(const std::string& message)>;
// The default sink: prints "warning: <message>" and a newline to stderr.
void print_warning(const std::string& message);

struct VolumeReadOptions {
  // Refuse a volume whose reading would need more than this many bytes at its peak:
  // the float32 samples plus any temporary buffer of the on-disk samples (0: a limit
  // derived from the machine's physical memory, see memory_limit_bytes()).
  std::uint64_t max_bytes = 0;
  // Non-finite voxels are an error unless a replacement value is given.
  std::optional<float> replace_non_finite;
  // DICOM: the SeriesInstanceUID to read. Required when a folder holds several series
  // (the error lists them); when set, it must name a series in the folder.
  std::string series_uid;
  // DICOM: slice gaps that differ from the median gap by more than
  // slice_gap_tolerance · median (a missing slice, a moved slice) are an error unless
  // this is set; then the slices are resampled linearly along the slice normal onto a
  // uniform grid whose spacing is the median gap, and a warning says so.
  bool resample_uneven_slices = false;
  double slice_gap_tolerance = 0.01;  // fraction of the median gap, in (0, 0.5)
  // Where warnings go (an empty function drops them); never called for errors.
  WarningSink warn = print_warning;
};

// Reads a volume (formats above). Throws IoError (missing, unreadable, truncated or
// malformed file) or InvalidInput (unsupported extension, bad geometry, 4-D or
// multi-component image, non-finite voxels without replacement, DICOM folder with
// several series and no series_uid, uneven DICOM slices without resampling).
Volume read_volume(const std::filesystem::path& path, const VolumeReadOptions& options = {});

// What `colonray info` prints about a volume file or a DICOM folder.
struct VolumeInfo {
  VolumeFormat format = VolumeFormat::kRaw;
  // False only for a DICOM folder with several series and no series_uid: then only
  // `series` is filled.
  bool has_volume = false;
  VolumeGeometry geometry;       // of the volume as read_volume returns it
  std::string component_type;    // samples on disk: "int16", "uint8", "float32", ...
  float min_value = 0.0f;        // HU, after rescaling, over the whole volume
  float max_value = 0.0f;
  std::vector<DicomSeriesInfo> series;  // DICOM: every series in the folder
  std::string series_uid;               // DICOM: the series described
};

// Reads the volume (so the value range is exact) and describes it. A DICOM folder with
// several series is not an error here: without options.series_uid the series are
// listed and has_volume is false. Throws what read_volume throws otherwise.
VolumeInfo read_volume_info(const std::filesystem::path& path,
                            const VolumeReadOptions& options = {});

struct VolumeWriteOptions {
  // Integer types: samples are rounded to the nearest integer and clamped to the
  // type's range (a non-finite sample is then an InvalidInput).
  SampleType type = SampleType::kFloat32;
  // gzip the samples of .nrrd/.nhdr and zlib those of .mha/.mhd. `.nii.gz` is always
  // and `.nii` never compressed; the raw format never is.
  bool compress = false;
};

// Writes `volume` to `path` in the format of its extension: `.nii`, `.nii.gz`,
// `.nrrd`, `.nhdr` (+ data file), `.mha`, `.mhd` (+ data file), or `.json`/`.raw`
// (writes both `stem.raw` and `stem.json`). Every file is written into a temporary
// folder beside the target under its final name and renamed into place only when all
// were written (data files first, the header last), so a failure leaves nothing and a
// success leaves a consistent header and data file. Direction matrices: NIfTI keeps
// only rotations and reflections (orthonormal directions). Throws IoError (cannot
// write) or InvalidInput (unknown extension, non-finite sample for an integer type).
void write_volume(const Volume& volume, const std::filesystem::path& path,
                  const VolumeWriteOptions& options = {});

// Default limit for read_volume: memory_limit_bytes() (src/core/memory_limit.h, half
// the physical memory of this machine).

}  // namespace colonray
