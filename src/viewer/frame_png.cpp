// PNG and JPEG frames in memory through OpenImageIO's IOProxy (the same 8-bit values
// write_color_image writes to a file).
#include <cmath>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include "render/film.h"
#include "src/core/errors.h"
#include "src/viewer/view_session.h"

namespace colonray::viewer {

namespace {

std::string encode(const char* format, const std::vector<glm::vec3>& linear_rgb, int width, int height) {
  if (width <= 0 || height <= 0 || linear_rgb.size() != static_cast<std::size_t>(width) * static_cast<std::size_t>(height)) {
    throw InternalError(concat("encode_png: ", width, " x ", height, " does not match ", linear_rgb.size(), " pixels"));
  }
  std::vector<std::uint8_t> bytes(linear_rgb.size() * 3);
  for (std::size_t i = 0; i < linear_rgb.size(); ++i) {
    for (int c = 0; c < 3; ++c) {
      bytes[i * 3 + static_cast<std::size_t>(c)] =
          static_cast<std::uint8_t>(std::lround(linear_to_srgb(linear_rgb[i][c]) * 255.0f));
    }
  }
  std::vector<unsigned char> buffer;
  OIIO::Filesystem::IOVecOutput proxy(buffer);
  std::unique_ptr<OIIO::ImageOutput> out = OIIO::ImageOutput::create(format);
  if (!out) throw InternalError(concat("OpenImageIO has no ", format, " writer"));
  OIIO::ImageSpec spec(width, height, 3, OIIO::TypeDesc::UINT8);
  spec.attribute("png:compressionLevel", 1);  // frames are sent once: speed over size
  spec.attribute("png:filter", 0x08);         // PNG_FILTER_NONE
  spec.attribute("CompressionQuality", 90);   // JPEG previews
  if (!out->set_ioproxy(&proxy) || !out->open(concat("frame.", format), spec) ||
      !out->write_image(OIIO::TypeDesc::UINT8, bytes.data()) || !out->close()) {
    throw InternalError(concat("encoding a ", format, " frame failed: ", out->geterror()));
  }
  return std::string(buffer.begin(), buffer.end());
}

}  // namespace

std::string encode_png(const std::vector<glm::vec3>& linear_rgb, int width, int height) {
  return encode("png", linear_rgb, width, height);
}

std::string encode_jpeg(const std::vector<glm::vec3>& linear_rgb, int width, int height) {
  return encode("jpg", linear_rgb, width, height);
}

}  // namespace colonray::viewer
