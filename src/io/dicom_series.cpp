// DICOM series reading and writing. The only translation unit that includes GDCM.
//
// Reading has three steps:
//  1. Every file of the folder is walked element by element (DICOM PS3.5 section 7):
//     each length is checked against the file (or the enclosing item), sequences and
//     encapsulated pixel data are followed to their delimiters, and the few top-level
//     values the series needs are kept. Why by hand: Debian's GDCM 3.0 aborts the
//     process (assertions left on) on a file cut inside its header, and reads a file
//     cut inside its pixel data with the missing pixels as zeros (both measured), and
//     gdcm::Scanner walks files the same way. The walk reads element headers only
//     (values are skipped by seeking), so listing a big folder stays cheap.
//  2. The files are grouped by SeriesInstanceUID (one series is read, never a mix),
//     checked for a common size and orientation, sorted by ImagePositionPatient along
//     the slice normal (not by name or InstanceNumber), and the gaps between positions
//     are checked (or resampled) — the same order GDCMSeriesFileNames would give, plus
//     the checks it does not make.
//  3. GDCM decodes each file's pixel data (any transfer syntax it supports: native,
//     JPEG, JPEG-LS, JPEG 2000, RLE), and RescaleSlope/RescaleIntercept turn the stored
//     values into HU.
#include "src/io/dicom_series.h"

#include <gdcmAttribute.h>
#include <gdcmDataElement.h>
#include <gdcmImage.h>
#include <gdcmImageReader.h>
#include <gdcmImageWriter.h>
#include <gdcmMediaStorage.h>
#include <gdcmPixelFormat.h>
#include <gdcmTrace.h>
#include <gdcmUIDGenerator.h>
#include <gdcmUIDs.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <map>
#include <numeric>
#include <optional>
#include <sstream>

#include <glm/glm.hpp>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/random.h"
#include "src/io/volume_io.h"
#include "src/io/volume_io_internal.h"

namespace colonray {

namespace fs = std::filesystem;

namespace {

constexpr std::uint32_t tag(std::uint16_t group, std::uint16_t element) {
  return (static_cast<std::uint32_t>(group) << 16) | element;
}

constexpr std::uint32_t kMediaStorageSop = tag(0x0002, 0x0002);
constexpr std::uint32_t kTransferSyntax = tag(0x0002, 0x0010);
constexpr std::uint32_t kSopClass = tag(0x0008, 0x0016);
constexpr std::uint32_t kModality = tag(0x0008, 0x0060);
constexpr std::uint32_t kSeriesDescription = tag(0x0008, 0x103E);
constexpr std::uint32_t kSliceThickness = tag(0x0018, 0x0050);
constexpr std::uint32_t kSpacingBetweenSlices = tag(0x0018, 0x0088);
constexpr std::uint32_t kSeriesUid = tag(0x0020, 0x000E);
constexpr std::uint32_t kPosition = tag(0x0020, 0x0032);
constexpr std::uint32_t kOrientation = tag(0x0020, 0x0037);
constexpr std::uint32_t kSamplesPerPixel = tag(0x0028, 0x0002);
constexpr std::uint32_t kPhotometric = tag(0x0028, 0x0004);
constexpr std::uint32_t kFrames = tag(0x0028, 0x0008);
constexpr std::uint32_t kFrameIncrementPointer = tag(0x0028, 0x0009);
constexpr std::uint32_t kRows = tag(0x0028, 0x0010);
constexpr std::uint32_t kColumns = tag(0x0028, 0x0011);
constexpr std::uint32_t kPixelSpacing = tag(0x0028, 0x0030);
constexpr std::uint32_t kBitsAllocated = tag(0x0028, 0x0100);
constexpr std::uint32_t kBitsStored = tag(0x0028, 0x0101);
constexpr std::uint32_t kPixelRepresentation = tag(0x0028, 0x0103);
constexpr std::uint32_t kRescaleIntercept = tag(0x0028, 0x1052);
constexpr std::uint32_t kRescaleSlope = tag(0x0028, 0x1053);
constexpr std::uint32_t kPixelData = tag(0x7FE0, 0x0010);
constexpr std::uint32_t kItem = tag(0xFFFE, 0xE000);
constexpr std::uint32_t kItemEnd = tag(0xFFFE, 0xE00D);
constexpr std::uint32_t kSequenceEnd = tag(0xFFFE, 0xE0DD);
constexpr std::uint32_t kUndefinedLength = 0xFFFFFFFFu;

constexpr std::array kKeptTags = {kSopClass,     kModality,        kSeriesDescription,   kSliceThickness,
                                  kSpacingBetweenSlices, kSeriesUid, kPosition,        kOrientation,
                                  kSamplesPerPixel, kPhotometric,  kFrames, kFrameIncrementPointer, kRows,
                                  kColumns,      kPixelSpacing,    kBitsAllocated,     kBitsStored,
                                  kPixelRepresentation, kRescaleIntercept, kRescaleSlope};

// The value representations GDCM insists on for the image attributes it reads: it aborts
// the process on an assertion when one of them has another VR (found by fuzzing).
struct ExpectedVr {
  std::uint32_t tag;
  char vr[3];
};
constexpr ExpectedVr kExpectedVrs[] = {
    {kSopClass, "UI"},        {kModality, "CS"},          {kSliceThickness, "DS"},    {kSpacingBetweenSlices, "DS"},
    {kSeriesUid, "UI"},       {kPosition, "DS"},          {kOrientation, "DS"},       {kSamplesPerPixel, "US"},
    {kPhotometric, "CS"},     {kFrames, "IS"},            {kFrameIncrementPointer, "AT"}, {kRows, "US"},
    {kColumns, "US"},         {kPixelSpacing, "DS"},      {kBitsAllocated, "US"},     {kBitsStored, "US"},
    {tag(0x0028, 0x0102), "US"},  // HighBit
    {tag(0x0028, 0x0006), "US"},  // PlanarConfiguration
    {kPixelRepresentation, "US"}, {kRescaleIntercept, "DS"}, {kRescaleSlope, "DS"},
};

// The value representations of the standard (PS3.5 6.2). GDCM aborts the process on an
// assertion when a file meta element has a VR outside this list, or is a sequence, so the
// file meta information is refused on both before GDCM reads the file.
constexpr const char* kStandardVrs[] = {"AE", "AS", "AT", "CS", "DA", "DS", "DT", "FD", "FL", "IS", "LO",
                                        "LT", "OB", "OD", "OF", "OL", "OV", "OW", "PN", "SH", "SL", "SQ",
                                        "SS", "ST", "SV", "TM", "UC", "UI", "UL", "UN", "UR", "US", "UT",
                                        "UV"};

bool standard_vr(const char vr[2]) {
  return std::any_of(std::begin(kStandardVrs), std::end(kStandardVrs),
                     [&](const char* v) { return v[0] == vr[0] && v[1] == vr[1]; });
}

std::string tag_name(std::uint32_t t) {
  std::ostringstream s;
  s << '(' << std::hex << std::uppercase << std::setfill('0') << std::setw(4) << (t >> 16) << ','
    << std::setw(4) << (t & 0xFFFF) << ')';
  return s.str();
}

std::string trim_value(std::string_view s) {
  std::size_t b = 0;
  std::size_t e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\0')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\0')) --e;
  return std::string(s.substr(b, e - b));
}

