#include "src/io/image_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <cstdint>

#include <OpenImageIO/imageio.h>

#include "src/core/atomic_file.h"
#include "src/core/colormap.h"
#include "src/core/errors.h"
#include "src/core/memory_limit.h"

namespace colonray {

namespace fs = std::filesystem;

namespace {

void write_pixels(const fs::path& path, const OIIO::ImageSpec& spec, OIIO::TypeDesc type, const void* pixels) {
  AtomicOutput atomic(path);
  const std::string temp = atomic.temp_path().string();
  auto out = OIIO::ImageOutput::create(temp);
  if (!out) {
    throw IoError(concat(path.string(), ": cannot write this image format: ", OIIO::geterror()));
  }
  if (!out->open(temp, spec) || !out->write_image(type, pixels) || !out->close()) {
    const std::string message = out->geterror();
    throw IoError(concat(path.string(), ": writing failed: ", message));
  }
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
  OIIO::ImageSpec spec(width, height, 3, OIIO::TypeDesc::UINT8);
  spec.attribute("oiio:ColorSpace", "sRGB");
  spec.attribute("Software", "colonray");
  write_pixels(path, spec, OIIO::TypeDesc::UINT8, bytes.data());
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
  OIIO::ImageSpec spec(width, height, 1, OIIO::TypeDesc::UINT8);
  spec.attribute("Software", "colonray");
  write_pixels(path, spec, OIIO::TypeDesc::UINT8, bytes.data());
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
  OIIO::ImageSpec spec(aovs.width, aovs.height, static_cast<int>(nc), OIIO::TypeDesc::FLOAT);
  spec.channelnames.clear();
  for (const ChannelView& c : channels) spec.channelnames.emplace_back(c.name);
  spec.attribute("compression", "zip");
  spec.attribute("Software", "colonray");
  std::vector<float> interleaved(pixels * nc);
  for (std::size_t p = 0; p < pixels; ++p) {
    for (std::size_t c = 0; c < nc; ++c) interleaved[p * nc + c] = channels[c].values[p];
  }
  write_pixels(path, spec, OIIO::TypeDesc::FLOAT, interleaved.data());
}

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

// a · b, or UINT64_MAX if that overflows (the limit check then refuses it).
std::uint64_t saturating_multiply(std::uint64_t a, std::uint64_t b) {
  if (a != 0 && b > UINT64_MAX / a) return UINT64_MAX;
  return a * b;
}

}  // namespace

Image read_image(const fs::path& path, const ImageReadOptions& options) {
  const char* format = image_format_of(path);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw IoError(concat(path.string(), ": no such file"));
  // Created by format name, not by file name: OpenImageIO would otherwise try every
  // format it knows on a file its extension's reader refuses.
  auto in = OIIO::ImageInput::create(format);
  if (!in) throw IoError(concat(path.string(), ": OpenImageIO has no ", format, " reader: ", OIIO::geterror()));
  OIIO::ImageSpec header;
  if (!in->open(path.string(), header)) {
    const std::string message = in->geterror();
    throw IoError(concat(path.string(), ": cannot read image: ", message));
  }
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0) {
    throw IoError(concat(path.string(), ": the header claims ", spec.width, " x ", spec.height, " pixels of ",
                         spec.nchannels, " channels"));
  }
  if (spec.depth != 1) {
    throw IoError(concat(path.string(), ": a 3-D image (depth ", spec.depth, "); expected a 2-D image"));
  }
  if (spec.deep) throw IoError(concat(path.string(), ": a deep image; expected flat pixels"));
  const std::uint64_t limit = options.max_bytes ? options.max_bytes : memory_limit_bytes();
  const std::uint64_t samples = saturating_multiply(
      saturating_multiply(static_cast<std::uint64_t>(spec.width), static_cast<std::uint64_t>(spec.height)),
      static_cast<std::uint64_t>(spec.nchannels));
  // The float pixels and the file's own samples (channels may differ in type).
  const std::uint64_t float_bytes = saturating_multiply(samples, sizeof(float));
  const std::uint64_t stored_bytes = spec.image_bytes(true);
  const std::uint64_t bytes = float_bytes > UINT64_MAX - stored_bytes ? UINT64_MAX : float_bytes + stored_bytes;
  if (bytes > limit) {
    throw IoError(concat(path.string(), ": ", spec.width, " x ", spec.height, " pixels of ", spec.nchannels,
                         " channels need ", bytes / (1 << 20), " MiB to read, more than the limit of ",
                         limit / (1 << 20), " MiB (raise it with ImageReadOptions::max_bytes)"));
  }
  Image image;
  image.width = spec.width;
  image.height = spec.height;
  image.channels = spec.nchannels;
  image.channel_names.assign(spec.channelnames.begin(), spec.channelnames.end());
  image.pixels.resize(static_cast<std::size_t>(samples));
  bool ok = true;
  if (spec.tile_width == 0) {
    // Scanlines: the file's own samples into a buffer of the image's size, converted here.
    // OpenImageIO's read_image converts through a buffer of about 64 MiB whatever the
    // image's size (a hundred thousand times an 8 x 6 PNG).
    std::vector<std::byte> file_samples(static_cast<std::size_t>(spec.image_bytes(true)));
    ok = in->read_native_scanlines(0, 0, spec.y, spec.y + spec.height, spec.z, file_samples.data());
    const auto pixel_bytes = static_cast<OIIO::stride_t>(spec.pixel_bytes(true));
    const auto row_bytes = static_cast<OIIO::stride_t>(spec.scanline_bytes(true));
    const auto float_pixel = static_cast<OIIO::stride_t>(sizeof(float) * static_cast<std::size_t>(spec.nchannels));
    std::size_t offset = 0;
    for (int c = 0; ok && c < spec.nchannels; ++c) {
      const OIIO::TypeDesc channel_format = spec.channelformats.empty() ? spec.format : spec.channelformat(c);
      ok = OIIO::convert_image(1, spec.width, spec.height, 1, file_samples.data() + offset, channel_format, pixel_bytes, row_bytes,
                               OIIO::AutoStride, image.pixels.data() + c, OIIO::TypeDesc::FLOAT, float_pixel,
                               float_pixel * spec.width, OIIO::AutoStride);
      offset += channel_format.size();
    }
  } else {
    ok = in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, image.pixels.data());
  }
  if (!ok) {
    const std::string message = in->geterror();
    throw IoError(concat(path.string(), ": cannot decode image: ", message));
  }
  in->close();
  return image;
}

}  // namespace colonray
