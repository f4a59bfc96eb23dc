#include "src/study/plan.h"

#include <cstdint>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>

#include "src/core/atomic_file.h"
#include "src/core/errors.h"
#include "src/scene/scene.h"
#include "src/study/task_id.h"
#include "src/study/task_scene.h"

namespace colonray::study {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<TaskStep> steps_for(const ScanSpec& scan, const CommandSpec& c, const std::vector<std::string>& variant,
                                const fs::path& truth) {
  std::vector<TaskStep> steps;
  if (scan.phantom) {
    TaskStep s{"phantom", {"phantom", "--size", scan.phantom_size, "--seed", std::to_string(scan.seed), "-o",
                           "{out}/input/volume.mha", "--truth", "{out}/truth.json"}};
    if (scan.family) s.args.push_back("--family");
    if (!scan.spacing.empty()) {
      std::ostringstream v;
      v << std::setprecision(17) << scan.spacing[0] << "," << scan.spacing[1] << "," << scan.spacing[2];
      s.args.insert(s.args.end(), {"--spacing", v.str()});
    }
    steps.push_back(std::move(s));
  }
  std::vector<std::string> sets;
  for (const std::string& s : c.sets) sets.insert(sets.end(), {"--set", s});
  for (const std::string& s : variant) sets.insert(sets.end(), {"--set", s});
  TaskStep main{c.run, {c.run, "{scene}"}};
  auto& a = main.args;
  if (c.run == "render") {
    a.insert(a.end(), {"-o", "{out}/image.png"});
  } else if (c.run == "compare") {
    a.insert(a.end(), {"--report", "{out}/compare"});
  } else if (c.run == "candidates") {
    a.insert(a.end(), {"-o", "{out}/candidates.json", "--kind", c.kind});
  } else if (c.run == "flythrough") {
    a.insert(a.end(), {"-o", "{out}/flythrough"});
    if (c.frames) a.insert(a.end(), {"--frames", std::to_string(*c.frames)});
    if (c.step_mm) {
      std::ostringstream v;
      v << std::setprecision(17) << *c.step_mm;
      a.insert(a.end(), {"--step", v.str()});
    }
    if (!c.video) a.push_back("--no-video");
  } else if (c.run == "mesh") {
    a.insert(a.end(), {"-o", "{out}/mesh." + c.mesh_format});
    if (!c.attributes.empty()) {
      std::string list;
      for (const std::string& at : c.attributes) list += (list.empty() ? "" : ",") + at;
      a.insert(a.end(), {"--attributes", list});
    }
  } else {
    throw InternalError(concat("unknown study command ", c.run));
  }
  a.insert(a.end(), sets.begin(), sets.end());
  steps.push_back(std::move(main));
  if (c.run == "candidates" && !truth.empty()) {
    std::ostringstream r;
    r << std::setprecision(17) << c.match_radius_mm;
    steps.push_back({"evaluate",
                     {"evaluate", "{out}/candidates.json", truth.string(), "--match-radius", r.str(), "--kind", c.kind,
                      "--json", "{out}/evaluation.json", "--froc", "{out}/froc.csv"}});
  }
  return steps;
}

json scan_json(const ScanSpec& s) {
  json j = {{"name", s.name}, {"where", s.where}};
  if (s.phantom) {
    j["phantom"] = {{"size", s.phantom_size}, {"seed", s.seed}, {"family", s.family}, {"spacing", s.spacing}};
  } else {
    j["path"] = s.path.string();
    j["truth"] = s.truth.string();
  }
  return j;
}

ScanSpec scan_from(const json& j) {
  ScanSpec s;
  s.name = j.at("name").get<std::string>();
  s.where = j.value("where", "");
  if (j.contains("phantom")) {
    s.phantom = true;
    s.phantom_size = j["phantom"].at("size").get<std::string>();
    s.seed = j["phantom"].at("seed").get<unsigned long long>();
    s.family = j["phantom"].value("family", false);
    s.spacing = j["phantom"].value("spacing", std::vector<double>{});
  } else {
    s.path = j.at("path").get<std::string>();
    s.truth = j.value("truth", "");
  }
  return s;
}

json command_json(const CommandSpec& c) {
  return {{"name", c.name}, {"run", c.run}, {"where", c.where}, {"scene", c.scene.string()},
          {"set", c.sets}, {"sweep", c.sweeps}};
}

CommandSpec command_from(const json& j) {
  CommandSpec c;
  c.name = j.at("name").get<std::string>();
  c.run = j.at("run").get<std::string>();
  c.where = j.value("where", "");
  c.scene = j.value("scene", "");
  c.sets = j.value("set", std::vector<std::string>{});
  c.sweeps = j.value("sweep", std::vector<std::string>{});
  return c;
}

json task_json(const Task& t) {
  json steps = json::array();
  for (const TaskStep& s : t.steps) steps.push_back({{"name", s.name}, {"args", s.args}});
  return {{"id", t.id},           {"scan", t.scan},     {"command", t.command},
          {"run", t.run},         {"variant", t.variant}, {"scene", t.scene.string()},
          {"volume", t.volume.string()}, {"truth", t.truth.string()}, {"steps", steps},
          {"fingerprint", t.fingerprint}};
}

Task task_from(const json& j) {
  Task t;
  t.id = j.at("id").get<std::string>();
  t.scan = j.at("scan").get<std::string>();
  t.command = j.at("command").get<std::string>();
  t.run = j.at("run").get<std::string>();
  t.variant = j.at("variant").get<std::string>();
  t.scene = j.at("scene").get<std::string>();
  t.volume = j.at("volume").get<std::string>();
  t.truth = j.at("truth").get<std::string>();
  for (const json& s : j.at("steps")) {
    t.steps.push_back({s.at("name").get<std::string>(), s.at("args").get<std::vector<std::string>>()});
  }
  t.fingerprint = j.at("fingerprint").get<std::string>();
  return t;
}

}  // namespace

