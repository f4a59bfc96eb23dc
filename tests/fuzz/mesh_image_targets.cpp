// Fuzz targets for the mesh and image readers: read_mesh (colonray's PLY checks, then
// OpenMesh's PLY reader) and read_image (OpenImageIO's PNG and OpenEXR readers, after
// colonray's header size check), on the file the input is.
#include <cstdint>

#include <OpenImageIO/imageio.h>

#include "meshing/mesh_export.h"
#include "src/core/errors.h"
#include "src/io/image_io.h"
#include "tests/fuzz/fuzz_input.h"

namespace colonray::fuzz {

namespace {

// Bounded memory, as for the volume targets: a header may claim any size.
constexpr std::uint64_t kMaxBytes = 256u << 20;
// Images: a damaged file of a few hundred bytes that claims a large image within the
// limit makes read_image allocate and zero its pixels before the decoder fails; 32 MiB
// (2.8 megapixels of RGB) keeps such inputs at milliseconds, and larger claims still
// exercise the refusal.
constexpr std::uint64_t kMaxImageBytes = 32u << 20;

// OpenImageIO's and OpenEXR's worker threads, once for the process: one input is a few
// hundred bytes, and handing it to a pool (whose threads a loaded machine schedules late)
// cost more than a hundred times the decoding. The decoders' code is the same on the
// calling thread.
const bool kSingleThreaded = [] {
  OIIO::attribute("threads", 1);
  OIIO::attribute("exr_threads", -1);
  // The OpenImageIO module (src/io/oiio_module.h) opened before the first input, so its
  // coverage counters are registered from the start.
  preload_image_library();
  return true;
}();

int read_image_file(InputFile& file, const std::uint8_t* data, std::size_t size) {
  (void)kSingleThreaded;
  try {
    read_image(file.write(data, size), ImageReadOptions{kMaxImageBytes});
  } catch (const Error&) {
    // IoError: damaged, 3-D, deep or over the limit.
  }
  return 0;
}

}  // namespace

int mesh(const std::uint8_t* data, std::size_t size) {
  static InputFile file("mesh.ply");
  try {
    read_mesh(file.write(data, size), MeshReadOptions{kMaxBytes});
  } catch (const Error&) {
    // IoError and InvalidInput name the file and the header line or record.
  }
  return 0;
}

int png(const std::uint8_t* data, std::size_t size) {
  static InputFile file("image.png");
  return read_image_file(file, data, size);
}

int exr(const std::uint8_t* data, std::size_t size) {
  static InputFile file("image.exr");
  return read_image_file(file, data, size);
}

}  // namespace colonray::fuzz
