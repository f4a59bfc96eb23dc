#include "meshing/ply_check.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "src/core/errors.h"

namespace colonray {

namespace fs = std::filesystem;

namespace {

// A longer header is not a mesh header: refused before reading on.
constexpr std::size_t kMaxHeaderBytes = std::size_t{1} << 20;
// A float colour is multiplied by 255 and converted to int by OpenMesh: beyond this the
// conversion is undefined.
constexpr double kMaxFloatColour = 1e6;

enum class Kind { kSigned, kUnsigned, kFloat };

struct Type {
  std::string_view name;
  int bytes;
  Kind kind;
};

constexpr std::array<Type, 16> kTypes = {{
    {"char", 1, Kind::kSigned},    {"int8", 1, Kind::kSigned},     {"uchar", 1, Kind::kUnsigned},
    {"uint8", 1, Kind::kUnsigned}, {"short", 2, Kind::kSigned},    {"int16", 2, Kind::kSigned},
    {"ushort", 2, Kind::kUnsigned}, {"uint16", 2, Kind::kUnsigned}, {"int", 4, Kind::kSigned},
    {"int32", 4, Kind::kSigned},   {"uint", 4, Kind::kUnsigned},   {"uint32", 4, Kind::kUnsigned},
    {"float", 4, Kind::kFloat},    {"float32", 4, Kind::kFloat},   {"double", 8, Kind::kFloat},
    {"float64", 8, Kind::kFloat},
}};

const Type* find_type(std::string_view name) {
  for (const Type& t : kTypes)
    if (t.name == name) return &t;
  return nullptr;
}

// What a property means to read_mesh, beside its type.
enum class Role { kOther, kCoordinate, kTexCoord, kColour, kVertexIndices };

struct Property {
  std::string name;
  const Type* type = nullptr;
  const Type* count_type = nullptr;  // lists only
  Role role = Role::kOther;
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> properties;
};

enum class Format { kAscii, kLittle, kBig };

std::vector<std::string_view> split_words(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t start = 0;
  while (true) {
    const std::size_t space = line.find(' ', start);
    words.push_back(line.substr(start, space == std::string_view::npos ? std::string_view::npos : space - start));
    if (space == std::string_view::npos) break;
    start = space + 1;
  }
  return words;
}

// "12 MiB", or "412 bytes" below a MiB.
std::string size_text(std::uint64_t bytes) {
  return bytes >= (std::uint64_t{1} << 20) ? concat(bytes >> 20, " MiB") : concat(bytes, " bytes");
}

bool is_keyword(std::string_view word) {
  return word == "comment" || word == "element" || word == "property" || word == "end_header";
}

// A buffered reader of the body, so that a large file is walked without being held.
class Body {
 public:
  Body(std::FILE* file, std::string_view rest) : file_(file), buffer_(rest.begin(), rest.end()) {}

  // The next byte, or nullopt at the end of the file.
  std::optional<unsigned char> get() {
    if (pos_ == buffer_.size() && !refill()) return std::nullopt;
    return static_cast<unsigned char>(buffer_[pos_++]);
  }
  std::optional<unsigned char> peek() {
    if (pos_ == buffer_.size() && !refill()) return std::nullopt;
    return static_cast<unsigned char>(buffer_[pos_]);
  }
  // Reads n bytes (n <= 8) into out; false at the end of the file.
  bool read(unsigned char* out, int n) {
    for (int i = 0; i < n; ++i) {
      const auto c = get();
      if (!c) return false;
      out[i] = *c;
    }
    return true;
  }

 private:
  bool refill() {
    buffer_.resize(1 << 16);
    const std::size_t n = std::fread(buffer_.data(), 1, buffer_.size(), file_);
    buffer_.resize(n);
    pos_ = 0;
    return n > 0;
  }
  std::FILE* file_;
  std::string buffer_;
  std::size_t pos_ = 0;
};

class Checker {
 public:
  Checker(const fs::path& path, std::uint64_t max_bytes) : path_(path), max_bytes_(max_bytes) {}

  PlyCounts run() {
    std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(path_.c_str(), "rb"), &std::fclose);
    if (!file) throw IoError(concat(path_.string(), ": cannot open for reading"));
    std::error_code ec;
    const std::uint64_t file_bytes = fs::file_size(path_, ec);
    if (ec) throw IoError(concat(path_.string(), ": cannot read its size: ", ec.message()));

