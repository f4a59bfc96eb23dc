// Shared machinery of the volume readers and writers (volume_io.cpp, volume_io_itk.cpp,
// volume_headers.cpp, dicom_series.cpp). Not part of the public API; no ITK or GDCM
// type appears here, so only volume_io_itk.cpp compiles ITK headers and only
// dicom_series.cpp GDCM headers.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "src/io/volume_io.h"

namespace colonray::io_detail {

// --- limits and sample conversion (volume_io.cpp) ---

// options.max_bytes, or memory_limit_bytes() when it is 0.
std::uint64_t read_limit(const VolumeReadOptions& options);

// Throws IoError naming `what` unless `bytes` (the peak memory of reading a volume of
// `dims`) is within `limit`.
void check_memory(const std::filesystem::path& what, const glm::ivec3& dims, std::uint64_t bytes,
                  std::uint64_t limit);

// Passes `message` to options.warn (nothing if it is empty).
void warn(const VolumeReadOptions& options, const std::string& message);

// Replaces non-finite samples by options.replace_non_finite, or throws InvalidInput
// naming `what`, the number of bad samples and the first one.
void check_finite(std::span<float> samples, const std::filesystem::path& what,
                  const VolumeReadOptions& options);

// out[n] = value[n] · slope + intercept for `count` samples of `type` in native byte order.
void decode_samples(const void* bytes, std::size_t count, SampleType type, double slope,
                    double intercept, float* out);

// The samples as `type`, native byte order: integers rounded to nearest and clamped.
// Throws InvalidInput naming `what` if an integer type meets a non-finite sample.
std::vector<unsigned char> encode_samples(std::span<const float> samples, SampleType type,
                                          const std::filesystem::path& what);

// A folder beside `target` (".<name>.partial-XXXXXX", created with mkdtemp) for writing
// files under their final names; removed with everything left in it on destruction.
// commit() renames the given files (names inside the folder, in this order) into
// target's parent folder. Throws IoError naming the target.
class StagingFolder {
 public:
  explicit StagingFolder(const std::filesystem::path& target);
  ~StagingFolder();
  StagingFolder(const StagingFolder&) = delete;
  StagingFolder& operator=(const StagingFolder&) = delete;

  const std::filesystem::path& path() const { return path_; }
  // Moves path()/name into `destination_folder` for each name, in order.
  void commit(const std::vector<std::string>& names, const std::filesystem::path& destination_folder);

