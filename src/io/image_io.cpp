#include "src/io/image_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <optional>
#include <string_view>
#include <utility>

#include <zlib.h>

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

// Writes `request` to `path` through the OpenImageIO module, atomically; an error names
// the path.
void write_with_module(const fs::path& path, oiio::WriteRequest& request) {
  const oiio::Api& module = oiio::api();
  AtomicOutput atomic(path);
  request.path = atomic.temp_path();
  oiio::Outcome outcome = module.write(request);
  if (outcome.kind != oiio::Outcome::Kind::kOk) outcome.message = concat(path.string(), ": ", outcome.message);
  oiio::rethrow(outcome);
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
  write_with_module(path, request);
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
  write_with_module(path, request);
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

// The chunks of a PNG file, checked before libpng reads them. libpng (as Debian builds
// it, without a chunk size limit) allocates a chunk's claimed length before reading it
// (a tEXt chunk claiming 2 GB in a 333-byte file) and inflates compressed text and ICC
// profiles to whatever size they expand to. Every chunk must fit in the file, and
// compressed ancillary chunks must inflate to at most kMaxPngInflatedBytes (libpng's own
// default limit for them when it is built with one).
constexpr std::uint64_t kMaxPngInflatedBytes = 8000000;

void check_png_chunks(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(concat(path.string(), ": cannot open for reading"));
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto fail = [&](const std::string& what) { throw IoError(concat(path.string(), ": PNG ", what)); };
  if (bytes.size() < 8 || bytes.compare(0, 8, "\x89PNG\r\n\x1a\n", 8) != 0) {
    throw IoError(concat(path.string(), ": not a PNG file (no signature)"));
  }
  auto be32 = [&](std::size_t at) {
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v = (v << 8) | static_cast<unsigned char>(bytes[at + static_cast<std::size_t>(i)]);
    return v;
  };
  std::size_t at = 8;
  while (true) {
    if (bytes.size() - at < 12) fail(concat("chunk at byte ", at, ": the file ends before its header and CRC"));
    const std::uint64_t length = be32(at);
    const std::string type = bytes.substr(at + 4, 4);
    if (length > bytes.size() - at - 12) {
      fail(concat("chunk ", type, " at byte ", at, " claims ", length, " bytes, more than the ", bytes.size() - at - 12,
                  " left in the file"));
    }
    const std::string_view data(bytes.data() + at + 8, static_cast<std::size_t>(length));
    // Where the zlib stream of a compressed chunk starts (after its keyword and flags).
    std::optional<std::size_t> stream;
    if (type == "zTXt" || type == "iCCP") {
      const std::size_t nul = data.find('\0');
      if (nul != std::string_view::npos) stream = nul + 2;
    } else if (type == "iTXt") {
      const std::size_t nul = data.find('\0');
      if (nul != std::string_view::npos && nul + 1 < data.size() && data[nul + 1] == 1) {
        const std::size_t language = data.find('\0', nul + 3);
        const std::size_t translated = language == std::string_view::npos ? language : data.find('\0', language + 1);
        if (translated != std::string_view::npos) stream = translated + 1;
      }
    }
    if (stream && *stream < data.size()) {
      z_stream z{};
      if (inflateInit(&z) != Z_OK) fail("cannot start zlib");
      z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data() + *stream));
      z.avail_in = static_cast<uInt>(data.size() - *stream);
      unsigned char sink[1 << 14];
      std::uint64_t inflated = 0;
      int ret = Z_OK;
      while (ret == Z_OK && inflated <= kMaxPngInflatedBytes) {
        z.next_out = sink;
        z.avail_out = sizeof sink;
        ret = inflate(&z, Z_NO_FLUSH);
        inflated += sizeof sink - z.avail_out;
        if (ret == Z_BUF_ERROR && z.avail_in == 0) break;  // truncated: libpng reports it
      }
      inflateEnd(&z);
      if (inflated > kMaxPngInflatedBytes) {
        fail(concat("chunk ", type, " at byte ", at, " inflates to more than ", kMaxPngInflatedBytes, " bytes"));
      }
    }
    at += 12 + static_cast<std::size_t>(length);
    if (type == "IEND") return;
  }
}

// a · b, or UINT64_MAX if that overflows (the limit check then refuses it).
std::uint64_t saturating_multiply(std::uint64_t a, std::uint64_t b) {
  if (a != 0 && b > UINT64_MAX / a) return UINT64_MAX;
  return a * b;
}

