#include "src/io/png_encoder.h"

#include <array>
#include <cstring>
#include <vector>

#include <zlib.h>

#include "src/core/errors.h"

namespace colonray {

namespace {

void put_u32(std::string& out, std::uint32_t v) {
  const char bytes[4] = {static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8),
                         static_cast<char>(v)};
  out.append(bytes, 4);
}

// length, type, data, CRC-32 over type and data (PNG specification, section 5.3).
void put_chunk(std::string& out, const char type[4], std::string_view data) {
  put_u32(out, static_cast<std::uint32_t>(data.size()));
  const std::size_t type_at = out.size();
  out.append(type, 4);
  out.append(data);
  const uLong crc = crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(out.data() + type_at),
                          static_cast<uInt>(4 + data.size()));
  put_u32(out, static_cast<std::uint32_t>(crc));
}

}  // namespace

std::string encode_png(std::span<const std::uint8_t> pixels, int width, int height, int channels,
                       const PngOptions& options) {
  if (channels != 1 && channels != 3) {
    throw InvalidInput(concat("PNG: ", channels, " channels; expected 1 (grey) or 3 (RGB)"));
  }
  if (width <= 0 || height <= 0 ||
      pixels.size() != static_cast<std::size_t>(width) * static_cast<std::size_t>(height) *
                           static_cast<std::size_t>(channels)) {
    throw InvalidInput(concat("PNG: ", pixels.size(), " bytes do not make a ", width, " x ", height, " x ", channels,
                              " image"));
  }
  const std::size_t row_bytes = static_cast<std::size_t>(width) * static_cast<std::size_t>(channels);
  // 1. Filtered scanlines: a filter-type byte, then the row (Sub: minus the byte one
  // pixel to the left, modulo 256; the first pixel is kept).
  const std::size_t bpp = static_cast<std::size_t>(channels);
  std::vector<std::uint8_t> raw((row_bytes + 1) * static_cast<std::size_t>(height));
  for (std::size_t y = 0; y < static_cast<std::size_t>(height); ++y) {
    std::uint8_t* out = raw.data() + y * (row_bytes + 1);
    const std::uint8_t* row = pixels.data() + y * row_bytes;
    if (options.filter_rows) {
      out[0] = 1;
      std::memcpy(out + 1, row, bpp);
      for (std::size_t i = bpp; i < row_bytes; ++i) out[1 + i] = static_cast<std::uint8_t>(row[i] - row[i - bpp]);
    } else {
      out[0] = 0;
      std::memcpy(out + 1, row, row_bytes);
    }
  }
  // 2. One zlib stream over all scanlines.
  z_stream z{};
  int status = deflateInit2(&z, options.zlib_level, Z_DEFLATED, 15, 8,
                            options.filter_rows ? Z_RLE : Z_DEFAULT_STRATEGY);
  if (status != Z_OK) throw InternalError(concat("PNG: zlib deflateInit2 failed with status ", status));
  std::string compressed(deflateBound(&z, static_cast<uLong>(raw.size())), '\0');
  z.next_in = raw.data();
  z.avail_in = static_cast<uInt>(raw.size());
  z.next_out = reinterpret_cast<Bytef*>(compressed.data());
  z.avail_out = static_cast<uInt>(compressed.size());
  status = deflate(&z, Z_FINISH);
  const uLong produced = z.total_out;
  deflateEnd(&z);
  if (status != Z_STREAM_END) throw InternalError(concat("PNG: zlib deflate failed with status ", status));
  compressed.resize(produced);

  // 3. Signature, IHDR, optional sRGB and tEXt, IDAT, IEND.
  std::string png("\x89PNG\r\n\x1a\n", 8);
  std::string header;
  put_u32(header, static_cast<std::uint32_t>(width));
  put_u32(header, static_cast<std::uint32_t>(height));
  const char rest[5] = {8, static_cast<char>(channels == 3 ? 2 : 0), 0, 0, 0};  // depth, colour type, deflate, filter, no interlace
  header.append(rest, 5);
  put_chunk(png, "IHDR", header);
  if (options.srgb) put_chunk(png, "sRGB", std::string_view("\0", 1));  // perceptual intent
  if (!options.software.empty()) put_chunk(png, "tEXt", std::string("Software") + '\0' + options.software);
  put_chunk(png, "IDAT", compressed);
  put_chunk(png, "IEND", {});
  return png;
}

}  // namespace colonray
