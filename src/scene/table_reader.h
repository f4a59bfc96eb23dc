// Internal to src/scene: reads one TOML table into typed values, remembering where
// each value came from and which keys were used, so that an unknown, unused,
// mistyped or out-of-range key is an error naming file:line:column and the key
// (as pbrt's ParameterDictionary with FileLoc and ReportUnused).
//
// Only scene .cpp files include this header; toml++ stays out of the rest of colonray.
#pragma once

#include <limits>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>
#include <toml++/toml.h>

#include "src/scene/scene.h"

namespace colonray::scene_detail {

// Where a node came from, as "file:line:column" (or the --set argument it came from).
SourceLocation location_of(const toml::node& node, const std::string& fallback_file);

// A closed or half-open interval for numeric checks, printed in messages.
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false;
  bool hi_open = false;
  bool contains(double v) const;
  std::string describe() const;
  static Range positive() { return {0.0, std::numeric_limits<double>::infinity(), true, false}; }
  static Range non_negative() { return {0.0, std::numeric_limits<double>::infinity(), false, false}; }
  static Range closed(double lo, double hi) { return {lo, hi, false, false}; }
  static Range open(double lo, double hi) { return {lo, hi, true, true}; }
};

class TableReader {
 public:
  // `prefix` is the dotted path of this table ("camera"); `file` names the scene;
  // `locations` (owned by the Scene) receives "prefix.key" -> location for every key read.
  // `overrides` maps dotted keys set on the command line to their "--set ..." text;
  // values under those keys are reported as coming from there.
  TableReader(const toml::table& table, std::string prefix, std::string file,
              std::map<std::string, SourceLocation>* locations,
              const std::map<std::string, std::string>* overrides);

  bool has(std::string_view key) const;
  const std::string& prefix() const { return prefix_; }

  double number(std::string_view key, double fallback, Range range = {});
  int integer(std::string_view key, int fallback, int lo, int hi);
  std::int64_t integer64(std::string_view key, std::int64_t fallback, std::int64_t lo, std::int64_t hi);
  bool boolean(std::string_view key, bool fallback);
  std::string string(std::string_view key, const std::string& fallback,
                     const std::vector<std::string_view>& allowed = {});
  glm::dvec3 vec3(std::string_view key, const glm::dvec3& fallback, Range range = {});
  // Linear RGB, each component >= 0.
  glm::vec3 color(std::string_view key, const glm::vec3& fallback);
  std::vector<std::string> string_list(std::string_view key, const std::vector<std::string>& fallback,
                                       const std::vector<std::string_view>& allowed = {});
  std::vector<double> number_list(std::string_view key, const std::vector<double>& fallback, Range range = {});

  // The inline tables of an array of tables `key` (e.g. transfer = [{...}, {...}]), each
  // read with the prefix "section.key[i]"; empty when the key is absent. SceneError if
  // the value is not an array of tables.
  std::vector<TableReader> table_list(std::string_view key);

  // A required key: throws SceneError "<where>: <prefix.key> is required" when absent.
  void require(std::string_view key) const;
  // The sub-table `key`, if present (SceneError if present but not a table).
  std::optional<TableReader> table(std::string_view key);

  // Throws a SceneError at the key's location (or the table's when the key is absent).
  [[noreturn]] void fail(std::string_view key, const std::string& message) const;
  // Throws SceneError for the first key that was never read, listing the known keys.
  void finish(const std::vector<std::string_view>& known_keys_hint = {}) const;

  std::string full_key(std::string_view key) const;

 private:
  const toml::node* lookup(std::string_view key);
  SourceLocation locate(std::string_view key, const toml::node& node) const;
  const toml::table& table_;
  std::string prefix_;
  std::string file_;
  std::map<std::string, SourceLocation>* locations_;
  const std::map<std::string, std::string>* overrides_;
  std::set<std::string, std::less<>> used_;
};

// Applies "--set a.b.c=value" overrides to a parsed document. The value is parsed as
// a TOML value (number, string, array, boolean, inline table); a bare word that is not
// valid TOML is taken as a string, so `--set output.image=out/x.png` works unquoted.
// Returns dotted key -> "--set a.b.c=value" for error messages (toml++ does not keep
// the source of a copied node).
std::map<std::string, std::string> apply_overrides(toml::table& document,
                                                   const std::vector<std::string>& overrides);

}  // namespace colonray::scene_detail
