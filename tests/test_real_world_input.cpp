// Real-world volume input: the third-party DICOM and NIfTI files Debian's python3-pydicom
// and python3-nibabel install, folders as scanners and archives export them (junk,
// reports, DICOMDIR, damaged files, several series), ACR-NEMA style files, NIfTI-2,
// and header transforms that must be refused before ITK sees them.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "src/io/dicom_series.h"
#include "src/io/volume_io.h"
#include "src/io/volume_io_internal.h"
#include "tests/cli_runner.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

namespace fs = std::filesystem;

const fs::path kPydicom = "/usr/lib/python3/dist-packages/pydicom/data/test_files";
const fs::path kNibabel = "/usr/lib/python3/dist-packages/nibabel/tests/data";

#define REQUIRE_DATA(folder, package)                                                                     \
  if (!fs::is_directory(folder)) GTEST_SKIP() << (folder).string() << " is missing: install Debian's " \
                                               << package << " (scripts/lib/common.sh lists it)"

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

void spit(const fs::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

struct Read {
  Volume volume;
  std::vector<std::string> warnings;
  std::string error;  // what() of the exception, empty if read
  bool invalid_input = false;
};

Read read(const fs::path& p, const std::string& series = {}) {
  Read r;
  VolumeReadOptions o;
  o.series_uid = series;
  o.warn = [&](const std::string& w) { r.warnings.push_back(w); };
  try {
    r.volume = read_volume(p, o);
  } catch (const InvalidInput& e) {
    r.error = e.what();
    r.invalid_input = true;
  } catch (const Error& e) {
    r.error = e.what();
  }
  return r;
}

// A small CT series written by colonray.
void write_series(const fs::path& dir, const std::string& uid, float value = 40.0f, int slices = 4) {
  VolumeGeometry g;
  g.dims = {6, 5, slices};
  g.spacing = {0.7, 0.8, 1.25};
  g.origin = {-20.0, 10.0, -300.0};
  Volume v(g, value);
  DicomWriteOptions o;
  o.series_uid = uid;
  o.file_prefix = "s" + uid.substr(uid.size() - 1) + "_";
  write_dicom_series(v, dir, o);
}

// One slice of a fresh series in `dir` (any of them), for tests that damage its bytes.
fs::path one_slice_of_a_series(const fs::path& dir, const std::string& uid) {
  write_series(dir, uid);
  fs::path slice;
  for (const fs::directory_entry& e : fs::directory_iterator(dir)) slice = e.path();
  return slice;
}

// --- pydicom's test files ---

TEST(RealWorldDicom, OneFileOfPydicomsFolderReadsItsSeriesDespiteTheOthers) {
  REQUIRE_DATA(kPydicom, "python3-pydicom");
  const Read r = read(kPydicom / "CT_small.dcm");
  ASSERT_TRUE(r.error.empty()) << r.error;
  const VolumeGeometry& g = r.volume.geometry();
  EXPECT_EQ(g.dims, glm::ivec3(128, 128, 1));
  EXPECT_NEAR(g.spacing.x, 0.661468, 1e-9);
  EXPECT_NEAR(g.spacing.y, 0.661468, 1e-9);
  EXPECT_NEAR(g.origin.x, -158.135803, 1e-9);
  EXPECT_NEAR(g.origin.y, -179.035797, 1e-9);
  EXPECT_NEAR(g.origin.z, -75.699997, 1e-9);
  // Stored values (pydicom's pixel_array) with RescaleIntercept -1024, slope 1.
  EXPECT_FLOAT_EQ(r.volume.at(0, 0, 0), 175.0f - 1024.0f);
  EXPECT_FLOAT_EQ(r.volume.at(1, 0, 0), 180.0f - 1024.0f);
  EXPECT_FLOAT_EQ(r.volume.at(20, 10, 0), 185.0f - 1024.0f);
  EXPECT_FLOAT_EQ(r.volume.at(127, 127, 0), 909.0f - 1024.0f);
  // Skipped files are named one per warning line, at most 8, then one summary line.
  std::size_t named = 0;
  bool summary = false;
  for (const std::string& w : r.warnings) {
    if (contains(w, ": skipped: ")) ++named;
    if (contains(w, "more files skipped")) summary = true;
  }
  EXPECT_EQ(named, 8u);
  EXPECT_TRUE(summary);
  EXPECT_LE(r.warnings.size(), 10u);  // 8 files, the summary, the single-slice note
}

TEST(RealWorldDicom, PydicomsFolderListsEverySeriesWithoutFailing) {
  REQUIRE_DATA(kPydicom, "python3-pydicom");
  const std::vector<DicomSeriesInfo> series = list_dicom_series(kPydicom);
  bool ct = false;
  bool mr = false;
  for (const DicomSeriesInfo& s : series) {
    // rtplan.dcm and its truncated copy: a plan, damaged or not, is no series of images.
    EXPECT_NE(s.uid, "1.2.333.444.55.6.7777.8888") << s.files << " files";
    if (s.uid == "1.3.6.1.4.1.5962.1.3.1.1.20040119072730.12322") ct = s.files == 1 && s.modality == "CT";
    if (s.uid == "1.3.6.1.4.1.5962.1.3.4.1.20040826185059.5457") mr = s.files == 9 && s.modality == "MR";
  }
  EXPECT_TRUE(ct);
  EXPECT_TRUE(mr);  // its truncated file stays in it
  // The folder itself holds many series: choosing is required, and the error lists them.
  const Read r = read(kPydicom);
  EXPECT_TRUE(r.invalid_input && contains(r.error, "DICOM series; choose one")) << r.error;
}

TEST(RealWorldDicom, EveryTransferSyntaxOfTheSameSliceGivesTheSameValues) {
  REQUIRE_DATA(kPydicom, "python3-pydicom");
  // pydicom's MR_small in native, big-endian, implicit, RLE, JPEG-LS and JPEG 2000 lossless
  // encodings: all the same 64 x 64 slice (pixel_array values: 905 at (0,0), 316 at row 10
  // column 20, 862 at (63,63)).
  for (const char* name : {"MR_small.dcm", "MR_small_bigendian.dcm", "MR_small_implicit.dcm", "MR_small_RLE.dcm",
                           "MR_small_jpeg_ls_lossless.dcm", "MR_small_jp2klossless.dcm", "MR_small_padded.dcm"}) {
    TempDir dir;
    fs::copy_file(kPydicom / name, dir.path() / name);
    const Read r = read(dir.path() / name);
    ASSERT_TRUE(r.error.empty()) << name << ": " << r.error;
    EXPECT_EQ(r.volume.dims(), glm::ivec3(64, 64, 1)) << name;
    EXPECT_EQ(r.volume.at(0, 0, 0), 905.0f) << name;
    EXPECT_EQ(r.volume.at(20, 10, 0), 316.0f) << name;
    EXPECT_EQ(r.volume.at(63, 63, 0), 862.0f) << name;
    EXPECT_NEAR(r.volume.geometry().spacing.x, 0.3125, 1e-12) << name;
  }
}

TEST(RealWorldDicom, DuplicatesAndDamagedSlicesOfASeriesAreRefusedNamingThem) {
  REQUIRE_DATA(kPydicom, "python3-pydicom");
  TempDir dir;
  for (const char* name : {"MR_small.dcm", "MR_small_implicit.dcm"}) fs::copy_file(kPydicom / name, dir.path() / name);
  Read r = read(dir.path());
  EXPECT_TRUE(r.invalid_input && contains(r.error, "two slices at the same position") &&
              contains(r.error, "MR_small.dcm") && contains(r.error, "MR_small_implicit.dcm"))
      << r.error;
  // A damaged file of the series stays in it (dropping it would lose a slice silently).
  fs::copy_file(kPydicom / "MR_truncated.dcm", dir.path() / "MR_truncated.dcm");
  r = read(dir.path() / "MR_small.dcm");
  EXPECT_TRUE(contains(r.error, "MR_truncated.dcm") && contains(r.error, "truncated")) << r.error;
}

// GDCM aborts the whole process on an assertion when a file meta element has a value
// representation the standard does not define, or is a sequence: such a file must be
// refused by colonray's walker, naming the element, before GDCM reads it.
TEST(RealWorldDicom, FileMetaElementsWithAnUndefinedVrOrASequenceAreRefusedBeforeGdcm) {
  TempDir dir;
  const fs::path slice = one_slice_of_a_series(dir.path(), "1.2.826.0.1.3680043.2.1143.77");
  const std::string bytes = slurp(slice);
  // (0002,0016) SourceApplicationEntityTitle, which GDCM's writer always puts in.
  const std::string source_title("\x02\x00\x16\x00" "AE", 6);
  const std::size_t at = bytes.find(source_title);
  ASSERT_NE(at, std::string::npos);
  ASSERT_LT(at, std::size_t{512}) << "not in the file meta information";
  ASSERT_TRUE(read(slice).error.empty()) << read(slice).error;
  // A damaged file is an I/O error naming the element, like any other damage the walker
  // finds (a truncated file, an impossible length).
  std::string damaged = bytes;
  damaged[at + 4] = 'Q';
  const fs::path undefined_vr = dir.path() / "meta_QE.dcm";
  spit(undefined_vr, damaged);
  Read r = read(undefined_vr);
  EXPECT_FALSE(r.invalid_input) << r.error;
  EXPECT_TRUE(contains(r.error, "meta_QE.dcm") && contains(r.error, "(0002,0016)") &&
              contains(r.error, "value representation \"QE\"")) << r.error;
  fs::remove(undefined_vr);
  // A sequence: the short AE header rewritten as SQ with a defined 32-bit length and an
  // empty value, which is valid DICOM encoding but not valid file meta information.
  const std::uint16_t old_length = static_cast<unsigned char>(bytes[at + 6]) |
                                   (static_cast<unsigned char>(bytes[at + 7]) << 8);
  std::string sequence = bytes.substr(0, at) + std::string("\x02\x00\x16\x00" "SQ\0\0\0\0\0\0", 12) +
                         bytes.substr(at + 8 + old_length);
  // The group length (0002,0000) at byte 132 no longer matches; the walker does not
  // rely on it, and neither does this test.
  const fs::path meta_sequence = dir.path() / "meta_SQ.dcm";
  spit(meta_sequence, sequence);
  r = read(meta_sequence);
  EXPECT_TRUE(contains(r.error, "meta_SQ.dcm") && contains(r.error, "(0002,0016)") && contains(r.error, "sequence"))
      << r.error;
}

// GDCM reads a VR the standard does not define as UN, with the 32-bit length of the long
// form. The walker read such an element with a 16-bit length, so the following elements
// lay elsewhere for it than for GDCM, whose mixed explicit/implicit fallback then took
// other bytes as a length of 2.4 GB and allocated it (found by fuzzing): the walker must
// read every element where GDCM reads it.
TEST(RealWorldDicom, UndefinedVrsOfTheDataSetAreWalkedAsUnWithA32BitLengthAsGdcmReadsThem) {
  TempDir dir;
  const fs::path slice = one_slice_of_a_series(dir.path(), "1.2.826.0.1.3680043.2.1143.78");
  const std::string bytes = slurp(slice);
  const std::size_t at = bytes.find(std::string("\x20\x00\x0D\x00" "UI", 6));  // StudyInstanceUID
  ASSERT_NE(at, std::string::npos);
  // (0019,1010) with the undefined VR "XY" in the long form: two reserved bytes, a 32-bit
  // length of 4, its 4 bytes.
  spit(slice, bytes.substr(0, at) + std::string("\x19\x00\x10\x10" "XY\0\0\x04\0\0\0" "abcd", 16) + bytes.substr(at));
  Read r = read(slice);
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.volume.dims(), glm::ivec3(6, 5, 4));
  EXPECT_EQ(r.volume.at(5, 4, 3), 40.0f);
  // The same element in the 16-bit form: GDCM takes its length for the reserved bytes and
  // reads a length of 1,684,234,849 from "abcd"; so does the walker, which refuses it as
  // more than the file holds.
  spit(slice, bytes.substr(0, at) + std::string("\x19\x00\x10\x10" "XY\x04\0" "abcd", 12) + bytes.substr(at));
  r = read(slice);
  EXPECT_TRUE(contains(r.error, slice.filename().string()) && contains(r.error, "(0019,1010)") &&
              contains(r.error, "claims 1684234849 bytes")) << r.error;
  // The fuzzer's file: (0018,9306) with the VR "HD" and a 16-bit length of 8; read as UN
  // its length is 0, and the next element then has no valid VR.
  fs::remove(slice);
  const fs::path found = dir.path() / "found.dcm";
  fs::copy_file(fs::path(COLONRAY_SOURCE_DIR) /
                    "tests/fuzz/regressions/dicom/unknown-vr-read-as-un-2.4-gb-fallback-length.dcm",
                found);
  r = read(found);
  EXPECT_TRUE(contains(r.error, "found.dcm") && contains(r.error, "(0000,3FE4)") &&
              contains(r.error, "no valid value representation")) << r.error;
}

