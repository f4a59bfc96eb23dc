#include "src/app/commands.h"

#include <filesystem>
#include <fstream>
#include <future>
#include <iomanip>
#include <iostream>
#include <optional>
#include <sstream>

#include <tbb/task_arena.h>

#include "meshing/mesh_export.h"
#include "src/core/atomic_file.h"
#include "src/core/errors.h"
#include "src/io/image_io.h"
#include "src/io/legend_image.h"
#include "src/io/dicom_series.h"
#include "src/io/volume_io.h"
#include "src/phantom/phantom.h"
#include "src/phantom/phantom_cache.h"
#include "src/pipeline/pipeline.h"
#include "src/pipeline/behind_wall_shading.h"

namespace colonray::app {

namespace fs = std::filesystem;

namespace {

Scene load(const std::string& scene_file, const std::vector<std::string>& sets, const std::string& series) {
  Scene scene = scene_file.empty() ? default_scene(sets) : load_scene(scene_file, sets);
  if (!series.empty()) {
    if (scene.volume.path.empty()) throw InvalidInput("--series applies only to a scene whose volume is a DICOM folder");
    scene.volume.series = series;
    scene.locations["volume.series"] = SourceLocation{"--series " + series};
  }
  return scene;
}

// `<stem>.exr` beside the image.
fs::path aov_path_for(const fs::path& image) {
  fs::path p = image;
  return p.replace_extension(".exr");
}

}  // namespace

void apply_threads_option(Scene& scene, const CommonArgs& common) {
  if (common.threads <= 0) return;
  scene.render.threads = common.threads;
  scene.locations["render.threads"] = SourceLocation{concat("--threads ", common.threads)};
}

void print_timing_summary(const Timings& timings, const CommonArgs& common, bool merge) {
  if (common.quiet) return;
  const int threads = tbb::this_task_arena::max_concurrency();
  std::ostringstream note;
  note << threads << (threads == 1 ? " thread, " : " threads, ") << std::fixed << std::setprecision(2)
       << process_cpu_seconds() << " CPU-s";
  timings.print(std::cerr, "timing summary", merge, note.str());
}

int run_render(const RenderArgs& args, const CommonArgs& common) {
  Timings timings;
  Scene scene = load(args.scene, args.sets, args.series);
  // Command-line options win over the scene and --set, and are named as themselves.
  if (!args.output.empty()) {
    scene.output.image = args.output;
    scene.locations["output.image"] = SourceLocation{"-o " + args.output};
  }
  if (!args.path.empty()) {
    scene.render.path = args.path == "implicit" ? RenderPath::kImplicit : RenderPath::kMesh;
    scene.locations["render.path"] = SourceLocation{"--path " + args.path};
  }
  apply_threads_option(scene, common);
  return run_with_threads(scene.render.threads, [&]() -> int {
    StageCache cache;
    Pipeline pipeline(std::move(scene), cache, timings, default_phantom_cache_dir());
    // One frame: its BVH holds only what the frame's rays reach, built at low quality
    // unless the scene names one.
    pipeline.set_single_view(true);
    // A shader that colours the wall by a value has a legend, written beside the image.
    // Checked before rendering, so a scene asking for a legend it cannot have writes nothing.
    const std::optional<ShaderLegend> legend = pipeline.legend();
    if (!pipeline.scene().output.legend.empty()) {
      if (!legend) {
        throw SceneError(concat(pipeline.scene().where("output.legend").str(), ": output.legend: shading.model = \"",
                                to_string(pipeline.scene().shading.model), "\" colours the wall by no value; there is no legend"));
      }
    }
    const bool exr = !pipeline.scene().output.aovs.empty();
    // The EXR and the legend need the OpenImageIO module: load it beside the render (its
    // 0.4 s of dynamic loading), not after. A failure shows again at the write.
    std::future<void> image_library;
    if (exr || legend) {
      image_library = std::async(std::launch::async, [] {
        try {
          preload_image_library();
        } catch (const std::exception&) {
        }
      });
    }
    const Film film = pipeline.render();
    if (image_library.valid()) image_library.get();
    const fs::path image = pipeline.scene().output.image;
    const fs::path ao_image = pipeline.scene().output.ao_image;  // the AO factor alone
    fs::path legend_path;
    if (legend) {
      legend_path = pipeline.scene().output.legend;
      if (legend_path.empty()) legend_path = fs::path(image).replace_extension().concat(".legend.png");
    }
    std::vector<LegendTick> ticks;
    {
      ScopedTiming t(timings, "write");
      // Image, AOVs, AO image and legend appear together or not at all.
      OutputTransaction out;
      const fs::path image_temp = out.add(image);
      const fs::path exr_temp = exr ? out.add(aov_path_for(image)) : fs::path();
      const fs::path ao_temp = ao_image.empty() ? fs::path() : out.add(ao_image);
      const fs::path legend_temp = legend ? out.add(legend_path) : fs::path();
      write_color_image(image_temp, film.color_view());
      if (exr) write_aov_exr(exr_temp, film.channels_view());
      if (!ao_image.empty()) write_gray_image(ao_temp, film.width(), film.height(), film.channel(film.find_channel("ao")).data);
      if (legend) {
        const LegendImage legend_image = make_legend(legend->map, legend->ticks);
        write_legend_png(legend_temp, legend_image, legend->title);
        ticks = legend_image.ticks;
      }
      out.commit();
    }
    std::cout << "wrote " << image.string();
    if (exr) std::cout << " and " << aov_path_for(image).string();
    if (!ao_image.empty()) std::cout << " and " << ao_image.string();
    std::cout << " (" << film.width() << " x " << film.height() << ", "
              << to_string(pipeline.scene().render.path) << " path)\n";
    if (legend) {
      std::cout << "legend " << legend_path.string() << ": " << legend->title << ", ticks";
      for (const LegendTick& t : ticks) std::cout << ' ' << t.label;
      std::cout << '\n';
    }
    print_timing_summary(timings, common);
    return 0;
  });
}

int run_mesh(const MeshArgs& args, const CommonArgs& common) {
  Scene scene = load(args.scene, args.sets, args.series);
  apply_threads_option(scene, common);
  Timings timings;
  StageCache cache;
  Pipeline pipeline(std::move(scene), cache, timings, default_phantom_cache_dir());
  return run_with_threads(pipeline.scene().render.threads, [&]() -> int {
    std::vector<std::string> wanted = args.attributes;
    if (!args.quality.empty()) wanted.push_back(args.quality);
    const std::shared_ptr<const SurfaceMesh> mesh = pipeline.annotated_mesh(wanted);
    MeshExportOptions options;
    options.ascii = args.ascii;
    options.attributes = args.attributes;
    options.quality_attribute = args.quality;
    {
      ScopedTiming t(timings, "write");
      write_mesh(*mesh, args.output, options);
    }
    std::cout << "wrote " << args.output << " (" << mesh->n_vertices() << " vertices, " << mesh->n_faces()
              << " triangles)\n";
    print_timing_summary(timings, common);
    return 0;
  });
}

int run_phantom(const PhantomArgs& args, const CommonArgs& common) {
  PhantomParams params;
  params.size = parse_phantom_size(args.size);
  params.seed = args.seed;
  params.noise_sigma_hu = args.noise;
  params.position = parse_patient_position(args.position);
  params.family = args.family;
  if (!args.spacing.empty()) params.spacing = {args.spacing[0], args.spacing[1], args.spacing[2]};
  VolumeWriteOptions write_options;
  write_options.type = parse_sample_type(args.type);
  if (!args.dicom) (void)volume_format_of(args.output);  // a bad extension is refused before the work
  Timings timings;
  Phantom phantom;
  {
    ScopedTiming t(timings, "phantom");
    Progress progress("phantom", static_cast<std::size_t>(phantom_geometry(params).dims.z));
    phantom = make_phantom_cached(params, default_phantom_cache_dir(), &progress);
  }
  {
    ScopedTiming t(timings, "write");
    // The volume and its truth appear together or not at all.
    OutputTransaction out;
    const fs::path volume_temp =
        out.add(args.output, args.dicom ? OutputTransaction::Kind::kFolder : OutputTransaction::Kind::kFile);
    const fs::path truth_temp = args.truth.empty() ? fs::path() : out.add(args.truth);
    if (args.dicom) {
      DicomWriteOptions dicom;
      dicom.description = concat("colonray phantom ", args.size, " seed ", args.seed, " ", args.position);
      write_dicom_series(phantom.volume, volume_temp, dicom);
    } else {
      write_volume(phantom.volume, volume_temp, write_options);
    }
    if (!args.truth.empty()) {
      std::ofstream file(truth_temp);
      file << std::setw(2) << truth_to_json(phantom.truth) << '\n';
      file.close();
      if (!file) throw IoError(concat(args.truth, ": write failed"));
    }
    out.commit();
  }
  const glm::ivec3 d = phantom.volume.dims();
  std::cout << "wrote " << args.output << " (" << d.x << " x " << d.y << " x " << d.z << " voxels, "
            << args.type << ")";
  if (!args.truth.empty()) std::cout << " and " << args.truth;
  std::cout << '\n';
  print_timing_summary(timings, common);
  return 0;
}

int run_info(const InfoArgs& args, const CommonArgs&) {
  VolumeReadOptions options;
  options.series_uid = args.series;
  options.max_bytes = args.max_memory_mib << 20;
  const VolumeInfo info = read_volume_info(args.path, options);
  // 7 significant digits: formats such as NIfTI store geometry as float32.
  std::cout << std::setprecision(7);
  std::cout << "path:       " << args.path << '\n' << "format:     " << to_string(info.format) << '\n';
  if (!info.series.empty()) {
    std::cout << "series:     " << info.series.size() << " found\n";
    for (const DicomSeriesInfo& s : info.series) {
      std::cout << "  " << (s.uid.empty() ? "(no SeriesInstanceUID)" : s.uid) << "  " << s.modality << "  " << s.files << " files  " << s.description
                << (s.uid == info.series_uid ? "  (described below)" : "") << '\n';
    }
    if (!info.has_volume) {
      std::cout << "(several series: pick one with --series UID)\n";
      return 0;
    }
  }
  const VolumeGeometry& g = info.geometry;
  std::cout << "dimensions: " << g.dims.x << " x " << g.dims.y << " x " << g.dims.z << " voxels\n"
            << "spacing:    " << g.spacing.x << " x " << g.spacing.y << " x " << g.spacing.z << " mm\n"
            << "origin:     (" << g.origin.x << ", " << g.origin.y << ", " << g.origin.z << ") mm, LPS\n"
            << "direction:  ";
  for (int r = 0; r < 3; ++r) {
    std::cout << (r ? "            " : "") << "[" << g.direction[0][r] << ", " << g.direction[1][r] << ", "
              << g.direction[2][r] << "]\n";
  }
  std::cout << "samples:    " << info.component_type << " on disk\n"
            << "values:     " << info.min_value << " to " << info.max_value << " HU\n";
  return 0;
}

namespace {

// A TOML basic string holding `text`.
std::string toml_string(const std::string& text) {
  std::string out = "\"";
  for (char c : text) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

}  // namespace

Scene scene_for_input(const std::string& input, const std::vector<std::string>& sets) {
  if (fs::path(input).extension() == ".toml") return load_scene(input, sets);
  std::error_code ec;
  if (!fs::exists(input, ec)) throw IoError(concat(input, ": no such volume file or DICOM folder"));
  const fs::path abs = fs::absolute(input, ec);
  return parse_scene(concat("[volume]\npath = ", toml_string(abs.string()), "\n"), input, fs::current_path(), sets);
}

}  // namespace colonray::app
