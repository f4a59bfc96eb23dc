// Fuzz targets for the volume readers: the whole read path of read_volume (colonray's
// header checks, then ITK or GDCM), as `colonray info` and `render` run it.
#include <string>

#include "src/core/errors.h"
#include "src/io/dicom_series.h"
#include "src/io/volume_io.h"
#include "tests/fuzz/fuzz_input.h"

namespace colonray::fuzz {

namespace {

// Bounded memory: a header may claim any size, and a fuzzer must not be able to make
// the reader allocate more than this (libFuzzer's own limit is 2 GiB).
constexpr std::uint64_t kMaxBytes = 256u << 20;

VolumeReadOptions fuzz_options() {
  VolumeReadOptions options;
  options.max_bytes = kMaxBytes;
  options.warn = {};
  return options;
}

int read_file(InputFile& file, const std::uint8_t* data, std::size_t size) {
  try {
    read_volume(file.write(data, size), fuzz_options());
  } catch (const Error&) {
    // IoError and InvalidInput are the expected answers to damaged input.
  }
  return 0;
}

}  // namespace

// The file name's extension picks the format.
int nifti(const std::uint8_t* data, std::size_t size) {
  static InputFile file("image.nii");
  return read_file(file, data, size);
}
int nrrd(const std::uint8_t* data, std::size_t size) {
  static InputFile file("image.nrrd");
  return read_file(file, data, size);
}
int metaimage(const std::uint8_t* data, std::size_t size) {
  static InputFile file("image.mha");
  return read_file(file, data, size);
}

int raw(const std::uint8_t* data, std::size_t size) {
  // The sidecar is the input; its samples file is fixed: volume.raw, 960 bytes of a byte
  // pattern (the size the seeds of fuzz_seeds.cpp describe).
  static InputFile sidecar("volume.json");
  static const bool samples_written = [] {
    std::string bytes(960, '\0');
    for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>(i * 7);
    InputFile::write_beside(sidecar, "volume.raw", bytes);
    return true;
  }();
  (void)samples_written;
  return read_file(sidecar, data, size);
}

int dicom(const std::uint8_t* data, std::size_t size) {
  static InputFile file("slice.dcm");
  file.write(data, size);
  try {
    read_volume(file.path(), fuzz_options());  // the file's series, from its folder
  } catch (const Error&) {
  }
  try {
    list_dicom_series(file.folder());
  } catch (const Error&) {
  }
  return 0;
}

}  // namespace colonray::fuzz
