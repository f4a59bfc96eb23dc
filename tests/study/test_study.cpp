// The study runner (docs/studies.md): manifest validation, stable task ids,
// sweeps, the task scene, the Slurm batch script, stale temporaries, and a small study
// through the command line (failures reported and kept apart, re-runs skip finished tasks).
// The run through a real Slurm cluster is tests/study/slurm_study_test.sh.
#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "src/core/errors.h"
#include "src/study/backend.h"
#include "src/study/collect.h"
#include "src/study/manifest.h"
#include "src/study/plan.h"
#include "src/study/task_id.h"
#include "src/study/task_runner.h"
#include "src/study/task_scene.h"
#include "tests/cli_runner.h"
#include "tests/temp_dir.h"

namespace colonray::study {
namespace {

namespace fs = std::filesystem;

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

void write(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path) << text;
}

std::string read(const fs::path& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

constexpr const char* kSmallScene = R"(
[volume.phantom]
size = "small"
seed = 4

[camera]
position = [0.0, 0.0, -25.0]
look_at = [0.0, 0.0, 20.0]
width = 24
height = 16
)";

// The message of the SceneError parse_manifest throws for `text`, or "" if it parses.
std::string manifest_error(const std::string& text, const fs::path& file) {
  try {
    (void)parse_manifest(text, file);
  } catch (const SceneError& e) {
    return e.what();
  }
  return "";
}

TEST(StudyManifest, ExpandsPhantomSeedsPathsAndGlobsIntoNamedScans) {
  TempDir dir;
  write(dir.path() / "scans" / "b.nii.gz", "x");
  write(dir.path() / "scans" / "a.nii.gz", "x");
  write(dir.path() / "scans" / "a.truth.json", "{}");
  write(dir.path() / "scans" / "b.truth.json", "{}");
  write(dir.path() / "one.mha", "x");
  write(dir.path() / "dicom" / "case7" / "IM0001.dcm", "x");
  write(dir.path() / "s.toml", kSmallScene);
  const Manifest m = parse_manifest(R"(
[study]
name = "cohort"
threads = 2

[[input]]
phantom = "small"
seeds = [3, 1]

[[input]]
glob = "scans/*.nii.gz"
truth = "scans/{stem}.truth.json"

[[input]]
path = "one.mha"
name = "case-one"

[[input]]
path = "dicom/case7/"

[[command]]
run = "candidates"
match_radius = 8.0

[[command]]
run = "compare"
scene = "s.toml"
sweep = ["surface.step=1,2"]

[slurm]
partition = "short"
cpus_per_task = 4
array_throttle = 10
sbatch = ["--account=lab"]
setup = ["module load colonray"]
)",
                                    dir.path() / "m.toml");
  EXPECT_EQ(m.name, "cohort");
  EXPECT_EQ(m.threads, 2);
  std::vector<std::string> names;
  for (const ScanSpec& s : m.scans) names.push_back(s.name);
  EXPECT_EQ(names, (std::vector<std::string>{"phantom-small-s3", "phantom-small-s1", "a", "b", "case-one", "case7"}));
  EXPECT_TRUE(m.scans[5].path.is_absolute()) << "a DICOM folder, resolved against the manifest's folder";
  EXPECT_EQ(m.scans[2].truth, dir.path() / "scans" / "a.truth.json");
  EXPECT_TRUE(m.scans[4].truth.empty());
  ASSERT_EQ(m.commands.size(), 2u);
  EXPECT_EQ(m.commands[0].match_radius_mm, 8.0);
  EXPECT_EQ(m.commands[1].scene, dir.path() / "s.toml");
  EXPECT_EQ(m.slurm.partition, "short");
  EXPECT_EQ(m.slurm.cpus_per_task, 4);
  EXPECT_EQ(m.slurm.array_throttle, 10);
  EXPECT_EQ(m.slurm.sbatch, std::vector<std::string>{"--account=lab"});
}