// GDCM reads Pixel Data of undefined length inside a sequence item (an icon's) as
// encapsulated fragments whatever its VR, and allocates a fragment's length before
// reading it: the walker walks it as fragments too, whose lengths must be defined.
TEST(RealWorldDicom, NestedEncapsulatedPixelDataIsWalkedAsFragmentsAsGdcmReadsIt) {
  TempDir dir;
  const fs::path slice = one_slice_of_a_series(dir.path(), "1.2.826.0.1.3680043.2.1143.79");
  const std::string bytes = slurp(slice);
  const std::size_t at = bytes.find(std::string("\x20\x00\x0D\x00" "UI", 6));  // StudyInstanceUID
  ASSERT_NE(at, std::string::npos);
  // IconImageSequence (0088,0200), one item, Pixel Data of VR `vr` and undefined length
  // holding an empty offset table and one fragment whose length field is `fragment`.
  auto icon = [&](const char* vr, const std::string& fragment) {
    const std::string ff("\xFF\xFF\xFF\xFF", 4);
    std::string e = std::string("\x88\x00\x00\x02" "SQ\0\0", 8) + ff + std::string("\xFE\xFF\x00\xE0", 4) + ff +
                    std::string("\xE0\x7F\x10\x00", 4) + vr + std::string("\0\0", 2) + ff +
                    std::string("\xFE\xFF\x00\xE0\0\0\0\0", 8) + std::string("\xFE\xFF\x00\xE0", 4) + fragment +
                    "abcd" + std::string("\xFE\xFF\xDD\xE0\0\0\0\0", 8) +   // fragments end
                    std::string("\xFE\xFF\x0D\xE0\0\0\0\0", 8) +            // item end
                    std::string("\xFE\xFF\xDD\xE0\0\0\0\0", 8);             // sequence end
    spit(slice, bytes.substr(0, at) + e + bytes.substr(at));
    return read(slice);
  };
  for (const char* vr : {"OB", "UN"}) {
    Read r = icon(vr, std::string("\x04\0\0\0", 4));
    ASSERT_TRUE(r.error.empty()) << vr << ": " << r.error;
    EXPECT_EQ(r.volume.at(5, 4, 3), 40.0f) << vr;
    // A fragment of undefined length: GDCM would allocate 4 GiB for it.
    r = icon(vr, std::string("\xFF\xFF\xFF\xFF", 4));
    EXPECT_TRUE(contains(r.error, "(FFFE,E000)") && contains(r.error, "not a pixel data fragment")) << vr << ": "
                                                                                                      << r.error;
  }
}

