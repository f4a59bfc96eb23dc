// DICOM series reading (dicom_series.h); the writer is dicom_writer.cpp. GDCM is included
// only by the dicom_*.cpp files.
//
// Reading has three steps:
//  1. Every file of the folder is walked element by element (DICOM PS3.5 section 7;
//     dicom_elements.cpp):
//     each length is checked against the file (or the enclosing item), sequences and
//     encapsulated pixel data are followed to their delimiters, and the few top-level
//     values the series needs are kept. Why by hand: Debian's GDCM 3.0 aborts the
//     process (assertions left on) on a file cut inside its header, and reads a file
//     cut inside its pixel data with the missing pixels as zeros (both measured), and
//     gdcm::Scanner walks files the same way. The walk reads element headers only
//     (values are skipped by seeking), so listing a big folder stays cheap.
//  2. The files are grouped by SeriesInstanceUID (one series is read, never a mix),
//     checked for a common size and orientation, sorted by ImagePositionPatient along
//     the slice normal (not by name or InstanceNumber), and the gaps between positions
//     are checked (or resampled) — the same order GDCMSeriesFileNames would give, plus
//     the checks it does not make.
//  3. GDCM decodes each file's pixel data (any transfer syntax it supports: native,
//     JPEG, JPEG-LS, JPEG 2000, RLE), and RescaleSlope/RescaleIntercept turn the stored
//     values into HU.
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
#include "src/io/dicom_elements.h"

