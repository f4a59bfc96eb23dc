#include "src/study/manifest.h"

#include <glob.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include <toml++/toml.h>

#include "src/core/errors.h"
#include "src/scene/table_reader.h"
#include "src/study/task_id.h"

namespace colonray::study {

namespace fs = std::filesystem;
using scene_detail::Range;
using scene_detail::TableReader;

namespace {

fs::path resolve(const fs::path& directory, const std::string& p) {
  const fs::path path(p);
  return (path.is_absolute() ? path : directory / path).lexically_normal();
}

// "case1.nii.gz" -> "case1"; a DICOM folder keeps its name.
std::string scan_stem(const fs::path& path) {
  std::string name = path.filename().string();
  if (name.empty()) name = path.parent_path().filename().string();
  for (const char* ext : {".nii.gz", ".nii", ".nrrd", ".nhdr", ".mha", ".mhd", ".json"}) {
    const std::string e(ext);
    if (name.size() > e.size() && name.compare(name.size() - e.size(), e.size(), e) == 0) {
      return name.substr(0, name.size() - e.size());
    }
  }
  return name;
}

std::string replace_all(std::string text, const std::string& from, const std::string& to) {
  for (std::size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size())) {
    text.replace(at, from.size(), to);
  }
  return text;
}

std::vector<fs::path> glob_paths(const std::string& pattern) {
  glob_t g{};
  const int rc = ::glob(pattern.c_str(), GLOB_NOSORT, nullptr, &g);
  std::vector<fs::path> out;
  if (rc == 0) {
    for (std::size_t i = 0; i < g.gl_pathc; ++i) out.emplace_back(g.gl_pathv[i]);
  }
  ::globfree(&g);
  std::sort(out.begin(), out.end());
  return out;
}

std::string where_of(TableReader& t, const std::string& file) {
  // The table's own position: TableReader reports it for a key that is absent.
  try {
    t.fail("\x01", "");
  } catch (const SceneError& e) {
    std::string text = e.what();
    const std::size_t colon = text.find(": ");
    return colon == std::string::npos ? file : text.substr(0, colon);
  }
  return file;
}

void read_study(TableReader& t, Manifest& m) {
  m.name = t.string("name", m.name);
  if (m.name.empty()) t.fail("name", "expected a non-empty name");
  m.threads = t.integer("threads", 0, 0, 4096);
  m.keep_volumes = t.boolean("keep_volumes", false);
  t.finish({"name", "threads", "keep_volumes"});
}

void read_input(TableReader& t, const fs::path& directory, const std::string& file, Manifest& m,
                std::map<std::string, std::string>& names) {
  const int sources = int(t.has("phantom")) + int(t.has("path")) + int(t.has("glob"));
  if (sources != 1) {
    t.fail(t.has("path") ? "path" : t.has("glob") ? "glob" : "phantom",
           "give exactly one of phantom, path or glob");
  }
  const std::string where = where_of(t, file);
  auto add = [&](ScanSpec scan, std::string_view key) {
    if (!valid_id_part(scan.name)) {
      t.fail(key, concat("scan name \"", scan.name, "\": use letters, digits, '.', '-' and '_' only"));
    }
    const auto [it, fresh] = names.emplace(scan.name, where);
    if (!fresh) {
      t.fail(key, concat("scan name \"", scan.name, "\" is already used by the input at ", it->second,
                         "; give this input a name"));
    }
    m.scans.push_back(std::move(scan));
  };
  if (t.has("phantom")) {
    ScanSpec base;
    base.phantom = true;
    base.where = where;
    base.phantom_size = t.string("phantom", "small", {"small", "default", "full"});
    base.family = t.boolean("family", false);
    base.spacing = t.number_list("spacing", {}, Range{0.05, 10.0});
    if (!base.spacing.empty() && base.spacing.size() != 3) t.fail("spacing", "expected 3 values in mm: [x, y, z]");
    if (t.has("seed") && t.has("seeds")) t.fail("seeds", "give seed or seeds, not both");
    std::vector<double> seeds;
    if (t.has("seed")) {
      seeds.push_back(static_cast<double>(t.integer64("seed", 1, 0, std::int64_t{1} << 53)));
    } else {
      t.require("seeds");
      seeds = t.number_list("seeds", {}, Range::non_negative());
      if (seeds.empty()) t.fail("seeds", "expected at least one seed");
      for (double s : seeds) {
        if (s != std::floor(s) || s > 9007199254740992.0) t.fail("seeds", "expected integer seeds");
      }
    }
    const std::string prefix = t.string("name", concat("phantom-", base.phantom_size, base.family ? "-family" : ""));
    for (double s : seeds) {
      ScanSpec scan = base;
      scan.seed = static_cast<unsigned long long>(s);
      scan.name = concat(prefix, "-s", scan.seed);
      add(std::move(scan), t.has("name") ? "name" : "seeds");
    }
    t.finish({"phantom", "seed", "seeds", "family", "spacing", "name"});
    return;
  }
  if (t.has("path")) {
    ScanSpec scan;
    scan.where = where;
    scan.path = resolve(directory, t.string("path", ""));
    std::error_code ec;
    if (!fs::exists(scan.path, ec)) t.fail("path", concat(scan.path.string(), ": no such volume file or DICOM folder"));
    const std::string truth = t.string("truth", "");
    if (!truth.empty()) {
      scan.truth = resolve(directory, truth);
      if (!fs::is_regular_file(scan.truth, ec)) t.fail("truth", concat(scan.truth.string(), ": no such truth file"));
    }
    scan.name = t.string("name", sanitize_id_part(scan_stem(scan.path)));
    add(std::move(scan), t.has("name") ? "name" : "path");
    t.finish({"path", "truth", "name"});
    return;
  }
  const std::string pattern = resolve(directory, t.string("glob", "")).string();
  const std::string truth_pattern = t.string("truth", "");
  const std::vector<fs::path> matches = glob_paths(pattern);
  if (matches.empty()) t.fail("glob", concat(pattern, ": matches no file or folder"));
  for (const fs::path& p : matches) {
    ScanSpec scan;
    scan.where = where;
    scan.path = p;
    const std::string stem = scan_stem(p);
    scan.name = sanitize_id_part(stem);
    if (!truth_pattern.empty()) {
      scan.truth = resolve(directory, replace_all(truth_pattern, "{stem}", stem));
      std::error_code ec;
      if (!fs::is_regular_file(scan.truth, ec)) {
        t.fail("truth", concat(scan.truth.string(), ": no such truth file (for ", p.string(), ")"));
      }
    }
    add(std::move(scan), "glob");
  }
  t.finish({"glob", "truth"});
}

void read_command(TableReader& t, const fs::path& directory, const std::string& file, Manifest& m,
                  std::map<std::string, std::string>& names) {
  CommandSpec c;
  c.where = where_of(t, file);
  t.require("run");
  c.run = t.string("run", "", {"render", "compare", "candidates", "flythrough", "mesh"});
  c.name = t.string("name", c.run);
  if (!valid_id_part(c.name)) t.fail("name", concat("\"", c.name, "\": use letters, digits, '.', '-' and '_' only"));
  const auto [it, fresh] = names.emplace(c.name, c.where);
  if (!fresh) {
    t.fail(t.has("name") ? "name" : "run",
           concat("command name \"", c.name, "\" is already used by the command at ", it->second,
                  "; give this command a name"));
  }
  const std::string scene = t.string("scene", "");
  if (!scene.empty()) {
    c.scene = resolve(directory, scene);
    std::error_code ec;
    if (!fs::is_regular_file(c.scene, ec)) t.fail("scene", concat(c.scene.string(), ": no such scene file"));
  }
  c.sets = t.string_list("set", {});
  for (const std::string& s : c.sets) {
    if (s.find('=') == std::string::npos || s.front() == '=') t.fail("set", concat("\"", s, "\": expected section.key=value"));
  }
  c.sweeps = t.string_list("sweep", {});
  for (const std::string& s : c.sweeps) {
    try {
      (void)parse_sweep(s);
    } catch (const InvalidInput& e) {
      t.fail("sweep", e.what());
    }
  }
  std::vector<std::string_view> known = {"run", "name", "scene", "set", "sweep"};
  if (c.run == "candidates") {
    c.kind = t.string("kind", "all", {"all", "contrast-cluster", "contrast-elevated"});
    c.match_radius_mm = t.number("match_radius", 10.0, Range::positive());
    known.insert(known.end(), {"kind", "match_radius"});
  } else if (c.run == "flythrough") {
    if (t.has("frames") && t.has("step")) t.fail("step", "give frames or step, not both");
    if (t.has("frames")) c.frames = t.integer("frames", 1, 1, 100000);
    if (t.has("step")) c.step_mm = t.number("step", 1.0, Range::positive());
    c.video = t.boolean("video", false);
    known.insert(known.end(), {"frames", "step", "video"});
  } else if (c.run == "mesh") {
    c.mesh_format = t.string("format", "ply", {"ply", "vtp", "obj", "stl"});
    c.attributes = t.string_list("attributes", {});
    known.insert(known.end(), {"format", "attributes"});
  }
  t.finish(known);
  m.commands.push_back(std::move(c));
}

void read_slurm(TableReader& t, SlurmSpec& s) {
  s.partition = t.string("partition", "");
  s.time = t.string("time", "");
  s.memory = t.string("memory", "");
  s.cpus_per_task = t.integer("cpus_per_task", 1, 1, 4096);
  s.array_throttle = t.integer("array_throttle", 0, 0, 1000000);
  s.sbatch = t.string_list("sbatch", {});
  s.setup = t.string_list("setup", {});
  for (const std::string& line : s.sbatch) {
    if (line.rfind("--", 0) != 0 && line.rfind("-", 0) != 0) {
      t.fail("sbatch", concat("\"", line, "\": expected an sbatch option such as --account=lab"));
    }
  }
  t.finish({"partition", "time", "memory", "cpus_per_task", "array_throttle", "sbatch", "setup"});
}

}  // namespace