TEST(StudyManifest, BadKeysAreNamedWithFileLineAndColumn) {
  TempDir dir;
  const fs::path file = dir.path() / "m.toml";
  const std::string inputs = "[[input]]\nphantom = \"small\"\nseed = 1\n\n";
  struct Case {
    std::string text;
    std::string expect;  // every part must appear in the message
    std::string expect2;
  };
  const Case cases[] = {
      {inputs + "[[command]]\nrun = \"render\"\nscnee = \"x.toml\"\n", ":7:1: unknown key command[0].scnee", "scene"},
      {inputs + "[[command]]\nrun = \"paint\"\n", ":6:7: command[0].run", "\"render\""},
      {inputs + "[[command]]\nrun = \"compare\"\nsweep = [\"surface.step\"]\n", ":7:", "key=v1,v2"},
      {inputs + "[[command]]\nrun = \"compare\"\nsweep = [\"surface.step=1,1\"]\n", "command[0].sweep", "repeated"},
      {inputs + "[[command]]\nrun = \"render\"\nframes = 3\n", "unknown key command[0].frames", ""},
      {"[[input]]\nphantom = \"small\"\nseeds = [1.5]\n[[command]]\nrun = \"render\"\n", ":3:", "integer seeds"},
      {"[[input]]\nglob = \"nothing/*.mha\"\n[[command]]\nrun = \"render\"\n", ":2:", "matches no file"},
      {"[[input]]\npath = \"missing.mha\"\n[[command]]\nrun = \"render\"\n", ":2:", "no such volume"},
      {"[[input]]\nphantom = \"small\"\npath = \"x\"\n[[command]]\nrun = \"render\"\n", "exactly one of", ""},
      {inputs + "[[input]]\nphantom = \"small\"\nseed = 1\n[[command]]\nrun = \"render\"\n", "already used", ""},
      {inputs + "[[command]]\nrun = \"render\"\n[[command]]\nrun = \"render\"\n", "command name \"render\"", ""},
      {inputs + "[[command]]\nrun = \"render\"\n[slurm]\ncpus_per_task = 0\n", "slurm.cpus_per_task", ""},
      {inputs + "[[command]]\nrun = \"render\"\n[slurm]\nsbatch = [\"account=lab\"]\n", "slurm.sbatch", ""},
      {inputs + "[[command]]\nrun = \"render\"\n[studdy]\n", "unknown key studdy", ""},
      {inputs, "no [[command]]", ""},
      {"[[input]\n", "m.toml:1:", ""},
  };
  for (const Case& c : cases) {
    const std::string message = manifest_error(c.text, file);
    EXPECT_TRUE(contains(message, c.expect)) << "manifest:\n" << c.text << "\nmessage: " << message;
    EXPECT_TRUE(contains(message, c.expect2)) << "manifest:\n" << c.text << "\nmessage: " << message;
    EXPECT_TRUE(contains(message, file.string())) << message;
  }
}

TEST(StudyTaskIds, SweepsSplitOutsideBracketsAndFormAGrid) {
  const Sweep s = parse_sweep("camera.position=[0,0,1],[0, 0, 2]");
  EXPECT_EQ(s.key, "camera.position");
  EXPECT_EQ(s.values, (std::vector<std::string>{"[0,0,1]", "[0, 0, 2]"}));
  EXPECT_THROW(parse_sweep("=1,2"), InvalidInput);
  EXPECT_THROW(parse_sweep("surface.step=1,,2"), InvalidInput);
  const auto grid = sweep_grid({parse_sweep("a.b=1,2"), parse_sweep("c.d=x,y,z")});
  ASSERT_EQ(grid.size(), 6u);
  EXPECT_EQ(grid[1], (std::vector<std::string>{"a.b=1", "c.d=y"}));
  EXPECT_EQ(sweep_grid({}).size(), 1u);
  EXPECT_EQ(variant_id({"surface.step=2"}), "surface.step-2");
  EXPECT_EQ(variant_id({"camera.position=[0, 0, 1]", "a.b=\"x\""}), "camera.position-0-0-1+a.b-x");
  EXPECT_EQ(sanitize_id_part("case 1.nii"), "case-1.nii");
  EXPECT_FALSE(valid_id_part(".hidden"));
  EXPECT_FALSE(valid_id_part("a/b"));
}