// What one file says about itself.
struct FileFacts {
  fs::path path;
  bool dicom = false;   // has the "DICM" marker, or is an ACR-NEMA style image (no_meta)
  bool no_meta = false;  // no preamble and no file meta information
  std::string error;    // why the file is damaged or unsupported; empty if sound
  bool little = true;   // dataset byte order
  bool has_pixel_data = false;
  bool encapsulated = false;
  std::uint64_t pixel_bytes = 0;  // native pixel data length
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
std::optional<std::vector<double>> parse_numbers(const std::string& value) {
  std::vector<double> out;
  std::size_t start = 0;
  while (start <= value.size()) {
    const std::size_t end = std::min(value.find('\\', start), value.size());
    const std::string item = trim_value(std::string_view(value).substr(start, end - start));
    if (item.empty()) return std::nullopt;
    char* stop = nullptr;
    const double v = std::strtod(item.c_str(), &stop);
    if (stop != item.c_str() + item.size()) return std::nullopt;
    out.push_back(v);
    start = end + 1;
  }
  return out;
}

// Walks the data elements of one file (see the comment at the top).
class DicomWalker {
 public:
  DicomWalker(const fs::path& path, FileFacts& facts) : path_(path), f_(facts) {}

  // Returns false if the file is not DICOM (no "DICM" marker); throws IoError if it is
  // damaged.
  bool run() {
    in_.open(path_, std::ios::binary);
    if (!in_) throw IoError("cannot open");
    std::error_code ec;
    size_ = fs::file_size(path_, ec);
    if (ec) throw IoError(concat("cannot read its size: ", ec.message()));
    char magic[4] = {0, 0, 0, 0};
    if (size_ >= 132) read(128, magic, 4);
    if (std::memcmp(magic, "DICM", 4) != 0) return run_without_preamble();
    f_.dicom = true;

    // File meta information: group 0002, always explicit VR little endian.
    std::uint64_t pos = 132;
    std::string syntax;
    while (pos + 8 <= size_) {
      unsigned char g[2];
      read(pos, g, 2);
      if ((g[0] | (g[1] << 8)) != 0x0002) break;
      const Header h = header(pos, size_, true, true);
      if (h.undefined) fail(h.tag, pos, "has an undefined length in the file meta information");
      if (!standard_vr(h.vr)) {
        fail(h.tag, pos, concat("has the value representation \"", std::string(h.vr, 2),
                                "\", which the standard does not define (malformed file meta information)"));
      }
      if (h.vr[0] == 'S' && h.vr[1] == 'Q') fail(h.tag, pos, "is a sequence in the file meta information");
      if (h.tag == kTransferSyntax) syntax = trim_value(value(h));
      if (h.tag == kMediaStorageSop && h.length <= 1024) f_.values[kMediaStorageSop] = value(h);
      pos = h.value_pos + h.length;
    }
    if (pos < size_ && pos + 8 > size_) throw IoError("truncated: the file ends inside an element header");
    if (syntax.empty()) throw IoError("the file meta information has no TransferSyntaxUID (0002,0010)");
    bool explicit_vr = true;
    if (syntax == "1.2.840.10008.1.2") {
      explicit_vr = false;
    } else if (syntax == "1.2.840.10008.1.2.2") {
      f_.little = false;
    } else if (syntax == "1.2.840.10008.1.2.1.99") {
      throw IoError("the deflated transfer syntax (1.2.840.10008.1.2.1.99) is not supported");
    }
    native_ = syntax == "1.2.840.10008.1.2" || syntax == "1.2.840.10008.1.2.1" || syntax == "1.2.840.10008.1.2.2";
    dataset(pos, size_, explicit_vr, false, 0, true);
    return true;
  }

 private:
  struct Header {
    std::uint32_t tag = 0;
    char vr[2] = {0, 0};
    std::uint32_t length = 0;
    std::uint64_t value_pos = 0;
    bool undefined = false;
  };

  // ACR-NEMA files and DICOM data sets written without the file meta information start
  // with their first data element. Recognised only by a plausible first element: a
  // group 0008 tag (Identifying), or a group 0000-0008 length or tag with an even group,
  // and for explicit VR an upper-case VR after it; anything else is not DICOM. Implicit
  // VR little endian (ACR-NEMA's and DICOM's default), explicit VR little endian and
  // explicit VR big endian are walked; the file counts as DICOM only if the walk
  // succeeds, and as an image only if it carries Rows, Columns and pixel data.
  bool run_without_preamble() {
    if (size_ < 8) return false;
    unsigned char b[8];
    read(0, b, 8);
    auto plausible_group = [](std::uint16_t g) { return g <= 0x0008 && g % 2 == 0; };
    auto upper = [](unsigned char c) { return c >= 'A' && c <= 'Z'; };
    const bool vr_letters = upper(b[4]) && upper(b[5]);
    bool explicit_vr = false;
    if (plausible_group(u16(b, true)) && u16(b + 2, true) <= 0x00FF) {
      explicit_vr = vr_letters;
    } else if (plausible_group(u16(b, false)) && u16(b + 2, false) <= 0x00FF && vr_letters) {
      explicit_vr = true;
      f_.little = false;
    } else {
      return false;
    }
    if (!explicit_vr && u32(b + 4, true) > size_) return false;  // an implicit-VR length beyond the file
    native_ = true;
    try {
      dataset(0, size_, explicit_vr, false, 0, true);
    } catch (const IoError&) {
      // Not a damaged DICOM file but most likely no DICOM at all: a plausible first
      // element is weak evidence.
      f_.values.clear();
      f_.has_pixel_data = false;
      return false;
    }
    if (!f_.has_pixel_data || f_.values.count(kRows) == 0 || f_.values.count(kColumns) == 0) {
      f_.values.clear();
      f_.has_pixel_data = false;
      return false;
    }
    f_.dicom = true;
    f_.no_meta = true;
    return true;
  }

  [[noreturn]] void fail(std::uint32_t t, std::uint64_t pos, const std::string& what) const {
    throw IoError(concat("element ", tag_name(t), " at byte ", pos, " ", what));
  }

  // Reads through a 64 KiB block: element headers are small and mostly close together,
  // and skipped values (the pixel data) are never read at all.
  void read(std::uint64_t pos, void* dst, std::size_t n) {
    if (pos + n > size_) throw IoError(concat("truncated: needs byte ", pos + n, " but the file has ", size_));
    auto* out = static_cast<char*>(dst);
    while (n > 0) {
      if (pos < block_start_ || pos >= block_start_ + block_.size()) {
        block_start_ = pos;
        block_.resize(static_cast<std::size_t>(std::min<std::uint64_t>(kBlock, size_ - pos)));
        in_.seekg(static_cast<std::streamoff>(pos));
        in_.read(block_.data(), static_cast<std::streamsize>(block_.size()));
        if (static_cast<std::size_t>(in_.gcount()) != block_.size()) throw IoError(concat("read failed at byte ", pos));
      }
      const std::size_t at = static_cast<std::size_t>(pos - block_start_);
      const std::size_t k = std::min(n, block_.size() - at);
      std::memcpy(out, block_.data() + at, k);
      out += k;
      pos += k;
      n -= k;
    }
  }

  static std::uint16_t u16(const unsigned char* p, bool little) {
    return static_cast<std::uint16_t>(little ? (p[0] | (p[1] << 8)) : ((p[0] << 8) | p[1]));
  }
  static std::uint32_t u32(const unsigned char* p, bool little) {
    return little ? (static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
                     (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24))
                  : ((static_cast<std::uint32_t>(p[0]) << 24) | (static_cast<std::uint32_t>(p[1]) << 16) |
                     (static_cast<std::uint32_t>(p[2]) << 8) | static_cast<std::uint32_t>(p[3]));
  }

