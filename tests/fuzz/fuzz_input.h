// Shared by the fuzz targets: the bytes under test as a file, because every colonray
// parser of untrusted bytes reads files (and ITK and GDCM only read files).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

namespace colonray::fuzz {

// A file named `name` in a private folder (in /dev/shm when it exists, so writing it
// costs no disk I/O), rewritten with each input. The folder holds nothing else, so a
// DICOM reader scanning it sees only this file. Removed at exit.
class InputFile {
 public:
  explicit InputFile(const std::string& name);
  ~InputFile();
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;

  // Replaces the file's contents by `data`; returns its path.
  const std::filesystem::path& write(const std::uint8_t* data, std::size_t size);
  const std::filesystem::path& path() const { return path_; }
  const std::filesystem::path& folder() const { return folder_; }
  // Writes a second, fixed file into the same folder (a data file the input refers to).
  static void write_beside(const InputFile& file, const std::string& name, const std::string& bytes);

 private:
  std::filesystem::path folder_;
  std::filesystem::path path_;
};

// The targets: each runs one parser on one input and returns 0 (libFuzzer's
// convention). Expected failures (colonray's IoError, InvalidInput, SceneError) are
// caught inside; anything else escapes and is a finding (an InternalError, a library's
// own exception type, std::bad_alloc, a crash or a sanitizer report).
int scene(const std::uint8_t* data, std::size_t size);       // scene TOML with its key checks
int nifti(const std::uint8_t* data, std::size_t size);       // .nii through the whole read path (ITK)
int nrrd(const std::uint8_t* data, std::size_t size);        // .nrrd, attached data (ITK)
int metaimage(const std::uint8_t* data, std::size_t size);   // .mha, local data (ITK)
int raw(const std::uint8_t* data, std::size_t size);         // raw-format JSON sidecar
int dicom(const std::uint8_t* data, std::size_t size);       // DICOM element walker, series checks, GDCM decoding
int candidates(const std::uint8_t* data, std::size_t size);  // candidates JSON
int truth(const std::uint8_t* data, std::size_t size);       // ground-truth JSON (evaluate)
int centerline(const std::uint8_t* data, std::size_t size);  // centerline JSON
int mesh(const std::uint8_t* data, std::size_t size);        // PLY through read_mesh (checks, then OpenMesh)
int png(const std::uint8_t* data, std::size_t size);         // PNG through read_image (OpenImageIO)
int exr(const std::uint8_t* data, std::size_t size);         // OpenEXR through read_image (OpenImageIO)

}  // namespace colonray::fuzz