TEST(StudyPlan, IdsAndFingerprintsDoNotDependOnTheOrderOfInputs) {
  TempDir dir;
  write(dir.path() / "s.toml", kSmallScene);
  const std::string a = "[[input]]\nphantom = \"small\"\nseeds = [1, 2]\n";
  const std::string b = "[[input]]\nphantom = \"default\"\nseed = 5\n";
  const std::string c = "[[command]]\nrun = \"compare\"\nscene = \"s.toml\"\nsweep = [\"surface.step=1,2\"]\n";
  const Plan p1 = build_plan(parse_manifest(a + b + c, dir.path() / "m.toml"));
  const Plan p2 = build_plan(parse_manifest(b + a + c, dir.path() / "m.toml"));
  ASSERT_EQ(p1.tasks.size(), 6u);
  EXPECT_EQ(p1.tasks[0].id, "phantom-small-s1.compare.surface.step-1");
  for (const Task& t : p1.tasks) {
    const Task* u = p2.find(t.id);
    ASSERT_NE(u, nullptr) << t.id;
    EXPECT_EQ(t.fingerprint, u->fingerprint) << t.id;
  }
  // The plan survives its JSON.
  const Plan back = plan_from_json(plan_to_json(p1));
  ASSERT_EQ(back.tasks.size(), p1.tasks.size());
  EXPECT_EQ(back.tasks[3].fingerprint, p1.tasks[3].fingerprint);
  EXPECT_EQ(back.tasks[3].steps.size(), p1.tasks[3].steps.size());
  // Editing the scene changes the fingerprint: a finished task becomes stale.
  write(dir.path() / "s.toml", std::string(kSmallScene) + "[surface]\niso = -600.0\n");
  const Plan p3 = build_plan(parse_manifest(a + b + c, dir.path() / "m.toml"));
  EXPECT_NE(p3.tasks[0].fingerprint, p1.tasks[0].fingerprint);
}

TEST(StudyPlan, CandidatesWithTruthAreEvaluatedAndBadOverridesAreRefusedUpFront) {
  TempDir dir;
  write(dir.path() / "s.toml", kSmallScene);
  const std::string in = "[[input]]\nphantom = \"small\"\nseed = 1\n";
  const Plan p = build_plan(parse_manifest(in + "[[command]]\nrun = \"candidates\"\n", dir.path() / "m.toml"));
  ASSERT_EQ(p.tasks.size(), 1u);
  std::vector<std::string> steps;
  for (const TaskStep& s : p.tasks[0].steps) steps.push_back(s.name);
  EXPECT_EQ(steps, (std::vector<std::string>{"phantom", "candidates", "evaluate"}));
  try {
    (void)build_plan(parse_manifest(in + "[[command]]\nrun = \"render\"\nscene = \"s.toml\"\nset = [\"camera.fvo=3\"]\n",
                                    dir.path() / "m.toml"));
    FAIL() << "expected a SceneError";
  } catch (const SceneError& e) {
    EXPECT_TRUE(contains(e.what(), "m.toml:4:1: command render")) << e.what();
    EXPECT_TRUE(contains(e.what(), "camera.fvo")) << e.what();
  }
  try {
    (void)build_plan(parse_manifest(in + "[[command]]\nrun = \"compare\"\nscene = \"s.toml\"\nsweep = [\"surface.stepp=1,2\"]\n",
                                    dir.path() / "m.toml"));
    FAIL() << "expected a SceneError";
  } catch (const SceneError& e) {
    EXPECT_TRUE(contains(e.what(), "surface.stepp")) << e.what();
  }
}