  // Reads the element header at `pos`; its value must fit before `end` unless its
  // length is undefined.
  Header header(std::uint64_t pos, std::uint64_t end, bool explicit_vr, bool little) {
    if (pos + 8 > end) throw IoError(concat("truncated: an element header at byte ", pos, " is cut off"));
    unsigned char b[12];
    read(pos, b, 8);
    Header h;
    h.tag = (static_cast<std::uint32_t>(u16(b, little)) << 16) | u16(b + 2, little);
    const bool item_tag = (h.tag >> 16) == 0xFFFE;
    if (explicit_vr && !item_tag) {
      h.vr[0] = static_cast<char>(b[4]);
      h.vr[1] = static_cast<char>(b[5]);
      if (h.vr[0] < 'A' || h.vr[0] > 'Z' || h.vr[1] < 'A' || h.vr[1] > 'Z') {
        fail(h.tag, pos, "has no valid value representation (malformed file)");
      }
      static constexpr const char* kLong[] = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ",
                                              "SV", "UC", "UN", "UR", "UT", "UV"};
      const bool long_form = std::any_of(std::begin(kLong), std::end(kLong),
                                         [&](const char* v) { return v[0] == h.vr[0] && v[1] == h.vr[1]; });
      if (long_form) {
        if (pos + 12 > end) throw IoError(concat("truncated: an element header at byte ", pos, " is cut off"));
        read(pos + 8, b + 8, 4);
        h.length = u32(b + 8, little);
        h.value_pos = pos + 12;
      } else {
        h.length = u16(b + 6, little);
        h.value_pos = pos + 8;
      }
    } else {
      h.length = u32(b + 4, little);
      h.value_pos = pos + 8;
    }
    h.undefined = h.length == kUndefinedLength;
    if (!h.undefined && h.value_pos + h.length > end) {
      fail(h.tag, pos, concat("claims ", h.length, " bytes but only ", end > h.value_pos ? end - h.value_pos : 0,
                              " remain: the file is truncated"));
    }
    return h;
  }

  std::string value(const Header& h) {
    std::string v(h.length, '\0');
    if (h.length > 0) read(h.value_pos, v.data(), h.length);
    return v;
  }

  // A data set from `pos`: up to `end`, or up to its item delimiter. Returns the
  // position after it.
  std::uint64_t dataset(std::uint64_t pos, std::uint64_t end, bool explicit_vr, bool until_delimiter, int depth,
                        bool top) {
    if (depth > 16) throw IoError(concat("sequences nested deeper than 16 levels at byte ", pos));
    for (;;) {
      if (!until_delimiter && pos == end) return pos;
      if (until_delimiter && pos + 8 > end) throw IoError("truncated: an item has no item delimiter");
      const Header h = header(pos, end, explicit_vr, f_.little);
      if (h.tag == kItemEnd) {
        if (!until_delimiter) fail(h.tag, pos, "ends an item that was not open (malformed file)");
        return h.value_pos;
      }
      if ((h.tag >> 16) == 0xFFFE) fail(h.tag, pos, "is an item tag outside a sequence (malformed file)");
      const bool sq = (explicit_vr && h.vr[0] == 'S' && h.vr[1] == 'Q');
      const bool un = (explicit_vr && h.vr[0] == 'U' && h.vr[1] == 'N');
      if (top && explicit_vr) {
        for (const ExpectedVr& e : kExpectedVrs) {
          if (e.tag == h.tag && (h.vr[0] != e.vr[0] || h.vr[1] != e.vr[1])) {
            fail(h.tag, pos, concat("has the value representation ", std::string(h.vr, 2), "; expected ", e.vr,
                                    " (malformed file)"));
          }
        }
      }
      if (top && h.tag == kPixelData) {
        f_.has_pixel_data = true;
        if (h.undefined) {
          if (native_) fail(h.tag, pos, "has an undefined length in a native transfer syntax (malformed file)");
          f_.encapsulated = true;
          pos = fragments(h.value_pos, end);
        } else {
          if (!native_) fail(h.tag, pos, "is not encapsulated in a compressed transfer syntax (malformed file)");
          f_.pixel_bytes = h.length;
          pos = h.value_pos + h.length;
        }
        continue;
      }
      if (h.undefined) {
        // An undefined length belongs to a sequence (in implicit VR every such element
        // is one; UN with undefined length holds implicit-VR items).
        if (explicit_vr && !sq && !un) fail(h.tag, pos, "has an undefined length but is not a sequence");
        pos = sequence(h.value_pos, end, explicit_vr && !un, depth + 1, true);
        continue;
      }
      if (sq) {
        sequence(h.value_pos, h.value_pos + h.length, true, depth + 1, false);
      } else if (top && h.length <= 1024 &&
                 std::find(kKeptTags.begin(), kKeptTags.end(), h.tag) != kKeptTags.end()) {
        f_.values[h.tag] = value(h);
      }
      pos = h.value_pos + h.length;
    }
  }

  // The items of a sequence: up to its delimiter (undefined length) or to `end`.
  std::uint64_t sequence(std::uint64_t pos, std::uint64_t end, bool explicit_vr, int depth, bool until_delimiter) {
    for (;;) {
      if (!until_delimiter && pos == end) return pos;
      if (pos + 8 > end) throw IoError("truncated: a sequence has no sequence delimiter");
      const Header h = header(pos, end, false, f_.little);  // item tags have no VR
      if (h.tag == kSequenceEnd) {
        if (!until_delimiter) fail(h.tag, pos, "ends a sequence of defined length (malformed file)");
        return h.value_pos;
      }
      if (h.tag != kItem) fail(h.tag, pos, "stands where a sequence item was expected (malformed file)");
      if (h.undefined) {
        pos = dataset(h.value_pos, end, explicit_vr, true, depth, false);
      } else {
        dataset(h.value_pos, h.value_pos + h.length, explicit_vr, false, depth, false);
        pos = h.value_pos + h.length;
      }
    }
  }

  // Encapsulated pixel data: items of defined length up to the sequence delimiter.
  std::uint64_t fragments(std::uint64_t pos, std::uint64_t end) {
    for (;;) {
      if (pos + 8 > end) throw IoError("truncated: the encapsulated pixel data has no sequence delimiter");
      const Header h = header(pos, end, false, true);
      if (h.tag == kSequenceEnd) return h.value_pos;
      if (h.tag != kItem || h.undefined) fail(h.tag, pos, "is not a pixel data fragment (malformed file)");
      pos = h.value_pos + h.length;
    }
  }

  static constexpr std::uint64_t kBlock = 1 << 16;

  fs::path path_;
  FileFacts& f_;
  std::ifstream in_;
  std::uint64_t size_ = 0;
  bool native_ = true;
  std::vector<char> block_;
  std::uint64_t block_start_ = 0;
};