namespace colonray {

namespace fs = std::filesystem;
using namespace dicom_detail;

namespace {

// Why a file found in a folder is not part of any series; empty if it is.
std::string skip_reason(const FileFacts& f) {
  if (!f.dicom) return "not a DICOM file (no \"DICM\" marker and no ACR-NEMA image elements)";
  const std::string sop = f.has(kSopClass) ? f.text(kSopClass) : f.text(kMediaStorageSop);
  if (sop == "1.2.840.10008.1.3.10") {
    return "a DICOMDIR (media directory): not followed; read the folder that holds the image files";
  }
  auto not_an_image = [&] {
    gdcm::UIDs uids;
    const char* name = !sop.empty() && uids.SetFromUID(sop.c_str()) ? uids.GetName() : nullptr;
    return concat("not an image (SOP class ", sop.empty() ? "unknown" : sop,
                  name && *name ? concat(", ", name) : std::string(), ")");
  };
  if (!f.error.empty()) {
    if (f.text(kSeriesUid).empty()) return f.error;
    // A damaged report or plan is no slice of anything.
    const bool image_class = !sop.empty() && gdcm::MediaStorage::IsImage(gdcm::MediaStorage::GetMSType(sop.c_str()));
    if (!sop.empty() && !image_class && !f.has(kRows)) return concat(not_an_image(), ", and damaged: ", f.error);
    // A damaged image whose series is known stays with its series, which then cannot be
    // read (dropping it would lose a slice silently); other series are not affected.
    return {};
  }
  if (!f.has_pixel_data) return not_an_image();
  return {};
}

struct SkippedFile {
  fs::path path;
  std::string reason;
};

struct FolderScan {
  fs::path dir;
  std::vector<FileFacts> images;  // image files by series (damaged ones too, if their series is known)
  std::vector<SkippedFile> skipped;  // everything else, with the reason
  std::size_t files = 0;          // regular files looked at
  bool has_subfolders = false;
};

// Every regular file directly in `dir`, each parsed on its own: a file that is not
// DICOM, not an image or damaged before its SeriesInstanceUID is skipped, never fatal.
FolderScan scan_folder(const fs::path& dir) {
  FolderScan scan;
  scan.dir = dir;
  std::vector<fs::path> paths;
  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  if (ec) throw IoError(concat(dir.string(), ": cannot list the folder: ", ec.message()));
  for (const fs::directory_entry& entry : it) {
    std::error_code type_ec;
    if (entry.is_directory(type_ec)) {
      scan.has_subfolders = true;
    } else if (entry.is_regular_file(type_ec)) {
      paths.push_back(entry.path());
    }
  }
  std::sort(paths.begin(), paths.end());  // a deterministic order; never the slice order
  scan.files = paths.size();
  for (const fs::path& p : paths) {
    FileFacts f = scan_file(p);
    std::string reason = skip_reason(f);
    if (reason.empty()) {
      scan.images.push_back(std::move(f));
    } else {
      scan.skipped.push_back({p, std::move(reason)});
    }
  }
  return scan;
}

// One warning line per skipped file, at most kWarnedFiles of them, then one line with
// the count of the rest.
void warn_skipped(const FolderScan& scan, const VolumeReadOptions& options) {
  constexpr std::size_t kWarnedFiles = 8;
  const std::size_t n = scan.skipped.size();
  for (std::size_t i = 0; i < std::min(n, kWarnedFiles); ++i) {
    io_detail::warn(options, concat(scan.skipped[i].path.string(), ": skipped: ", scan.skipped[i].reason));
  }
  if (n > kWarnedFiles) {
    io_detail::warn(options, concat(scan.dir.string(), ": ", n - kWarnedFiles, " more files skipped (", n, " of ",
                                    scan.files, " files in the folder are not DICOM images)"));
  }
}

// " (N files of the folder were skipped: a.dcm: why; ...)", for errors a skipped file may explain.
std::string skipped_note(const FolderScan& scan) {
  std::string note = concat(" (", scan.skipped.size(), scan.skipped.size() == 1 ? " file" : " files",
                            " of the folder skipped: ");
  for (std::size_t i = 0; i < std::min<std::size_t>(scan.skipped.size(), 3); ++i) {
    note += concat(i ? "; " : "", scan.skipped[i].path.filename().string(), ": ", scan.skipped[i].reason);
  }
  if (scan.skipped.size() > 3) note += concat("; and ", scan.skipped.size() - 3, " more");
  return note + ")";
}

// The series of a scan, ordered by UID.
std::map<std::string, std::vector<const FileFacts*>> group_series(const FolderScan& scan) {
  std::map<std::string, std::vector<const FileFacts*>> groups;
  for (const FileFacts& f : scan.images) groups[f.text(kSeriesUid)].push_back(&f);
  return groups;
}

std::vector<DicomSeriesInfo> describe(const std::map<std::string, std::vector<const FileFacts*>>& groups) {
  std::vector<DicomSeriesInfo> out;
  for (const auto& [uid, files] : groups) {
    DicomSeriesInfo s;
    s.uid = uid;
    s.files = files.size();
    for (const FileFacts* f : files) {
      if (s.description.empty()) s.description = f->text(kSeriesDescription);
      if (s.modality.empty()) s.modality = f->text(kModality);
    }
    out.push_back(std::move(s));
  }
  return out;
}

std::string list_for_message(const std::vector<DicomSeriesInfo>& series) {
  std::string text;
  for (std::size_t i = 0; i < series.size(); ++i) {
    const DicomSeriesInfo& s = series[i];
    text += concat("\n  [", i + 1, "] ", s.uid.empty() ? "(no SeriesInstanceUID)" : s.uid, "  \"", s.description,
                   "\"  ", s.modality.empty() ? "?" : s.modality, "  ", s.files, s.files == 1 ? " file" : " files");
  }
  return text;
}

[[noreturn]] void no_images(const FolderScan& scan) {
  std::string detail = concat(scan.files, scan.files == 1 ? " file" : " files");
  if (scan.has_subfolders) detail += "; subfolders are not searched";
  std::string skipped;
  for (std::size_t i = 0; i < std::min<std::size_t>(scan.skipped.size(), 4); ++i) {
    skipped += concat("\n  ", scan.skipped[i].path.filename().string(), ": ", scan.skipped[i].reason);
  }
  if (scan.skipped.size() > 4) skipped += concat("\n  and ", scan.skipped.size() - 4, " more");
  throw IoError(concat(scan.dir.string(), ": no DICOM images in this folder (", detail, ")", skipped));
}

// One slice's stored values turned into HU.
void read_slice(const FileFacts& f, int rows, int columns, float* out) {
  gdcm::ImageReader reader;
  reader.SetFileName(f.path.c_str());
  if (!reader.Read()) throw IoError(concat(f.path.string(), ": GDCM cannot read the image"));
  const gdcm::Image& image = reader.GetImage();
  if (image.GetDimension(0) != static_cast<unsigned>(columns) || image.GetDimension(1) != static_cast<unsigned>(rows)) {
    throw IoError(concat(f.path.string(), ": GDCM decodes a ", image.GetDimension(0), " x ", image.GetDimension(1),
                         " image where the header says ", columns, " x ", rows));
  }
  const int bits = f.us(kBitsAllocated).value_or(0);
  const int stored = f.us(kBitsStored).value_or(bits);
  const bool is_signed = f.us(kPixelRepresentation).value_or(0) == 1;
  const std::size_t count = static_cast<std::size_t>(rows) * static_cast<std::size_t>(columns);
  const std::size_t length = image.GetBufferLength();
  if (length != count * static_cast<std::size_t>(bits / 8)) {
    throw IoError(concat(f.path.string(), ": the decoded pixel data has ", length, " bytes; expected ",
                         count * static_cast<std::size_t>(bits / 8)));
  }
  std::vector<char> buffer(length);
  if (!image.GetBuffer(buffer.data())) {
    throw IoError(concat(f.path.string(), ": GDCM cannot decode the pixel data (damaged or unsupported compression)"));
  }
  const double slope = parse_numbers(f.text(kRescaleSlope)).value_or(std::vector<double>{1.0})[0];
  const double intercept = parse_numbers(f.text(kRescaleIntercept)).value_or(std::vector<double>{0.0})[0];
  // Bits above BitsStored may hold overlays; keep the stored bits and extend the sign.
  auto clean = [&](std::int64_t v) -> std::int64_t {
    if (stored >= bits || stored <= 0) return v;
    const std::int64_t mask = (std::int64_t{1} << stored) - 1;
    v &= mask;
    if (is_signed && (v >> (stored - 1)) & 1) v -= (std::int64_t{1} << stored);
    return v;
  };
  for (std::size_t n = 0; n < count; ++n) {
    std::int64_t v = 0;
    if (bits == 8) {
      v = is_signed ? static_cast<std::int64_t>(reinterpret_cast<const std::int8_t*>(buffer.data())[n])
                    : static_cast<std::int64_t>(reinterpret_cast<const std::uint8_t*>(buffer.data())[n]);
    } else if (bits == 16) {
      std::uint16_t u;
      std::memcpy(&u, buffer.data() + 2 * n, 2);
      v = is_signed ? static_cast<std::int64_t>(static_cast<std::int16_t>(u)) : static_cast<std::int64_t>(u);
    } else {
      std::uint32_t u;
      std::memcpy(&u, buffer.data() + 4 * n, 4);
      v = is_signed ? static_cast<std::int64_t>(static_cast<std::int32_t>(u)) : static_cast<std::int64_t>(u);
    }
    out[n] = static_cast<float>(static_cast<double>(clean(v)) * slope + intercept);
  }
}

struct Slice {
  const FileFacts* file;
  glm::dvec3 position;  // ImagePositionPatient, mm
  double along = 0.0;   // position along the slice normal, mm
};

std::string position_text(const Slice& s) {
  return concat(s.along, " mm (", s.file->path.filename().string(), ", ImagePositionPatient ", s.position.x, "\\",
                s.position.y, "\\", s.position.z, ")");
}

Volume read_series(const FolderScan& scan, const std::string& uid, const std::vector<const FileFacts*>& files,
                   const VolumeReadOptions& options, std::string& component_type) {
  const fs::path& dir = scan.dir;
  const std::string series = concat(dir.string(), ": series ", uid.empty() ? "(no SeriesInstanceUID)" : uid);
  for (const FileFacts* f : files) {
    if (!f->error.empty()) throw IoError(concat(f->path.string(), ": ", f->error));
  }
  if (!(options.slice_gap_tolerance > 0.0 && options.slice_gap_tolerance < 0.5)) {
    throw InvalidInput(concat("slice_gap_tolerance is ", options.slice_gap_tolerance, "; expected a fraction in (0, 0.5)"));
  }

  // 1. What every slice must share.
  const FileFacts& first = *files.front();
  auto require_us = [&](const FileFacts& f, std::uint32_t t, const char* name) {
    const std::optional<int> v = f.us(t);
    if (!v) throw InvalidInput(concat(f.path.string(), ": has no ", name, " ", tag_name(t)));
    return *v;
  };
  auto require_numbers = [&](const FileFacts& f, std::uint32_t t, const char* name, std::size_t n) {
    const auto v = parse_numbers(f.text(t));
    if (!f.has(t)) throw InvalidInput(concat(f.path.string(), ": has no ", name, " ", tag_name(t)));
    if (!v || v->size() != n) {
      throw InvalidInput(concat(f.path.string(), ": ", name, " ", tag_name(t), " is \"", f.text(t), "\"; expected ", n,
                                " numbers"));
    }
    for (double x : *v) {
      if (!std::isfinite(x)) throw InvalidInput(concat(f.path.string(), ": ", name, " is not finite"));
    }
    return *v;
  };
  // What the files are (colour, multi-frame) before what they lack (geometry): the
  // first is the better message for a secondary capture or an enhanced image.
  for (const FileFacts* f : files) {
    const int spp = f->us(kSamplesPerPixel).value_or(1);
    if (spp != 1) {
      throw InvalidInput(concat(f->path.string(), ": has ", spp, " samples per pixel; expected one grey value (HU) per voxel"));
    }
    const std::string photometric = f->text(kPhotometric);
    if (!photometric.empty() && photometric != "MONOCHROME1" && photometric != "MONOCHROME2") {
      throw InvalidInput(concat(f->path.string(), ": photometric interpretation ", photometric, "; expected grey-scale (MONOCHROME2)"));
    }
    if (const auto n = parse_numbers(f->text(kFrames)); n && !n->empty() && (*n)[0] > 1) {
      throw InvalidInput(concat(f->path.string(), ": is a multi-frame image (", (*n)[0],
                                " frames); expected one slice per file (enhanced multi-frame DICOM is not supported)"));
    }
    // GDCM 3.0 follows the pointer to NumberOfFrames and aborts the process on an
    // assertion when that is missing (pydicom's rtdose_1frame.dcm, found by fuzzing).
    if (f->has(kFrameIncrementPointer) && !f->has(kFrames)) {
      throw InvalidInput(concat(f->path.string(), ": has a FrameIncrementPointer (0028,0009) but no NumberOfFrames "
                                "(0028,0008); expected a single-frame image without frame pointers"));
    }
    // The same for an RT Dose (GDCM reads its NumberOfFrames for the grid spacing).
    constexpr const char* kRtDose = "1.2.840.10008.5.1.4.1.1.481.2";
    if ((f->text(kSopClass) == kRtDose || f->text(kMediaStorageSop) == kRtDose) && !f->has(kFrames)) {
      throw InvalidInput(concat(f->path.string(), ": is an RT Dose without NumberOfFrames (0028,0008); expected a CT "
                                "slice (a dose grid is no HU volume)"));
    }
  }
  const int rows = require_us(first, kRows, "Rows");
  const int columns = require_us(first, kColumns, "Columns");
  const int bits = require_us(first, kBitsAllocated, "BitsAllocated");
  const std::vector<double> orientation = require_numbers(first, kOrientation, "ImageOrientationPatient", 6);
  const std::vector<double> pixel_spacing = require_numbers(first, kPixelSpacing, "PixelSpacing", 2);
  const int is_signed = first.us(kPixelRepresentation).value_or(0);
  for (const FileFacts* f : files) {
    if (require_us(*f, kRows, "Rows") != rows || require_us(*f, kColumns, "Columns") != columns ||
        require_us(*f, kBitsAllocated, "BitsAllocated") != bits || f->us(kPixelRepresentation).value_or(0) != is_signed) {
      throw InvalidInput(concat(series, ": mixes image sizes or pixel types (", first.path.filename().string(), " is ",
                                columns, " x ", rows, ", ", bits, " bits; ", f->path.filename().string(), " is ",
                                f->us(kColumns).value_or(0), " x ", f->us(kRows).value_or(0), ", ",
                                f->us(kBitsAllocated).value_or(0), " bits)"));
    }
    const std::vector<double> o = require_numbers(*f, kOrientation, "ImageOrientationPatient", 6);
    const std::vector<double> ps = require_numbers(*f, kPixelSpacing, "PixelSpacing", 2);
    for (int i = 0; i < 6; ++i) {
      if (std::abs(o[static_cast<std::size_t>(i)] - orientation[static_cast<std::size_t>(i)]) > 1e-4) {
        throw InvalidInput(concat(series, ": slices have different orientations (", first.path.filename().string(),
                                  " and ", f->path.filename().string(), "); expected one stack"));
      }
    }
    if (std::abs(ps[0] - pixel_spacing[0]) > 1e-6 || std::abs(ps[1] - pixel_spacing[1]) > 1e-6) {
      throw InvalidInput(concat(series, ": slices have different PixelSpacing (", first.path.filename().string(),
                                " and ", f->path.filename().string(), ")"));
    }
  }
  if (bits != 8 && bits != 16 && bits != 32) {
    throw InvalidInput(concat(first.path.string(), ": BitsAllocated is ", bits, "; expected 8, 16 or 32"));
  }
  if (!(pixel_spacing[0] > 0.0) || !(pixel_spacing[1] > 0.0)) {
    throw InvalidInput(concat(first.path.string(), ": PixelSpacing is ", pixel_spacing[0], "\\", pixel_spacing[1],
                              "; expected positive spacings in mm"));
  }
  for (const FileFacts* f : files) {
    for (std::uint32_t t : {kRescaleSlope, kRescaleIntercept}) {
      if (!f->has(t)) continue;
      const auto v = parse_numbers(f->text(t));
      if (!v || v->size() != 1 || !std::isfinite((*v)[0]) || (t == kRescaleSlope && (*v)[0] == 0.0)) {
        throw InvalidInput(concat(f->path.string(), ": ", t == kRescaleSlope ? "RescaleSlope" : "RescaleIntercept", " is \"",
                                  f->text(t), "\"; expected a finite", t == kRescaleSlope ? ", non-zero" : "", " number"));
      }
    }
  }
  const std::string modality = first.text(kModality);
  if (modality != "CT") {
    io_detail::warn(options, concat(series, " has modality ", modality.empty() ? "(none)" : modality,
                        ", not CT; its values are read as HU anyway"));
  }

  // 2. Orientation: row and column directions, the normal, and each slice along it.
  glm::dvec3 row(orientation[0], orientation[1], orientation[2]);
  glm::dvec3 col(orientation[3], orientation[4], orientation[5]);
  if (std::abs(glm::length(row) - 1.0) > 1e-3 || std::abs(glm::length(col) - 1.0) > 1e-3 ||
      std::abs(glm::dot(row, col)) > 1e-3) {
    throw InvalidInput(concat(first.path.string(), ": ImageOrientationPatient ", first.text(kOrientation),
                              " is not two orthogonal unit vectors"));
  }
  row = glm::normalize(row);
  col = glm::normalize(col - glm::dot(row, col) * row);  // remove the rounding of the decimal strings
  const glm::dvec3 normal = glm::cross(row, col);
  std::vector<Slice> slices;
  for (const FileFacts* f : files) {
    const std::vector<double> p = require_numbers(*f, kPosition, "ImagePositionPatient", 3);
    const glm::dvec3 position(p[0], p[1], p[2]);
    slices.push_back({f, position, glm::dot(position, normal)});
  }
  std::stable_sort(slices.begin(), slices.end(), [](const Slice& a, const Slice& b) { return a.along < b.along; });
  const std::size_t n = slices.size();

  // 3. Gaps between positions.
  double dz = 1.0;
  bool resample = false;
  std::vector<double> gaps;
  for (std::size_t k = 0; k + 1 < n; ++k) {
    const double gap = slices[k + 1].along - slices[k].along;
    if (gap < 1e-4) {
      throw InvalidInput(concat(series, ": two slices at the same position along the normal: ", position_text(slices[k]),
                                " and ", position_text(slices[k + 1]), "; expected one slice per position"));
    }
    gaps.push_back(gap);
  }
  if (n == 1) {
    const auto between = parse_numbers(first.text(kSpacingBetweenSlices));
    const auto thickness = parse_numbers(first.text(kSliceThickness));
    const char* source = "nothing (1 mm assumed)";
    if (between && (*between)[0] > 0.0 && std::isfinite((*between)[0])) {
      dz = (*between)[0];
      source = "SpacingBetweenSlices";
    } else if (thickness && (*thickness)[0] > 0.0 && std::isfinite((*thickness)[0])) {
      dz = (*thickness)[0];
      source = "SliceThickness";
    }
    io_detail::warn(options, concat(series, " has a single slice; its z spacing (", dz, " mm) comes from ", source));
  } else {
    std::vector<double> sorted = gaps;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    double median = sorted[sorted.size() / 2];
    if (sorted.size() % 2 == 0) {
      median = 0.5 * (median + *std::max_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2)));
    }
    const double tolerance = options.slice_gap_tolerance * median;
    std::vector<std::size_t> uneven;
    for (std::size_t k = 0; k < gaps.size(); ++k) {
      if (std::abs(gaps[k] - median) > tolerance) uneven.push_back(k);
    }
    // Slices must also lie on one line along the normal (no gantry tilt, no shear).
    for (std::size_t k = 1; k < n; ++k) {
      const glm::dvec3 off = slices[k].position - slices[0].position - (slices[k].along - slices[0].along) * normal;
      if (glm::length(off) > std::max(1e-3, tolerance)) {
        throw InvalidInput(concat(series, ": slice ", position_text(slices[k]), " is offset ", glm::length(off),
                                  " mm sideways from the stack through ", position_text(slices[0]),
                                  "; tilted or sheared stacks (gantry tilt) are not supported"));
      }
    }
    if (!uneven.empty()) {
      std::string list;
      for (std::size_t i = 0; i < std::min<std::size_t>(uneven.size(), 4); ++i) {
        const std::size_t k = uneven[i];
        list += concat(i ? "; " : "", "gap ", gaps[k], " mm between ", position_text(slices[k]), " and ",
                       position_text(slices[k + 1]));
      }
      if (uneven.size() > 4) list += concat("; and ", uneven.size() - 4, " more");
      if (!options.resample_uneven_slices) {
        throw InvalidInput(concat(series, ": slices are not evenly spaced along the normal (median gap ", median,
                                  " mm, tolerance ", tolerance, " mm): ", list,
                                  ". A slice may be missing or moved; resampling onto a uniform grid "
                                  "(resample_uneven_slices) reads it anyway"));
      }
      resample = true;
      dz = median;
      io_detail::warn(options, concat(series, ": uneven slice gaps (", list, "); resampled linearly along the normal onto a uniform ",
                          median, " mm grid"));
    } else {
      dz = (slices.back().along - slices.front().along) / static_cast<double>(n - 1);
    }
  }

