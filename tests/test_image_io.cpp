#include "src/io/image_io.h"

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include <zlib.h>

#include <gtest/gtest.h>
#include <zlib.h>

#include "render/film.h"
#include "src/core/errors.h"
#include "src/io/png_encoder.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

TEST(ImageIo, SrgbTransferFunction) {
  EXPECT_FLOAT_EQ(linear_to_srgb(0.0f), 0.0f);
  EXPECT_FLOAT_EQ(linear_to_srgb(1.0f), 1.0f);
  EXPECT_NEAR(linear_to_srgb(0.18f), 0.4614f, 1e-3f);  // mid grey
  EXPECT_FLOAT_EQ(linear_to_srgb(2.0f), 1.0f);
  EXPECT_FLOAT_EQ(linear_to_srgb(-1.0f), 0.0f);
}

TEST(ImageIo, PngHoldsSrgbBytesWithRowZeroAtTheTop) {
  TempDir dir;
  Film film(3, 2);
  film.color()[film.pixel_index(0, 0)] = {1.0f, 0.0f, 0.0f};
  film.color()[film.pixel_index(2, 1)] = {0.0f, 0.18f, 1.0f};
  film.color()[film.pixel_index(1, 0)] = {NAN, 5.0f, -1.0f};
  const fs::path png = dir.path() / "a.png";
  write_color_image(png, film.color_view());
  const Image image = read_image(png);
  ASSERT_EQ(image.width, 3);
  ASSERT_EQ(image.height, 2);
  ASSERT_EQ(image.channels, 3);
  EXPECT_FLOAT_EQ(image.at(0, 0, 0), 1.0f);
  EXPECT_FLOAT_EQ(image.at(0, 0, 1), 0.0f);
  EXPECT_NEAR(image.at(2, 1, 1), 118.0f / 255.0f, 1e-6f);  // round(0.4614 * 255)
  EXPECT_FLOAT_EQ(image.at(1, 0, 0), 0.0f);  // non-finite is written as black
  EXPECT_FLOAT_EQ(image.at(1, 0, 1), 1.0f);
}

TEST(ImageIo, ExrRoundTripsNamedFloatChannelsExactly) {
  TempDir dir;
  Film film(4, 3);
  film.add_aov("depth");
  film.add_aov("normal");
  film.channel(film.find_channel("depth")).data[5] = 123.456f;
  film.channel(film.find_channel("normal.y")).data[7] = -0.25f;
  const fs::path exr = dir.path() / "a.exr";
  write_aov_exr(exr, film.channels_view());
  const Image image = read_image(exr);
  ASSERT_EQ(image.channels, 4);
  int depth = -1, ny = -1;
  for (int c = 0; c < image.channels; ++c) {
    if (image.channel_names[static_cast<std::size_t>(c)] == "depth") depth = c;
    if (image.channel_names[static_cast<std::size_t>(c)] == "normal.y") ny = c;
  }
  ASSERT_GE(depth, 0);
  ASSERT_GE(ny, 0);
  EXPECT_EQ(image.at(1, 1, depth), 123.456f);
  EXPECT_EQ(image.at(0, 0, depth), std::numeric_limits<float>::infinity());  // a miss
  EXPECT_EQ(image.at(3, 1, ny), -0.25f);
}

TEST(ImageIo, FailuresNameTheFileAndLeaveNothing) {
  TempDir dir;
  Film film(2, 2);
  const fs::path blocker = dir.path() / "file";
  std::ofstream(blocker) << "x";
  try {
    write_color_image(blocker / "x.png", film.color_view());
    FAIL() << "expected IoError";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("x.png"), std::string::npos) << e.what();
  }
  EXPECT_THROW(write_color_image(dir.path() / "x.unknownformat", film.color_view()), IoError);
  EXPECT_THROW(write_aov_exr(dir.path() / "x.exr", film.channels_view()), InvalidInput);  // no channels
  EXPECT_THROW(read_image(dir.path() / "missing.png"), IoError);
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++entries;
  EXPECT_EQ(entries, 1u);
}