FileFacts scan_file(const fs::path& path) {
  FileFacts facts;
  facts.path = path;
  try {
    DicomWalker walker(path, facts);
    if (!walker.run()) return facts;
  } catch (const IoError& e) {
    facts.error = e.what();
    return facts;
  }
  if (!facts.has_pixel_data) {
    // An image without pixel data is a file cut at an element boundary; other files
    // without pixels (DICOMDIR, reports) are simply not images.
    const std::string sop = facts.has(kSopClass) ? facts.text(kSopClass) : facts.text(kMediaStorageSop);
    const bool image_class =
        !sop.empty() && gdcm::MediaStorage::IsImage(gdcm::MediaStorage::GetMSType(sop.c_str()));
    if (image_class || facts.has(kRows)) {
      facts.error = concat("is an image (SOP class ", sop.empty() ? "?" : sop,
                           ") without pixel data: the file is truncated or damaged");
    }
    return facts;
  }
  // Native pixel data must hold every pixel the header describes.
  if (!facts.encapsulated) {
    const std::uint64_t rows = static_cast<std::uint64_t>(facts.us(kRows).value_or(0));
    const std::uint64_t columns = static_cast<std::uint64_t>(facts.us(kColumns).value_or(0));
    const std::uint64_t samples = static_cast<std::uint64_t>(facts.us(kSamplesPerPixel).value_or(1));
    const std::uint64_t bits = static_cast<std::uint64_t>(facts.us(kBitsAllocated).value_or(0));
    std::uint64_t frames = 1;
    if (const auto n = parse_numbers(facts.text(kFrames)); n && !n->empty() && (*n)[0] >= 1) {
      frames = static_cast<std::uint64_t>(std::min((*n)[0], 1e9));  // a count beyond any file: no overflow
    }
    const std::uint64_t need = rows * columns * samples * frames * bits / 8;
    if (facts.pixel_bytes < need) {
      facts.error = concat("the pixel data holds ", facts.pixel_bytes, " bytes, but ", rows, " rows x ", columns,
                           " columns x ", bits, " bits need ", need, " (truncated or inconsistent)");
    }
  }
  return facts;
}

// Why a file found in a folder is not part of any series; empty if it is.
std::string skip_reason(const FileFacts& f) {
  if (!f.dicom) return "not a DICOM file (no \"DICM\" marker and no ACR-NEMA image elements)";
  const std::string sop = f.has(kSopClass) ? f.text(kSopClass) : f.text(kMediaStorageSop);
  if (sop == "1.2.840.10008.1.3.10") {
    return "a DICOMDIR (media directory): not followed; read the folder that holds the image files";
  }
  auto not_an_image = [&] {
    gdcm::UIDs uids;
    const char* name = !sop.empty() && uids.SetFromUID(sop.c_str()) ? uids.GetName() : nullptr;
    return concat("not an image (SOP class ", sop.empty() ? "unknown" : sop,
                  name && *name ? concat(", ", name) : std::string(), ")");
  };
  if (!f.error.empty()) {
    if (f.text(kSeriesUid).empty()) return f.error;
    // A damaged report or plan is no slice of anything.
    const bool image_class = !sop.empty() && gdcm::MediaStorage::IsImage(gdcm::MediaStorage::GetMSType(sop.c_str()));
    if (!sop.empty() && !image_class && !f.has(kRows)) return concat(not_an_image(), ", and damaged: ", f.error);
    // A damaged image whose series is known stays with its series, which then cannot be
    // read (dropping it would lose a slice silently); other series are not affected.
    return {};
  }
  if (!f.has_pixel_data) return not_an_image();
  return {};
}

struct SkippedFile {
  fs::path path;
  std::string reason;
};

struct FolderScan {
  fs::path dir;
  std::vector<FileFacts> images;  // image files by series (damaged ones too, if their series is known)
  std::vector<SkippedFile> skipped;  // everything else, with the reason
  std::size_t files = 0;          // regular files looked at
  bool has_subfolders = false;
};

// Every regular file directly in `dir`, each parsed on its own: a file that is not
// DICOM, not an image or damaged before its SeriesInstanceUID is skipped, never fatal.
FolderScan scan_folder(const fs::path& dir) {
  FolderScan scan;
  scan.dir = dir;
  std::vector<fs::path> paths;
  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  if (ec) throw IoError(concat(dir.string(), ": cannot list the folder: ", ec.message()));
  for (const fs::directory_entry& entry : it) {
    std::error_code type_ec;
    if (entry.is_directory(type_ec)) {
      scan.has_subfolders = true;
    } else if (entry.is_regular_file(type_ec)) {
      paths.push_back(entry.path());
    }
  }
  std::sort(paths.begin(), paths.end());  // a deterministic order; never the slice order
  scan.files = paths.size();
  for (const fs::path& p : paths) {
    FileFacts f = scan_file(p);
    std::string reason = skip_reason(f);
    if (reason.empty()) {
      scan.images.push_back(std::move(f));
    } else {
      scan.skipped.push_back({p, std::move(reason)});
    }
  }
  return scan;
}

// One warning line per skipped file, at most kWarnedFiles of them, then one line with
// the count of the rest.
void warn_skipped(const FolderScan& scan, const VolumeReadOptions& options) {
  constexpr std::size_t kWarnedFiles = 8;
  const std::size_t n = scan.skipped.size();
  for (std::size_t i = 0; i < std::min(n, kWarnedFiles); ++i) {
    io_detail::warn(options, concat(scan.skipped[i].path.string(), ": skipped: ", scan.skipped[i].reason));
  }
  if (n > kWarnedFiles) {
    io_detail::warn(options, concat(scan.dir.string(), ": ", n - kWarnedFiles, " more files skipped (", n, " of ",
                                    scan.files, " files in the folder are not DICOM images)"));
  }
}

// " (N files of the folder were skipped: a.dcm: why; ...)", for errors a skipped file may explain.
std::string skipped_note(const FolderScan& scan) {
  std::string note = concat(" (", scan.skipped.size(), scan.skipped.size() == 1 ? " file" : " files",
                            " of the folder skipped: ");
  for (std::size_t i = 0; i < std::min<std::size_t>(scan.skipped.size(), 3); ++i) {
    note += concat(i ? "; " : "", scan.skipped[i].path.filename().string(), ": ", scan.skipped[i].reason);
  }
  if (scan.skipped.size() > 3) note += concat("; and ", scan.skipped.size() - 3, " more");
  return note + ")";
}

// The series of a scan, ordered by UID.
std::map<std::string, std::vector<const FileFacts*>> group_series(const FolderScan& scan) {
  std::map<std::string, std::vector<const FileFacts*>> groups;
  for (const FileFacts& f : scan.images) groups[f.text(kSeriesUid)].push_back(&f);
  return groups;
}

std::vector<DicomSeriesInfo> describe(const std::map<std::string, std::vector<const FileFacts*>>& groups) {
  std::vector<DicomSeriesInfo> out;
  for (const auto& [uid, files] : groups) {
    DicomSeriesInfo s;
    s.uid = uid;
    s.files = files.size();
    for (const FileFacts* f : files) {
      if (s.description.empty()) s.description = f->text(kSeriesDescription);
      if (s.modality.empty()) s.modality = f->text(kModality);
    }
    out.push_back(std::move(s));
  }
  return out;
}

std::string list_for_message(const std::vector<DicomSeriesInfo>& series) {
  std::string text;
  for (std::size_t i = 0; i < series.size(); ++i) {
    const DicomSeriesInfo& s = series[i];
    text += concat("\n  [", i + 1, "] ", s.uid.empty() ? "(no SeriesInstanceUID)" : s.uid, "  \"", s.description,
                   "\"  ", s.modality.empty() ? "?" : s.modality, "  ", s.files, s.files == 1 ? " file" : " files");
  }
  return text;
}

