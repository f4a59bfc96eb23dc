#include "src/io/image_io.h"

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>

#include <gtest/gtest.h>
#include <zlib.h>

#include "render/film.h"
#include "src/core/errors.h"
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