    std::string head(std::min<std::uint64_t>(file_bytes, kMaxHeaderBytes), '\0');
    head.resize(std::fread(head.data(), 1, head.size(), file.get()));
    const std::size_t header_bytes = parse_header(head);
    const std::uint64_t body_bytes = file_bytes - header_bytes;
    check_counts(body_bytes);

    Body body(file.get(), std::string_view(head).substr(header_bytes));
    for (const Element& e : elements_) walk(body, e);
    check_trailer(body);
    return counts_;
  }

 private:
  [[noreturn]] void header_error(int line, const std::string& what) const {
    throw IoError(concat(path_.string(), ": PLY header line ", line, ": ", what));
  }
  [[noreturn]] void unsupported(int line, const std::string& what) const {
    throw InvalidInput(concat(path_.string(), ": PLY header line ", line, ": ", what));
  }
  [[noreturn]] void body_error(const Element& e, std::uint64_t record, const std::string& what) const {
    throw IoError(concat(path_.string(), ": PLY ", e.name, " ", record, ": ", what));
  }

  // Returns the header's size in bytes (the body starts there).
  std::size_t parse_header(std::string_view head) {
    std::size_t pos = 0;
    int line_number = 0;
    std::optional<bool> crlf;
    auto next_line = [&](std::string_view& line) {
      const std::size_t end = head.find('\n', pos);
      if (end == std::string_view::npos) {
        throw IoError(concat(path_.string(), ": not a PLY mesh: no end_header line",
                             head.size() == kMaxHeaderBytes ? " in its first MiB" : ""));
      }
      line = head.substr(pos, end - pos);
      pos = end + 1;
      ++line_number;
      const bool this_crlf = !line.empty() && line.back() == '\r';
      if (this_crlf) line.remove_suffix(1);
      if (crlf && *crlf != this_crlf) header_error(line_number, "mixed line endings (LF and CRLF)");
      crlf = this_crlf;
    };
    // Words of a line that is not a comment: printable ASCII separated by single spaces,
    // so that OpenMesh's word-by-word reading sees the same words.
    auto words_of = [&](std::string_view line) {
      for (const char c : line) {
        if (c < 0x20 || c > 0x7e) header_error(line_number, "a control or non-ASCII character");
      }
      std::vector<std::string_view> words = split_words(line);
      for (const std::string_view w : words) {
        if (w.empty()) header_error(line_number, "words must be separated by single spaces");
      }
      return words;
    };

    std::string_view line;
    next_line(line);
    if (line != "ply") throw IoError(concat(path_.string(), ": not a PLY mesh: the first line is not \"ply\""));
    next_line(line);
    {
      const auto words = words_of(line);
      if (words.size() != 3 || words[0] != "format" || words[2] != "1.0") {
        header_error(line_number, "expected \"format ascii|binary_little_endian|binary_big_endian 1.0\"");
      }
      if (words[1] == "ascii") {
        format_ = Format::kAscii;
      } else if (words[1] == "binary_little_endian") {
        format_ = Format::kLittle;
      } else if (words[1] == "binary_big_endian") {
        format_ = Format::kBig;
      } else {
        header_error(line_number, concat("unknown format \"", words[1], "\""));
      }
    }
    counts_.binary = format_ != Format::kAscii;

    std::set<std::string, std::less<>> element_names;
    bool previous_was_comment = false;
    while (true) {
      next_line(line);
      const bool after_comment = previous_was_comment;
      previous_was_comment = line == "comment" || line.starts_with("comment ");
      if (previous_was_comment) continue;
      const auto words = words_of(line);
      if (words[0] == "end_header") {
        if (words.size() != 1) header_error(line_number, "end_header must be alone on its line");
        // OpenMesh finds the binary body by stepping from the end of the previous line's
        // last word: after a comment line it starts one byte late.
        if (counts_.binary && !*crlf && after_comment) {
          header_error(line_number, "a comment directly before end_header in a binary file");
        }
        break;
      }
      if (words[0] == "obj_info") {
        // OpenMesh reads the words of an obj_info line as keywords of their own.
        for (std::size_t i = 1; i < words.size(); ++i) {
          if (is_keyword(words[i])) header_error(line_number, concat("obj_info holds the keyword \"", words[i], "\""));
        }
        continue;
      }
      if (words[0] == "element") {
        if (words.size() != 3) header_error(line_number, "expected \"element NAME COUNT\"");
        Element e;
        e.name = std::string(words[1]);
        e.count = parse_count(words[2], line_number);
        if (!element_names.insert(e.name).second) header_error(line_number, concat("element ", e.name, " twice"));
        if (e.name == "face" && !element_names.contains("vertex")) {
          header_error(line_number, "element face before element vertex");
        }
        if (e.name == "vertex") counts_.vertices = e.count;
        if (e.name == "face") counts_.faces = e.count;
        elements_.push_back(std::move(e));
        continue;
      }
      if (words[0] == "property") {
        if (elements_.empty()) header_error(line_number, "a property before any element");
        add_property(elements_.back(), words, line_number);
        continue;
      }
      header_error(line_number, concat("unknown keyword \"", words[0], "\""));
    }
    for (const Element& e : elements_) {
      if (e.count > 0 && e.properties.empty()) {
        throw IoError(concat(path_.string(), ": PLY element ", e.name, " has ", e.count, " records but no properties"));
      }
    }
    if (element_names.contains("vertex")) {
      const Element& v = *std::find_if(elements_.begin(), elements_.end(), [](const Element& e) { return e.name == "vertex"; });
      for (const char* name : {"x", "y", "z", "nx", "ny", "nz"}) {
        if (std::none_of(v.properties.begin(), v.properties.end(), [&](const Property& p) { return p.name == name; })) {
          throw IoError(concat(path_.string(), ": PLY element vertex has no property ", name,
                               " (read_mesh needs positions x, y, z and normals nx, ny, nz)"));
        }
      }
    } else {
      throw IoError(concat(path_.string(), ": PLY header has no element vertex"));
    }
    return pos;
  }