// Reads the 4-byte big-endian integer at `at`.
std::uint32_t be32(const std::string& s, std::size_t at) {
  return (static_cast<std::uint32_t>(static_cast<unsigned char>(s[at])) << 24) |
         (static_cast<std::uint32_t>(static_cast<unsigned char>(s[at + 1])) << 16) |
         (static_cast<std::uint32_t>(static_cast<unsigned char>(s[at + 2])) << 8) |
         static_cast<std::uint32_t>(static_cast<unsigned char>(s[at + 3]));
}

TEST(PngEncoder, ChunksAreWellFormedAndEveryCrcHolds) {
  const std::vector<std::uint8_t> pixels = {0, 10, 20, 30, 40, 50, 200, 210, 220, 250, 251, 252};  // 2 x 2 RGB
  PngOptions options;
  options.srgb = true;
  options.software = "colonray";
  const std::string png = encode_png(pixels, 2, 2, 3, options);
  ASSERT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  std::vector<std::string> types;
  std::size_t at = 8;
  while (at + 12 <= png.size()) {
    const std::uint32_t length = be32(png, at);
    ASSERT_LE(at + 12 + length, png.size());
    const std::string type = png.substr(at + 4, 4);
    const uLong crc = crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(png.data() + at + 4), 4 + length);
    EXPECT_EQ(be32(png, at + 8 + length), static_cast<std::uint32_t>(crc)) << "chunk " << type;
    if (type == "IHDR") {
      EXPECT_EQ(length, 13u);
      EXPECT_EQ(be32(png, at + 8), 2u);
      EXPECT_EQ(be32(png, at + 12), 2u);
      EXPECT_EQ(png[at + 16], 8);  // bit depth
      EXPECT_EQ(png[at + 17], 2);  // truecolour
    }
    types.push_back(type);
    at += 12 + length;
  }
  EXPECT_EQ(at, png.size());
  EXPECT_EQ(types, (std::vector<std::string>{"IHDR", "sRGB", "tEXt", "IDAT", "IEND"}));
}

TEST(PngEncoder, DecodesToTheSameBytesWithAndWithoutFiltering) {
  TempDir dir;
  // A gradient with wrap-around, so the Sub filter's modulo-256 differences are exercised.
  const int w = 37, h = 11;
  for (const int channels : {1, 3}) {
    std::vector<std::uint8_t> pixels(static_cast<std::size_t>(w * h * channels));
    for (std::size_t i = 0; i < pixels.size(); ++i) pixels[i] = static_cast<std::uint8_t>((i * 37u + i / 7u) & 0xFFu);
    for (const bool filter : {true, false}) {
      PngOptions options;
      options.filter_rows = filter;
      options.zlib_level = filter ? 9 : 0;
      const fs::path file = dir.path() / "p.png";
      const std::string png = encode_png(pixels, w, h, channels, options);
      std::ofstream(file, std::ios::binary).write(png.data(), static_cast<std::streamsize>(png.size()));
      const Image image = read_image(file);  // decoded by OpenImageIO (libpng)
      ASSERT_EQ(image.width, w);
      ASSERT_EQ(image.height, h);
      ASSERT_EQ(image.channels, channels);
      for (std::size_t i = 0; i < pixels.size(); ++i) {
        ASSERT_EQ(std::lround(image.pixels[i] * 255.0f), pixels[i])
            << "byte " << i << ", channels " << channels << ", filter " << filter;
      }
    }
  }
}

TEST(PngEncoder, RefusesSizesThatDoNotMatch) {
  const std::vector<std::uint8_t> pixels(12);
  EXPECT_THROW(encode_png(pixels, 2, 2, 1), InvalidInput);
  EXPECT_THROW(encode_png(pixels, 2, 2, 4), InvalidInput);
  EXPECT_THROW(encode_png(pixels, 0, 2, 3), InvalidInput);
  EXPECT_NO_THROW(encode_png(pixels, 2, 2, 3));
}

