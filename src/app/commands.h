// The colonray commands, one function each; main.cpp parses the command line (CLI11)
// into these structs and calls them. Each returns the process exit code and throws
// colonray exceptions for bad input, which main turns into a message and exit code.
#pragma once

#include <cstdint>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "src/core/parallel.h"

namespace colonray {
struct Scene;
class Timings;
}  // namespace colonray

namespace colonray::app {

struct CommonArgs {
  int threads = 0;      // 0: all hardware threads
  bool quiet = false;   // no timing summary
};

// --threads wins over the scene's render.threads (and is named as itself in messages).
void apply_threads_option(Scene& scene, const CommonArgs& common);

// Runs `work` with `threads` worker threads (a scene's render.threads once
// apply_threads_option has run; 0: all hardware threads).
template <typename F>
auto run_with_threads(int threads, F&& work) {
  ThreadLimit limit(threads);
  return limit.run(std::forward<F>(work));
}

// The timing summary a command ends with, on stderr unless -q; its total line names the
// worker threads the command ran with and the process's CPU seconds (all threads).
void print_timing_summary(const Timings& timings, const CommonArgs& common, bool merge = true);

// The scene of a command input that is a scene file (.toml), or else a volume file or
// DICOM folder (a scene holding just that volume, with the defaults), with --set overrides.
// Throws IoError if a volume input does not exist.
Scene scene_for_input(const std::string& input, const std::vector<std::string>& sets);

struct RenderArgs {
  std::string scene;                  // empty: the built-in default scene
  std::string output;                 // overrides output.image
  std::string path;                   // "mesh" | "implicit", overrides render.path
  std::string series;                 // DICOM series UID, overrides volume.series
  std::vector<std::string> sets;      // --set section.key=value
};
int run_render(const RenderArgs& args, const CommonArgs& common);

struct MeshArgs {
  std::string scene;
  std::string output;                 // .ply, .vtp, .obj, .stl
  bool ascii = false;
  std::vector<std::string> attributes;  // vertex attributes to compute and export
  std::string quality;                // PLY: attribute duplicated as `quality`
  std::string series;
  std::vector<std::string> sets;
};
int run_mesh(const MeshArgs& args, const CommonArgs& common);

struct PhantomArgs {
  std::string size = "default";
  unsigned long long seed = 1;
  std::string output;                 // volume file or DICOM folder (format by extension)
  bool dicom = false;                 // write `output` as a DICOM series folder
  std::string truth;                  // ground-truth JSON, optional
  std::string type = "int16";         // sample type on disk
  double noise = 20.0;                // HU
  std::string position = "supine";
  bool family = false;                // the randomized family (noise and blur drawn per seed)
  std::vector<double> spacing;        // mm, 3 values; empty: 0.7 x 0.7 x 1.0
};
int run_phantom(const PhantomArgs& args, const CommonArgs& common);

struct CenterlineArgs {
  std::string input;                  // a scene (.toml) or a volume file / DICOM folder
  std::string output;                 // centerline JSON
  std::vector<std::string> sets;      // scene overrides (scene input only)
};
int run_centerline(const CenterlineArgs& args, const CommonArgs& common);

struct FlythroughArgs {
  std::string scene;
  std::string output;                 // folder for frame_00000.png ... and flythrough.mp4
  std::optional<int> frames;          // overrides flythrough.frames
  std::optional<double> step_mm;      // overrides flythrough.step
  std::string side_by_side;           // a second scene rendered beside each frame
  bool no_video = false;              // skip the MP4 even when ffmpeg is present
  std::vector<std::string> sets;      // overrides for both scenes
};
int run_flythrough(const FlythroughArgs& args, const CommonArgs& common);

struct InfoArgs {
  std::string path;
  std::string series;                 // DICOM: describe this series of a folder
  std::uint64_t max_memory_mib = 0;   // read limit; 0: memory_limit_bytes()
};
int run_info(const InfoArgs& args, const CommonArgs& common);

struct CandidatesArgs {
  std::string input;                  // a scene (.toml) or a volume file / DICOM folder
  std::string output;                 // candidates JSON
  std::string kind = "all";           // contrast-cluster | contrast-elevated | all
  std::vector<std::string> sets;      // scene overrides ([lesions] ...)
};
int run_candidates(const CandidatesArgs& args, const CommonArgs& common);

struct EvaluateArgs {
  std::string candidates;             // candidates JSON (colonray candidates)
  std::string truth;                  // truth JSON (colonray phantom --truth, or hand-made)
  double match_radius_mm = 10.0;
  std::string kind = "all";           // evaluate only this candidate kind
  std::string json;                   // optional evaluation JSON
  std::string froc;                   // optional FROC points (CSV)
};
int run_evaluate(const EvaluateArgs& args, const CommonArgs& common);

struct CompareArgs {
  std::string scene;                  // empty: the built-in default scene
  std::string report;                 // folder for report.html, metrics.json, ...; empty: print only
  std::vector<std::string> sweeps;    // --sweep KEY=V1,V2,... (scene keys; several form a grid)
  std::vector<std::string> sets;      // --set section.key=value
  std::string reference = "implicit";  // --reference implicit|mesh
  int seeds = 1;                      // --seeds K
  double target_error = std::numeric_limits<double>::quiet_NaN();  // --target-error E (NaN: none)
  double ao_standard_error = 0.004;   // --reference-ao-se: bound of the converged AO reference
  int ao_max_samples = 16384;         // --reference-ao-max-samples
  int ao_pass_samples = 256;          // --reference-ao-pass-samples
  std::string cache;                  // --cache DIR; empty: default_reference_cache_dir()
  bool no_cache = false;              // --no-cache
};
int run_compare(const CompareArgs& args, const CommonArgs& common);

struct ViewArgs {
  std::string scene;                  // empty: the built-in default scene
  int port = 8019;                    // 0: any free port
  std::string bind = "127.0.0.1";     // loopback unless told otherwise
  std::string bookmarks;              // bookmark folder; empty: <scene folder>/bookmarks
};
int run_view(const ViewArgs& args, const CommonArgs& common);  // view_command.cpp
// colonray study (docs/studies.md): a manifest run locally or as a Slurm job array, the
// merge of a study folder, and the one-task entry point both back ends start.
struct StudyArgs {
  std::string manifest;               // MANIFEST.toml (run a study)
  std::string output;                 // -o DIR
  std::string collect;                // --collect DIR
  std::vector<std::string> run_task;  // --run-task DIR ID (internal: one task)
  int jobs = 1;                       // local: tasks at once
  bool slurm = false;
  bool no_wait = false;
  double poll_seconds = 10.0;         // Slurm: squeue interval while waiting
  std::optional<std::string> partition, time, memory;
  std::optional<int> cpus_per_task, array_throttle;
  std::vector<std::string> sbatch;    // extra #SBATCH lines
  std::vector<std::string> setup;     // extra shell lines before each task
};
int run_study(const StudyArgs& args, const CommonArgs& common);

}  // namespace colonray::app