std::string fingerprint_of(const std::string& text) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  std::ostringstream out;
  out << std::hex << std::setw(16) << std::setfill('0') << h;
  return out.str();
}

const Task* Plan::find(const std::string& id) const {
  for (const Task& t : tasks) {
    if (t.id == id) return &t;
  }
  return nullptr;
}

Plan build_plan(const Manifest& manifest) {
  Plan plan;
  plan.name = manifest.name;
  plan.manifest = manifest.file;
  plan.keep_volumes = manifest.keep_volumes;
  plan.scans = manifest.scans;
  plan.commands = manifest.commands;
  // Variants per command, each checked against the command's scene once.
  std::vector<std::vector<std::vector<std::string>>> variants;
  std::vector<std::string> scene_texts;
  for (const CommandSpec& c : manifest.commands) {
    std::vector<Sweep> sweeps;
    for (const std::string& s : c.sweeps) sweeps.push_back(parse_sweep(s));
    variants.push_back(sweep_grid(sweeps));
    scene_texts.push_back(c.scene.empty() ? std::string(default_scene_text()) : read_text(c.scene));
    const std::string scene_name = c.scene.empty() ? std::string("<built-in default scene>") : c.scene.string();
    for (const auto& v : variants.back()) {
      std::vector<std::string> sets = c.sets;
      sets.insert(sets.end(), v.begin(), v.end());
      try {
        const fs::path directory = c.scene.empty() ? fs::current_path() : c.scene.parent_path();
        (void)parse_scene(task_scene_text(c.scene, "/study-scan.mha"), scene_name, directory, sets);
      } catch (const SceneError& e) {
        throw SceneError(concat(c.where, ": command ", c.name, ": ", e.what()));
      }
    }
  }
  std::map<std::string, std::string> ids;
  for (const ScanSpec& scan : manifest.scans) {
    for (std::size_t ci = 0; ci < manifest.commands.size(); ++ci) {
      const CommandSpec& c = manifest.commands[ci];
      for (const auto& v : variants[ci]) {
        Task t;
        t.scan = scan.name;
        t.command = c.name;
        t.run = c.run;
        for (const std::string& s : v) t.variant += (t.variant.empty() ? "" : "+") + s;
        t.id = concat(scan.name, ".", c.name, v.empty() ? "" : ".", variant_id(v));
        t.scene = c.scene;
        t.volume = scan.phantom ? fs::path("{out}/input/volume.mha") : scan.path;
        t.truth = scan.phantom ? fs::path("{out}/truth.json") : scan.truth;
        t.steps = steps_for(scan, c, v, t.truth);
        json basis = task_json(t);
        basis["scene_text"] = fingerprint_of(scene_texts[ci]);
        basis["scan"] = scan_json(scan);
        basis.erase("fingerprint");
        basis["scan"].erase("where");
        t.fingerprint = fingerprint_of(basis.dump());
        const auto [it, fresh] = ids.emplace(t.id, concat(scan.where, " x ", c.where));
        if (!fresh) {
          throw SceneError(concat(c.where, ": task id ", t.id, " is made twice (also by ", it->second,
                                  "); rename a scan or a command"));
        }
        plan.tasks.push_back(std::move(t));
      }
    }
  }
  return plan;
}

json plan_to_json(const Plan& plan) {
  json scans = json::array();
  for (const ScanSpec& s : plan.scans) scans.push_back(scan_json(s));
  json commands = json::array();
  for (const CommandSpec& c : plan.commands) commands.push_back(command_json(c));
  json tasks = json::array();
  for (const Task& t : plan.tasks) tasks.push_back(task_json(t));
  return {{"format", "colonray-study-1"}, {"name", plan.name}, {"manifest", plan.manifest.string()},
          {"keep_volumes", plan.keep_volumes}, {"scans", scans}, {"commands", commands}, {"tasks", tasks}};
}

Plan plan_from_json(const json& j) {
  Plan plan;
  plan.name = j.at("name").get<std::string>();
  plan.manifest = j.at("manifest").get<std::string>();
  plan.keep_volumes = j.value("keep_volumes", false);
  for (const json& s : j.at("scans")) plan.scans.push_back(scan_from(s));
  for (const json& c : j.at("commands")) plan.commands.push_back(command_from(c));
  for (const json& t : j.at("tasks")) plan.tasks.push_back(task_from(t));
  return plan;
}

void write_plan(const Plan& plan, const fs::path& dir) {
  const fs::path target = dir / "study.json";
  AtomicOutput out(target);
  {
    std::ofstream file(out.temp_path(), std::ios::binary);
    file << plan_to_json(plan).dump(2) << '\n';
    file.close();
    if (!file) throw IoError(concat(target.string(), ": write failed"));
  }
  out.commit();
}

Plan read_plan(const fs::path& dir) {
  const fs::path file = dir / "study.json";
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    throw IoError(concat(file.string(), ": cannot open the study plan (is ", dir.string(),
                         " the -o folder of a colonray study?)"));
  }
  try {
    return plan_from_json(json::parse(in));
  } catch (const json::exception& e) {
    throw IoError(concat(file.string(), ": not a colonray study plan: ", e.what()));
  }
}

}  // namespace colonray::study