[[noreturn]] void no_images(const FolderScan& scan) {
  std::string detail = concat(scan.files, scan.files == 1 ? " file" : " files");
  if (scan.has_subfolders) detail += "; subfolders are not searched";
  std::string skipped;
  for (std::size_t i = 0; i < std::min<std::size_t>(scan.skipped.size(), 4); ++i) {
    skipped += concat("\n  ", scan.skipped[i].path.filename().string(), ": ", scan.skipped[i].reason);
  }
  if (scan.skipped.size() > 4) skipped += concat("\n  and ", scan.skipped.size() - 4, " more");
  throw IoError(concat(scan.dir.string(), ": no DICOM images in this folder (", detail, ")", skipped));
}

// One slice's stored values turned into HU.
void read_slice(const FileFacts& f, int rows, int columns, float* out) {
  gdcm::ImageReader reader;
  reader.SetFileName(f.path.c_str());
  if (!reader.Read()) throw IoError(concat(f.path.string(), ": GDCM cannot read the image"));
  const gdcm::Image& image = reader.GetImage();
  if (image.GetDimension(0) != static_cast<unsigned>(columns) || image.GetDimension(1) != static_cast<unsigned>(rows)) {
    throw IoError(concat(f.path.string(), ": GDCM decodes a ", image.GetDimension(0), " x ", image.GetDimension(1),
                         " image where the header says ", columns, " x ", rows));
  }
  const int bits = f.us(kBitsAllocated).value_or(0);
  const int stored = f.us(kBitsStored).value_or(bits);
  const bool is_signed = f.us(kPixelRepresentation).value_or(0) == 1;
  const std::size_t count = static_cast<std::size_t>(rows) * static_cast<std::size_t>(columns);
  const std::size_t length = image.GetBufferLength();
  if (length != count * static_cast<std::size_t>(bits / 8)) {
    throw IoError(concat(f.path.string(), ": the decoded pixel data has ", length, " bytes; expected ",
                         count * static_cast<std::size_t>(bits / 8)));
  }
  std::vector<char> buffer(length);
  if (!image.GetBuffer(buffer.data())) {
    throw IoError(concat(f.path.string(), ": GDCM cannot decode the pixel data (damaged or unsupported compression)"));
  }
  const double slope = parse_numbers(f.text(kRescaleSlope)).value_or(std::vector<double>{1.0})[0];
  const double intercept = parse_numbers(f.text(kRescaleIntercept)).value_or(std::vector<double>{0.0})[0];
  // Bits above BitsStored may hold overlays; keep the stored bits and extend the sign.
  auto clean = [&](std::int64_t v) -> std::int64_t {
    if (stored >= bits || stored <= 0) return v;
    const std::int64_t mask = (std::int64_t{1} << stored) - 1;
    v &= mask;
    if (is_signed && (v >> (stored - 1)) & 1) v -= (std::int64_t{1} << stored);
    return v;
  };
  for (std::size_t n = 0; n < count; ++n) {
    std::int64_t v = 0;
    if (bits == 8) {
      v = is_signed ? static_cast<std::int64_t>(reinterpret_cast<const std::int8_t*>(buffer.data())[n])
                    : static_cast<std::int64_t>(reinterpret_cast<const std::uint8_t*>(buffer.data())[n]);
    } else if (bits == 16) {
      std::uint16_t u;
      std::memcpy(&u, buffer.data() + 2 * n, 2);
      v = is_signed ? static_cast<std::int64_t>(static_cast<std::int16_t>(u)) : static_cast<std::int64_t>(u);
    } else {
      std::uint32_t u;
      std::memcpy(&u, buffer.data() + 4 * n, 4);
      v = is_signed ? static_cast<std::int64_t>(static_cast<std::int32_t>(u)) : static_cast<std::int64_t>(u);
    }
    out[n] = static_cast<float>(static_cast<double>(clean(v)) * slope + intercept);
  }
}

struct Slice {
  const FileFacts* file;
  glm::dvec3 position;  // ImagePositionPatient, mm
  double along = 0.0;   // position along the slice normal, mm
};

std::string position_text(const Slice& s) {
  return concat(s.along, " mm (", s.file->path.filename().string(), ", ImagePositionPatient ", s.position.x, "\\",
                s.position.y, "\\", s.position.z, ")");
}