  std::uint64_t parse_count(std::string_view word, int line_number) const {
    std::uint64_t value = 0;
    const bool digits = !word.empty() && word.size() <= 10 &&
                        std::all_of(word.begin(), word.end(), [](char c) { return c >= '0' && c <= '9'; });
    if (digits) std::from_chars(word.data(), word.data() + word.size(), value);
    if (!digits || value > std::numeric_limits<std::uint32_t>::max()) {
      header_error(line_number, concat("element count \"", word, "\" is not a whole number below 2^32"));
    }
    return value;
  }

  void add_property(Element& e, const std::vector<std::string_view>& words, int line_number) const {
    Property p;
    if (words.size() == 5 && words[1] == "list") {
      p.count_type = find_type(words[2]);
      p.type = find_type(words[3]);
      p.name = std::string(words[4]);
      if (p.type == nullptr) header_error(line_number, concat("unknown list type \"", words[3], "\""));
      if (e.name != "face" || (p.name != "vertex_indices" && p.name != "vertex_index")) {
        unsupported(line_number, concat("list property ", p.name, " of element ", e.name,
                                        ": the only list read_mesh reads is the face's vertex_indices"));
      }
      const std::string_view count_name = words[2];
      if (count_name != "uchar" && count_name != "uint8" && count_name != "uint16" && count_name != "int") {
        unsupported(line_number, concat("list count type \"", count_name, "\"; expected uchar, uint8, uint16 or int"));
      }
      if (p.type->kind == Kind::kFloat) unsupported(line_number, "vertex indices must be integers");
      p.role = Role::kVertexIndices;
    } else if (words.size() == 3 && words[1] != "list") {
      p.type = find_type(words[1]);
      p.name = std::string(words[2]);
      if (p.type == nullptr) header_error(line_number, concat("unknown type \"", words[1], "\""));
      if (find_type(p.name) != nullptr) header_error(line_number, concat("a property named like a type: ", p.name));
      const bool vertex = e.name == "vertex", face = e.name == "face";
      const std::string& n = p.name;
      if (vertex && (n == "x" || n == "y" || n == "z" || n == "nx" || n == "ny" || n == "nz")) {
        p.role = Role::kCoordinate;
      } else if (vertex && (n == "u" || n == "v" || n == "s" || n == "t")) {
        p.role = Role::kTexCoord;
      } else if ((vertex && (n == "red" || n == "green" || n == "blue" || n == "alpha" || n == "diffuse_red" ||
                             n == "diffuse_green" || n == "diffuse_blue")) ||
                 (face && (n == "red" || n == "green" || n == "blue" || n == "alpha"))) {
        p.role = Role::kColour;
      }
      if ((p.role == Role::kCoordinate || p.role == Role::kTexCoord) && p.type->kind != Kind::kFloat) {
        unsupported(line_number, concat("property ", n, " of type ", p.type->name, "; expected float or double"));
      }
      if (p.role == Role::kColour && p.type->kind == Kind::kFloat && p.type->bytes != 4) {
        unsupported(line_number, concat("colour property ", n, " of type ", p.type->name, "; expected an integer type or float"));
      }
    } else {
      header_error(line_number, "expected \"property TYPE NAME\" or \"property list COUNT_TYPE TYPE NAME\"");
    }
    for (const Property& q : e.properties) {
      if (q.name == p.name) header_error(line_number, concat("property ", p.name, " of element ", e.name, " twice"));
      if (q.role == Role::kVertexIndices && p.role == Role::kVertexIndices) {
        header_error(line_number, "two vertex index lists in element face");
      }
    }
    e.properties.push_back(std::move(p));
  }

