#include "src/io/image_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <fstream>

#include "src/core/atomic_file.h"
#include "src/core/colormap.h"
#include "src/core/errors.h"
#include "src/core/memory_limit.h"
#include "src/io/oiio_module.h"
#include "src/io/png_encoder.h"

namespace colonray {

namespace fs = std::filesystem;

namespace {

bool is_png(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png";
}

void write_file(const fs::path& path, const std::string& bytes) {
  AtomicOutput atomic(path);
  {
    std::ofstream out(atomic.temp_path(), std::ios::binary);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) throw IoError(concat(path.string(), ": writing failed"));
  }
  atomic.commit();
}

// 8-bit images: PNG with zlib here (no OpenImageIO in the process), other formats
// through the OpenImageIO module.
void write_bytes(const fs::path& path, int width, int height, int channels, const std::vector<std::uint8_t>& bytes,
                 bool srgb) {
  if (is_png(path)) {
    PngOptions options;
    options.srgb = srgb;
    options.software = "colonray";
    write_file(path, encode_png(bytes, width, height, channels, options));
    return;
  }
  oiio::WriteRequest request;
  request.width = width;
  request.height = height;
  request.channels = channels;
  request.pixels = bytes.data();
  if (srgb) request.string_attributes.emplace_back("oiio:ColorSpace", "sRGB");
  request.string_attributes.emplace_back("Software", "colonray");
  const oiio::Api& module = oiio::api();
  AtomicOutput atomic(path);
  request.path = atomic.temp_path();
  oiio::Outcome outcome = module.write(request);
  if (outcome.kind != oiio::Outcome::Kind::kOk) outcome.message = concat(path.string(), ": ", outcome.message);
  oiio::rethrow(outcome);
  atomic.commit();
}

}  // namespace

void write_color_image(const fs::path& path, int width, int height, const std::vector<glm::vec3>& linear_rgb) {
  write_color_image(path, RgbImageView{width, height, linear_rgb});
}

void write_color_image(const fs::path& path, const RgbImageView& image) {
  const std::span<const glm::vec3> linear_rgb = image.linear_rgb;
  const int width = image.width, height = image.height;
  if (width <= 0 || height <= 0 ||
      linear_rgb.size() != static_cast<std::size_t>(width) * static_cast<std::size_t>(height)) {
    throw InvalidInput(concat(path.string(), ": image size ", width, " x ", height, " does not match ",
                              linear_rgb.size(), " pixels"));
  }
  std::vector<std::uint8_t> bytes(linear_rgb.size() * 3);
  for (std::size_t i = 0; i < linear_rgb.size(); ++i) {
    for (int c = 0; c < 3; ++c) {
      const float s = linear_to_srgb(linear_rgb[i][c]);
      bytes[i * 3 + static_cast<std::size_t>(c)] = static_cast<std::uint8_t>(std::lround(s * 255.0f));
    }
  }
  write_bytes(path, width, height, 3, bytes, /*srgb=*/true);
}

void write_gray_image(const fs::path& path, int width, int height, const std::vector<float>& values) {
  if (width <= 0 || height <= 0 || values.size() != static_cast<std::size_t>(width) * static_cast<std::size_t>(height)) {
    throw InvalidInput(concat(path.string(), ": image size ", width, " x ", height, " does not match ",
                              values.size(), " pixels"));
  }
  std::vector<std::uint8_t> bytes(values.size());
  for (std::size_t i = 0; i < values.size(); ++i) {
    const float v = std::isfinite(values[i]) ? std::clamp(values[i], 0.0f, 1.0f) : 0.0f;
    bytes[i] = static_cast<std::uint8_t>(std::lround(v * 255.0f));
  }
  write_bytes(path, width, height, 1, bytes, /*srgb=*/false);
}

void write_aov_exr(const fs::path& path, const ChannelsView& aovs) {
  const std::vector<ChannelView>& channels = aovs.channels;
  if (channels.empty()) throw InvalidInput(concat(path.string(), ": the render has no AOV channels to write"));
  const std::size_t pixels = static_cast<std::size_t>(std::max(aovs.width, 0)) * static_cast<std::size_t>(std::max(aovs.height, 0));
  for (const ChannelView& c : channels) {
    if (pixels == 0 || c.values.size() != pixels) {
      throw InvalidInput(concat(path.string(), ": channel ", c.name, " holds ", c.values.size(), " values, not ",
                                aovs.width, " x ", aovs.height));
    }
  }
  const std::size_t nc = channels.size();
  std::vector<float> interleaved(pixels * nc);
  for (std::size_t p = 0; p < pixels; ++p) {
    for (std::size_t c = 0; c < nc; ++c) interleaved[p * nc + c] = channels[c].values[p];
  }
  oiio::WriteRequest request;
  request.width = aovs.width;
  request.height = aovs.height;
  request.channels = static_cast<int>(nc);
  request.float_pixels = true;
  request.pixels = interleaved.data();
  for (const ChannelView& c : channels) request.channel_names.emplace_back(c.name);
  request.string_attributes.emplace_back("compression", "zip");
  request.string_attributes.emplace_back("Software", "colonray");
  const oiio::Api& module = oiio::api();
  AtomicOutput atomic(path);
  request.path = atomic.temp_path();
  oiio::Outcome outcome = module.write(request);
  if (outcome.kind != oiio::Outcome::Kind::kOk) outcome.message = concat(path.string(), ": ", outcome.message);
  oiio::rethrow(outcome);
  atomic.commit();
}

void preload_image_library() { static_cast<void>(oiio::api()); }

namespace {

// OpenImageIO's format names of the extensions read_image accepts.
const char* image_format_of(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".png") return "png";
  if (ext == ".exr") return "openexr";
  if (ext == ".jpg" || ext == ".jpeg") return "jpeg";
  if (ext == ".tif" || ext == ".tiff") return "tiff";
  throw InvalidInput(concat(path.string(), ": cannot read an image with extension \"", ext,
                            "\"; expected .png, .exr, .jpg, .jpeg, .tif or .tiff"));
}

}  // namespace

Image read_image(const fs::path& path, const ImageReadOptions& options) {
  const char* format = image_format_of(path);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw IoError(concat(path.string(), ": no such file"));
  oiio::ReadRequest request;
  request.path = path;
  request.format = format;
  request.max_bytes = options.max_bytes ? options.max_bytes : memory_limit_bytes();
  Image image;
  oiio::rethrow(oiio::api().read(request, image));
  return image;
}

}  // namespace colonray