// GDCM's JPEG 2000 codec steps over the first fragment's marker segments by the lengths
// they claim, up to SOD, without checking that they stay within the fragment: a segment
// claiming more bytes than remain made it read far beyond (a segmentation fault, found by
// fuzzing). The walker makes the same walk and refuses such a file.
TEST(RealWorldDicom, Jpeg2000MarkerSegmentsBeyondTheFirstFragmentAreRefusedBeforeGdcm) {
  REQUIRE_DATA(kPydicom, "python3-pydicom");
  const std::string bytes = slurp(kPydicom / "MR_small_jp2klossless.dcm");
  const std::size_t soc = bytes.find(std::string("\xFF\x4F\xFF\x51", 4));
  const std::size_t sot = bytes.find(std::string("\xFF\x90\x00\x0A", 4), soc);  // SOT, 10 bytes
  ASSERT_NE(sot, std::string::npos);
  TempDir dir;
  const fs::path slice = dir.path() / "j2k.dcm";
  spit(slice, bytes);
  Read r = read(slice);
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.volume.at(20, 10, 0), 316.0f);
  // SOD (after SOT's 10 bytes) becomes a marker with a length: GDCM walks on into the
  // compressed data, whose bytes it then takes for markers and lengths.
  std::string damaged = bytes;
  damaged[sot + 12 + 1] = '\x64';  // FF93 -> FF64 (COM)
  damaged[sot + 14] = '\xFF';      // claiming 65,535 bytes
  damaged[sot + 15] = '\xFF';
  spit(slice, damaged);
  r = read(slice);
  EXPECT_TRUE(contains(r.error, "j2k.dcm") && contains(r.error, "JPEG 2000 codestream of the first fragment") &&
              contains(r.error, "claims more bytes than the fragment holds")) << r.error;
  // The fuzzer's file (a mutation of a CQ500 slice).
  fs::copy_file(fs::path(COLONRAY_SOURCE_DIR) / "tests/fuzz/regressions/dicom/jpeg2000-marker-segment-beyond-the-fragment.dcm",
                slice, fs::copy_options::overwrite_existing);
  r = read(slice);
  EXPECT_TRUE(contains(r.error, "claims more bytes than the fragment holds")) << r.error;
}