Manifest parse_manifest(const std::string& text, const fs::path& file) {
  const std::string name = file.string();
  toml::table doc;
  try {
    doc = toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    const auto& begin = e.source().begin;
    throw SceneError(concat(name, ":", begin.line, ":", begin.column, ": ", e.description()));
  }
  const fs::path directory = fs::absolute(file.has_parent_path() ? file.parent_path() : fs::path(".")).lexically_normal();
  std::map<std::string, SourceLocation> locations;
  const std::map<std::string, std::string> no_overrides;
  TableReader root(doc, "", name, &locations, &no_overrides);
  Manifest m;
  m.file = fs::absolute(file);
  m.name = sanitize_id_part(file.stem().string());
  if (std::optional<TableReader> t = root.table("study")) read_study(*t, m);
  std::map<std::string, std::string> scan_names;
  for (TableReader& t : root.table_list("input")) read_input(t, directory, name, m, scan_names);
  std::map<std::string, std::string> command_names;
  for (TableReader& t : root.table_list("command")) read_command(t, directory, name, m, command_names);
  if (std::optional<TableReader> t = root.table("slurm")) read_slurm(*t, m.slurm);
  root.finish({"study", "input", "command", "slurm"});
  if (m.scans.empty()) throw SceneError(concat(name, ": no [[input]]: a study needs at least one scan"));
  if (m.commands.empty()) throw SceneError(concat(name, ": no [[command]]: a study needs at least one command"));
  return m;
}

Manifest read_manifest(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw IoError(concat(file.string(), ": cannot open the study manifest"));
  std::ostringstream text;
  text << in.rdbuf();
  return parse_manifest(text.str(), file);
}

}  // namespace colonray::study
