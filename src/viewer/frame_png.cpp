// PNG and JPEG frames in memory (the same 8-bit values write_color_image writes to a
// file): PNG with zlib, JPEG through the OpenImageIO module (src/io/oiio_module.h).
#include <cmath>

#include "render/film.h"
#include "src/core/errors.h"
#include "src/io/oiio_module.h"
#include "src/io/png_encoder.h"
#include "src/viewer/view_session.h"

namespace colonray::viewer {

namespace {

std::vector<std::uint8_t> srgb_bytes(const std::vector<glm::vec3>& linear_rgb, int width, int height) {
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
  return bytes;
}

}  // namespace

std::string encode_png(const std::vector<glm::vec3>& linear_rgb, int width, int height) {
  const std::vector<std::uint8_t> bytes = srgb_bytes(linear_rgb, width, height);
  return colonray::encode_png(bytes, width, height, 3);  // the fast defaults: frames are sent once
}

std::string encode_jpeg(const std::vector<glm::vec3>& linear_rgb, int width, int height) {
  const std::vector<std::uint8_t> bytes = srgb_bytes(linear_rgb, width, height);
  oiio::WriteRequest request;
  request.width = width;
  request.height = height;
  request.channels = 3;
  request.pixels = bytes.data();
  request.int_attributes.emplace_back("CompressionQuality", 90);
  std::string out;
  oiio::rethrow(oiio::api().encode("jpg", request, out));
  return out;
}

}  // namespace colonray::viewer