Volume read_series(const FolderScan& scan, const std::string& uid, const std::vector<const FileFacts*>& files,
                   const VolumeReadOptions& options, std::string& component_type) {
  const fs::path& dir = scan.dir;
  const std::string series = concat(dir.string(), ": series ", uid.empty() ? "(no SeriesInstanceUID)" : uid);
  for (const FileFacts* f : files) {
    if (!f->error.empty()) throw IoError(concat(f->path.string(), ": ", f->error));
  }
  if (!(options.slice_gap_tolerance > 0.0 && options.slice_gap_tolerance < 0.5)) {
    throw InvalidInput(concat("slice_gap_tolerance is ", options.slice_gap_tolerance, "; expected a fraction in (0, 0.5)"));
  }

  // 1. What every slice must share.
  const FileFacts& first = *files.front();
  auto require_us = [&](const FileFacts& f, std::uint32_t t, const char* name) {
    const std::optional<int> v = f.us(t);
    if (!v) throw InvalidInput(concat(f.path.string(), ": has no ", name, " ", tag_name(t)));
    return *v;
  };
  auto require_numbers = [&](const FileFacts& f, std::uint32_t t, const char* name, std::size_t n) {
    const auto v = parse_numbers(f.text(t));
    if (!f.has(t)) throw InvalidInput(concat(f.path.string(), ": has no ", name, " ", tag_name(t)));
    if (!v || v->size() != n) {
      throw InvalidInput(concat(f.path.string(), ": ", name, " ", tag_name(t), " is \"", f.text(t), "\"; expected ", n,
                                " numbers"));
    }
    for (double x : *v) {
      if (!std::isfinite(x)) throw InvalidInput(concat(f.path.string(), ": ", name, " is not finite"));
    }
    return *v;
  };
  // What the files are (colour, multi-frame) before what they lack (geometry): the
  // first is the better message for a secondary capture or an enhanced image.
  for (const FileFacts* f : files) {
    const int spp = f->us(kSamplesPerPixel).value_or(1);
    if (spp != 1) {
      throw InvalidInput(concat(f->path.string(), ": has ", spp, " samples per pixel; expected one grey value (HU) per voxel"));
    }
    const std::string photometric = f->text(kPhotometric);
    if (!photometric.empty() && photometric != "MONOCHROME1" && photometric != "MONOCHROME2") {
      throw InvalidInput(concat(f->path.string(), ": photometric interpretation ", photometric, "; expected grey-scale (MONOCHROME2)"));
    }
    if (const auto n = parse_numbers(f->text(kFrames)); n && !n->empty() && (*n)[0] > 1) {
      throw InvalidInput(concat(f->path.string(), ": is a multi-frame image (", (*n)[0],
                                " frames); expected one slice per file (enhanced multi-frame DICOM is not supported)"));
    }
    // GDCM 3.0 follows the pointer to NumberOfFrames and aborts the process on an
    // assertion when that is missing (pydicom's rtdose_1frame.dcm, found by fuzzing).
    if (f->has(kFrameIncrementPointer) && !f->has(kFrames)) {
      throw InvalidInput(concat(f->path.string(), ": has a FrameIncrementPointer (0028,0009) but no NumberOfFrames "
                                "(0028,0008); expected a single-frame image without frame pointers"));
    }
    // The same for an RT Dose (GDCM reads its NumberOfFrames for the grid spacing).
    constexpr const char* kRtDose = "1.2.840.10008.5.1.4.1.1.481.2";
    if ((f->text(kSopClass) == kRtDose || f->text(kMediaStorageSop) == kRtDose) && !f->has(kFrames)) {
      throw InvalidInput(concat(f->path.string(), ": is an RT Dose without NumberOfFrames (0028,0008); expected a CT "
                                "slice (a dose grid is no HU volume)"));
    }
  }
  const int rows = require_us(first, kRows, "Rows");
  const int columns = require_us(first, kColumns, "Columns");
  const int bits = require_us(first, kBitsAllocated, "BitsAllocated");
  const std::vector<double> orientation = require_numbers(first, kOrientation, "ImageOrientationPatient", 6);
  const std::vector<double> pixel_spacing = require_numbers(first, kPixelSpacing, "PixelSpacing", 2);
  const int is_signed = first.us(kPixelRepresentation).value_or(0);
  for (const FileFacts* f : files) {
    if (require_us(*f, kRows, "Rows") != rows || require_us(*f, kColumns, "Columns") != columns ||
        require_us(*f, kBitsAllocated, "BitsAllocated") != bits || f->us(kPixelRepresentation).value_or(0) != is_signed) {
      throw InvalidInput(concat(series, ": mixes image sizes or pixel types (", first.path.filename().string(), " is ",
                                columns, " x ", rows, ", ", bits, " bits; ", f->path.filename().string(), " is ",
                                f->us(kColumns).value_or(0), " x ", f->us(kRows).value_or(0), ", ",
                                f->us(kBitsAllocated).value_or(0), " bits)"));
    }
    const std::vector<double> o = require_numbers(*f, kOrientation, "ImageOrientationPatient", 6);
    const std::vector<double> ps = require_numbers(*f, kPixelSpacing, "PixelSpacing", 2);
    for (int i = 0; i < 6; ++i) {
      if (std::abs(o[static_cast<std::size_t>(i)] - orientation[static_cast<std::size_t>(i)]) > 1e-4) {
        throw InvalidInput(concat(series, ": slices have different orientations (", first.path.filename().string(),
                                  " and ", f->path.filename().string(), "); expected one stack"));
      }
    }
    if (std::abs(ps[0] - pixel_spacing[0]) > 1e-6 || std::abs(ps[1] - pixel_spacing[1]) > 1e-6) {
      throw InvalidInput(concat(series, ": slices have different PixelSpacing (", first.path.filename().string(),
                                " and ", f->path.filename().string(), ")"));
    }
  }
  if (bits != 8 && bits != 16 && bits != 32) {
    throw InvalidInput(concat(first.path.string(), ": BitsAllocated is ", bits, "; expected 8, 16 or 32"));
  }
  if (!(pixel_spacing[0] > 0.0) || !(pixel_spacing[1] > 0.0)) {
    throw InvalidInput(concat(first.path.string(), ": PixelSpacing is ", pixel_spacing[0], "\\", pixel_spacing[1],
                              "; expected positive spacings in mm"));
  }
  for (const FileFacts* f : files) {
    for (std::uint32_t t : {kRescaleSlope, kRescaleIntercept}) {
      if (!f->has(t)) continue;
      const auto v = parse_numbers(f->text(t));
      if (!v || v->size() != 1 || !std::isfinite((*v)[0]) || (t == kRescaleSlope && (*v)[0] == 0.0)) {
        throw InvalidInput(concat(f->path.string(), ": ", t == kRescaleSlope ? "RescaleSlope" : "RescaleIntercept", " is \"",
                                  f->text(t), "\"; expected a finite", t == kRescaleSlope ? ", non-zero" : "", " number"));
      }
    }
  }
  const std::string modality = first.text(kModality);
  if (modality != "CT") {
    io_detail::warn(options, concat(series, " has modality ", modality.empty() ? "(none)" : modality,
                        ", not CT; its values are read as HU anyway"));
  }

  // 2. Orientation: row and column directions, the normal, and each slice along it.
  glm::dvec3 row(orientation[0], orientation[1], orientation[2]);
  glm::dvec3 col(orientation[3], orientation[4], orientation[5]);
  if (std::abs(glm::length(row) - 1.0) > 1e-3 || std::abs(glm::length(col) - 1.0) > 1e-3 ||
      std::abs(glm::dot(row, col)) > 1e-3) {
    throw InvalidInput(concat(first.path.string(), ": ImageOrientationPatient ", first.text(kOrientation),
                              " is not two orthogonal unit vectors"));
  }
  row = glm::normalize(row);
  col = glm::normalize(col - glm::dot(row, col) * row);  // remove the rounding of the decimal strings
  const glm::dvec3 normal = glm::cross(row, col);
  std::vector<Slice> slices;
  for (const FileFacts* f : files) {
    const std::vector<double> p = require_numbers(*f, kPosition, "ImagePositionPatient", 3);
    const glm::dvec3 position(p[0], p[1], p[2]);
    slices.push_back({f, position, glm::dot(position, normal)});
  }
  std::stable_sort(slices.begin(), slices.end(), [](const Slice& a, const Slice& b) { return a.along < b.along; });
  const std::size_t n = slices.size();

  // 3. Gaps between positions.
  double dz = 1.0;
  bool resample = false;
  std::vector<double> gaps;
  for (std::size_t k = 0; k + 1 < n; ++k) {
    const double gap = slices[k + 1].along - slices[k].along;
    if (gap < 1e-4) {
      throw InvalidInput(concat(series, ": two slices at the same position along the normal: ", position_text(slices[k]),
                                " and ", position_text(slices[k + 1]), "; expected one slice per position"));
    }
    gaps.push_back(gap);
  }
  if (n == 1) {
    const auto between = parse_numbers(first.text(kSpacingBetweenSlices));
    const auto thickness = parse_numbers(first.text(kSliceThickness));
    const char* source = "nothing (1 mm assumed)";
    if (between && (*between)[0] > 0.0 && std::isfinite((*between)[0])) {
      dz = (*between)[0];
      source = "SpacingBetweenSlices";
    } else if (thickness && (*thickness)[0] > 0.0 && std::isfinite((*thickness)[0])) {
      dz = (*thickness)[0];
      source = "SliceThickness";
    }
    io_detail::warn(options, concat(series, " has a single slice; its z spacing (", dz, " mm) comes from ", source));
  } else {
    std::vector<double> sorted = gaps;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    double median = sorted[sorted.size() / 2];
    if (sorted.size() % 2 == 0) {
      median = 0.5 * (median + *std::max_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2)));
    }
    const double tolerance = options.slice_gap_tolerance * median;
    std::vector<std::size_t> uneven;
    for (std::size_t k = 0; k < gaps.size(); ++k) {
      if (std::abs(gaps[k] - median) > tolerance) uneven.push_back(k);
    }
    // Slices must also lie on one line along the normal (no gantry tilt, no shear).
    for (std::size_t k = 1; k < n; ++k) {
      const glm::dvec3 off = slices[k].position - slices[0].position - (slices[k].along - slices[0].along) * normal;
      if (glm::length(off) > std::max(1e-3, tolerance)) {
        throw InvalidInput(concat(series, ": slice ", position_text(slices[k]), " is offset ", glm::length(off),
                                  " mm sideways from the stack through ", position_text(slices[0]),
                                  "; tilted or sheared stacks (gantry tilt) are not supported"));
      }
    }
    if (!uneven.empty()) {
      std::string list;
      for (std::size_t i = 0; i < std::min<std::size_t>(uneven.size(), 4); ++i) {
        const std::size_t k = uneven[i];
        list += concat(i ? "; " : "", "gap ", gaps[k], " mm between ", position_text(slices[k]), " and ",
                       position_text(slices[k + 1]));
      }
      if (uneven.size() > 4) list += concat("; and ", uneven.size() - 4, " more");
      if (!options.resample_uneven_slices) {
        throw InvalidInput(concat(series, ": slices are not evenly spaced along the normal (median gap ", median,
                                  " mm, tolerance ", tolerance, " mm): ", list,
                                  ". A slice may be missing or moved; resampling onto a uniform grid "
                                  "(resample_uneven_slices) reads it anyway"));
      }
      resample = true;
      dz = median;
      io_detail::warn(options, concat(series, ": uneven slice gaps (", list, "); resampled linearly along the normal onto a uniform ",
                          median, " mm grid"));
    } else {
      dz = (slices.back().along - slices.front().along) / static_cast<double>(n - 1);
    }
  }

  // 4. Memory, then the pixels.
  const std::size_t per_slice = static_cast<std::size_t>(rows) * static_cast<std::size_t>(columns);
  std::size_t out_slices = n;
  if (resample) {
    out_slices = static_cast<std::size_t>(std::floor((slices.back().along - slices.front().along) / dz + 0.5)) + 1;
  }
  const glm::ivec3 dims(columns, rows, static_cast<int>(std::min<std::size_t>(out_slices, 1u << 20)));
  std::uint64_t bytes = static_cast<std::uint64_t>(per_slice) * n * sizeof(float);
  if (resample) bytes += static_cast<std::uint64_t>(per_slice) * out_slices * sizeof(float);
  io_detail::check_memory(dir, dims, bytes, io_detail::read_limit(options));

  std::vector<float> samples(per_slice * n);
  for (std::size_t k = 0; k < n; ++k) read_slice(*slices[k].file, rows, columns, samples.data() + k * per_slice);
  if (resample) {
    std::vector<float> out(per_slice * out_slices);
    std::size_t k = 0;
    for (std::size_t j = 0; j < out_slices; ++j) {
      const double t = slices.front().along + static_cast<double>(j) * dz;
      while (k + 2 < n && slices[k + 1].along < t) ++k;
      const double w = std::clamp((t - slices[k].along) / (slices[k + 1].along - slices[k].along), 0.0, 1.0);
      const float* a = samples.data() + k * per_slice;
      const float* b = samples.data() + (k + 1) * per_slice;
      float* o = out.data() + j * per_slice;
      for (std::size_t i = 0; i < per_slice; ++i) {
        o[i] = static_cast<float>(static_cast<double>(a[i]) + w * (static_cast<double>(b[i]) - static_cast<double>(a[i])));
      }
    }
    samples = std::move(out);
  }
  io_detail::check_finite(samples, dir, options);

  VolumeGeometry g;
  g.dims = glm::ivec3(columns, rows, static_cast<int>(out_slices));
  g.spacing = glm::dvec3(pixel_spacing[1], pixel_spacing[0], dz);  // PixelSpacing is row spacing \ column spacing
  g.origin = slices.front().position;
  g.direction = glm::dmat3(row, col, normal);
  g.validate(series);
  component_type = concat(is_signed ? "int" : "uint", bits);
  return Volume(g, std::move(samples));
}

}  // namespace

