// 8-bit PNG encoding with zlib alone. The rendered image is written on every
// `colonray render`, and linking OpenImageIO for it costs a process about 0.4 s of
// dynamic loading (it pulls in some 250 shared libraries, LIBS.md); PNG needs only
// deflate and CRC-32, which zlib has.
#pragma once

#include <cstdint>
#include <span>
#include <string>

namespace colonray {

struct PngOptions {
  bool srgb = false;             // an sRGB chunk (the bytes are sRGB-encoded colour)
  int zlib_level = 1;            // 0 (store) .. 9
  // The "Sub" filter (each byte minus the same channel of the pixel to its left) with
  // zlib's run-length strategy: on a rendered 512² frame 6 ms and 175 KB, against 42 ms
  // and 150 KB for the Up filter at level 6. Off: no filter, zlib's default strategy.
  bool filter_rows = true;
  std::string software;          // a tEXt "Software" chunk when not empty
};

// `pixels` holds width × height × channels bytes, row 0 at the top; channels is 1 (grey)
// or 3 (RGB). Returns the file's bytes. Throws InvalidInput for a size that does not
// match or a channel count other than 1 or 3; InternalError if zlib fails.
std::string encode_png(std::span<const std::uint8_t> pixels, int width, int height, int channels,
                       const PngOptions& options = {});

}  // namespace colonray
