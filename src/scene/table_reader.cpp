#include "src/scene/table_reader.h"

#include <cmath>
#include <sstream>

#include "src/core/errors.h"

namespace colonray::scene_detail {

namespace {

constexpr std::string_view kOverridePrefix = "--set ";

std::string type_name(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a floating-point number";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::array: return "an array";
    case toml::node_type::table: return "a table";
    case toml::node_type::date:
    case toml::node_type::time:
    case toml::node_type::date_time: return "a date/time";
    case toml::node_type::none: break;
  }
  return "nothing";
}

std::string join(const std::vector<std::string_view>& words) {
  std::string out;
  for (std::size_t i = 0; i < words.size(); ++i) {
    if (i) out += i + 1 == words.size() ? " or " : ", ";
    out += '"';
    out += words[i];
    out += '"';
  }
  return out;
}

std::optional<double> as_number(const toml::node& node) {
  if (const auto* i = node.as_integer()) return static_cast<double>(i->get());
  if (const auto* f = node.as_floating_point()) return f->get();
  return std::nullopt;
}

std::string format_number(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

}  // namespace

SourceLocation location_of(const toml::node& node, const std::string& fallback_file) {
  SourceLocation loc;
  const toml::source_region& src = node.source();
  loc.file = src.path ? *src.path : fallback_file;
  if (loc.file.rfind(kOverridePrefix, 0) == 0) return loc;  // overrides have no useful line
  loc.line = static_cast<int>(src.begin.line);
  loc.column = static_cast<int>(src.begin.column);
  return loc;
}

bool Range::contains(double v) const {
  if (!std::isfinite(v)) return false;
  if (lo_open ? !(v > lo) : !(v >= lo)) return false;
  if (hi_open ? !(v < hi) : !(v <= hi)) return false;
  return true;
}

std::string Range::describe() const {
  const bool has_lo = std::isfinite(lo), has_hi = std::isfinite(hi);
  if (!has_lo && !has_hi) return "a finite number";
  if (has_lo && !has_hi) return concat("a number ", lo_open ? "> " : ">= ", format_number(lo));
  if (!has_lo) return concat("a number ", hi_open ? "< " : "<= ", format_number(hi));
  return concat("a number in ", lo_open ? "(" : "[", format_number(lo), ", ", format_number(hi), hi_open ? ")" : "]");
}

TableReader::TableReader(const toml::table& table, std::string prefix, std::string file,
                         std::map<std::string, SourceLocation>* locations,
                         const std::map<std::string, std::string>* overrides)
    : table_(table),
      prefix_(std::move(prefix)),
      file_(std::move(file)),
      locations_(locations),
      overrides_(overrides) {}

SourceLocation TableReader::locate(std::string_view key, const toml::node& node) const {
  if (overrides_) {
    // The key itself or any enclosing table may have been set on the command line.
    const std::string full = key.empty() ? prefix_ : full_key(key);
    for (std::size_t end = full.size();; end = full.rfind('.', end - 1)) {
      const auto it = overrides_->find(full.substr(0, end));
      if (it != overrides_->end()) return SourceLocation{it->second, 0, 0};
      if (end == 0 || end == std::string::npos || full.rfind('.', end - 1) == std::string::npos) break;
    }
  }
  return location_of(node, file_);
}

std::string TableReader::full_key(std::string_view key) const {
  return prefix_.empty() ? std::string(key) : concat(prefix_, ".", key);
}

bool TableReader::has(std::string_view key) const { return table_.get(key) != nullptr; }

const toml::node* TableReader::lookup(std::string_view key) {
  const toml::node* node = table_.get(key);
  if (!node) return nullptr;
  used_.insert(std::string(key));
  if (locations_) (*locations_)[full_key(key)] = locate(key, *node);
  return node;
}

void TableReader::fail(std::string_view key, const std::string& message) const {
  const toml::node* node = table_.get(key);
  const SourceLocation loc = node ? locate(key, *node) : locate("", table_);
  throw SceneError(concat(loc.str(), ": ", full_key(key), ": ", message));
}

void TableReader::require(std::string_view key) const {
  if (!has(key)) {
    const SourceLocation loc = locate("", table_);
    throw SceneError(concat(loc.str(), ": ", full_key(key), " is required"));
  }
}

double TableReader::number(std::string_view key, double fallback, Range range) {
  const toml::node* node = lookup(key);
  if (!node) return fallback;
  const std::optional<double> v = as_number(*node);
  if (!v) fail(key, concat("expected ", range.describe(), ", got ", type_name(*node)));
  if (!range.contains(*v)) fail(key, concat("expected ", range.describe(), ", got ", format_number(*v)));
  return *v;
}

std::int64_t TableReader::integer64(std::string_view key, std::int64_t fallback, std::int64_t lo, std::int64_t hi) {
  const toml::node* node = lookup(key);
  if (!node) return fallback;
  const auto* i = node->as_integer();
  if (!i) fail(key, concat("expected an integer in [", lo, ", ", hi, "], got ", type_name(*node)));
  const std::int64_t v = i->get();
  if (v < lo || v > hi) fail(key, concat("expected an integer in [", lo, ", ", hi, "], got ", v));
  return v;
}

int TableReader::integer(std::string_view key, int fallback, int lo, int hi) {
  return static_cast<int>(integer64(key, fallback, lo, hi));
}

bool TableReader::boolean(std::string_view key, bool fallback) {
  const toml::node* node = lookup(key);
  if (!node) return fallback;
  const auto* b = node->as_boolean();
  if (!b) fail(key, concat("expected true or false, got ", type_name(*node)));
  return b->get();
}

std::string TableReader::string(std::string_view key, const std::string& fallback,
                                const std::vector<std::string_view>& allowed) {
  const toml::node* node = lookup(key);
  if (!node) return fallback;
  const auto* s = node->as_string();
  if (!s) {
    fail(key, allowed.empty() ? concat("expected a string, got ", type_name(*node))
                              : concat("expected one of ", join(allowed), ", got ", type_name(*node)));
  }
  const std::string& v = s->get();
  if (!allowed.empty()) {
    bool ok = false;
    for (std::string_view a : allowed) ok = ok || a == v;
    if (!ok) fail(key, concat("expected one of ", join(allowed), ", got \"", v, "\""));
  }
  return v;
}

std::vector<double> TableReader::number_list(std::string_view key, const std::vector<double>& fallback, Range range) {
  const toml::node* node = lookup(key);
  if (!node) return fallback;
  const auto* arr = node->as_array();
  if (!arr) fail(key, concat("expected an array of numbers, got ", type_name(*node)));
  std::vector<double> out;
  for (const toml::node& element : *arr) {
    const std::optional<double> v = as_number(element);
    if (!v) fail(key, concat("expected an array of numbers, found ", type_name(element)));
    if (!range.contains(*v)) fail(key, concat("every element must be ", range.describe(), ", got ", format_number(*v)));
    out.push_back(*v);
  }
  return out;
}

glm::dvec3 TableReader::vec3(std::string_view key, const glm::dvec3& fallback, Range range) {
  if (!has(key)) return fallback;
  const std::vector<double> v = number_list(key, {}, range);
  if (v.size() != 3) fail(key, concat("expected an array of 3 numbers, got ", v.size()));
  return {v[0], v[1], v[2]};
}

glm::vec3 TableReader::color(std::string_view key, const glm::vec3& fallback) {
  if (!has(key)) return fallback;
  const glm::dvec3 c = vec3(key, glm::dvec3(fallback), Range::non_negative());
  return glm::vec3(c);
}

std::vector<std::string> TableReader::string_list(std::string_view key, const std::vector<std::string>& fallback,
                                                  const std::vector<std::string_view>& allowed) {
  const toml::node* node = lookup(key);
  if (!node) return fallback;
  const auto* arr = node->as_array();
  if (!arr) fail(key, concat("expected an array of strings, got ", type_name(*node)));
  std::vector<std::string> out;
  for (const toml::node& element : *arr) {
    const auto* s = element.as_string();
    if (!s) fail(key, concat("expected an array of strings, found ", type_name(element)));
    if (!allowed.empty()) {
      bool ok = false;
      for (std::string_view a : allowed) ok = ok || a == s->get();
      if (!ok) fail(key, concat("\"", s->get(), "\" is not one of ", join(allowed)));
    }
    out.push_back(s->get());
  }
  return out;
}

std::optional<TableReader> TableReader::table(std::string_view key) {
  const toml::node* node = lookup(key);
  if (!node) return std::nullopt;
  const auto* t = node->as_table();
  if (!t) fail(key, concat("expected a table, got ", type_name(*node)));
  return TableReader(*t, full_key(key), file_, locations_, overrides_);
}

std::vector<TableReader> TableReader::table_list(std::string_view key) {
  const toml::node* node = lookup(key);
  std::vector<TableReader> out;
  if (!node) return out;
  const auto* arr = node->as_array();
  if (!arr) fail(key, concat("expected an array of tables, got ", type_name(*node)));
  for (std::size_t i = 0; i < arr->size(); ++i) {
    const auto* t = (*arr)[i].as_table();
    if (!t) fail(key, concat("expected an array of tables, element ", i, " is ", type_name((*arr)[i])));
    out.emplace_back(*t, concat(full_key(key), "[", i, "]"), file_, locations_, overrides_);
  }
  return out;
}

void TableReader::finish(const std::vector<std::string_view>& known_keys_hint) const {
  for (auto&& [k, node] : table_) {
    if (used_.count(k.str()) == 0) {
      SourceLocation loc = locate(k.str(), node);
      if (loc.line > 0 && k.source().begin.line > 0) {  // point at the key, not its value
        loc.line = static_cast<int>(k.source().begin.line);
        loc.column = static_cast<int>(k.source().begin.column);
      }
      std::string message = concat(loc.str(), ": unknown key ", full_key(k.str()));
      if (!known_keys_hint.empty()) message += concat("; expected one of ", join(known_keys_hint));
      throw SceneError(message);
    }
  }
}

std::map<std::string, std::string> apply_overrides(toml::table& document,
                                                   const std::vector<std::string>& overrides) {
  std::map<std::string, std::string> sources;
  for (const std::string& arg : overrides) {
    const std::string source = concat(kOverridePrefix, arg);
    const std::size_t eq = arg.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw SceneError(concat(source, ": expected section.key=value"));
    }
    const std::string key = arg.substr(0, eq);
    const std::string text = arg.substr(eq + 1);
    toml::table parsed;
    try {
      parsed = toml::parse(concat("value = ", text), source);
    } catch (const toml::parse_error&) {
      // Not a TOML value: take it as a plain string (paths, names).
      parsed = toml::parse(concat("value = ", toml::value<std::string>(text)), source);
    }
    std::vector<std::string> parts;
    for (std::size_t start = 0;;) {
      const std::size_t dot = key.find('.', start);
      parts.push_back(key.substr(start, dot - start));
      if (dot == std::string::npos) break;
      start = dot + 1;
    }
    for (const std::string& p : parts) {
      if (p.empty()) throw SceneError(concat(source, ": the key '", key, "' has an empty part"));
    }
    toml::table* t = &document;
    for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
      toml::node* child = t->get(parts[i]);
      if (!child) {
        t->insert(parts[i], toml::table{});
        child = t->get(parts[i]);
      }
      if (!child->is_table()) {
        throw SceneError(concat(source, ": ", parts[i], " is not a table, cannot set ", key));
      }
      t = child->as_table();
    }
    parsed.get("value")->visit([&](auto&& value) { t->insert_or_assign(parts.back(), value); });
    sources[key] = source;
  }
  return sources;
}

}  // namespace colonray::scene_detail