TEST(StudyTaskScene, ReplacesTheVolumeAndAbsolutizesOtherPaths) {
  TempDir dir;
  write(dir.path() / "scenes" / "s.toml",
        "[volume]\npath = \"old.nii\"\nmax_memory_mib = 64\n[centerline]\npath = \"c.json\"\n"
        "[camera]\nwidth = 8\nheight = 8\n");
  const std::string text = task_scene_text(dir.path() / "scenes" / "s.toml", "/data/scan.mha");
  EXPECT_TRUE(contains(text, "path = '/data/scan.mha'") || contains(text, "path = \"/data/scan.mha\"")) << text;
  EXPECT_TRUE(contains(text, "max_memory_mib = 64")) << text;
  EXPECT_TRUE(contains(text, (dir.path() / "scenes" / "c.json").string())) << text;
  EXPECT_FALSE(contains(text, "old.nii")) << text;
  const std::string from_default = task_scene_text({}, "/data/scan.mha");
  EXPECT_FALSE(contains(from_default, "phantom")) << from_default;
  EXPECT_TRUE(contains(from_default, "/data/scan.mha")) << from_default;
}

TEST(StudySlurm, TheBatchScriptCarriesEveryOptionAndRunsOneTaskPerIndex) {
  SlurmOptions o;
  o.spec.partition = "short";
  o.spec.time = "00:30:00";
  o.spec.memory = "4G";
  o.spec.cpus_per_task = 4;
  o.spec.array_throttle = 8;
  o.spec.sbatch = {"--account=lab", "--qos=low"};
  o.spec.setup = {"module load gcc/12"};
  const std::string s = slurm_script(o, "colonray-x", "/opt/colonray", "/scratch/study", "/scratch/study/slurm/submit-0.tasks", 120);
  for (const char* line :
       {"#!/bin/bash\n", "#SBATCH --array=0-119%8\n", "#SBATCH --partition=short\n", "#SBATCH --time=00:30:00\n",
        "#SBATCH --mem=4G\n", "#SBATCH --cpus-per-task=4\n", "#SBATCH --account=lab\n", "#SBATCH --qos=low\n",
        "#SBATCH --output=/scratch/study/slurm/%A_%a.out\n", "module load gcc/12\n",
        "exec '/opt/colonray' --threads \"${SLURM_CPUS_PER_TASK:-1}\" study --run-task '/scratch/study' \"$id\"\n"}) {
    EXPECT_TRUE(contains(s, line)) << "missing " << line << " in\n" << s;
  }
  EXPECT_EQ(s.rfind("#!", 0), 0u);
  EXPECT_LT(s.find("#SBATCH --qos"), s.find("module load")) << "every #SBATCH line before the first command";
}

TEST(StudyTaskRunner, StaleTemporariesOfATaskAreFoundByItsIdOnly) {
  TempDir dir;
  const fs::path tasks = dir.path() / "tasks";
  for (const char* name : {".case1.partial-123-0.candidates", ".case1.previous-9-2.candidates",
                           ".case1.partial-123-1.compare.surface.step-1", ".case1.x.partial-5-0.candidates",
                           "case1.candidates"}) {
    fs::create_directories(tasks / name);
  }
  EXPECT_EQ(remove_stale_temporaries(dir.path(), "case1.candidates"), 2);
  EXPECT_TRUE(fs::exists(tasks / ".case1.partial-123-1.compare.surface.step-1"));
  EXPECT_TRUE(fs::exists(tasks / ".case1.x.partial-5-0.candidates"));
  EXPECT_TRUE(fs::exists(tasks / "case1.candidates"));
  EXPECT_TRUE(is_timing_column("wall_s"));
  EXPECT_TRUE(is_timing_column("mesh_total_s"));
  EXPECT_TRUE(is_timing_column("peak_rss_mib"));
  EXPECT_FALSE(is_timing_column("image_rmse"));
  EXPECT_FALSE(is_timing_column("status"));
}