std::vector<DicomSeriesInfo> list_dicom_series(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw IoError(concat(dir.string(), ": not a folder"));
  return describe(group_series(scan_folder(dir)));
}

namespace io_detail {

Volume read_dicom_volume(const fs::path& path, const VolumeReadOptions& options, VolumeInfo* info) {
  // GDCM's own warnings (for example on every ACR-NEMA file) go to stderr unasked;
  // colonray reports what matters itself.
  gdcm::Trace::WarningOff();
  std::error_code ec;
  const bool is_dir = fs::is_directory(path, ec);
  fs::path dir = is_dir ? path : path.parent_path();
  if (dir.empty()) dir = ".";
  std::string wanted = options.series_uid;
  if (!is_dir) {
    // A single .dcm names its series.
    const FileFacts f = scan_file(path);
    if (!f.dicom) {
      throw IoError(concat(path.string(), ": not a DICOM file (no \"DICM\" marker and no ACR-NEMA image elements)"));
    }
    if (!f.error.empty()) throw IoError(concat(path.string(), ": ", f.error));
    // Well-formed but not an image (a report, a plan, a DICOMDIR): bad input, not a failure to read.
    if (!f.has_pixel_data) throw InvalidInput(concat(path.string(), ": ", skip_reason(f), "; expected a DICOM image"));
    const std::string uid = f.text(kSeriesUid);
    if (!wanted.empty() && wanted != uid) {
      throw InvalidInput(concat(path.string(), ": belongs to series ", uid, ", not to the requested series ", wanted));
    }
    wanted = uid;
  }
  const FolderScan scan = scan_folder(dir);
  if (scan.images.empty()) no_images(scan);
  warn_skipped(scan, options);
  const auto groups = group_series(scan);
  const std::vector<DicomSeriesInfo> series = describe(groups);
  if (info) info->series = series;
  if (wanted.empty() && groups.size() > 1) {
    if (info) {
      info->has_volume = false;
      return Volume();
    }
    throw InvalidInput(concat(dir.string(), ": holds ", groups.size(), " DICOM series; choose one by its UID (series_uid):",
                              list_for_message(series)));
  }
  const auto it = wanted.empty() ? groups.begin() : groups.find(wanted);
  if (it == groups.end()) {
    throw InvalidInput(concat(dir.string(), ": has no series ", wanted, "; it holds:", list_for_message(series)));
  }
  std::string component_type;
  Volume volume;
  try {
    volume = read_series(scan, it->first, it->second, options, component_type);
  } catch (const InvalidInput& e) {
    // A gap may be a slice that was skipped as damaged: say so beside the gap.
    if (scan.skipped.empty()) throw;
    throw InvalidInput(concat(e.what(), skipped_note(scan)));
  }
  if (info) {
    info->series_uid = it->first;
    info->component_type = component_type;
  }
  return volume;
}

}  // namespace io_detail

std::string new_dicom_uid() {
  gdcm::UIDGenerator generator;
  const char* uid = generator.Generate();
  if (uid == nullptr) throw InternalError("GDCM could not generate a UID");
  return std::string(uid);
}

namespace {

void check_uid(const std::string& uid, const char* what) {
  const bool ok = !uid.empty() && uid.size() <= 64 && uid.front() != '.' && uid.back() != '.' &&
                  std::all_of(uid.begin(), uid.end(), [](char c) { return (c >= '0' && c <= '9') || c == '.'; });
  if (!ok) throw InvalidInput(concat(what, " \"", uid, "\" is not a DICOM UID (digits and dots, at most 64 characters)"));
}

// Replaces (or adds) a string element; DICOM values have even lengths (UI pads with NUL).
void put(gdcm::DataSet& ds, std::uint16_t group, std::uint16_t element, gdcm::VR vr, std::string value) {
  if (value.size() % 2) value += (vr == gdcm::VR::UI) ? '\0' : ' ';
  gdcm::DataElement de(gdcm::Tag(group, element));
  de.SetVR(vr);
  de.SetByteValue(value.data(), static_cast<std::uint32_t>(value.size()));
  ds.Replace(de);
}

std::string decimal(double v) {
  std::ostringstream s;
  s << std::setprecision(10) << v;
  std::string text = s.str();
  if (text.size() > 16) {  // DS holds at most 16 characters
    s.str("");
    s << std::setprecision(8) << v;
    text = s.str();
  }
  return text;
}

}  // namespace