  // The fewest bytes one record of `e` takes in the body.
  std::uint64_t min_record_bytes(const Element& e) const {
    std::uint64_t bytes = 0;
    for (const Property& p : e.properties) {
      if (format_ == Format::kAscii) {
        bytes += 2;  // a digit and a separator
      } else {
        bytes += static_cast<std::uint64_t>(p.count_type ? p.count_type->bytes : p.type->bytes);
      }
    }
    return bytes;
  }

  void check_counts(std::uint64_t body_bytes) const {
    // The last ASCII value of the file may end without a separator.
    const std::uint64_t available = body_bytes + (format_ == Format::kAscii ? 1 : 0);
    std::uint64_t needed = 0;
    for (const Element& e : elements_) {
      const std::uint64_t record = min_record_bytes(e);
      needed += e.count * record;  // at most 2^32 * 2^21, no overflow
      if (needed > available) {
        throw IoError(concat(path_.string(), ": PLY header claims ", e.count, " ", e.name, " records, more than the ",
                             body_bytes, " bytes after the header can hold"));
      }
    }
    const std::uint64_t bytes = ply_mesh_bytes(counts_);
    if (bytes > max_bytes_) {
      throw IoError(concat(path_.string(), ": ", counts_.vertices, " vertices and ", counts_.faces, " faces need about ",
                           size_text(bytes), " to read, more than the limit of ", size_text(max_bytes_),
                           " (raise it with MeshReadOptions::max_bytes)"));
    }
  }

  // --- the body -----------------------------------------------------------------

  // ASCII: the next white-space separated word (OpenMesh reads with operator>>).
  std::string_view next_word(Body& body, const Element& e, std::uint64_t record) {
    word_.clear();
    auto c = body.get();
    while (c && std::isspace(*c)) c = body.get();
    if (!c) body_error(e, record, "the file ends inside the record");
    while (c && !std::isspace(*c)) {
      if (word_.size() == 64) body_error(e, record, "a value longer than 64 characters");
      word_ += static_cast<char>(*c);
      c = body.peek();
      if (c && !std::isspace(*c)) body.get();
    }
    return word_;
  }

  std::int64_t ascii_integer(std::string_view w, const Type& type, const Element& e, std::uint64_t record,
                             const Property& p) {
    std::int64_t value = 0;
    const auto [end, ec] = std::from_chars(w.data(), w.data() + w.size(), value);
    const std::int64_t lo = type.kind == Kind::kUnsigned ? 0 : -(std::int64_t{1} << (8 * type.bytes - 1));
    const std::int64_t hi = type.kind == Kind::kUnsigned ? (std::int64_t{1} << (8 * type.bytes)) - 1
                                                         : (std::int64_t{1} << (8 * type.bytes - 1)) - 1;
    if (ec != std::errc() || end != w.data() + w.size() || value < lo || value > hi) {
      body_error(e, record, concat(p.name, ": \"", w, "\" is not a ", type.name));
    }
    return value;
  }

  double ascii_float(std::string_view w, const Type& type, const Element& e, std::uint64_t record, const Property& p) {
    double value = 0;
    // from_chars also reads "nan" and "inf", which operator>> does not.
    const bool numeric = !w.empty() && (std::isdigit(static_cast<unsigned char>(w[0])) || w[0] == '-' || w[0] == '.');
    const auto [end, ec] = std::from_chars(w.data(), w.data() + w.size(), value);
    const double max = type.bytes == 4 ? std::numeric_limits<float>::max() : std::numeric_limits<double>::max();
    if (!numeric || ec != std::errc() || end != w.data() + w.size() || !std::isfinite(value) || std::abs(value) > max) {
      body_error(e, record, concat(p.name, ": \"", w, "\" is not a finite ", type.name));
    }
    return value;
  }