TEST(StudyManifest, TheReferenceExampleInDocsParses) {
  const std::string doc = read(fs::path(COLONRAY_SOURCE_DIR) / "docs" / "studies.md");
  const std::size_t begin = doc.find("```toml\n");
  ASSERT_NE(begin, std::string::npos);
  const std::size_t end = doc.find("```", begin + 8);
  const std::string text = doc.substr(begin + 8, end - begin - 8);
  TempDir dir;
  for (const char* f : {"extra/case00.nii.gz", "extra/case00.truth.json", "scans/case01.nii.gz",
                        "scans/case01.truth.json", "scans/case02.nii.gz", "scans/case02.truth.json"}) {
    write(dir.path() / f, "x");
  }
  write(dir.path() / "scenes" / "lesions.toml", kSmallScene);
  write(dir.path() / "scenes" / "small.toml", kSmallScene);
  const Plan plan = build_plan(parse_manifest(text, dir.path() / "cohort.toml"));
  ASSERT_EQ(plan.scans.size(), 3u + 1u + 2u);
  EXPECT_EQ(plan.scans[3].name, "case00");
  EXPECT_EQ(plan.scans[5].name, "case02");
  EXPECT_EQ(plan.scans[5].truth, dir.path() / "scans" / "case02.truth.json");
  EXPECT_EQ(plan.commands.size(), 4u);
  EXPECT_EQ(plan.tasks.size(), 6u * (1u + 2u + 1u + 1u));
  EXPECT_EQ(plan.tasks[1].id, "ph-s1.compare.surface.step-1");
}

// --- through the command line -----------------------------------------------------------

std::vector<std::string> csv_lines(const fs::path& file) {
  std::ifstream in(file);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

TEST(StudyCli, ManifestErrorsExitTwoAndWriteNothing) {
  TempDir dir;
  write(dir.path() / "m.toml", "[[input]]\nphantom = \"small\"\nseed = 1\n[[command]]\nrun = \"render\"\ncolour = 1\n");
  const CliResult r = run_colonray("study m.toml -o out", dir.path());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_TRUE(contains(r.output, "m.toml:6:1: unknown key command[0].colour")) << r.output;
  EXPECT_FALSE(fs::exists(dir.path() / "out"));
  const CliResult c = run_colonray("study --collect nowhere", dir.path());
  EXPECT_EQ(c.exit_code, 1) << c.output;
  EXPECT_TRUE(contains(c.output, "study.json")) << c.output;
  EXPECT_EQ(run_colonray("study m.toml", dir.path()).exit_code, 2);
  EXPECT_EQ(run_colonray("study m.toml -o out --no-wait", dir.path()).exit_code, 2) << "--no-wait needs --slurm";
}

TEST(StudyCli, AFailedTaskIsReportedAndRerunWhileFinishedTasksAreKept) {
  TempDir dir;
  write(dir.path() / "s.toml", kSmallScene);
  // render reads the volume under a 1 MiB limit: a failure at run time, not at planning.
  write(dir.path() / "m.toml", R"(
[[input]]
phantom = "small"
seed = 2

[[command]]
run = "render"
scene = "s.toml"

[[command]]
run = "render"
name = "starved"
scene = "s.toml"
set = ["volume.max_memory_mib=1"]
)");
  const CliResult r = run_colonray("study m.toml -o out --jobs 2", dir.path());
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(contains(r.output, "FAILED phantom-small-s2.starved")) << r.output;
  EXPECT_TRUE(contains(r.output, "max_memory_mib")) << "the end of the failed task's log is shown:\n" << r.output;
  const fs::path ok = dir.path() / "out" / "tasks" / "phantom-small-s2.render";
  const fs::path bad = dir.path() / "out" / "tasks" / "phantom-small-s2.starved";
  ASSERT_TRUE(fs::exists(ok / "image.png")) << r.output;
  EXPECT_FALSE(fs::exists(ok / "input")) << "the generated volume is removed";
  const nlohmann::json st = nlohmann::json::parse(read(ok / "status.json"));
  EXPECT_EQ(st["status"], "ok");
  EXPECT_GT(st["peak_rss_mib"].get<double>(), 1.0);
  EXPECT_GE(st["wall_s"].get<double>(), st["steps"][0]["wall_s"].get<double>());
  EXPECT_EQ(st["figures"]["width"], 24);
  const nlohmann::json failed = nlohmann::json::parse(read(bad / "status.json"));
  EXPECT_EQ(failed["status"], "failed");
  EXPECT_EQ(failed["failed_step"], "render");
  EXPECT_EQ(failed["exit_code"], 1);
  EXPECT_TRUE(contains(read(bad / "log.txt"), "more than the limit")) << read(bad / "log.txt");

  const std::vector<std::string> rows = csv_lines(dir.path() / "out" / "results.csv");
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].rfind("id,scan,command,run,variant,status,exit_code,failed_step,wall_s,cpu_s,peak_rss_mib,width,height", 0), 0u)
      << rows[0];
  EXPECT_EQ(rows[1].rfind("phantom-small-s2.render,phantom-small-s2,render,render,,ok,0,,", 0), 0u) << rows[1];
  EXPECT_EQ(rows[2].rfind("phantom-small-s2.starved,phantom-small-s2,starved,render,,failed,1,render,", 0), 0u) << rows[2];
  const std::string report = read(dir.path() / "out" / "report.html");
  EXPECT_TRUE(contains(report, "Failed and unfinished tasks")) << report;
  EXPECT_TRUE(contains(report, "more than the limit")) << "the log tail is in the report";

  // A killed run of the failed task left a temporary behind; the re-run removes it, runs
  // only the failed task and leaves the finished one alone.
  struct stat before{};
  ASSERT_EQ(::stat((ok / "status.json").c_str(), &before), 0);
  fs::create_directories(dir.path() / "out" / "tasks" / ".phantom-small-s2.partial-99999-0.starved");
  const CliResult again = run_colonray("study m.toml -o out", dir.path());
  EXPECT_EQ(again.exit_code, 1) << again.output;
  EXPECT_TRUE(contains(again.output, "1 finished already, 1 to run (1 failed before, 0 changed")) << again.output;
  EXPECT_FALSE(fs::exists(dir.path() / "out" / "tasks" / ".phantom-small-s2.partial-99999-0.starved"));
  struct stat after{};
  ASSERT_EQ(::stat((ok / "status.json").c_str(), &after), 0);
  EXPECT_EQ(before.st_ino, after.st_ino);
  EXPECT_EQ(before.st_mtim.tv_nsec, after.st_mtim.tv_nsec);

  // --run-task of a finished task does nothing; --collect merges the same rows.
  EXPECT_EQ(run_colonray("study --run-task out phantom-small-s2.render", dir.path()).exit_code, 0);
  struct stat third{};
  ASSERT_EQ(::stat((ok / "status.json").c_str(), &third), 0);
  EXPECT_EQ(before.st_ino, third.st_ino);
  EXPECT_EQ(run_colonray("study --run-task out no-such-task", dir.path()).exit_code, 2);
  const CliResult c = run_colonray("study --collect out", dir.path());
  EXPECT_EQ(c.exit_code, 1) << c.output;
  EXPECT_EQ(csv_lines(dir.path() / "out" / "results.csv").size(), 3u);
}

}  // namespace
}  // namespace colonray::study