// GDCM repairs an implicit-VR length of 13 to 10 (a GE workstation's files) except in
// Manufacturer and InstitutionName; the walker must step over the same 10 bytes, or it
// walks into the middle of the next element.
TEST(RealWorldDicom, ImplicitVrLengthsOf13AreWalkedAsTheTenBytesGdcmReads) {
  REQUIRE_DATA(kPydicom, "python3-pydicom");
  const std::string bytes = slurp(kPydicom / "MR_small_implicit.dcm");
  // The first data set element after the file meta information: SpecificCharacterSet or
  // ImageType, (0008,0005) or (0008,0008).
  std::size_t at = std::string::npos;
  for (const char* first : {"\x08\x00\x05\x00", "\x08\x00\x08\x00"}) {
    const std::size_t p = bytes.find(std::string(first, 4), 132);
    if (p != std::string::npos && p < at) at = p;
  }
  ASSERT_NE(at, std::string::npos);
  TempDir dir;
  const fs::path slice = dir.path() / "ge13.dcm";
  // (0009,1010) claims 13 bytes, holds 10, and the file goes on after the 10.
  spit(slice, bytes.substr(0, at) + std::string("\x09\x00\x10\x10\x0D\0\0\0", 8) + "0123456789" + bytes.substr(at));
  Read r = read(slice);
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.volume.at(20, 10, 0), 316.0f);
  // Manufacturer keeps its 13 bytes.
  spit(slice, bytes.substr(0, at) + std::string("\x08\x00\x70\x00\x0D\0\0\0", 8) + "GE MEDICAL S " + bytes.substr(at));
  r = read(slice);
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.volume.at(20, 10, 0), 316.0f);
}

TEST(RealWorldDicom, ColourMultiFrameAndSegmentationsAreRefusedAsBadInput) {
  REQUIRE_DATA(kPydicom, "python3-pydicom");
  struct Case {
    const char* file;
    const char* says;
  };
  for (const Case& c : {Case{"SC_rgb_rle.dcm", "3 samples per pixel"}, Case{"rtdose.dcm", "multi-frame image (15 frames)"},
                        Case{"image_dfl.dcm", "deflated"},
                        // GDCM alone aborts the process on this one (found by fuzzing)
                        Case{"rtdose_1frame.dcm", "FrameIncrementPointer (0028,0009) but no NumberOfFrames"}}) {
    TempDir dir;
    fs::copy_file(kPydicom / c.file, dir.path() / c.file);
    const Read r = read(dir.path() / c.file);
    EXPECT_TRUE(contains(r.error, c.file) && contains(r.error, c.says)) << c.file << ": " << r.error;
  }
  TempDir dir;
  fs::copy_file(kPydicom / "test-SR.dcm", dir.path() / "test-SR.dcm");
  const Read r = read(dir.path() / "test-SR.dcm");
  EXPECT_TRUE(r.invalid_input && contains(r.error, "not an image") && contains(r.error, "1.2.840.10008.5.1.4.1.1.88.33"))
      << r.error;
}

// --- folders as archives hold them ---

TEST(RealWorldDicom, JunkReportsDicomdirAndDamagedFilesAreSkippedOneWarningEach) {
  REQUIRE_DATA(kPydicom, "python3-pydicom");
  TempDir dir;
  write_series(dir.path(), "1.2.826.0.1.3680043.2.1125.7");
  spit(dir.path() / "notes.txt", "exported by a PACS\n");
  fs::copy_file(kPydicom / "test-SR.dcm", dir.path() / "report.dcm");
  fs::copy_file(kPydicom / "dicomdirtests" / "DICOMDIR", dir.path() / "DICOMDIR");
  // A slice of another series cut before its SeriesInstanceUID.
  spit(dir.path() / "cut.dcm", slurp(kPydicom / "CT_small.dcm").substr(0, 400));
  const Read r = read(dir.path());
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.volume.dims(), glm::ivec3(6, 5, 4));
  EXPECT_FLOAT_EQ(r.volume.at(3, 2, 1), 40.0f);
  ASSERT_EQ(r.warnings.size(), 4u);
  auto warned = [&](const std::string& file, const std::string& why) {
    for (const std::string& w : r.warnings) {
      if (contains(w, file + ": skipped: ") && contains(w, why)) return true;
    }
    return false;
  };
  EXPECT_TRUE(warned("notes.txt", "not a DICOM file"));
  EXPECT_TRUE(warned("report.dcm", "not an image (SOP class 1.2.840.10008.5.1.4.1.1.88.33"));
  EXPECT_TRUE(warned("DICOMDIR", "DICOMDIR (media directory): not followed"));
  EXPECT_TRUE(warned("cut.dcm", "truncated"));
  // Many skipped files: 8 lines, then one with the count.
  for (int i = 0; i < 12; ++i) spit(dir.path() / concat("junk", i, ".bin"), "junk");
  const Read many = read(dir.path());
  ASSERT_TRUE(many.error.empty()) << many.error;
  ASSERT_EQ(many.warnings.size(), 9u);
  EXPECT_TRUE(contains(many.warnings[8], "8 more files skipped (16 of 20 files")) << many.warnings[8];
}

