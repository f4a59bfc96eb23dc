// Reading and writing volumes.
//
// Formats are chosen by the path: a raw sample file with a JSON sidecar (colonray's
// native interchange: `name.json` describing `name.raw`). Medical formats (DICOM
// series, NIfTI, NRRD, MetaImage) come through ITK in volume_io_itk.cpp.
// Whatever the format, the result is a float32 HU Volume with LPS world geometry.
//
// Bad input never allocates unbounded memory or leaves partial output: headers are
// checked against the file size and against memory before any voxel is read, and
// every error is an IoError or InvalidInput naming the file and what was expected.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "src/core/volume.h"

namespace colonray {

// Sample types on disk for the raw format.
enum class SampleType { kUInt8, kInt8, kUInt16, kInt16, kUInt32, kInt32, kFloat32, kFloat64 };
std::string_view to_string(SampleType type);
// Parses "uint8", "int16", "float32", ... (InvalidInput naming the value otherwise).
SampleType parse_sample_type(std::string_view name);
std::size_t sample_size(SampleType type);

struct VolumeReadOptions {
  // Refuse volumes whose float32 samples would need more than this many bytes
  // (0: a limit derived from the machine's physical memory, see memory_limit_bytes()).
  std::uint64_t max_bytes = 0;
  // Non-finite voxels are an error unless a replacement value is given.
  std::optional<float> replace_non_finite;
};

// Reads a volume. `path` is a raw sidecar (`.json`, or the `.raw` next to one).
// Throws IoError (missing, unreadable, truncated or malformed file) or InvalidInput
// (unsupported extension, bad geometry, non-finite voxels without replacement).
Volume read_volume(const std::filesystem::path& path, const VolumeReadOptions& options = {});

struct VolumeWriteOptions {
  SampleType type = SampleType::kFloat32;  // raw format: samples are rounded and clamped
};

// Writes `volume` to `path` (`.json` or `.raw`: writes both `stem.raw` and `stem.json`).
// Files appear complete or not at all. Throws IoError or InvalidInput.
void write_volume(const Volume& volume, const std::filesystem::path& path,
                  const VolumeWriteOptions& options = {});

// Default limit for read_volume: half the physical memory of this machine.
std::uint64_t memory_limit_bytes();

}  // namespace colonray
