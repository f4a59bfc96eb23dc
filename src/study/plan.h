// The study plan: every (scan x command x variant) of a manifest as one task with a stable
// id and the colonray command lines that make its outputs. The plan is written to
// DIR/study.json when a study starts; `study --run-task`, the Slurm array and `--collect`
// read it from there, so every back end runs exactly the same tasks.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "src/study/manifest.h"

namespace colonray::study {

// One colonray command line of a task. Arguments may hold the placeholders {out} (the task's
// output folder while it runs), {scene} (the task's scene, written there) and {volume}.
struct TaskStep {
  std::string name;               // "phantom", "candidates", "evaluate", ...
  std::vector<std::string> args;  // after "colonray"
};

struct Task {
  std::string id;                 // "<scan>.<command>[.<variant>]"
  std::string scan;               // ScanSpec::name
  std::string command;            // CommandSpec::name
  std::string run;                // render | compare | candidates | flythrough | mesh
  std::string variant;            // "surface.step=2" ("+"-joined for a grid); empty without sweep
  std::filesystem::path scene;    // the command's scene; empty: the built-in default scene
  std::filesystem::path volume;   // the scan's volume ({out}/input/volume.mha for a phantom)
  std::filesystem::path truth;    // the scan's truth ({out}/truth.json for a phantom); may be empty
  std::vector<TaskStep> steps;
  std::string fingerprint;        // of everything above and the scene file's text
};

struct Plan {
  std::string name;
  std::filesystem::path manifest;
  bool keep_volumes = false;
  std::vector<ScanSpec> scans;
  std::vector<CommandSpec> commands;
  std::vector<Task> tasks;        // scan-major, then command, then variant
  const Task* find(const std::string& id) const;  // nullptr if absent
};

// Expands a manifest. Every command's scene is loaded with its sets and each variant's sets,
// so a bad scene or override is a SceneError (exit 2) before anything runs; two tasks with
// the same id are one too.
Plan build_plan(const Manifest& manifest);

nlohmann::json plan_to_json(const Plan& plan);
Plan plan_from_json(const nlohmann::json& json);
// DIR/study.json, written atomically / read back (IoError naming the file).
void write_plan(const Plan& plan, const std::filesystem::path& dir);
Plan read_plan(const std::filesystem::path& dir);

// 64-bit FNV-1a as 16 hex digits: a fingerprint stable across builds and machines.
std::string fingerprint_of(const std::string& text);

}  // namespace colonray::study