  // 4. Memory, then the pixels.
  const std::size_t per_slice = static_cast<std::size_t>(rows) * static_cast<std::size_t>(columns);
  std::size_t out_slices = n;
  if (resample) {
    out_slices = static_cast<std::size_t>(std::floor((slices.back().along - slices.front().along) / dz + 0.5)) + 1;
  }
  const glm::ivec3 dims(columns, rows, static_cast<int>(std::min<std::size_t>(out_slices, 1u << 20)));
  std::uint64_t bytes = static_cast<std::uint64_t>(per_slice) * n * sizeof(float);
  if (resample) bytes += static_cast<std::uint64_t>(per_slice) * out_slices * sizeof(float);
  io_detail::check_memory(dir, dims, bytes, io_detail::read_limit(options));

  std::vector<float> samples(per_slice * n);
  for (std::size_t k = 0; k < n; ++k) read_slice(*slices[k].file, rows, columns, samples.data() + k * per_slice);
  if (resample) {
    std::vector<float> out(per_slice * out_slices);
    std::size_t k = 0;
    for (std::size_t j = 0; j < out_slices; ++j) {
      const double t = slices.front().along + static_cast<double>(j) * dz;
      while (k + 2 < n && slices[k + 1].along < t) ++k;
      const double w = std::clamp((t - slices[k].along) / (slices[k + 1].along - slices[k].along), 0.0, 1.0);
      const float* a = samples.data() + k * per_slice;
      const float* b = samples.data() + (k + 1) * per_slice;
      float* o = out.data() + j * per_slice;
      for (std::size_t i = 0; i < per_slice; ++i) {
        o[i] = static_cast<float>(static_cast<double>(a[i]) + w * (static_cast<double>(b[i]) - static_cast<double>(a[i])));
      }
    }
    samples = std::move(out);
  }
  io_detail::check_finite(samples, dir, options);