TEST(RealWorldDicom, AFileNamesItsSeriesAndSeriesPicksAmongSeveral) {
  TempDir dir;
  write_series(dir.path(), "1.2.826.0.1.3680043.2.1125.1", 10.0f, 3);
  write_series(dir.path(), "1.2.826.0.1.3680043.2.1125.2", 20.0f, 5);
  spit(dir.path() / "junk.dcm", "DICM but not really");
  Read r = read(dir.path());
  EXPECT_TRUE(r.invalid_input && contains(r.error, "holds 2 DICOM series")) << r.error;
  r = read(dir.path(), "1.2.826.0.1.3680043.2.1125.2");
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.volume.dims().z, 5);
  EXPECT_FLOAT_EQ(r.volume.at(0, 0, 0), 20.0f);
  r = read(dir.path() / "s1_0001.dcm");
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.volume.dims().z, 3);
  EXPECT_FLOAT_EQ(r.volume.at(0, 0, 0), 10.0f);
  // A damaged slice of one series does not block the other.
  const std::string slice = slurp(dir.path() / "s2_0002.dcm");
  spit(dir.path() / "s2_0002.dcm", slice.substr(0, slice.size() - 10));
  r = read(dir.path(), "1.2.826.0.1.3680043.2.1125.1");
  EXPECT_TRUE(r.error.empty()) << r.error;
  r = read(dir.path(), "1.2.826.0.1.3680043.2.1125.2");
  EXPECT_TRUE(contains(r.error, "s2_0002.dcm") && contains(r.error, "truncated")) << r.error;
  // A slice cut before its UID is skipped, and the gap it leaves names it.
  spit(dir.path() / "s2_0002.dcm", slice.substr(0, 300));
  r = read(dir.path(), "1.2.826.0.1.3680043.2.1125.2");
  EXPECT_TRUE(r.invalid_input && contains(r.error, "not evenly spaced") && contains(r.error, "s2_0002.dcm: element") &&
              contains(r.error, "truncated"))
      << r.error;
}

// Element writer for hand-built data sets: implicit VR little endian.
void element(std::string& out, std::uint16_t group, std::uint16_t elem, const std::string& value) {
  std::string v = value;
  if (v.size() % 2) v += ' ';
  const std::uint32_t length = static_cast<std::uint32_t>(v.size());
  char head[8];
  std::memcpy(head, &group, 2);
  std::memcpy(head + 2, &elem, 2);
  std::memcpy(head + 4, &length, 4);
  out.append(head, 8);
  out += v;
}
std::string us(std::uint16_t v) { return std::string(reinterpret_cast<const char*>(&v), 2); }

TEST(RealWorldDicom, AcrNemaStyleFilesWithoutPreambleAreReadWhenTheyAreImages) {
  TempDir dir;
  const std::string uid = "1.2.826.0.1.3680043.2.1125.9";
  for (int k = 0; k < 3; ++k) {
    std::string ds;
    element(ds, 0x0008, 0x0060, "CT");
    element(ds, 0x0020, 0x000E, uid);
    element(ds, 0x0020, 0x0032, concat("-10\\5\\", 2.5 * k));
    element(ds, 0x0020, 0x0037, "1\\0\\0\\0\\1\\0");
    element(ds, 0x0028, 0x0002, us(1));
    element(ds, 0x0028, 0x0004, "MONOCHROME2");
    element(ds, 0x0028, 0x0010, us(2));  // rows
    element(ds, 0x0028, 0x0011, us(3));  // columns
    element(ds, 0x0028, 0x0030, "0.5\\0.75");
    element(ds, 0x0028, 0x0100, us(16));
    element(ds, 0x0028, 0x0101, us(16));
    element(ds, 0x0028, 0x0103, us(1));
    element(ds, 0x0028, 0x1052, "-1024");
    element(ds, 0x0028, 0x1053, "1");
    std::string pixels;
    for (int i = 0; i < 6; ++i) pixels += us(static_cast<std::uint16_t>(1000 + 100 * k + i));
    element(ds, 0x7FE0, 0x0010, pixels);
    spit(dir.path() / concat("IM", k), ds);
  }
  const Read r = read(dir.path());
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.volume.dims(), glm::ivec3(3, 2, 3));
  EXPECT_DOUBLE_EQ(r.volume.geometry().spacing.x, 0.75);  // PixelSpacing: row \ column spacing
  EXPECT_DOUBLE_EQ(r.volume.geometry().spacing.y, 0.5);
  EXPECT_DOUBLE_EQ(r.volume.geometry().spacing.z, 2.5);
  EXPECT_FLOAT_EQ(r.volume.at(0, 0, 0), 1000.0f - 1024.0f);
  EXPECT_FLOAT_EQ(r.volume.at(2, 1, 2), 1205.0f - 1024.0f);
  EXPECT_TRUE(r.warnings.empty());
}

TEST(RealWorldDicom, APydicomSliceStrippedOfPreambleAndMetaStillReads) {
  REQUIRE_DATA(kPydicom, "python3-pydicom");
  // MR_small_implicit.dcm without its 128-byte preamble, "DICM" and group 0002: what
  // ACR-NEMA era software and some exporters write.
  const std::string whole = slurp(kPydicom / "MR_small_implicit.dcm");
  std::size_t pos = 132;
  while (pos + 8 <= whole.size() && static_cast<unsigned char>(whole[pos]) == 0x02 && whole[pos + 1] == 0) {
    // Meta elements are explicit VR little endian; OB (the version) has the long form.
    if (whole.compare(pos + 4, 2, "OB") == 0) {
      std::uint32_t length = 0;
      std::memcpy(&length, whole.data() + pos + 8, 4);
      pos += 12 + length;
    } else {
      std::uint16_t length = 0;
      std::memcpy(&length, whole.data() + pos + 6, 2);
      pos += 8 + length;
    }
  }
  TempDir dir;
  spit(dir.path() / "MR_small_nometa", whole.substr(pos));
  const Read r = read(dir.path() / "MR_small_nometa");
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.volume.at(0, 0, 0), 905.0f);
  EXPECT_EQ(r.volume.at(63, 63, 0), 862.0f);
}