void write_dicom_series(const Volume& volume, const fs::path& dir_in, const DicomWriteOptions& options) {
  fs::path dir = dir_in;
  if (!dir.has_filename()) dir = dir.parent_path();
  if (volume.empty()) throw InvalidInput(concat(dir.string(), ": the volume to write is empty"));
  const VolumeGeometry& g = volume.geometry();
  if (g.dims.x > 65535 || g.dims.y > 65535 || g.dims.z > 99999) {
    throw InvalidInput(concat(dir.string(), ": ", g.dims.x, " x ", g.dims.y, " x ", g.dims.z,
                              " voxels do not fit a DICOM series (at most 65535 x 65535 x 99999)"));
  }
  if (!(options.rescale_slope > 0.0) || !std::isfinite(options.rescale_slope) || !std::isfinite(options.rescale_intercept)) {
    throw InvalidInput(concat(dir.string(), ": rescale slope ", options.rescale_slope, " and intercept ",
                              options.rescale_intercept, "; expected a positive, finite slope and a finite intercept"));
  }
  const glm::dvec3 row = g.direction[0];
  const glm::dvec3 col = g.direction[1];
  const glm::dvec3 normal = glm::cross(row, col);
  if (std::abs(glm::length(row) - 1.0) > 1e-6 || std::abs(glm::length(col) - 1.0) > 1e-6 ||
      std::abs(glm::dot(row, col)) > 1e-6) {
    throw InvalidInput(concat(dir.string(), ": the x and y directions must be orthonormal for DICOM slices"));
  }
  if (std::abs(std::abs(glm::dot(g.direction[2], normal)) - 1.0) > 1e-6) {
    throw InvalidInput(concat(dir.string(), ": the z direction must be along ±(x × y) for a DICOM stack "
                              "(sheared volumes cannot be written as slices)"));
  }
  const std::string series_uid = options.series_uid.empty() ? new_dicom_uid() : options.series_uid;
  const std::string study_uid = options.study_uid.empty() ? new_dicom_uid() : options.study_uid;
  const std::string frame_uid = new_dicom_uid();
  check_uid(series_uid, "series UID");
  check_uid(study_uid, "study UID");
  if (options.file_prefix.find('/') != std::string::npos) {
    throw InvalidInput(concat("file prefix \"", options.file_prefix, "\" must not contain '/'"));
  }

  // Stored values first: a non-finite sample fails before any file exists.
  const std::size_t per_slice = static_cast<std::size_t>(g.dims.x) * static_cast<std::size_t>(g.dims.y);
  std::vector<std::int16_t> stored(volume.size());
  for (std::size_t n = 0; n < stored.size(); ++n) {
    const double v = volume.samples()[n];
    if (!std::isfinite(v)) throw InvalidInput(concat(dir.string(), ": sample ", n, " is ", v, "; DICOM needs finite values"));
    stored[n] = static_cast<std::int16_t>(std::clamp(std::round((v - options.rescale_intercept) / options.rescale_slope),
                                                     -32768.0, 32767.0));
  }

  // File number of each slice: z order, or a seeded permutation (Fisher–Yates).
  std::vector<int> number(static_cast<std::size_t>(g.dims.z));
  std::iota(number.begin(), number.end(), 0);
  if (options.shuffle_file_names) {
    Rng rng(options.shuffle_seed);
    for (std::size_t i = number.size(); i > 1; --i) {
      const std::size_t j = static_cast<std::size_t>(rng.next_u64() % i);
      std::swap(number[i - 1], number[j]);
    }
  }

  io_detail::StagingFolder staging(dir);
  std::vector<std::string> names;
  const double thickness = options.slice_thickness.value_or(g.spacing.z);
  for (int k = 0; k < g.dims.z; ++k) {
    const glm::dvec3 position = g.world_from_voxel(glm::dvec3(0.0, 0.0, static_cast<double>(k)));
    gdcm::ImageWriter writer;
    gdcm::Image& image = writer.GetImage();
    image.SetNumberOfDimensions(2);
    const unsigned int image_dims[2] = {static_cast<unsigned>(g.dims.x), static_cast<unsigned>(g.dims.y)};
    image.SetDimensions(image_dims);
    image.SetPixelFormat(gdcm::PixelFormat::INT16);
    image.SetPhotometricInterpretation(gdcm::PhotometricInterpretation::MONOCHROME2);
    image.SetTransferSyntax(gdcm::TransferSyntax::ExplicitVRLittleEndian);
    for (unsigned a = 0; a < 3; ++a) image.SetOrigin(a, position[static_cast<int>(a)]);
    const double cosines[6] = {row.x, row.y, row.z, col.x, col.y, col.z};
    image.SetDirectionCosines(cosines);
    image.SetSpacing(0, g.spacing.x);
    image.SetSpacing(1, g.spacing.y);
    image.SetSpacing(2, g.spacing.z);
    image.SetIntercept(options.rescale_intercept);
    image.SetSlope(options.rescale_slope);
    gdcm::DataElement pixels(gdcm::Tag(0x7FE0, 0x0010));
    pixels.SetVR(gdcm::VR::OW);
    pixels.SetByteValue(reinterpret_cast<const char*>(stored.data() + static_cast<std::size_t>(k) * per_slice),
                        static_cast<std::uint32_t>(per_slice * sizeof(std::int16_t)));
    image.SetDataElement(pixels);

    gdcm::DataSet& ds = writer.GetFile().GetDataSet();
    put(ds, 0x0008, 0x0016, gdcm::VR::UI, gdcm::MediaStorage::GetMSString(gdcm::MediaStorage::CTImageStorage));
    put(ds, 0x0008, 0x0018, gdcm::VR::UI, new_dicom_uid());
    put(ds, 0x0008, 0x0060, gdcm::VR::CS, options.modality);
    put(ds, 0x0008, 0x103E, gdcm::VR::LO, options.description);
    put(ds, 0x0010, 0x0020, gdcm::VR::LO, "colonray");
    put(ds, 0x0018, 0x0050, gdcm::VR::DS, decimal(thickness));
    put(ds, 0x0020, 0x000D, gdcm::VR::UI, study_uid);
    put(ds, 0x0020, 0x000E, gdcm::VR::UI, series_uid);
    put(ds, 0x0020, 0x0052, gdcm::VR::UI, frame_uid);
    put(ds, 0x0020, 0x0013, gdcm::VR::IS, std::to_string(number[static_cast<std::size_t>(k)] + 1));
    put(ds, 0x0028, 0x0004, gdcm::VR::CS, "MONOCHROME2");
    put(ds, 0x0028, 0x1054, gdcm::VR::LO, "HU");

    std::ostringstream name;
    name << options.file_prefix << std::setw(4) << std::setfill('0') << number[static_cast<std::size_t>(k)] << ".dcm";
    writer.SetFileName((staging.path() / name.str()).c_str());
    if (!writer.Write()) throw IoError(concat((dir / name.str()).string(), ": GDCM cannot write the slice"));
    names.push_back(name.str());
  }
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    throw IoError(concat(dir.string(), ": cannot create the folder", ec ? ": " + ec.message() : std::string()));
  }
  std::sort(names.begin(), names.end());
  staging.commit(names, dir);
}

}  // namespace colonray
