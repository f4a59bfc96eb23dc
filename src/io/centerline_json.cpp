#include "src/io/centerline_json.h"

#include <cmath>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "src/core/atomic_file.h"
#include "src/core/errors.h"
#include "src/io/json_file.h"

namespace colonray {

void write_centerline_json(const Centerline& centerline, const std::filesystem::path& path) {
  nlohmann::json points = nlohmann::json::array();
  for (const CenterlineNode& p : centerline.points) {
    points.push_back({{"position", {p.position.x, p.position.y, p.position.z}},
                      {"radius", p.radius_mm},
                      {"arc_length", p.arc_length_mm}});
  }
  const nlohmann::json doc = {{"space", "LPS"}, {"units", "mm"}, {"points", std::move(points)}};
  AtomicOutput out(path);
  {
    std::ofstream file(out.temp_path(), std::ios::binary | std::ios::trunc);
    if (!file) throw IoError(concat(path.string(), ": cannot open for writing"));
    file << doc.dump(1) << '\n';
    file.flush();
    if (!file) throw IoError(concat(path.string(), ": write failed"));
  }
  out.commit();
}

Centerline read_centerline_json(const std::filesystem::path& path) {
  const nlohmann::json doc = read_json_file(path, "centerline");
  const std::string where = path.string();
  auto fail = [&](const std::string& key, const std::string& expected) -> void {
    throw InvalidInput(concat(where, ": ", key, ": expected ", expected));
  };
  if (!doc.is_object()) fail("(top level)", "an object with \"space\", \"units\" and \"points\"");
  auto expect_string = [&](const char* key, const char* value) {
    const auto it = doc.find(key);
    if (it == doc.end() || !it->is_string() || it->get<std::string>() != value) {
      fail(key, concat("the string \"", value, "\""));
    }
  };
  expect_string("space", "LPS");
  expect_string("units", "mm");
  const auto pts = doc.find("points");
  if (pts == doc.end() || !pts->is_array()) fail("points", "an array of points");
  auto number = [&](const nlohmann::json& j, const std::string& key) {
    if (!j.is_number()) fail(key, "a number");
    const double v = j.get<double>();
    if (!std::isfinite(v)) fail(key, "a finite number");
    return v;
  };
  Centerline c;
  c.points.reserve(pts->size());
  for (std::size_t i = 0; i < pts->size(); ++i) {
    const nlohmann::json& p = (*pts)[i];
    const std::string at = concat("points[", i, "]");
    if (!p.is_object()) fail(at, "an object with \"position\", \"radius\" and \"arc_length\"");
    CenterlineNode n;
    const auto pos = p.find("position");
    if (pos == p.end() || !pos->is_array() || pos->size() != 3) fail(at + ".position", "[x, y, z]");
    for (int k = 0; k < 3; ++k) n.position[k] = number((*pos)[static_cast<std::size_t>(k)], concat(at, ".position[", k, "]"));
    const auto r = p.find("radius");
    if (r == p.end()) fail(at + ".radius", "a number (mm)");
    n.radius_mm = number(*r, at + ".radius");
    if (n.radius_mm < 0.0) fail(at + ".radius", "a radius >= 0 mm");
    const auto s = p.find("arc_length");
    if (s == p.end()) fail(at + ".arc_length", "a number (mm)");
    n.arc_length_mm = number(*s, at + ".arc_length");
    if (!c.points.empty() && n.arc_length_mm < c.points.back().arc_length_mm) {
      fail(at + ".arc_length", concat("a value >= the previous point's ", c.points.back().arc_length_mm, " mm"));
    }
    c.points.push_back(n);
  }
  return c;
}

}  // namespace colonray