// --- NIfTI-2 and header transforms ---

// The NIfTI-2 form of a single-file NIfTI-1 image (.nii): the same fields widened, the
// samples moved behind the 540-byte header (+ 4 extension bytes).
std::string nifti2_from_nifti1(const std::string& n1) {
  std::int32_t size = 0;
  std::memcpy(&size, n1.data(), 4);
  const bool swap = size != 348;
  auto get16 = [&](std::size_t at) {
    unsigned char b[2] = {static_cast<unsigned char>(n1[at]), static_cast<unsigned char>(n1[at + 1])};
    if (swap) std::swap(b[0], b[1]);
    std::int16_t v;
    std::memcpy(&v, b, 2);
    return v;
  };
  auto getf = [&](std::size_t at) {
    unsigned char b[4];
    std::memcpy(b, n1.data() + at, 4);
    if (swap) std::reverse(b, b + 4);
    float v;
    std::memcpy(&v, b, 4);
    return static_cast<double>(v);
  };
  std::string n2(544, '\0');
  auto put = [&](std::size_t at, auto value) { std::memcpy(n2.data() + at, &value, sizeof(value)); };
  put(0, std::int32_t{540});
  std::memcpy(n2.data() + 4, "n+2\0\r\n\032\n", 8);
  put(12, get16(70));
  put(14, get16(72));
  for (int i = 0; i < 8; ++i) put(16 + 8 * i, static_cast<std::int64_t>(get16(40 + 2 * i)));
  for (int i = 0; i < 8; ++i) put(104 + 8 * i, getf(76 + 4 * i));
  put(168, std::int64_t{544});
  put(176, getf(112));
  put(184, getf(116));
  put(344, static_cast<std::int32_t>(get16(252)));
  put(348, static_cast<std::int32_t>(get16(254)));
  for (int i = 0; i < 6; ++i) put(352 + 8 * i, getf(256 + 4 * i));
  for (int i = 0; i < 12; ++i) put(400 + 8 * i, getf(280 + 4 * i));
  put(500, static_cast<std::int32_t>(static_cast<unsigned char>(n1[123])));
  float vox_offset = static_cast<float>(getf(108));
  std::string samples = n1.substr(static_cast<std::size_t>(vox_offset));
  if (swap) {  // NIfTI-2 written little-endian: swap each sample
    const std::size_t bytes = static_cast<std::size_t>(get16(72) / 8);
    for (std::size_t i = 0; i + bytes <= samples.size(); i += bytes) std::reverse(samples.begin() + i, samples.begin() + i + bytes);
  }
  return n2 + samples;
}

void expect_same_volume(const Volume& a, const Volume& b, double tolerance_mm) {
  const VolumeGeometry& ga = a.geometry();
  const VolumeGeometry& gb = b.geometry();
  ASSERT_EQ(ga.dims, gb.dims);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(ga.spacing[i], gb.spacing[i], tolerance_mm);
    EXPECT_NEAR(ga.origin[i], gb.origin[i], tolerance_mm);
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(ga.direction[i][j], gb.direction[i][j], 1e-6);
  }
  for (std::size_t n = 0; n < a.size(); ++n) ASSERT_EQ(a.samples()[n], b.samples()[n]) << "sample " << n;
}

TEST(RealWorldNifti, Nifti2ReadsWithTheGeometryOfTheSameNifti1Header) {
  REQUIRE_DATA(kNibabel, "python3-nibabel");
  // nibabel's anatomical.nii (big-endian int16, qform and sform) and one of colonray's
  // own files with an oblique frame, each also as NIfTI-2.
  TempDir dir;
  VolumeGeometry g;
  g.dims = {5, 4, 3};
  g.spacing = {0.7, 0.8, 1.25};
  g.origin = {-120.5, 33.25, -610.0};
  const glm::dvec3 x = glm::normalize(glm::dvec3(0.9, 0.3, -0.2));
  const glm::dvec3 y = glm::normalize(glm::cross(glm::dvec3(0.1, -0.2, 1.0), x));
  g.direction = glm::dmat3(x, y, glm::cross(x, y));
  Volume own(g, 0.0f);
  for (std::size_t n = 0; n < own.size(); ++n) own.samples()[n] = static_cast<float>(n) - 30.0f;
  write_volume(own, dir.path() / "own.nii");
  for (const fs::path& n1 : {kNibabel / "anatomical.nii", dir.path() / "own.nii"}) {
    const fs::path n2 = dir.path() / ("v2_" + n1.filename().string());
    spit(n2, nifti2_from_nifti1(slurp(n1)));
    const Read a = read(n1);
    const Read b = read(n2);
    ASSERT_TRUE(a.error.empty()) << a.error;
    ASSERT_TRUE(b.error.empty()) << b.error;
    expect_same_volume(a.volume, b.volume, 1e-9);
  }
  const Read back = read(dir.path() / "v2_own.nii");
  expect_same_volume(own, back.volume, 1e-4);
}

TEST(RealWorldNifti, NibabelsFourDimensionalNifti2IsBadInputSayingWhatItIs) {
  REQUIRE_DATA(kNibabel, "python3-nibabel");
  const Read r = read(kNibabel / "example_nifti2.nii.gz");
  EXPECT_TRUE(r.invalid_input && contains(r.error, "4-D image (32 x 20 x 12 x 2)") && contains(r.error, "expected a 3-D"))
      << r.error;
  const Read f = read(kNibabel / "functional.nii");
  EXPECT_TRUE(f.invalid_input && contains(f.error, "4-D image (17 x 21 x 3 x 20)")) << f.error;
}