// The header of an OpenEXR file, checked before OpenEXR reads it. OpenEXR 3.1 allocates
// what a header claims before reading it: a string attribute of its declared size (up
// to 2 GiB in a file of a few hundred bytes), each string of a stringvector and a preview
// image by their own counts, and an offset table of one entry per scanline block of the
// data window. Every size is checked against the bytes the file holds, and the pixels
// against the read limit, so that only a header the file can back reaches OpenEXR.
// The size of an OpenEXR attribute value of a fixed-size type, bytes; empty for the
// types whose size the attribute gives (string, stringvector, preview, opaque) or that
// end themselves (chlist).
std::optional<std::uint64_t> exr_fixed_size(std::string_view type) {
  static constexpr std::pair<std::string_view, std::uint64_t> kSizes[] = {
      {"box2i", 16}, {"box2f", 16},  {"compression", 1}, {"lineOrder", 1}, {"envmap", 1},
      {"deepImageState", 1}, {"float", 4}, {"double", 8}, {"int", 4}, {"v2i", 8},
      {"v2f", 8},    {"v2d", 16},    {"v3i", 12},        {"v3f", 12},      {"v3d", 24},
      {"m33f", 36},  {"m33d", 72},   {"m44f", 64},       {"m44d", 128},    {"chromaticities", 32},
      {"keycode", 28}, {"timecode", 8}, {"rational", 8},  {"tiledesc", 9}};
  for (const auto& [name, bytes] : kSizes) {
    if (name == type) return bytes;
  }
  return std::nullopt;
}

class ExrHeaderCheck {
 public:
  ExrHeaderCheck(const fs::path& path, std::uint64_t limit) : path_(path), limit_(limit) {}

