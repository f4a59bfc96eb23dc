// Step 1 of reading a DICOM series (dicom_series.cpp):
// Every file of the folder is walked element by element (DICOM PS3.5 section 7):
// each length is checked against the file (or the enclosing item), sequences and
// encapsulated pixel data are followed to their delimiters, and the few top-level
// values the series needs are kept. Why by hand: Debian's GDCM 3.0 aborts the
// process (assertions left on) on a file cut inside its header, and reads a file
// cut inside its pixel data with the missing pixels as zeros (both measured), and
// gdcm::Scanner walks files the same way. The walk reads element headers only
// (values are skipped by seeking), so listing a big folder stays cheap.
#include "src/io/dicom_elements.h"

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

namespace colonray::dicom_detail {

namespace fs = std::filesystem;

namespace {

constexpr std::array kKeptTags = {kSopClass,     kModality,        kSeriesDescription,   kSliceThickness,
                                  kSpacingBetweenSlices, kSeriesUid, kPosition,        kOrientation,
                                  kSamplesPerPixel, kPhotometric,  kFrames, kFrameIncrementPointer, kRows,
                                  kColumns,      kPixelSpacing,    kBitsAllocated,     kBitsStored,
                                  kPixelRepresentation, kRescaleIntercept, kRescaleSlope};

// GDCM reads an explicit-VR element with this tag as Pixel Data running to the end of the
// file (a repair for one broken writer), whatever its header says.
constexpr std::uint32_t kBrokenPixelData = tag(0x00FF, 0x4AA5);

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

}  // namespace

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

namespace {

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
      // Before the header is read: the data set reads an undefined VR as UN (long form).
      unsigned char e[6];
      read(pos, e, 6);
      const char meta_vr[2] = {static_cast<char>(e[4]), static_cast<char>(e[5])};
      if (!standard_vr(meta_vr)) {
        fail(tag(0x0002, static_cast<std::uint16_t>(e[2] | (e[3] << 8))), pos,
             concat("has the value representation \"", std::string(meta_vr, 2),
                    "\", which the standard does not define (malformed file meta information)"));
      }
      const Header h = header(pos, size_, true, true);
      if (h.undefined) fail(h.tag, pos, "has an undefined length in the file meta information");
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
    jpeg2000_ = syntax == "1.2.840.10008.1.2.4.90" || syntax == "1.2.840.10008.1.2.4.91" ||
                syntax == "1.2.840.10008.1.2.4.92" || syntax == "1.2.840.10008.1.2.4.93";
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
    bool unknown_vr = false;  // explicit VR outside the standard's list: read as UN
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
      // GDCM takes VR bytes outside the printable range for a damaged element and
      // re-reads the whole data set in its mixed explicit/implicit mode, which takes other
      // bytes for lengths (and allocates them); printable ones it reads as UN. Neither is
      // a standard VR: both are refused.
      if (h.vr[0] < 'A' || h.vr[0] > 'Z' || h.vr[1] < 'A' || h.vr[1] > 'Z') {
        fail(h.tag, pos, "has no valid value representation (malformed file)");
      }
      if (h.tag == kBrokenPixelData) {
        fail(h.tag, pos, "is the pixel data tag of a broken writer, which GDCM reads as the rest of the file");
      }
      // A VR the standard does not define is read as UN, with the 32-bit length of the
      // long form (PS3.5 6.2, and what GDCM does): reading its 16-bit form would put
      // every later element somewhere other than where GDCM reads it.
      h.unknown_vr = !standard_vr(h.vr);
      static constexpr const char* kLong[] = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ",
                                              "SV", "UC", "UN", "UR", "UT", "UV"};
      const bool long_form = h.unknown_vr || std::any_of(std::begin(kLong), std::end(kLong), [&](const char* v) {
                               return v[0] == h.vr[0] && v[1] == h.vr[1];
                             });
      if (long_form) {
        if (pos + 12 > end) throw IoError(concat("truncated: an element header at byte ", pos, " is cut off"));
        read(pos + 8, b + 8, 4);
        h.length = u32(b + 8, little);
        h.value_pos = pos + 12;
      } else {
        h.length = u16(b + 6, little);
        h.value_pos = pos + 8;
        // GDCM's repair of a Siemens writer: a UL of private group 0009 claiming 6
        // bytes holds 4.
        if ((h.tag >> 16) == 0x0009 && h.length == 6 && h.vr[0] == 'U' && h.vr[1] == 'L') h.length = 4;
      }
    } else {
      h.length = u32(b + 4, little);
      h.value_pos = pos + 8;
      if (!explicit_vr && !item_tag) {
        // GDCM's repairs of two writers' implicit-VR lengths, mirrored so that the walk
        // and GDCM's read agree on where every element starts: 13 bytes are read as 10
        // (a GE workstation) except in Manufacturer and InstitutionName (which Theralys
        // wrote with 13), and one Papyrus element's length is replaced by 202.
        if (h.length == 13 && h.tag != tag(0x0008, 0x0070) && h.tag != tag(0x0008, 0x0080)) h.length = 10;
        if (h.tag == tag(0x031E, 0x0324) && h.length == 0x31F031C) h.length = 202;
      }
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
      const bool un = (explicit_vr && ((h.vr[0] == 'U' && h.vr[1] == 'N') || h.unknown_vr));
      // GDCM asserts that Pixel Data, at any depth, is OB, OW or UN.
      if (explicit_vr && h.tag == kPixelData && !un && !(h.vr[0] == 'O' && (h.vr[1] == 'B' || h.vr[1] == 'W'))) {
        fail(h.tag, pos, concat("has the value representation ", std::string(h.vr, 2),
                                "; expected OB or OW (malformed file)"));
      }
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
          pos = fragments(h.value_pos, end, true);
        } else {
          if (!native_) fail(h.tag, pos, "is not encapsulated in a compressed transfer syntax (malformed file)");
          f_.pixel_bytes = h.length;
          pos = h.value_pos + h.length;
        }
        continue;
      }
      // Nested Pixel Data of undefined length (an icon's) is encapsulated for GDCM
      // whatever its VR: walked as fragments, whose lengths must be defined, not as
      // sequence items.
      if (h.tag == kPixelData && h.undefined) {
        pos = fragments(h.value_pos, end, false);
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

  // Encapsulated pixel data: items of defined length up to the sequence delimiter. The
  // image's own (`image`) has its first frame's JPEG 2000 size read.
  std::uint64_t fragments(std::uint64_t pos, std::uint64_t end, bool image) {
    int items = 0;
    for (;;) {
      if (pos + 8 > end) throw IoError("truncated: the encapsulated pixel data has no sequence delimiter");
      const Header h = header(pos, end, false, true);
      if (h.tag == kSequenceEnd) return h.value_pos;
      if (h.tag != kItem || h.undefined) fail(h.tag, pos, "is not a pixel data fragment (malformed file)");
      // Item 0 is the basic offset table; item 1 starts the first frame.
      if (++items == 2 && image) {
        codestream_size(h.value_pos, h.length);
        if (jpeg2000_) gdcm_marker_walk(h.value_pos, h.length);
      }
      pos = h.value_pos + h.length;
    }
  }

  // The SIZ marker of a JPEG 2000 codestream (ISO 15444-1 A.5.1: SOC, SIZ, Lsiz, Rsiz,
  // Xsiz, Ysiz, XOsiz, YOsiz, ..., Csiz), bare or inside a JP2 file, found in the first
  // 4 KB of the fragment.
  void codestream_size(std::uint64_t pos, std::uint64_t length) {
    const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(length, 4096));
    if (n < 42) return;
    std::string bytes(n, '\0');
    read(pos, bytes.data(), n);
    const std::size_t at = bytes.find(std::string("\xFF\x4F\xFF\x51", 4));
    if (at == std::string::npos || at + 42 > n) return;
    const auto* b = reinterpret_cast<const unsigned char*>(bytes.data()) + at + 4;
    auto be32 = [&](std::size_t o) {
      return (std::uint32_t{b[o]} << 24) | (std::uint32_t{b[o + 1]} << 16) | (std::uint32_t{b[o + 2]} << 8) | b[o + 3];
    };
    const std::uint32_t x = be32(4), y = be32(8), x0 = be32(12), y0 = be32(16);
    f_.j2k_width = x > x0 ? x - x0 : 0;
    f_.j2k_height = y > y0 ? y - y0 : 0;
    f_.j2k_components = (std::uint32_t{b[36]} << 8) | b[37];
  }

  // GDCM's JPEG 2000 codec walks the first fragment's marker segments itself (to tell a
  // lossless codestream from a lossy one, after OpenJPEG has read the header): it steps
  // over each segment by the length the segment claims, stops only at SOD or at a COD,
  // and never checks that a step stays within the fragment (in a JP2 file it does not
  // even count the boxes it steps over), so a damaged length made it read far beyond the
  // fragment (a segmentation fault, found by fuzzing). The same walk here, byte for byte
  // as GDCM 3.0 makes it; a file whose walk would read outside the fragment is refused.
  void gdcm_marker_walk(std::uint64_t pos, std::uint64_t length) {
    const std::uint64_t limit = pos + length;
    auto bad = [&](std::uint64_t at) {
      throw IoError(concat("the JPEG 2000 codestream of the first fragment (at byte ", pos,
                           ") has a marker segment or box at byte ", at,
                           " that claims more bytes than the fragment holds (damaged)"));
    };
    auto bytes = [&](std::uint64_t at, std::size_t n) {
      if (at > limit || n > limit - at) bad(at);
      std::uint64_t v = 0;
      unsigned char b[8];
      read(at, b, n);
      for (std::size_t i = 0; i < n; ++i) v = (v << 8) | b[i];
      return v;
    };
    if (length == 0) return;  // GDCM skips an empty fragment
    // GDCM compares the first 13 bytes with the JP2 signature (12 bytes and the NUL that
    // ends its string).
    if (length < 13) {
      throw IoError(concat("the first JPEG 2000 fragment (at byte ", pos, ") holds only ", length,
                           " bytes (damaged)"));
    }
    // A bare codestream from `cur`, `size` bytes as GDCM counts them (wrapping as its
    // size_t does).
    auto codestream = [&](std::uint64_t cur, std::uint64_t size) {
      while (size >= 2) {
        const auto marker = static_cast<std::uint16_t>(bytes(cur, 2));
        cur += 2;
        size -= 2;
        const bool no_length = (marker >= 0xFF30 && marker <= 0xFF3F) || marker == 0xFF4F || marker == 0xFF93 ||
                               marker == 0xFFD9 || marker == 0xFF92;
        if (no_length) {
          if (marker == 0xFF93) return;  // SOD
          continue;
        }
        if (size < 2) return;
        const std::uint64_t l = bytes(cur, 2);
        cur += 2;
        size -= 2;
        if (l < 2) return;
        if (marker == 0xFF52) {  // COD: GDCM reads its bytes 4 and 9
          const std::uint64_t mct = bytes(cur + 4, 1);
          const std::uint64_t transformation = bytes(cur + 9, 1);
          if (mct > 1 || transformation != 1) return;
        }
        if (l - 2 > limit - std::min(cur, limit)) bad(cur);
        cur += l - 2;
        size -= l - 2;
      }
    };
    if (bytes(pos, 4) != 0x0000000C || bytes(pos + 4, 4) != 0x6A502020 || bytes(pos + 8, 4) != 0x0D0A870A ||
        bytes(pos + 12, 1) != 0) {
      codestream(pos, length);
      return;
    }
    // A JP2 file: boxes up to the contiguous codestream box (jp2c).
    std::uint64_t cur = pos;
    std::uint64_t size = length;
    while (size >= 4) {
      std::uint64_t box = bytes(cur, 4);
      cur += 4;
      size -= 4;
      if (size < 4) return;
      const std::uint64_t type = bytes(cur, 4);
      cur += 4;
      size -= 4;
      if (box == 1) {  // a 64-bit box length; GDCM asserts that it is there
        if (size < 8) bad(cur);
        box = bytes(cur, 8) - 8;
        cur += 8;
        size -= 8;
      }
      if (type == 0x6A703263) {  // jp2c
        if (box == 0) box = length - (cur - pos) + 8;
        if (box < 8) bad(cur);  // GDCM asserts
        codestream(cur, box - 8);
        return;
      }
      if (box < 8 || box - 8 > limit - cur) bad(cur);
      cur += box - 8;  // GDCM does not count these bytes off `size`
    }
  }

  static constexpr std::uint64_t kBlock = 1 << 16;

  fs::path path_;
  FileFacts& f_;
  std::ifstream in_;
  std::uint64_t size_ = 0;
  bool native_ = true;
  bool jpeg2000_ = false;  // a JPEG 2000 transfer syntax
  std::vector<char> block_;
  std::uint64_t block_start_ = 0;
};

}  // namespace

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
  // A JPEG 2000 codestream must describe the image the header describes.
  if (facts.encapsulated && facts.j2k_components != 0) {
    const std::uint32_t rows = static_cast<std::uint32_t>(facts.us(kRows).value_or(0));
    const std::uint32_t columns = static_cast<std::uint32_t>(facts.us(kColumns).value_or(0));
    const std::uint32_t samples = static_cast<std::uint32_t>(facts.us(kSamplesPerPixel).value_or(1));
    if (facts.j2k_width != columns || facts.j2k_height != rows || facts.j2k_components != samples) {
      facts.error = concat("its JPEG 2000 codestream describes a ", facts.j2k_width, " x ", facts.j2k_height,
                           " image with ", facts.j2k_components, " components, but the header says ", columns,
                           " columns x ", rows, " rows x ", samples, " samples (damaged or inconsistent)");
    }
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

}  // namespace colonray::dicom_detail