// nibabel's standard.nii.gz decompressed (4 x 5 x 7 uint8, sform_code 2, diagonal sform
// 1, 3, 2; vox_offset 0, which niftilib reads as 352).
std::string standard_nii() {
  std::vector<unsigned char> bytes(4096);
  const io_detail::InflateResult r = io_detail::inflate_prefix(kNibabel / "standard.nii.gz", 0, bytes.size(), bytes);
  return std::string(reinterpret_cast<const char*>(bytes.data()),
                     static_cast<std::size_t>(std::min<std::uint64_t>(r.bytes, bytes.size())));
}

// The same with one float32 field of the header replaced.
std::string standard_nii_with(std::size_t offset, float value) {
  std::string text = standard_nii();
  std::memcpy(text.data() + offset, &value, 4);
  return text;
}

TEST(RealWorldNifti, NonFiniteOrSingularTransformsAreRefusedBeforeItkSeesThem) {
  REQUIRE_DATA(kNibabel, "python3-nibabel");
  TempDir dir;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const fs::path p = dir.path() / "t.nii";
  spit(p, standard_nii_with(312 + 8, 0.0f));  // srow_z[2] = 0: a finite but singular sform
  Read r = read(p);
  EXPECT_TRUE(r.invalid_input && contains(r.error, "sform matrix") && contains(r.error, "singular")) << r.error;
  // The case that made ITK abort the process (vnl: "matrix has non-finite elements").
  spit(p, standard_nii_with(312 + 8, nan));
  r = read(p);
  EXPECT_TRUE(r.invalid_input && contains(r.error, "srow_z[2] is nan")) << r.error;
  spit(p, standard_nii_with(280, std::numeric_limits<float>::infinity()));
  r = read(p);
  EXPECT_TRUE(r.invalid_input && contains(r.error, "srow_x[0] is inf")) << r.error;
  // qform: give it a code, then a NaN quaternion or offset.
  std::string q = standard_nii_with(256, nan);
  q[252] = 1;
  spit(p, q);
  r = read(p);
  EXPECT_TRUE(r.invalid_input && contains(r.error, "quatern_b is nan")) << r.error;
  q = standard_nii_with(276, std::numeric_limits<float>::infinity());
  q[252] = 1;
  spit(p, q);
  r = read(p);
  EXPECT_TRUE(r.invalid_input && contains(r.error, "qoffset_z is inf")) << r.error;
  // pixdim: NaN spacing.
  spit(p, standard_nii_with(76 + 8, nan));
  r = read(p);
  EXPECT_TRUE(r.invalid_input && contains(r.error, "pixdim[2]")) << r.error;
  // Untouched, it reads: 4 x 5 x 7 uint8.
  spit(p, standard_nii());
  r = read(p);
  EXPECT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.volume.dims(), glm::ivec3(4, 5, 7));
}

// NrrdIO formats an error message quoting a header line it cannot parse into a 1025-byte
// stack buffer without a bound: a long line smashed its stack (found by fuzzing). Header
// lines over 480 bytes are refused before ITK, naming the line; 480 still read.
TEST(RealWorldHeaders, LongNrrdHeaderLinesAreRefusedBeforeNrrdIoQuotesThem) {
  TempDir dir;
  const fs::path p = dir.path() / "t.nrrd";
  auto nrrd = [&](const std::string& extra_line) {
    spit(p, concat("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\n", extra_line,
                   "\nencoding: raw\n\n", std::string(8, '\x05')));
    return read(p);
  };
  // A comment of 480 bytes in all is read; one of 481 is not.
  Read r = nrrd("#" + std::string(479, 'c'));
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.volume.at(1, 1, 1), 5.0f);
  r = nrrd("#" + std::string(480, 'c'));
  EXPECT_TRUE(contains(r.error, "t.nrrd") && contains(r.error, "line 5 of the NRRD header is 481 bytes long"))
      << r.error;
  // An unknown field of 2000 bytes: what overflowed NrrdIO's buffer.
  r = nrrd(std::string(2000, 'x') + ": 1");
  EXPECT_TRUE(contains(r.error, "line 5 of the NRRD header is 2003 bytes long")) << r.error;
  fs::copy_file(fs::path(COLONRAY_SOURCE_DIR) / "tests/fuzz/regressions/nrrd/nrrdio-error-message-stack-overflow.nrrd",
                p, fs::copy_options::overwrite_existing);
  r = read(p);
  EXPECT_TRUE(contains(r.error, "of the NRRD header is") && contains(r.error, "bytes long; at most 480 are read"))
      << r.error;
}