  VolumeGeometry g;
  g.dims = glm::ivec3(columns, rows, static_cast<int>(out_slices));
  g.spacing = glm::dvec3(pixel_spacing[1], pixel_spacing[0], dz);  // PixelSpacing is row spacing \ column spacing
  g.origin = slices.front().position;
  g.direction = glm::dmat3(row, col, normal);
  g.validate(series);
  component_type = concat(is_signed ? "int" : "uint", bits);
  return Volume(g, std::move(samples));
}

}  // namespace

std::vector<DicomSeriesInfo> list_dicom_series(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw IoError(concat(dir.string(), ": not a folder"));
  return describe(group_series(scan_folder(dir)));
}

namespace io_detail {

Volume read_dicom_volume(const fs::path& path, const VolumeReadOptions& options, VolumeInfo* info) {
  // GDCM's own warnings (for example on every ACR-NEMA file) go to stderr unasked;
  // colonray reports what matters itself.
  gdcm::Trace::WarningOff();
  std::error_code ec;
  const bool is_dir = fs::is_directory(path, ec);
  fs::path dir = is_dir ? path : path.parent_path();
  if (dir.empty()) dir = ".";
  std::string wanted = options.series_uid;
  if (!is_dir) {
    // A single .dcm names its series.
    const FileFacts f = scan_file(path);
    if (!f.dicom) {
      throw IoError(concat(path.string(), ": not a DICOM file (no \"DICM\" marker and no ACR-NEMA image elements)"));
    }
    if (!f.error.empty()) throw IoError(concat(path.string(), ": ", f.error));
    // Well-formed but not an image (a report, a plan, a DICOMDIR): bad input, not a failure to read.
    if (!f.has_pixel_data) throw InvalidInput(concat(path.string(), ": ", skip_reason(f), "; expected a DICOM image"));
    const std::string uid = f.text(kSeriesUid);
    if (!wanted.empty() && wanted != uid) {
      throw InvalidInput(concat(path.string(), ": belongs to series ", uid, ", not to the requested series ", wanted));
    }
    wanted = uid;
  }
  const FolderScan scan = scan_folder(dir);
  if (scan.images.empty()) no_images(scan);
  warn_skipped(scan, options);
  const auto groups = group_series(scan);
  const std::vector<DicomSeriesInfo> series = describe(groups);
  if (info) info->series = series;
  if (wanted.empty() && groups.size() > 1) {
    if (info) {
      info->has_volume = false;
      return Volume();
    }
    throw InvalidInput(concat(dir.string(), ": holds ", groups.size(), " DICOM series; choose one by its UID (series_uid):",
                              list_for_message(series)));
  }
  const auto it = wanted.empty() ? groups.begin() : groups.find(wanted);
  if (it == groups.end()) {
    throw InvalidInput(concat(dir.string(), ": has no series ", wanted, "; it holds:", list_for_message(series)));
  }
  std::string component_type;
  Volume volume;
  try {
    volume = read_series(scan, it->first, it->second, options, component_type);
  } catch (const InvalidInput& e) {
    // A gap may be a slice that was skipped as damaged: say so beside the gap.
    if (scan.skipped.empty()) throw;
    throw InvalidInput(concat(e.what(), skipped_note(scan)));
  }
  if (info) {
    info->series_uid = it->first;
    info->component_type = component_type;
  }
  return volume;
}

}  // namespace io_detail

}  // namespace colonray