namespace colonray::study {
namespace {

TEST(StudyCli, FlythroughAndMeshTasksReportTheirFigures) {
  TempDir dir;
  write(dir.path() / "s.toml", kSmallScene);
  write(dir.path() / "m.toml", R"(
[[input]]
phantom = "small"
seed = 5

[[command]]
run = "flythrough"
scene = "s.toml"
frames = 2

[[command]]
run = "mesh"
scene = "s.toml"
format = "obj"
)");
  const CliResult r = run_colonray("-q study m.toml -o out --jobs 2", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::vector<std::string> rows = csv_lines(dir.path() / "out" / "results.csv");
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_TRUE(contains(rows[0], ",frames,mesh_bytes")) << rows[0];
  EXPECT_TRUE(contains(rows[1], ",ok,0,,") && rows[1].find(",2,") != std::string::npos) << rows[1];
  EXPECT_TRUE(fs::exists(dir.path() / "out" / "tasks" / "phantom-small-s5.flythrough" / "flythrough" / "frame_00001.png"));
  const fs::path mesh = dir.path() / "out" / "tasks" / "phantom-small-s5.mesh" / "mesh.obj";
  ASSERT_TRUE(fs::exists(mesh));
  EXPECT_TRUE(contains(rows[2], concat(",", fs::file_size(mesh)))) << rows[2];
}

}  // namespace
}  // namespace colonray::study