TEST(RealWorldHeaders, NrrdAndMetaImageDirectionsAreCheckedBeforeItk) {
  TempDir dir;
  auto nrrd = [&](const std::string& directions, const std::string& origin) {
    const fs::path p = dir.path() / "t.nrrd";
    spit(p, concat("NRRD0004\ntype: uint8\ndimension: 3\nspace: left-posterior-superior\nsizes: 2 2 2\n",
                   "space directions: ", directions, "\nspace origin: ", origin, "\nencoding: raw\n\n",
                   std::string(8, '\x05')));
    return read(p);
  };
  Read r = nrrd("(1,0,0) (0,1,0) (0,0,1)", "(0,0,0)");
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.volume.at(1, 1, 1), 5.0f);
  r = nrrd("(1,0,0) (0,nan,0) (0,0,1)", "(0,0,0)");
  EXPECT_TRUE(r.invalid_input && contains(r.error, "space directions has the component nan")) << r.error;
  r = nrrd("(1,0,0) (2,0,0) (0,0,1)", "(0,0,0)");
  EXPECT_TRUE(r.invalid_input && contains(r.error, "singular")) << r.error;
  r = nrrd("(1,0,0) (0,1,0) (0,0,1)", "(0,inf,0)");
  EXPECT_TRUE(r.invalid_input && contains(r.error, "space origin has the component inf")) << r.error;

  auto mha = [&](const std::string& matrix, const std::string& offset) {
    const fs::path p = dir.path() / "t.mha";
    spit(p, concat("ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementSpacing = 1 1 1\n",
                   "TransformMatrix = ", matrix, "\nOffset = ", offset, "\nElementDataFile = LOCAL\n",
                   std::string(8, '\x07')));
    return read(p);
  };
  r = mha("1 0 0 0 1 0 0 0 1", "0 0 0");
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.volume.at(1, 1, 1), 7.0f);
  r = mha("1 0 0 0 nan 0 0 0 1", "0 0 0");
  EXPECT_TRUE(r.invalid_input && contains(r.error, "TransformMatrix holds nan")) << r.error;
  r = mha("1 0 0 1 0 0 0 0 1", "0 0 0");
  EXPECT_TRUE(r.invalid_input && contains(r.error, "singular")) << r.error;
  r = mha("1 0 0 0 1 0 0 0 1", "0 -inf 0");
  EXPECT_TRUE(r.invalid_input && contains(r.error, "Offset holds -inf")) << r.error;
  // MetaIO strcpy's string values into 255-byte fields: a 254-character Comment is read,
  // a 255-character one refused before ITK, as is the fuzzing input that overflowed
  // ObjectType (glibc's fortify check aborted the process).
  auto commented = [&](std::size_t length) {
    const fs::path p = dir.path() / "c.mha";
    spit(p, concat("ObjectType = Image\nNDims = 3\nComment = ", std::string(length, 'c'),
                   "\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n", std::string(8, '\x07')));
    return read(p);
  };
  r = commented(254);
  EXPECT_TRUE(r.error.empty()) << r.error;
  r = commented(255);
  EXPECT_TRUE(r.invalid_input && contains(r.error, "value of Comment is 255 characters long; MetaIO reads at most 254"))
      << r.error;
  r = read(fs::path(COLONRAY_SOURCE_DIR) / "tests/fuzz/regressions/metaimage/metaio-strcpy-overflow-long-object-type.mha");
  EXPECT_TRUE(r.invalid_input && contains(r.error, "value of ObjectType is")) << r.error;
  // MetaIO reads NDims numbers per array field: it hung on this one (found by fuzzing).
  const fs::path hang = fs::path(COLONRAY_SOURCE_DIR) / "tests/fuzz/regressions/metaimage/ndims-5616863434.mha";
  r = read(hang);
  EXPECT_TRUE(r.invalid_input && contains(r.error, "NDims is \"5616863434\"; expected 1 to 10")) << r.error;
  // GDCM aborted the process on Columns with another VR than US (found by fuzzing).
  TempDir slice_dir;
  fs::copy_file(fs::path(COLONRAY_SOURCE_DIR) / "tests/fuzz/regressions/dicom/columns-with-wrong-vr.dcm",
                slice_dir.path() / "slice.dcm");
  r = read(slice_dir.path() / "slice.dcm");
  EXPECT_TRUE(contains(r.error, "(0028,0011)") && contains(r.error, "expected US")) << r.error;
}

TEST(RealWorldHeaders, HugeClaimsAreRefusedBeforeAllocatingAgainstARaisableLimit) {
  TempDir dir;
  const fs::path p = dir.path() / "huge.mha";
  spit(p, "ObjectType = Image\nNDims = 3\nDimSize = 4000 4000 4000\nElementType = MET_SHORT\n"
          "ElementSpacing = 1 1 1\nElementDataFile = LOCAL\nxx");
  VolumeReadOptions o;
  o.max_bytes = 1u << 30;
  try {
    read_volume(p, o);
    ADD_FAILURE() << "read";
  } catch (const IoError& e) {
    EXPECT_TRUE(contains(e.what(), "more than the limit of 1024 MiB") && contains(e.what(), "max_memory_mib")) << e.what();
  }
  o.max_bytes = std::uint64_t{1} << 40;  // raised: then the file is too short for the claim
  try {
    read_volume(p, o);
    ADD_FAILURE() << "read";
  } catch (const IoError& e) {
    EXPECT_TRUE(contains(e.what(), "truncated") && contains(e.what(), "4000 x 4000 x 4000")) << e.what();
  }
}

// --- the command line: exit 2 for bad input, 1 for I/O failures ---

TEST(RealWorldCli, InfoOnThirdPartyFilesExitsWithTheRightCode) {
  REQUIRE_DATA(kPydicom, "python3-pydicom");
  REQUIRE_DATA(kNibabel, "python3-nibabel");
  TempDir dir;
  CliResult r = run_colonray("info '" + (kPydicom / "CT_small.dcm").string() + "'", dir.path());
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(contains(r.output, "dimensions: 128 x 128 x 1 voxels") && contains(r.output, "skipped")) << r.output;
  r = run_colonray("info '" + (kNibabel / "example_nifti2.nii.gz").string() + "'", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "4-D image")) << r.output;
  const fs::path nan_sform = fs::path(COLONRAY_SOURCE_DIR) / "tests/fuzz/regressions/nifti/standard-srow_z-nan.nii";
  fs::copy_file(nan_sform, dir.path() / "nan.nii");
  r = run_colonray("info nan.nii", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "srow_z[2] is nan")) << r.output;
  r = run_colonray("info missing.nii", dir.path());
  EXPECT_EQ(r.exit_code, 1) << r.output;
  // The read limit is the user's to raise or lower.
  r = run_colonray("info '" + (kNibabel / "anatomical.nii").string() + "' --max-memory 1", dir.path());
  EXPECT_EQ(r.exit_code, 0) << r.output;  // 33 x 41 x 25 floats fit 1 MiB
  spit(dir.path() / "big.mha", "ObjectType = Image\nNDims = 3\nDimSize = 512 512 512\nElementType = MET_SHORT\n"
                               "ElementSpacing = 1 1 1\nElementDataFile = LOCAL\n");
  r = run_colonray("info big.mha --max-memory 64", dir.path());
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(contains(r.output, "more than the limit of 64 MiB")) << r.output;
}

}  // namespace
}  // namespace colonray