// The CRC-32 of PNG chunks (ISO 3309), to write a header that libpng accepts.
std::uint32_t png_crc(const std::string& bytes) {
  std::uint32_t crc = 0xFFFFFFFFu;
  for (const char ch : bytes) {
    crc ^= static_cast<unsigned char>(ch);
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return crc ^ 0xFFFFFFFFu;
}

void put_be32(std::string& bytes, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) bytes[at + static_cast<std::size_t>(i)] = static_cast<char>((v >> (24 - 8 * i)) & 0xFF);
}

std::string read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(ImageIo, TheHeaderSizeIsCheckedAgainstALimitThatCanBeRaised) {
  TempDir dir;
  const fs::path png = dir.path() / "a.png";
  write_color_image(png, Film(64, 32).color_view());
  // 64 x 32 pixels x 3 channels x (4 bytes of float + 1 stored byte).
  const std::uint64_t need = 64u * 32u * 3u * 5u;
  try {
    read_image(png, ImageReadOptions{need - 1});
    FAIL() << need - 1 << " bytes were enough for " << need;
  } catch (const IoError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(png.string()), std::string::npos) << message;
    EXPECT_NE(message.find("64 x 32 pixels of 3 channels"), std::string::npos) << message;
    EXPECT_NE(message.find("ImageReadOptions::max_bytes"), std::string::npos) << message;
  }
  EXPECT_EQ(read_image(png, ImageReadOptions{need}).width, 64);

  // The same file whose IHDR claims 60000 x 60000 pixels (CRC rewritten, so libpng takes
  // it): 54 GB, refused from the header before any pixel buffer exists.
  std::string bytes = read_bytes(png);
  ASSERT_EQ(bytes.substr(12, 4), "IHDR");
  put_be32(bytes, 16, 60000);
  put_be32(bytes, 20, 60000);
  put_be32(bytes, 29, png_crc(bytes.substr(12, 17)));
  const fs::path huge = dir.path() / "huge.png";
  std::ofstream(huge, std::ios::binary) << bytes;
  try {
    read_image(huge, ImageReadOptions{std::uint64_t{1} << 30});
    FAIL() << "a 60000 x 60000 header was read";
  } catch (const IoError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("huge.png: 60000 x 60000 pixels of 3 channels need 51498 MiB to read, more than the limit of 1024 MiB"),
              std::string::npos)
        << message;
  }
}

// The message of the IoError read_image throws on `bytes` written as `name`.
std::string exr_refusal(const TempDir& dir, const std::string& name, const std::string& bytes, std::uint64_t limit) {
  const fs::path path = dir.path() / name;
  std::ofstream(path, std::ios::binary) << bytes;
  try {
    read_image(path, ImageReadOptions{limit});
  } catch (const IoError& e) {
    return e.what();
  }
  ADD_FAILURE() << name << " was read";
  return {};
}

void put_le32(std::string& bytes, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) bytes[at + static_cast<std::size_t>(i)] = static_cast<char>((v >> (8 * i)) & 0xFF);
}

TEST(ImageIo, ExrHeadersAreCheckedAgainstTheFileBeforeOpenExrAllocates) {
  TempDir dir;
  Film film(4, 3);
  film.add_aov("depth");
  const fs::path exr = dir.path() / "a.exr";
  write_aov_exr(exr, film.channels_view());
  const std::string good = read_bytes(exr);
  ASSERT_EQ(read_image(exr).width, 4);

  // The Software string claims 2 GiB: OpenEXR 3.1 would allocate them.
  std::string bytes = good;
  const std::size_t software = bytes.find(std::string("Software\0string\0", 16));
  ASSERT_NE(software, std::string::npos);
  put_le32(bytes, software + 16, 0x7FFFFFF0u);
  std::string message = exr_refusal(dir, "string.exr", bytes, 1u << 30);
  EXPECT_NE(message.find("string.exr: OpenEXR header: attribute Software claims 2147483632 bytes, more than the"),
            std::string::npos)
      << message;

  // A data window of 4 x 2·10^9 pixels: refused by the limit, and with any limit by the
  // offset table the file cannot hold.
  bytes = good;
  const std::size_t window = bytes.find(std::string("dataWindow\0box2i\0", 17));
  ASSERT_NE(window, std::string::npos);
  put_le32(bytes, window + 17 + 4 + 12, 2000000000u);  // ymax
  message = exr_refusal(dir, "window.exr", bytes, 1u << 30);
  EXPECT_NE(message.find("window.exr: 4 x 2000000001 pixels of 1 channels need 61035 MiB to read, more than the limit of 1024 MiB"),
            std::string::npos)
      << message;
  message = exr_refusal(dir, "window.exr", bytes, std::uint64_t{1} << 62);
  EXPECT_NE(message.find("OpenEXR header: 4 x 2000000001 pixels need 125000001 blocks of at least 16 bytes"),  // zip: 16 rows a block
            std::string::npos)
      << message;

  // A truncated header.
  message = exr_refusal(dir, "cut.exr", good.substr(0, 40), 1u << 30);
  EXPECT_NE(message.find("OpenEXR header: "), std::string::npos) << message;
}

