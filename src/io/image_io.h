// Image files through OpenImageIO: the rendered image as 8-bit sRGB PNG and the AOVs
// as a multi-channel float EXR. Files appear complete or not at all. The writers take
// core image views (src/core/image_view.h; a render's Film gives them with color_view()
// and channels_view()), so file IO does not depend on the renderer.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "src/core/image_view.h"

namespace colonray {

// Linear RGB in [0, 1] (clamped) → sRGB-encoded 8-bit; the format follows the
// extension (.png, .jpg, .tif, .exr...). Throws IoError naming the file.
void write_color_image(const std::filesystem::path& path, int width, int height,
                       const std::vector<glm::vec3>& linear_rgb);
void write_color_image(const std::filesystem::path& path, const RgbImageView& image);

// One scalar per pixel in [0, 1] (clamped; NaN 0) as an 8-bit greyscale image, value ·
// 255 without any transfer function (the AO factor image: 255 = open). Throws IoError.
void write_gray_image(const std::filesystem::path& path, int width, int height, const std::vector<float>& values);

// All channels as float32 channels of one EXR (zip compression), named as in the view
// ("depth", "normal.x", ...). Throws IoError, or InvalidInput if there are no channels
// or one does not hold width × height values.
void write_aov_exr(const std::filesystem::path& path, const ChannelsView& aovs);

// A decoded image: `channels` floats a pixel, row 0 at the top. 8-bit files are
// returned as-is in [0, 1] (still sRGB-encoded).
struct Image {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<std::string> channel_names;
  std::vector<float> pixels;
  float at(int x, int y, int c) const {
    return pixels[(static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                   static_cast<std::size_t>(x)) * static_cast<std::size_t>(channels) +
                  static_cast<std::size_t>(c)];
  }
};
struct ImageReadOptions {
  // Refuse an image whose reading would need more than this many bytes: the float
  // pixels returned plus the decoder's buffer of the file's own samples (width ×
  // height × channels × (4 + bytes per stored sample)), checked from the header before
  // any pixel buffer exists (0: memory_limit_bytes(), half the physical memory).
  std::uint64_t max_bytes = 0;
};

// Reads a .png, .exr, .jpg/.jpeg or .tif/.tiff file with the OpenImageIO reader of its
// extension only (a file that is not what its extension says is an error, never tried
// with every other format). Throws InvalidInput for another extension, IoError naming
// the file if it is missing, damaged, a 3-D or deep image, or over options.max_bytes.
Image read_image(const std::filesystem::path& path, const ImageReadOptions& options = {});

// Opens the OpenImageIO module now (src/io/oiio_module.h: every format but 8-bit PNG,
// reading, legends), so that a later write does not wait for it: a command that knows
// it will write an EXR calls this on another thread while it renders. Thread-safe;
// throws IoError if the module cannot be opened (the write would throw the same).
void preload_image_library();

}  // namespace colonray