 private:
  std::filesystem::path target_;
  std::filesystem::path path_;
};

// --- header checks before allocating (volume_headers.cpp, zlib, no ITK) ---

// Where the samples of a file are and how they are stored, from its header.
struct DataLayout {
  enum class Encoding { kRaw, kCompressed, kText };
  std::filesystem::path file;   // the file holding the samples
  Encoding encoding = Encoding::kRaw;
  std::uint64_t file_offset = 0;    // bytes of the file before the samples (raw) or the stream
  std::uint64_t stream_skip = 0;    // compressed: decompressed bytes before the samples
  bool at_end = false;              // raw: the samples are the last bytes of the file
};

// From the NIfTI-1/NIfTI-2 header of `path` (.nii or .nii.gz; the gzip stream is
// decompressed only as far as the header): the data layout, the on-disk component
// type name, and the spacing pixdim[1..3] (checked here because niftilib silently
// replaces a zero or NaN pixdim by 1). Throws IoError for an unreadable header,
// InvalidInput for a zero, negative or non-finite pixdim of a used axis.
struct NiftiHeaderFacts {
  DataLayout layout;
  std::string component_type;
  int datatype = 0;            // NIfTI datatype code
  int dimensions = 0;          // dim[0]
  std::uint64_t voxels = 0;    // product of dim[1..dim[0]]
  std::size_t bytes_per_voxel = 0;  // bitpix / 8
  bool swapped = false;             // header and samples in the other byte order
  double scl_slope = 1.0;           // as niftilib applies them (no scaling: 1 and 0)
  double scl_inter = 0.0;
  int version = 1;                  // 1 or 2
  // NIfTI-2 only: the equivalent NIfTI-1 header (vox_offset 352, no data) that ITK,
  // which reads only NIfTI-1, takes the geometry from.
  std::array<unsigned char, 352> nifti1_header{};
};
NiftiHeaderFacts inspect_nifti_header(const std::filesystem::path& path);

// Reads the scalar samples of a NIfTI file (facts from inspect_nifti_header) into `out`
// in file order (the voxel order ITK keeps), scaled by scl_slope/scl_inter as niftilib
// does, through a fixed buffer (decompressing .nii.gz). ITK still supplies the
// geometry. Why not ITK's Read: in ITK 5.2 it silently turns NaN and infinite samples
// into 0 (measured), which must instead be an error or the user's replacement value;
// it also keeps a second full copy of the samples and ran 20x slower (140 ms against
// 7 ms for NRRD on 256 x 256 x 96 int16). Throws IoError if the samples end early,
// InvalidInput for a non-scalar datatype.
void read_nifti_samples(const std::filesystem::path& path, const NiftiHeaderFacts& facts,
                        std::span<float> out);

// From the text header of a NRRD file (.nrrd, .nhdr): the data layout. Sets
// `has_spacing` if the header gives spacings or space directions. Throws IoError for a
// malformed header, InvalidInput for multi-file data.
DataLayout inspect_nrrd_header(const std::filesystem::path& path, bool& has_spacing);

// From the text header of a MetaImage file (.mha, .mhd): the data layout. Throws
// IoError for a malformed header, InvalidInput for multi-file data (LIST or patterns).
DataLayout inspect_metaimage_header(const std::filesystem::path& path);

// Throws IoError naming `header` and layout.file unless layout.file holds at least
// `data_bytes` bytes of samples (decompressing a compressed stream through a fixed
// buffer until enough bytes came out or the stream ended). `description` says what the
// header claims, e.g. "20 x 16 x 12 int16 voxels".
void check_data_size(const DataLayout& layout, std::uint64_t data_bytes, std::uint64_t values,
                     const std::filesystem::path& header, const std::string& description);

struct InflateResult {
  std::uint64_t bytes = 0;  // decompressed bytes seen (at most `enough` + one buffer)
  bool ended = false;       // the stream ended cleanly (all members)
  std::string error;        // zlib's complaint if it did not
};
// Decompresses the gzip or zlib stream (concatenated gzip members too) of `file` from
// byte `offset` through fixed buffers until `enough` bytes came out or the stream
// ended, handing each piece of output to `sink`.
InflateResult inflate_stream(const std::filesystem::path& file, std::uint64_t offset, std::uint64_t enough,
                             const std::function<void(const unsigned char*, std::size_t)>& sink);
// The same, copying the first head.size() decompressed bytes into `head`.
InflateResult inflate_prefix(const std::filesystem::path& file, std::uint64_t offset,
                             std::uint64_t enough, std::span<unsigned char> head);

// --- format readers and writers ---

// NIfTI, NRRD, MetaImage through ITK's ImageIO classes (volume_io_itk.cpp).
Volume read_itk_volume(const std::filesystem::path& path, VolumeFormat format,
                       const VolumeReadOptions& options, VolumeInfo* info);
void write_itk_volume(const Volume& volume, const std::filesystem::path& path, VolumeFormat format,
                      const VolumeWriteOptions& options);

// A DICOM series from a folder, or the series of one `.dcm` file (dicom_series.cpp).
// With `info` set and several series without options.series_uid, fills info->series,
// sets has_volume = false and returns an empty Volume instead of throwing.
Volume read_dicom_volume(const std::filesystem::path& path, const VolumeReadOptions& options,
                         VolumeInfo* info);

}  // namespace colonray::io_detail
