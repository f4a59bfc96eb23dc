// libcolonray_oiio.so: every use of OpenImageIO, behind the table of oiio_module.h.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <vector>
#include <stdexcept>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include "src/core/errors.h"
#include "src/io/legend_image.h"
#include "src/io/oiio_module.h"

namespace colonray::oiio {

namespace {

// Runs `f`, turning colonray's exceptions into an Outcome: exceptions must not cross the
// dlopen boundary.
template <typename F>
Outcome guarded(F&& f) {
  try {
    f();
    return {};
  } catch (const IoError& e) {
    return {Outcome::Kind::kIoError, e.what()};
  } catch (const InvalidInput& e) {
    return {Outcome::Kind::kInvalidInput, e.what()};
  } catch (const std::logic_error& e) {  // InternalError: a bug
    return {Outcome::Kind::kInternalError, e.what()};
  } catch (const std::exception& e) {  // OpenImageIO or the system failed
    return {Outcome::Kind::kIoError, e.what()};
  }
}

OIIO::ImageSpec spec_of(const WriteRequest& request) {
  const OIIO::TypeDesc type = request.float_pixels ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8;
  OIIO::ImageSpec spec(request.width, request.height, request.channels, type);
  if (!request.channel_names.empty()) {
    spec.channelnames.clear();
    for (const std::string& name : request.channel_names) spec.channelnames.emplace_back(name);
  }
  for (const auto& [name, value] : request.string_attributes) spec.attribute(name, value);
  for (const auto& [name, value] : request.int_attributes) spec.attribute(name, value);
  return spec;
}

Outcome write(const WriteRequest& request) {
  return guarded([&] {
    const std::string path = request.path.string();
    auto out = OIIO::ImageOutput::create(path);
    if (!out) throw IoError(concat("cannot write this image format: ", OIIO::geterror()));
    const OIIO::TypeDesc type = request.float_pixels ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8;
    if (!out->open(path, spec_of(request)) || !out->write_image(type, request.pixels) || !out->close()) {
      const std::string message = out->geterror();
      throw IoError(concat("writing failed: ", message));
    }
  });
}

Outcome encode(const char* format, const WriteRequest& request, std::string& bytes) {
  return guarded([&] {
    std::vector<unsigned char> buffer;
    OIIO::Filesystem::IOVecOutput proxy(buffer);
    std::unique_ptr<OIIO::ImageOutput> out = OIIO::ImageOutput::create(format);
    if (!out) throw InternalError(concat("OpenImageIO has no ", format, " writer"));
    const OIIO::TypeDesc type = request.float_pixels ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8;
    if (!out->set_ioproxy(&proxy) || !out->open(concat("frame.", format), spec_of(request)) ||
        !out->write_image(type, request.pixels) || !out->close()) {
      throw InternalError(concat("encoding a ", format, " frame failed: ", out->geterror()));
    }
    bytes.assign(buffer.begin(), buffer.end());
  });
}

// a · b, or UINT64_MAX if that overflows (the limit check then refuses it).
std::uint64_t saturating_multiply(std::uint64_t a, std::uint64_t b) {
  if (a != 0 && b > UINT64_MAX / a) return UINT64_MAX;
  return a * b;
}

Outcome read(const ReadRequest& request, Image& image) {
  return guarded([&] {
    const std::filesystem::path& path = request.path;
    // Created by format name, not by file name: OpenImageIO would otherwise try every
    // format it knows on a file its extension's reader refuses.
    auto in = OIIO::ImageInput::create(request.format);
    if (!in) throw IoError(concat(path.string(), ": OpenImageIO has no ", request.format, " reader: ", OIIO::geterror()));
    // OpenImageIO keeps the pending error message of an ImageInput in a per-thread table
    // after the ImageInput is gone (a few dozen bytes for every damaged file): close and
    // clear it on every path.
    struct CloseAndClear {
      OIIO::ImageInput& in;
      ~CloseAndClear() {
        in.close();
        (void)in.geterror();
      }
    } close_and_clear{*in};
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
    const std::uint64_t samples = saturating_multiply(
        saturating_multiply(static_cast<std::uint64_t>(spec.width), static_cast<std::uint64_t>(spec.height)),
        static_cast<std::uint64_t>(spec.nchannels));
    // The float pixels and the file's own samples (channels may differ in type).
    const std::uint64_t float_bytes = saturating_multiply(samples, sizeof(float));
    const std::uint64_t stored_bytes = spec.image_bytes(true);
    const std::uint64_t bytes = float_bytes > UINT64_MAX - stored_bytes ? UINT64_MAX : float_bytes + stored_bytes;
    if (bytes > request.max_bytes) {
      throw IoError(concat(path.string(), ": ", spec.width, " x ", spec.height, " pixels of ", spec.nchannels,
                           " channels need ", bytes / (1 << 20), " MiB to read, more than the limit of ",
                           request.max_bytes / (1 << 20), " MiB (raise it with ImageReadOptions::max_bytes)"));
    }
    image = Image{};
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
  });
}

Outcome plot(const std::filesystem::path& path, const PlotSpec& spec) {
  return guarded([&] { write_plot(path, spec); });
}

Outcome legend(const std::filesystem::path& path, const LegendImage& image, const std::string& title) {
  return guarded([&] { write_legend_png(path, image, title); });
}

const Api kApi{kApiVersion, &write, &encode, &read, &plot, &legend};

}  // namespace

}  // namespace colonray::oiio

extern "C" __attribute__((visibility("default"))) const colonray::oiio::Api* colonray_oiio_api() {
  return &colonray::oiio::kApi;
}