  // Binary: a value of `type` as a double (integers exactly up to 2^53, enough for 4 bytes).
  double binary_value(Body& body, const Type& type, const Element& e, std::uint64_t record) {
    unsigned char b[8];
    if (!body.read(b, type.bytes)) body_error(e, record, "the file ends inside the record");
    if (format_ == Format::kBig) std::reverse(b, b + type.bytes);
    auto as = [&]<typename T>(T) {
      T v;
      std::memcpy(&v, b, sizeof v);
      return static_cast<double>(v);
    };
    switch (type.kind) {
      case Kind::kSigned:
        return type.bytes == 1 ? as(std::int8_t{}) : type.bytes == 2 ? as(std::int16_t{}) : as(std::int32_t{});
      case Kind::kUnsigned:
        return type.bytes == 1 ? as(std::uint8_t{}) : type.bytes == 2 ? as(std::uint16_t{}) : as(std::uint32_t{});
      case Kind::kFloat:
        return type.bytes == 4 ? as(float{}) : as(double{});
    }
    return 0;
  }

  // A value of property p (the count of a list when counting): checked by its role.
  double value(Body& body, const Type& type, const Element& e, std::uint64_t record, const Property& p, bool check) {
    double v = 0;
    if (format_ == Format::kAscii) {
      const std::string_view w = next_word(body, e, record);
      if (type.kind == Kind::kFloat) {
        // Custom properties are skipped as words by OpenMesh: only what it converts is checked.
        if (!check) return 0;
        v = ascii_float(w, type, e, record, p);
      } else {
        if (!check) return 0;
        v = static_cast<double>(ascii_integer(w, type, e, record, p));
      }
    } else {
      v = binary_value(body, type, e, record);
    }
    if (!check) return v;
    if (p.role == Role::kCoordinate && !std::isfinite(v)) body_error(e, record, concat(p.name, " is not finite"));
    if (p.role == Role::kColour && type.kind == Kind::kFloat && !(std::abs(v) <= kMaxFloatColour)) {
      body_error(e, record, concat(p.name, " = ", v, " is not a colour"));
    }
    return v;
  }

  void walk(Body& body, const Element& e) {
    for (std::uint64_t record = 0; record < e.count; ++record) {
      for (const Property& p : e.properties) {
        if (p.role != Role::kVertexIndices) {
          value(body, *p.type, e, record, p, p.role != Role::kOther);
          continue;
        }
        const double n = value(body, *p.count_type, e, record, p, true);
        if (n < 0) body_error(e, record, concat("a list of ", n, " vertex indices"));
        const auto count = static_cast<std::uint64_t>(n);
        for (std::uint64_t i = 0; i < count; ++i) {
          const double index = value(body, *p.type, e, record, p, true);
          if (index < 0 || index >= static_cast<double>(counts_.vertices)) {
            body_error(e, record, concat("vertex index ", index, " is not below the vertex count ", counts_.vertices));
          }
        }
      }
    }
  }

  void check_trailer(Body& body) {
    std::uint64_t extra = 0;
    while (const auto c = body.get()) {
      if (format_ == Format::kAscii && std::isspace(*c)) continue;
      ++extra;
    }
    if (extra > 0) {
      throw IoError(concat(path_.string(), ": PLY body holds ", extra, " more bytes than its elements"));
    }
  }

  fs::path path_;
  std::uint64_t max_bytes_;
  Format format_ = Format::kAscii;
  std::vector<Element> elements_;
  PlyCounts counts_;
  std::string word_;
};

}  // namespace

std::uint64_t ply_mesh_bytes(const PlyCounts& counts) {
  // Vertex: Vec3d point 24, Vec3f normal 12, halfedge 4; three edges of two halfedges of
  // 16 bytes (next, previous, vertex, face). Face: halfedge 4.
  constexpr std::uint64_t kPerVertex = 24 + 12 + 4 + 3 * 2 * 16;
  constexpr std::uint64_t kPerFace = 4;
  return counts.vertices * kPerVertex + counts.faces * kPerFace;
}

PlyCounts check_ply_file(const fs::path& path, std::uint64_t max_bytes) { return Checker(path, max_bytes).run(); }

}  // namespace colonray
