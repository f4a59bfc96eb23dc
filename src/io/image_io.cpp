#include "src/io/image_io.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include <OpenImageIO/imageio.h>

#include "src/core/atomic_file.h"
#include "src/core/colormap.h"
#include "src/core/errors.h"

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

Image read_image(const fs::path& path) {
  auto in = OIIO::ImageInput::open(path.string());
  if (!in) throw IoError(concat(path.string(), ": cannot read image: ", OIIO::geterror()));
  const OIIO::ImageSpec& spec = in->spec();
  Image image;
  image.width = spec.width;
  image.height = spec.height;
  image.channels = spec.nchannels;
  image.channel_names.assign(spec.channelnames.begin(), spec.channelnames.end());
  image.pixels.resize(static_cast<std::size_t>(spec.width) * static_cast<std::size_t>(spec.height) *
                      static_cast<std::size_t>(spec.nchannels));
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, image.pixels.data())) {
    const std::string message = in->geterror();
    throw IoError(concat(path.string(), ": cannot decode image: ", message));
  }
  in->close();
  return image;
}

}  // namespace colonray
