// colonray's command line. CLI11 is confined to this file (it costs ~8 s and 350 MB
// per including translation unit); the commands live in commands.cpp.
#include <algorithm>
#include <cstdlib>
#include <iostream>

#include <CLI/CLI.hpp>

#include "src/app/commands.h"
#include "src/core/errors.h"
#include "src/core/parallel.h"

namespace {

using namespace colonray;

void add_set_option(CLI::App* command, std::vector<std::string>& sets) {
  command->add_option("--set", sets, "Override a scene value: section.key=value (repeatable)")
      ->allow_extra_args(false)
      ->type_name("KEY=VALUE");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App cli("colonray: rendering and analysis for CT colonography research", "colonray");
  cli.require_subcommand(1);
  cli.fallthrough();  // --threads and -q work before or after the command
  cli.set_version_flag("--version", "colonray 0.1.0");
  app::CommonArgs common;
  cli.add_option("--threads", common.threads, "Worker threads (0: all)")->check(CLI::NonNegativeNumber);
  cli.add_flag("-q,--quiet", common.quiet, "Print no timing summary");

  app::RenderArgs render;
  CLI::App* render_cmd = cli.add_subcommand("render", "Render a scene (default: the built-in scene) to an image");
  render_cmd->add_option("scene", render.scene, "Scene file (TOML)");
  render_cmd->add_option("-o,--output", render.output, "Output image (overrides output.image)");
  render_cmd->add_option("--path", render.path, "Ray path (overrides render.path)")
      ->check(CLI::IsMember({"mesh", "implicit"}));
  render_cmd->add_option("--series", render.series, "DICOM series UID (overrides volume.series)");
  add_set_option(render_cmd, render.sets);

  app::MeshArgs mesh;
  CLI::App* mesh_cmd = cli.add_subcommand("mesh", "Export the surface a scene renders");
  mesh_cmd->add_option("scene", mesh.scene, "Scene file (TOML)")->required();
  mesh_cmd->add_option("-o,--output", mesh.output, "Output mesh (.ply, .vtp, .obj, .stl)")->required();
  mesh_cmd->add_flag("--ascii", mesh.ascii, "Write ASCII PLY instead of binary");
  mesh_cmd->add_option("--attributes", mesh.attributes, "Vertex attributes to export, comma-separated")
      ->delimiter(',')
      ->type_name("A,B,...");
  mesh_cmd->add_option("--quality", mesh.quality, "PLY: attribute duplicated as `quality` (MeshLab)");
  mesh_cmd->add_option("--series", mesh.series, "DICOM series UID (overrides volume.series)");
  add_set_option(mesh_cmd, mesh.sets);

  app::PhantomArgs phantom;
  CLI::App* phantom_cmd = cli.add_subcommand("phantom", "Write the built-in colon phantom and its ground truth");
  phantom_cmd->add_option("--size", phantom.size, "small | default | full")
      ->check(CLI::IsMember({"small", "default", "full"}))
      ->capture_default_str();
  phantom_cmd->add_option("--seed", phantom.seed, "Random seed")->capture_default_str();
  phantom_cmd->add_option("-o,--output", phantom.output,
                          "Volume file: .nii, .nii.gz, .nrrd, .nhdr, .mha, .mhd, .json/.raw; or a folder with --dicom")
      ->required();
  phantom_cmd->add_flag("--dicom", phantom.dicom, "Write a DICOM series (int16 CT slices) into the folder -o");
  phantom_cmd->add_option("--truth", phantom.truth, "Ground-truth JSON file");
  phantom_cmd->add_option("--type", phantom.type, "Sample type on disk")
      ->check(CLI::IsMember({"uint8", "int8", "uint16", "int16", "uint32", "int32", "float32", "float64"}))
      ->capture_default_str();
  CLI::Option* phantom_noise =
      phantom_cmd->add_option("--noise", phantom.noise, "Noise sigma, HU")->check(CLI::Range(0.0, 1000.0))->capture_default_str();
  phantom_cmd->add_option("--position", phantom.position, "supine | prone")
      ->check(CLI::IsMember({"supine", "prone"}))
      ->capture_default_str();
  phantom_cmd
      ->add_flag("--family", phantom.family,
                 "The randomized family: lesions, films, pools, stool, noise and blur drawn per seed "
                 "(docs/volume-input.md)")
      ->excludes(phantom_noise);
  phantom_cmd->add_option("--spacing", phantom.spacing, "Voxel spacing X,Y,Z in mm (default 0.7,0.7,1.0)")
      ->delimiter(',')
      ->expected(3)
      ->check(CLI::Range(0.05, 10.0))
      ->type_name("X,Y,Z");

  app::CenterlineArgs centerline;
  CLI::App* centerline_cmd = cli.add_subcommand("centerline", "Extract the lumen centerline to JSON (world mm, with radius)");
  centerline_cmd->add_option("input", centerline.input, "Scene (.toml), volume file or DICOM folder")->required();
  centerline_cmd->add_option("-o,--output", centerline.output, "Centerline JSON")->required();
  add_set_option(centerline_cmd, centerline.sets);

  app::FlythroughArgs fly;
  CLI::App* fly_cmd = cli.add_subcommand("flythrough", "Render frames along the centerline (and an MP4 when ffmpeg is present)");
  fly_cmd->add_option("scene", fly.scene, "Scene file (TOML)")->required();
  fly_cmd->add_option("-o,--output", fly.output, "Output folder")->required();
  CLI::Option* frames_opt = fly_cmd->add_option("--frames", fly.frames, "Number of frames (overrides flythrough.frames)")
                                ->check(CLI::Range(1, 100000));
  fly_cmd->add_option("--step", fly.step_mm, "Arc length between frames, mm (overrides flythrough.step)")
      ->excludes(frames_opt);
  fly_cmd->add_option("--side-by-side", fly.side_by_side, "Second scene rendered beside each frame")
      ;
  fly_cmd->add_flag("--no-video", fly.no_video, "Do not assemble an MP4");
  add_set_option(fly_cmd, fly.sets);

  app::CompareArgs compare;
  CLI::App* compare_cmd = cli.add_subcommand("compare", "Render a scene on both ray paths and measure the mesh path against the implicit reference");
  compare_cmd->add_option("scene", compare.scene, "Scene file (TOML; default: the built-in scene)");
  compare_cmd->add_option("--report", compare.report, "Folder for report.html, metrics.json and the images");
  compare_cmd->add_option("--sweep", compare.sweeps, "Repeat for each value of a scene key; several --sweep form a grid (docs/experiments.md)")
      ->allow_extra_args(false)
      ->type_name("KEY=V1,V2,...");
  compare_cmd->add_option("--reference", compare.reference, "Path of the converged reference of a sweep: implicit | mesh")
      ->capture_default_str();
  compare_cmd->add_option("--seeds", compare.seeds, "Render every sweep row with K seeds: per-pixel noise, bias apart")
      ->capture_default_str();
  compare_cmd->add_option("--target-error", compare.target_error, "Name the fastest row per path whose error RMSE is at most E");
  compare_cmd->add_option("--reference-ao-se", compare.ao_standard_error, "Converged AO reference: bound on the RMS per-pixel standard error")
      ->capture_default_str();
  compare_cmd->add_option("--reference-ao-max-samples", compare.ao_max_samples, "Converged AO reference: sample cap a pixel")
      ->capture_default_str();
  compare_cmd->add_option("--reference-ao-pass-samples", compare.ao_pass_samples, "Converged AO reference: Sobol' samples of each stream's first pass")
      ->capture_default_str();
  compare_cmd->add_option("--cache", compare.cache, "Folder of the converged-reference cache (default $XDG_CACHE_HOME/colonray/references or ~/.cache/colonray/references)");
  compare_cmd->add_flag("--no-cache", compare.no_cache, "Neither read nor write the reference cache");
  add_set_option(compare_cmd, compare.sets);

  app::InfoArgs info;
  CLI::App* info_cmd = cli.add_subcommand("info", "Describe a volume file or DICOM folder");
  info_cmd->add_option("path", info.path, "Volume file or DICOM folder")->required();
  info_cmd->add_option("--series", info.series, "DICOM series UID to describe");
  info_cmd->add_option("--max-memory", info.max_memory_mib,
                       "Refuse volumes needing more MiB to read (default: half the physical memory)")
      ->check(CLI::Range(std::uint64_t{1}, std::uint64_t{1} << 40));

  app::CandidatesArgs candidates;
  CLI::App* candidates_cmd = cli.add_subcommand("candidates", "Find flat-lesion candidates (contrast clusters, with elevation) to JSON");
  candidates_cmd->add_option("input", candidates.input, "Scene (.toml), volume file or DICOM folder")->required();
  candidates_cmd->add_option("-o,--output", candidates.output, "Candidates JSON")->required();
  candidates_cmd->add_option("--kind", candidates.kind, "contrast-cluster | contrast-elevated | all")->capture_default_str();
  add_set_option(candidates_cmd, candidates.sets);

  app::EvaluateArgs evaluate;
  CLI::App* evaluate_cmd = cli.add_subcommand("evaluate", "Sensitivity and false positives of candidates against ground truth");
  evaluate_cmd->add_option("candidates", evaluate.candidates, "Candidates JSON")->required();
  evaluate_cmd->add_option("truth", evaluate.truth, "Truth JSON (colonray phantom --truth)")->required();
  evaluate_cmd->add_option("--match-radius", evaluate.match_radius_mm, "Match radius, mm")->capture_default_str();
  evaluate_cmd->add_option("--kind", evaluate.kind, "contrast-cluster | contrast-elevated | all")->capture_default_str();
  evaluate_cmd->add_option("--json", evaluate.json, "Also write the evaluation as JSON");
  evaluate_cmd->add_option("--froc", evaluate.froc, "Also write the FROC points (one per candidate score) as CSV");

  app::ViewArgs view;
  CLI::App* view_cmd = cli.add_subcommand("view", "Serve an interactive viewer of a scene to a browser (docs/viewer.md)");
  view_cmd->add_option("scene", view.scene, "Scene file (TOML; default: the built-in scene)");
  view_cmd->add_option("--port", view.port, "TCP port (0: any free port)")->check(CLI::Range(0, 65535))->capture_default_str();
  view_cmd->add_option("--bind", view.bind, "Address to listen on (default loopback only)")->capture_default_str();
  view_cmd->add_option("--bookmarks", view.bookmarks, "Bookmark folder (default: bookmarks/ beside the scene)");
  app::StudyArgs study;
  CLI::App* study_cmd = cli.add_subcommand("study", "Run a study manifest over many scans, locally or as a Slurm job array (docs/studies.md)");
  study_cmd->add_option("manifest", study.manifest, "Study manifest (TOML)");
  study_cmd->add_option("-o,--output", study.output, "Study folder: tasks/, results.csv, report.html");
  study_cmd->add_option("--collect", study.collect, "Merge what has finished in a study folder into results.csv and report.html")
      ->type_name("DIR");
  study_cmd->add_option("--run-task", study.run_task, "Run one task of a study folder (what both back ends start)")
      ->expected(2)
      ->type_name("DIR ID");
  study_cmd->add_option("--jobs,-j", study.jobs, "Local: tasks run at once")->check(CLI::Range(1, 4096))->capture_default_str();
  CLI::Option* slurm_opt = study_cmd->add_flag("--slurm", study.slurm, "Submit the tasks as one Slurm job array (sbatch)");
  study_cmd->add_flag("--no-wait", study.no_wait, "Slurm: return after submitting; merge later with --collect")->needs(slurm_opt);
  study_cmd->add_option("--poll", study.poll_seconds, "Slurm: seconds between squeue polls while waiting")
      ->check(CLI::Range(0.1, 3600.0))->capture_default_str()->needs(slurm_opt);
  study_cmd->add_option("--partition", study.partition, "Slurm partition (overrides slurm.partition)")->needs(slurm_opt);
  study_cmd->add_option("--time", study.time, "Slurm time limit per task, e.g. 00:30:00 (overrides slurm.time)")->needs(slurm_opt);
  study_cmd->add_option("--mem", study.memory, "Slurm memory per task, e.g. 4G (overrides slurm.memory)")->needs(slurm_opt);
  study_cmd->add_option("--cpus-per-task", study.cpus_per_task, "Slurm CPUs per task (overrides slurm.cpus_per_task)")
      ->check(CLI::Range(1, 4096))->needs(slurm_opt);
  study_cmd->add_option("--array-throttle", study.array_throttle, "Slurm: at most N array tasks at once (overrides slurm.array_throttle)")
      ->check(CLI::Range(0, 1000000))->needs(slurm_opt);
  study_cmd->add_option("--sbatch", study.sbatch, "Extra #SBATCH option, e.g. --account=lab (repeatable)")
      ->allow_extra_args(false)->type_name("OPTION")->needs(slurm_opt);
  study_cmd->add_option("--setup", study.setup, "Shell line run before each task, e.g. 'module load gcc' (repeatable)")
      ->allow_extra_args(false)->type_name("LINE")->needs(slurm_opt);

  // CLI11 reports a mistyped command as "a subcommand is required"; name the word instead.
  const auto commands = cli.get_subcommands([](const CLI::App*) { return true; });
  for (int a = 1; a < argc; ++a) {
    const std::string word = argv[a];
    if (word == "--threads") {
      ++a;
      continue;
    }
    if (word.empty() || word[0] == '-') continue;
    if (std::none_of(commands.begin(), commands.end(), [&](const CLI::App* c) { return c->get_name() == word; })) {
      std::cerr << "colonray: error: unknown command '" << word << "'; expected one of:";
      for (const CLI::App* c : commands) std::cerr << ' ' << c->get_name();
      std::cerr << '\n';
      return kExitBadInput;
    }
    break;
  }
  try {
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // cli.exit prints the help, the version or the error; CLI11's own codes (100 and up)
    // would break the documented contract, so every usage error is bad input.
    return cli.exit(e) == 0 ? 0 : kExitBadInput;
  }

  try {
    ThreadLimit threads(common.threads);
    return threads.run([&]() -> int {
      if (*render_cmd) return app::run_render(render, common);
      if (*mesh_cmd) return app::run_mesh(mesh, common);
      if (*phantom_cmd) return app::run_phantom(phantom, common);
      if (*info_cmd) return app::run_info(info, common);
      if (*centerline_cmd) return app::run_centerline(centerline, common);
      if (*fly_cmd) return app::run_flythrough(fly, common);
      if (*candidates_cmd) return app::run_candidates(candidates, common);
      if (*evaluate_cmd) return app::run_evaluate(evaluate, common);
      if (*compare_cmd) return app::run_compare(compare, common);
      if (*view_cmd) return app::run_view(view, common);
      if (*study_cmd) return app::run_study(study, common);
      throw InternalError("no command selected although CLI11 requires one");
    });
  } catch (const std::exception& e) {
    const ExitReport report = exit_report(e);
    std::cerr << report.message << '\n';
    return report.code;
  }
}