// `png` with a chunk of `type` holding `data` inserted after IHDR (CRC computed).
std::string with_chunk(const std::string& png, const std::string& type, const std::string& data) {
  std::string chunk(4, '\0');
  put_be32(chunk, 0, static_cast<std::uint32_t>(data.size()));
  chunk += type + data + std::string(4, '\0');
  put_be32(chunk, chunk.size() - 4, png_crc(type + data));
  return png.substr(0, 33) + chunk + png.substr(33);
}

TEST(ImageIo, PngChunksAreCheckedAgainstTheFileBeforeLibpngAllocates) {
  TempDir dir;
  const fs::path png = dir.path() / "a.png";
  write_color_image(png, Film(8, 6).color_view());
  const std::string good = read_bytes(png);

  // Found by the png fuzz target: a tEXt chunk whose length says 2 GB.
  const fs::path found = fs::path(COLONRAY_SOURCE_DIR) / "tests/fuzz/regressions/png/text-chunk-claims-2-gb.png";
  try {
    read_image(found);
    FAIL() << "read " << found;
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("PNG chunk tEXt at byte 159 claims 2052348020 bytes, more than the 162 left in the file"),
              std::string::npos)
        << e.what();
  }

  // A zTXt chunk of 9 MB of zeros compressed to a few kB: refused; a small one is read.
  auto compressed_text = [](std::size_t n) {
    const std::string zeros(n, '\0');
    uLongf size = compressBound(static_cast<uLong>(n));
    std::string z(size, '\0');
    EXPECT_EQ(compress(reinterpret_cast<Bytef*>(z.data()), &size, reinterpret_cast<const Bytef*>(zeros.data()),
                       static_cast<uLong>(n)),
              Z_OK);
    z.resize(size);
    return std::string("Comment\0\0", 9) + z;
  };
  const fs::path bomb = dir.path() / "bomb.png";
  std::ofstream(bomb, std::ios::binary) << with_chunk(good, "zTXt", compressed_text(9000000));
  try {
    read_image(bomb);
    FAIL() << "read " << bomb;
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("bomb.png: PNG chunk zTXt at byte 33 inflates to more than 8000000 bytes"),
              std::string::npos)
        << e.what();
  }
  const fs::path note = dir.path() / "note.png";
  std::ofstream(note, std::ios::binary) << with_chunk(good, "zTXt", compressed_text(1000));
  EXPECT_EQ(read_image(note).width, 8);
}

TEST(ImageIo, OnlyTheReaderOfTheExtensionReadsTheFile) {
  TempDir dir;
  const fs::path png = dir.path() / "a.png";
  write_color_image(png, Film(4, 4).color_view());
  // A PNG named .exr is not handed to the PNG reader behind the user's back.
  const fs::path exr = dir.path() / "a.exr";
  fs::copy_file(png, exr);
  try {
    read_image(exr);
    FAIL() << "a PNG was read as .exr";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("a.exr: not an OpenEXR file"), std::string::npos) << e.what();
  }
  const fs::path bmp = dir.path() / "a.bmp";
  fs::copy_file(png, bmp);
  try {
    read_image(bmp);
    FAIL() << ".bmp was read";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("expected .png, .exr"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace colonray