  void run() {
    in_.open(path_, std::ios::binary);
    if (!in_) throw IoError(concat(path_.string(), ": cannot open for reading"));
    std::error_code ec;
    size_ = fs::file_size(path_, ec);
    if (ec) throw IoError(concat(path_.string(), ": cannot read its size: ", ec.message()));
    const std::uint32_t magic = u32();
    if (magic != 20000630u) throw IoError(concat(path_.string(), ": not an OpenEXR file (no magic number)"));
    const std::uint32_t version = u32();
    if ((version & 0xFFu) != 2u) fail(concat("version ", version & 0xFFu, "; expected 2"));
    if (version & 0x1800u) fail("a multi-part or deep file; expected one flat image");
    const bool tiled = (version & 0x200u) != 0;
    const std::size_t max_name = (version & 0x400u) ? 255 : 31;

    bool have_window = false, have_channels = false;
    std::int64_t width = 0, height = 0;
    std::uint64_t channels = 0;
    int compression = -1;
    std::uint32_t tile_x = 0, tile_y = 0;
    while (true) {
      const std::string name = text(max_name, "attribute name");
      if (name.empty()) break;
      const std::string type = text(max_name, "attribute type");
      const std::int32_t size = static_cast<std::int32_t>(u32());
      const std::uint64_t at = position();
      if (size < 0 || static_cast<std::uint64_t>(size) > size_ - at) {
        fail(concat("attribute ", name, " claims ", size, " bytes, more than the ", size_ - at, " left in the file"));
      }
      const auto bytes = static_cast<std::uint64_t>(size);
      // OpenEXR reads a value of these types by its own size, not the declared one: a
      // mismatch would leave it reading the rest of the header from another offset.
      if (const std::optional<std::uint64_t> expected = exr_fixed_size(type); expected && *expected != bytes) {
        fail(concat("attribute ", name, " of type ", type, " is ", size, " bytes; expected ", *expected));
      }
      if (name == "dataWindow" && type == "box2i" && bytes == 16) {
        const auto x0 = static_cast<std::int32_t>(u32()), y0 = static_cast<std::int32_t>(u32());
        const auto x1 = static_cast<std::int32_t>(u32()), y1 = static_cast<std::int32_t>(u32());
        width = std::int64_t{x1} - x0 + 1;
        height = std::int64_t{y1} - y0 + 1;
        have_window = true;
      } else if (type == "chlist") {
        // Each channel: a name, then pixel type, linear flag and reserved bytes, x and y
        // sampling (16 bytes); an empty name ends the list.
        const std::uint64_t channels_before = channels;
        std::uint64_t used = 0;
        while (true) {
          const std::string channel = text(max_name, "channel name");
          used += channel.size() + 1;
          if (channel.empty()) break;
          skip(16, "channel");
          used += 16;
          ++channels;
          if (used > bytes) fail("the channel list is longer than its attribute");
        }
        if (used != bytes) fail("the channel list is shorter than its attribute");
        // OpenEXR reads every channel list up to its empty name, whatever the attribute's
        // size says, so each one is walked; only "channels" describes the pixels.
        if (name == "channels") {
          have_channels = true;
        } else {
          channels = channels_before;
        }
      } else if (name == "compression" && type == "compression" && bytes == 1) {
        compression = static_cast<unsigned char>(byte());
      } else if (name == "tiles" && type == "tiledesc" && bytes == 9) {
        tile_x = u32();
        tile_y = u32();
        byte();
      } else if (type == "preview") {
        const std::uint64_t w = bytes >= 8 ? u32() : 0, h = bytes >= 8 ? u32() : 0;
        if (bytes < 8 || w * h * 4 != bytes - 8) fail(concat("preview image ", w, " x ", h, " does not fill its ", size, " bytes"));
        skip(bytes - 8, "preview");
      } else if (type == "stringvector") {
        std::uint64_t used = 0;
        while (used < bytes) {
          if (bytes - used < 4) fail(concat("attribute ", name, ": a string length cut short"));
          const std::int32_t length = static_cast<std::int32_t>(u32());
          used += 4;
          if (length < 0 || static_cast<std::uint64_t>(length) > bytes - used) {
            fail(concat("attribute ", name, ": a string of ", length, " bytes in ", bytes - used, " left"));
          }
          skip(static_cast<std::uint64_t>(length), name);
          used += static_cast<std::uint64_t>(length);
        }
      } else {
        skip(bytes, name);
      }
      if (position() != at + bytes) fail(concat("attribute ", name, " of type ", type, " is not ", size, " bytes"));
    }
    if (!have_window || !have_channels || compression < 0) {
      fail("no dataWindow, channels or compression attribute");
    }
    if (width <= 0 || height <= 0 || channels == 0) {
      fail(concat("a data window of ", width, " x ", height, " pixels with ", channels, " channels"));
    }
    // Float pixels and up to 4 bytes a stored sample.
    const std::uint64_t samples = saturating_multiply(
        saturating_multiply(static_cast<std::uint64_t>(width), static_cast<std::uint64_t>(height)), channels);
    const std::uint64_t need = saturating_multiply(samples, 8);
    if (need > limit_) {
      throw IoError(concat(path_.string(), ": ", width, " x ", height, " pixels of ", channels, " channels need ",
                           need / (1 << 20), " MiB to read, more than the limit of ", limit_ / (1 << 20),
                           " MiB (raise it with ImageReadOptions::max_bytes)"));
    }
    // The offset table: one 8-byte entry per block of scanlines (or per tile of the first
    // level), each block holding at least its 8-byte header.
    std::uint64_t blocks = 0;
    if (tiled) {
      if (tile_x == 0 || tile_y == 0) fail("a tiled file without a valid tiles attribute");
      blocks = saturating_multiply((static_cast<std::uint64_t>(width) + tile_x - 1) / tile_x,
                                   (static_cast<std::uint64_t>(height) + tile_y - 1) / tile_y);
    } else {
      static constexpr int kLinesPerBlock[] = {1, 1, 1, 16, 32, 16, 32, 32, 32, 256};
      const int lines = compression < 10 ? kLinesPerBlock[compression] : 1;
      blocks = (static_cast<std::uint64_t>(height) + static_cast<std::uint64_t>(lines) - 1) /
               static_cast<std::uint64_t>(lines);
    }
    const std::uint64_t left = size_ - position();
    if (saturating_multiply(blocks, 16) > left) {
      fail(concat(width, " x ", height, " pixels need ", blocks, " blocks of at least 16 bytes, more than the ", left,
                  " bytes after the header"));
    }
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw IoError(concat(path_.string(), ": OpenEXR header: ", what));
  }
  std::uint64_t position() { return static_cast<std::uint64_t>(in_.tellg()); }
  char byte() {
    char c = 0;
    if (!in_.get(c)) fail("the file ends inside the header");
    return c;
  }
  std::uint32_t u32() {
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(static_cast<unsigned char>(byte())) << (8 * i);
    return v;
  }
  std::string text(std::size_t max, const char* what) {
    std::string s;
    for (char c = byte(); c != '\0'; c = byte()) {
      if (s.size() == max) fail(concat("a ", what, " longer than ", max, " characters"));
      s += c;
    }
    return s;
  }
  void skip(std::uint64_t n, const std::string& what) {
    if (n > size_ - position()) fail(concat(what, ": the file ends inside the header"));
    in_.seekg(static_cast<std::streamoff>(n), std::ios::cur);
  }

  fs::path path_;
  std::uint64_t limit_;
  std::ifstream in_;
  std::uint64_t size_ = 0;
};

}  // namespace

Image read_image(const fs::path& path, const ImageReadOptions& options) {
  const char* format = image_format_of(path);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw IoError(concat(path.string(), ": no such file"));
  oiio::ReadRequest request;
  request.path = path;
  request.format = format;
  request.max_bytes = options.max_bytes ? options.max_bytes : memory_limit_bytes();
  if (std::string_view(format) == "openexr") ExrHeaderCheck(path, request.max_bytes).run();
  if (std::string_view(format) == "png") check_png_chunks(path);
  Image image;
  oiio::rethrow(oiio::api().read(request, image));
  return image;
}

}  // namespace colonray
