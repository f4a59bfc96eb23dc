// Internal to src/io: the DICOM element walker (PS3.5 section 7) that reads what a file
// says about itself without trusting GDCM with a damaged file (dicom_series.cpp, step 1).
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace colonray::dicom_detail {

inline constexpr std::uint32_t tag(std::uint16_t group, std::uint16_t element) {
  return (static_cast<std::uint32_t>(group) << 16) | element;
}

inline constexpr std::uint32_t kMediaStorageSop = tag(0x0002, 0x0002);
inline constexpr std::uint32_t kTransferSyntax = tag(0x0002, 0x0010);
inline constexpr std::uint32_t kSopClass = tag(0x0008, 0x0016);
inline constexpr std::uint32_t kModality = tag(0x0008, 0x0060);
inline constexpr std::uint32_t kSeriesDescription = tag(0x0008, 0x103E);
inline constexpr std::uint32_t kSliceThickness = tag(0x0018, 0x0050);
inline constexpr std::uint32_t kSpacingBetweenSlices = tag(0x0018, 0x0088);
inline constexpr std::uint32_t kSeriesUid = tag(0x0020, 0x000E);
inline constexpr std::uint32_t kPosition = tag(0x0020, 0x0032);
inline constexpr std::uint32_t kOrientation = tag(0x0020, 0x0037);
inline constexpr std::uint32_t kSamplesPerPixel = tag(0x0028, 0x0002);
inline constexpr std::uint32_t kPhotometric = tag(0x0028, 0x0004);
inline constexpr std::uint32_t kFrames = tag(0x0028, 0x0008);
inline constexpr std::uint32_t kFrameIncrementPointer = tag(0x0028, 0x0009);
inline constexpr std::uint32_t kRows = tag(0x0028, 0x0010);
inline constexpr std::uint32_t kColumns = tag(0x0028, 0x0011);
inline constexpr std::uint32_t kPixelSpacing = tag(0x0028, 0x0030);
inline constexpr std::uint32_t kBitsAllocated = tag(0x0028, 0x0100);
inline constexpr std::uint32_t kBitsStored = tag(0x0028, 0x0101);
inline constexpr std::uint32_t kPixelRepresentation = tag(0x0028, 0x0103);
inline constexpr std::uint32_t kRescaleIntercept = tag(0x0028, 0x1052);
inline constexpr std::uint32_t kRescaleSlope = tag(0x0028, 0x1053);
inline constexpr std::uint32_t kPixelData = tag(0x7FE0, 0x0010);
inline constexpr std::uint32_t kItem = tag(0xFFFE, 0xE000);
inline constexpr std::uint32_t kItemEnd = tag(0xFFFE, 0xE00D);
inline constexpr std::uint32_t kSequenceEnd = tag(0xFFFE, 0xE0DD);
inline constexpr std::uint32_t kUndefinedLength = 0xFFFFFFFFu;

// "(GGGG,EEEE)".
std::string tag_name(std::uint32_t t);
// A value without its padding (trailing and leading spaces and NULs).
std::string trim_value(std::string_view s);

// What one file says about itself.
struct FileFacts {
  std::filesystem::path path;
  bool dicom = false;   // has the "DICM" marker, or is an ACR-NEMA style image (no_meta)
  bool no_meta = false;  // no preamble and no file meta information
  std::string error;    // why the file is damaged or unsupported; empty if sound
  bool little = true;   // dataset byte order
  bool has_pixel_data = false;
  bool encapsulated = false;
  std::uint64_t pixel_bytes = 0;  // native pixel data length
  // The image size and components the first JPEG 2000 codestream of encapsulated pixel
  // data declares in its SIZ marker (zero when there is none): OpenJPEG allocates what
  // they claim before decoding, so they are checked against Rows, Columns and
  // SamplesPerPixel first.
  std::uint32_t j2k_width = 0, j2k_height = 0, j2k_components = 0;
  std::map<std::uint32_t, std::string> values;  // raw values of kKeptTags

  std::string text(std::uint32_t t) const {
    const auto it = values.find(t);
    return it == values.end() ? std::string() : trim_value(it->second);
  }
  bool has(std::uint32_t t) const { return values.count(t) > 0; }
  std::optional<int> us(std::uint32_t t) const {
    const auto it = values.find(t);
    if (it == values.end() || it->second.size() < 2) return std::nullopt;
    const auto* p = reinterpret_cast<const unsigned char*>(it->second.data());
    return little ? (p[0] | (p[1] << 8)) : ((p[0] << 8) | p[1]);
  }
};


// Decimal strings (DS) and integer strings (IS), backslash-separated.
std::optional<std::vector<double>> parse_numbers(const std::string& value);

// Walks one file element by element: its facts, with `error` set when it is damaged or
// unsupported (never throws for a bad file).
FileFacts scan_file(const std::filesystem::path& path);

}  // namespace colonray::dicom_detail
