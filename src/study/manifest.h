// The study manifest (docs/studies.md): which scans, which commands on each, their scenes,
// overrides and sweeps, and how Slurm should run them. A TOML file read like a scene: every
// unknown, mistyped or out-of-range key is a SceneError naming "file:line:column" and the
// key, so a study never starts from a manifest it half understood.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace colonray::study {

// One scan of the study, after the manifest's inputs were expanded: a phantom seed, or a
// volume file / DICOM folder (given or matched by a glob). Paths are absolute.
struct ScanSpec {
  std::string name;                        // unique; the first part of every task id
  std::string where;                       // "file:line:column" of its [[input]] table
  bool phantom = false;
  std::string phantom_size = "small";      // small | default | full
  unsigned long long seed = 1;
  bool family = false;                     // the randomized family (colonray phantom --family)
  std::vector<double> spacing;             // mm, 3 values; empty: the phantom's 0.7 x 0.7 x 1.0
  std::filesystem::path path;              // volume file or DICOM folder (not a phantom)
  std::filesystem::path truth;             // truth JSON, empty if none (a phantom always has truth)
};

// One command of the manifest: run on every scan, once per variant.
struct CommandSpec {
  std::string where;
  std::string run;                         // render | compare | candidates | flythrough | mesh
  std::string name;                        // task id part; default: `run`
  std::filesystem::path scene;             // empty: the built-in default scene
  std::vector<std::string> sets;           // --set overrides for every variant
  // Sweeps: "key=v1,v2,..."; several form a grid; every point of the grid is one variant
  // (one task per scan), its values given to the command as --set key=value.
  std::vector<std::string> sweeps;
  // candidates (+ evaluate when the scan has truth)
  std::string kind = "all";
  double match_radius_mm = 10.0;
  // flythrough
  std::optional<int> frames;
  std::optional<double> step_mm;
  bool video = false;
  // mesh
  std::string mesh_format = "ply";         // ply | vtp | obj | stl
  std::vector<std::string> attributes;
};

// How --slurm submits the job array (every field has a command-line override).
struct SlurmSpec {
  std::string partition;
  std::string time;                        // sbatch --time, e.g. "00:30:00"
  std::string memory;                      // sbatch --mem, e.g. "4G"
  int cpus_per_task = 1;
  int array_throttle = 0;                  // at most this many array tasks at once; 0: no limit
  std::vector<std::string> sbatch;         // extra "#SBATCH ..." options, e.g. "--account=lab"
  std::vector<std::string> setup;          // shell lines before each task ("module load ...")
};

struct Manifest {
  std::filesystem::path file;
  std::string name;                        // study.name; default: the manifest's stem
  int threads = 0;                         // threads per task; 0: cores / jobs (local), cpus_per_task (Slurm)
  bool keep_volumes = false;               // keep each task's generated phantom volume
  std::vector<ScanSpec> scans;            // in manifest order; globs sorted
  std::vector<CommandSpec> commands;
  SlurmSpec slurm;
};

inline constexpr const char* kStudyCommands[] = {"render", "compare", "candidates", "flythrough", "mesh"};

// Reads and validates a manifest. SceneError (bad input, exit 2) names file:line:column and
// the key for syntax errors, unknown keys, wrong types, values out of range, sweeps that are
// not key=v1,v2; IoError if the file cannot be read.
Manifest read_manifest(const std::filesystem::path& file);
// The same from text (`file` names it in messages; relative paths resolve against its folder).
Manifest parse_manifest(const std::string& text, const std::filesystem::path& file);

}  // namespace colonray::study
