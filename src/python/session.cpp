// colonray.Session: one scene, one stage cache, many calls (docs/python.md).
//
// Every call builds a Pipeline over the session's scene and the StageCache of one
// CompareSession, exactly as one command-line run does with its cache, so the volume,
// the mesh and the BVH are built once and reused by later renders, meshes, compares
// and candidate searches; a changed scene key reaches only the stages whose keys hold
// it. All native work runs through call_native (GIL released, Ctrl-C cancels renders).
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <fstream>
#include <sstream>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "src/core/errors.h"
#include "src/io/candidates_json.h"
#include "src/io/centerline_json.h"
#include "src/phantom/phantom.h"
#include "src/pipeline/compare.h"
#include "src/pipeline/experiment.h"
#include "src/phantom/phantom_cache.h"
#include "src/pipeline/pipeline.h"
#include "src/python/bindings.h"
#include "src/python/native_call.h"

namespace py = pybind11;
namespace fs = std::filesystem;

namespace colonray::python {

namespace {

py::array read_only(py::array a) {
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

// The film as numpy arrays without copying colour and scalar channels: "image" (H, W, 3)
// linear RGB, "srgb" (H, W, 3) uint8 exactly as the PNG, and one entry per AOV group:
// "depth", "ao", "shadow" (H, W) and "normal", "position" (H, W, 3).
py::dict film_to_python(Film&& film) {
  auto* owned = new Film(std::move(film));
  const py::capsule base(owned, [](void* p) { delete static_cast<Film*>(p); });
  const py::ssize_t h = owned->height(), w = owned->width();
  const auto f = static_cast<py::ssize_t>(sizeof(float));
  py::dict out;
  static_assert(sizeof(glm::vec3) == 3 * sizeof(float));
  out["image"] = py::array(py::dtype::of<float>(), {h, w, py::ssize_t{3}}, {3 * f * w, 3 * f, f},
                           reinterpret_cast<const float*>(owned->color().data()), base);
  py::array_t<std::uint8_t> srgb({h, w, py::ssize_t{3}});
  std::uint8_t* bytes = srgb.mutable_data();
  const std::vector<glm::vec3>& color = owned->color();
  for (std::size_t i = 0; i < color.size(); ++i) {
    for (int c = 0; c < 3; ++c) {
      // As write_color_image writes the PNG (src/io/image_io.cpp).
      bytes[i * 3 + static_cast<std::size_t>(c)] =
          static_cast<std::uint8_t>(std::lround(linear_to_srgb(color[i][c]) * 255.0f));
    }
  }
  out["srgb"] = srgb;
  std::map<std::string, std::vector<const FilmChannel*>> groups;  // "normal" -> x, y, z
  for (const FilmChannel& ch : owned->channels()) {
    const std::size_t dot = ch.name.find('.');
    if (dot == std::string::npos) {
      out[py::str(ch.name)] = py::array(py::dtype::of<float>(), {h, w}, {f * w, f}, ch.data.data(), base);
    } else {
      groups[ch.name.substr(0, dot)].push_back(&ch);
    }
  }
  for (const auto& [name, channels] : groups) {
    const py::ssize_t n = static_cast<py::ssize_t>(channels.size());
    py::array_t<float> a({h, w, n});
    float* dst = a.mutable_data();
    for (std::size_t i = 0; i < owned->pixel_count(); ++i) {
      for (std::size_t c = 0; c < channels.size(); ++c) dst[i * channels.size() + c] = channels[c]->data[i];
    }
    out[py::str(name)] = a;
  }
  return out;
}

// Views of the mesh's points, normals and vertex properties (read-only: the mesh is the
// cached stage's), faces as an (M, 3) int32 copy.
py::dict mesh_to_python(const std::shared_ptr<const SurfaceMesh>& mesh, const std::vector<std::string>& names) {
  auto* keep = new std::shared_ptr<const SurfaceMesh>(mesh);
  const py::capsule base(keep, [](void* p) { delete static_cast<std::shared_ptr<const SurfaceMesh>*>(p); });
  const auto n = static_cast<py::ssize_t>(mesh->n_vertices());
  py::dict out;
  out["vertices"] = read_only(py::array(py::dtype::of<double>(), {n, py::ssize_t{3}},
                                        {py::ssize_t{3 * sizeof(double)}, py::ssize_t{sizeof(double)}},
                                        n ? mesh->points()[0].data() : nullptr, base));
  out["normals"] = read_only(py::array(py::dtype::of<float>(), {n, py::ssize_t{3}},
                                       {py::ssize_t{3 * sizeof(float)}, py::ssize_t{sizeof(float)}},
                                       n ? mesh->vertex_normals()[0].data() : nullptr, base));
  py::array_t<std::int32_t> faces({static_cast<py::ssize_t>(mesh->n_faces()), py::ssize_t{3}});
  std::int32_t* f = faces.mutable_data();
  for (const auto fh : mesh->faces()) {
    for (const auto vh : mesh->fv_range(fh)) *f++ = static_cast<std::int32_t>(vh.idx());
  }
  out["faces"] = faces;
  py::dict attributes;
  for (const std::string& name : names) {
    const char* key = name.c_str();
    if (auto hf = find_vertex_property<float>(*mesh, key)) {
      attributes[py::str(name)] = read_only(py::array(py::dtype::of<float>(), {n}, {py::ssize_t{sizeof(float)}},
                                                      mesh->property(*hf).data_vector().data(), base));
    } else if (auto hd = find_vertex_property<double>(*mesh, key)) {
      attributes[py::str(name)] = read_only(py::array(py::dtype::of<double>(), {n}, {py::ssize_t{sizeof(double)}},
                                                      mesh->property(*hd).data_vector().data(), base));
    } else if (auto hi = find_vertex_property<int>(*mesh, key)) {
      attributes[py::str(name)] = read_only(py::array(py::dtype::of<int>(), {n}, {py::ssize_t{sizeof(int)}},
                                                      mesh->property(*hi).data_vector().data(), base));
    } else if (auto hv = find_vertex_property<OpenMesh::Vec3f>(*mesh, key)) {
      attributes[py::str(name)] = read_only(py::array(py::dtype::of<float>(), {n, py::ssize_t{3}},
                                                      {py::ssize_t{3 * sizeof(float)}, py::ssize_t{sizeof(float)}},
                                                      mesh->property(*hv).data_vector().data()->data(), base));
    } else {
      throw InternalError(concat("mesh attribute '", name, "' was computed but has no supported type"));
    }
  }
  out["attributes"] = attributes;
  return out;
}

std::string kind_name(py::handle key) { return py::str(key).cast<std::string>(); }

class Session {
 public:
  Session(const SceneSource& scene, int threads, bool progress)
      : scene_(scene),
        threads_(threads),
        progress_(progress),
        compare_(
            [this](const std::vector<std::string>& extra) {
              // threads= wins over the scene's render.threads, as --threads does.
              Scene s = scene_.with(extra);
              if (threads_ > 0) s.render.threads = threads_;
              return s;
            },
            timings_, default_phantom_cache_dir()) {
    if (threads < 0) throw InvalidInput(concat("threads=", threads, ": expected 0 (all) or more"));
    compare_.set_cancel_flag(&cancel_);
  }
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  const SceneSource& scene() const { return scene_; }

  template <typename F>
  auto native(F work) -> decltype(work()) {
    // threads= (0) leaves the count to the scene's render.threads (0: all).
    return call_native(cancel_, threads_ > 0 ? threads_ : scene_.scene().render.threads, std::move(work));
  }

  void set(const std::string& assignment) {
    scene_.set(assignment);
    memo_.reset();
  }

  py::dict render(const std::optional<std::string>& path, py::object camera, py::object aovs) {
    std::vector<std::string> extra;
    if (path) {
      if (*path != "mesh" && *path != "implicit") {
        throw InvalidInput(concat("path='", *path, "': expected mesh or implicit"));
      }
      extra.push_back(concat("render.path=\"", *path, "\""));
    }
    if (!camera.is_none()) {
      if (!py::isinstance<py::dict>(camera)) throw InvalidInput("camera: expected a dict of [camera] keys");
      for (const auto& [k, v] : camera.cast<py::dict>()) {
        const std::string key = concat("camera.", kind_name(k));
        extra.push_back(concat(key, "=", toml_value(key, v)));
      }
    }
    const py::object aov_list = aovs.is_none() ? py::cast(std::vector<std::string>{"depth", "normal", "position", "ao", "shadow"}) : aovs;
    extra.push_back(concat("output.aovs=", toml_value("output.aovs", aov_list)));
    Scene scene = scene_for(extra);
    Film film = native([&]() {
      Pipeline pipeline(std::move(scene), compare_.cache(), timings_, default_phantom_cache_dir());
      pipeline.set_progress_lines(progress_);
      pipeline.set_cancel_flag(&cancel_);
      return pipeline.render();
    });
    return film_to_python(std::move(film));
  }

  py::dict mesh(const std::vector<std::string>& attributes) {
    const Scene scene = scene_.scene();
    std::shared_ptr<const SurfaceMesh> mesh = native([&]() {
      Pipeline pipeline(scene, compare_.cache(), timings_, default_phantom_cache_dir());
      pipeline.set_progress_lines(progress_);
      return pipeline.annotated_mesh(attributes);
    });
    return mesh_to_python(mesh, attributes);
  }

  py::object volume() {
    const Scene scene = scene_.scene();
    return to_python(native([&]() {
      Pipeline pipeline(scene, compare_.cache(), timings_, default_phantom_cache_dir());
      pipeline.set_progress_lines(progress_);
      return pipeline.volume();
    }));
  }

  py::object truth() {
    const Scene scene = scene_.scene();
    std::shared_ptr<const PhantomTruth> truth = native([&]() {
      Pipeline pipeline(scene, compare_.cache(), timings_, default_phantom_cache_dir());
      pipeline.set_progress_lines(progress_);
      return pipeline.phantom_truth();
    });
    if (!truth) return py::none();
    return to_python(truth_to_json(*truth));
  }

  py::object candidates(const std::string& kind) {
    std::optional<CandidateKind> only;
    if (!kind.empty() && kind != "all") {
      try {
        only = parse_candidate_kind(kind);
      } catch (const InvalidInput&) {
        throw InvalidInput(concat("kind='", kind, "': expected contrast-cluster, contrast-elevated or all"));
      }
    }
    const Scene scene = scene_.scene();
    const nlohmann::json json = native([&]() {
      Pipeline pipeline(scene, compare_.cache(), timings_, default_phantom_cache_dir());
      pipeline.set_progress_lines(progress_);
      // The stages in the order `colonray candidates` asks for them.
      pipeline.volume();
      pipeline.wall_masks();
      pipeline.contrast_clusters();
      std::vector<Candidate> kept;
      for (const Candidate& c : *pipeline.candidates()) {
        if (!only || c.kind == *only) kept.push_back(c);
      }
      return candidates_to_json(kept);
    });
    return to_python(json);
  }

  py::object centerline() {
    const Scene scene = scene_.scene();
    const std::string text = native([&]() {
      Pipeline pipeline(scene, compare_.cache(), timings_, default_phantom_cache_dir());
      pipeline.set_progress_lines(progress_);
      const std::shared_ptr<const Centerline> c = pipeline.centerline();
      // The command line's file, byte for byte (features/centerline.h has no in-memory form).
      static std::atomic<int> counter{0};
      const fs::path file = fs::temp_directory_path() /
                            concat("colonray-centerline-", ::getpid(), "-", counter.fetch_add(1), ".json");
      write_centerline_json(*c, file);
      std::ifstream in(file, std::ios::binary);
      std::ostringstream s;
      s << in.rdbuf();
      std::error_code ec;
      fs::remove(file, ec);
      return s.str();
    });
    return py::module_::import("json").attr("loads")(text);
  }

  py::object compare(py::object sweep, const std::string& reference, int seeds, std::optional<double> target_error,
                     double ao_se, int ao_max_samples, int ao_pass_samples, std::optional<fs::path> cache_dir,
                     bool use_cache, std::optional<fs::path> report) {
    // The checks of `colonray compare`, in its order, naming the keyword arguments.
    ExperimentOptions options;
    if (!sweep.is_none()) {
      if (py::isinstance<py::dict>(sweep)) {
        for (const auto& [k, values] : sweep.cast<py::dict>()) {
          const std::string key = kind_name(k);
          std::vector<std::string> texts;
          for (const py::handle v : values) {
            // Strings go as the command line's words (ao.sequence=sobol), the rest as TOML.
            texts.push_back(py::isinstance<py::str>(v) ? v.cast<std::string>() : toml_value(key, v));
          }
          std::string argument = key + "=";
          for (std::size_t i = 0; i < texts.size(); ++i) argument += (i ? "," : "") + texts[i];
          options.sweeps.push_back(parse_sweep(argument));
        }
      } else if (py::isinstance<py::str>(sweep)) {
        options.sweeps.push_back(parse_sweep(sweep.cast<std::string>()));
      } else {
        for (const py::handle s : sweep) options.sweeps.push_back(parse_sweep(py::str(s).cast<std::string>()));
      }
    }
    if (reference != "implicit" && reference != "mesh") {
      throw InvalidInput(concat("reference='", reference, "': expected implicit or mesh"));
    }
    options.reference = reference == "mesh" ? RenderPath::kMesh : RenderPath::kImplicit;
    if (seeds < 1 || seeds > 64) throw InvalidInput(concat("seeds=", seeds, ": expected 1 to 64"));
    options.seeds = seeds;
    if (target_error) {
      if (!(*target_error > 0.0 && std::isfinite(*target_error))) {
        throw InvalidInput(concat("target_error=", *target_error, ": expected a positive number"));
      }
      options.target_error = *target_error;
    }
    if (!(ao_se > 0.0 && ao_se < 1.0)) throw InvalidInput(concat("reference_ao_se=", ao_se, ": expected a number in (0, 1)"));
    options.convergence.ao_standard_error = ao_se;
    if (ao_pass_samples < 1 || ao_pass_samples > 4096) {
      throw InvalidInput(concat("reference_ao_pass_samples=", ao_pass_samples, ": expected 1 to 4096"));
    }
    options.convergence.ao_pass_samples = ao_pass_samples;
    if (ao_max_samples < 2 * ao_pass_samples || ao_max_samples > (1 << 20)) {
      throw InvalidInput(concat("reference_ao_max_samples=", ao_max_samples, ": expected ", 2 * ao_pass_samples,
                                " to ", 1 << 20));
    }
    options.convergence.ao_max_samples = ao_max_samples;
    if (use_cache) options.cache_dir = cache_dir ? *cache_dir : default_reference_cache_dir();
    if (options.sweeps.empty() && (seeds > 1 || options.target_error)) {
      throw InvalidInput("seeds and target_error measure sweep rows; give a sweep");
    }
    if (!options.sweeps.empty()) validate_experiment_options(options);
    options.scene_identity = scene_.identity();
    const std::string json = native([&]() {
      for (const SweepSpec& spec : options.sweeps) compare_.validate(spec);
      const CompareResult result = compare_.compare();
      std::optional<ExperimentResult> experiment;
      if (!options.sweeps.empty()) experiment = run_experiment(compare_, options);
      if (report) {
        ScopedTiming t(timings_, "write report");
        write_compare_report(*report, result, experiment ? &*experiment : nullptr);
      }
      return compare_metrics_json(result, experiment ? &*experiment : nullptr);
    });
    return py::module_::import("json").attr("loads")(json);
  }

  py::list timings(bool merge) const {
    py::list out;
    for (const Timings::Entry& e : merge ? timings_.merged() : timings_.entries()) {
      py::dict d;
      d["stage"] = e.stage;
      d["seconds"] = e.seconds;
      d["note"] = e.note;
      out.append(d);
    }
    return out;
  }

  py::list stage_runs() const {
    py::list out;
    for (const StageCache::Run& r : compare_.cache().runs()) {
      py::dict d;
      d["stage"] = r.stage;
      d["key"] = r.key;
      d["seconds"] = r.seconds;
      d["reused"] = r.reused;
      out.append(d);
    }
    return out;
  }

 private:

  // The session's scene with `extra` overrides; the last one is kept, so a loop of
  // renders with the same arguments parses the scene once.
  Scene scene_for(const std::vector<std::string>& extra) {
    if (!memo_ || memo_->first != extra) memo_.emplace(extra, scene_.with(extra));
    return memo_->second;
  }

  SceneSource scene_;
  int threads_ = 0;
  bool progress_ = false;
  Timings timings_;
  CancelFlag cancel_;
  CompareSession compare_;  // owns the StageCache every call shares
  std::optional<std::pair<std::vector<std::string>, Scene>> memo_;
};

}  // namespace

void bind_session(py::module_& m) {
  py::class_<Session>(m, "Session", R"doc(
One scene and the stages built for it, kept in memory across calls.

Every call asks the pipeline for what it needs through one stage cache, exactly as one
command-line run does: the volume, the mesh and the BVH are built by the first call that
needs them and reused by every later one; set() changes a scene key and only the stages
whose parameters hold it are built again. timings() and stage_runs() show what was
computed and what reused. Native work runs with the GIL released; Ctrl-C stops a render
at its next tile and raises KeyboardInterrupt (the session stays usable).
)doc")
      .def(py::init([](const std::optional<SceneSource>& scene, const std::optional<PyVolume>& volume, int threads,
                       bool progress) {
             SceneSource source = scene ? *scene : SceneSource::default_scene();
             if (volume) source.attach_volume(volume->volume);
             return std::make_unique<Session>(source, threads, progress);
           }),
           py::arg("scene") = py::none(), py::kw_only(), py::arg("volume") = py::none(), py::arg("threads") = 0,
           py::arg("progress") = false,
           "A session on a copy of `scene` (default: the built-in scene); volume: a Volume rendered instead of the "
           "scene's phantom or file (no copy; stage keys name its contents, so an equal volume reuses the stages); "
           "threads: TBB worker threads (0: all); progress: draw progress lines on a terminal's stderr.")
      .def_property_readonly("scene", &Session::scene, "A copy of the session's scene.")
      .def("set",
           [](Session& s, const std::string& key, py::object value) -> Session& {
             s.set(assignment(key, value));
             return s;
           },
           py::arg("key"), py::arg("value") = py::none(),
           "Sets a key of the session's scene as Scene.set (same validation, messages); returns the session.")
      .def("render", &Session::render, py::arg("path") = py::none(), py::arg("camera") = py::none(),
           py::arg("aovs") = py::none(),
           R"doc(Renders the scene's camera (as colonray render) and returns a dict of numpy arrays:
"image" (H, W, 3) float32 linear RGB (the film), "srgb" (H, W, 3) uint8 (the PNG's pixels),
and per AOV "depth" (H, W) mm along the unit ray (+inf on a miss), "normal" and "position"
(H, W, 3), "ao" and "shadow" (H, W) -- the EXR's channels. path: "mesh" | "implicit"
(render.path); camera: a dict of [camera] keys (position, look_at, up, fov, width, height,
...) applied as overrides for this call; aovs: the AOVs to return (default all five).)doc")
      .def("mesh", &Session::mesh, py::arg("attributes") = std::vector<std::string>{},
           R"doc(The surface as colonray mesh exports it: {"vertices": (N, 3) float64 world mm,
"normals": (N, 3) float32 (into the lumen), "faces": (M, 3) int32, "attributes": {name: (N,)
or (N, 3) array}} for the named vertex attributes (shape_index, curvedness, k1, k2,
k1_direction, k2_direction, displacement, contrast, contrast_peak_hu, wall_thickness, ao).
Arrays other than faces are read-only views of the cached mesh.)doc")
      .def("volume", &Session::volume, "The HU volume the pipeline uses (after [volume.prefilter]).")
      .def("truth", &Session::truth, "The phantom's ground truth as a dict (colonray phantom --truth), or None.")
      .def("candidates", &Session::candidates, py::arg("kind") = "all",
           R"doc(Flat-lesion candidates, the dict of colonray candidates' JSON ({"candidates": [...]}).
kind: contrast-cluster | contrast-elevated | all.)doc")
      .def("centerline", &Session::centerline,
           "The lumen centerline, the dict of colonray centerline's JSON (space, units, points).")
      .def("compare", &Session::compare, py::arg("sweep") = py::none(), py::arg("reference") = "implicit",
           py::arg("seeds") = 1, py::arg("target_error") = py::none(), py::arg("reference_ao_se") = 0.004,
           py::arg("reference_ao_max_samples") = 16384, py::arg("reference_ao_pass_samples") = 256,
           py::arg("cache_dir") = py::none(), py::arg("use_cache") = true, py::arg("report") = py::none(),
           R"doc(Both ray paths, and with `sweep` an experiment against converged references, as colonray
compare; returns the dict of its metrics.json. sweep: {"ao.samples": [4, 16], ...} (a grid, the
first key outermost; strings are passed as command-line words) or "KEY=V1,V2" strings. The other
arguments are the command's options (--reference, --seeds, --target-error, --reference-ao-se,
--reference-ao-max-samples, --reference-ao-pass-samples, --cache, --no-cache as use_cache=False,
--report DIR).)doc")
      .def("timings", &Session::timings, py::arg("merge") = false,
           R"doc(Every stage time so far: [{"stage", "seconds", "note"}], in order; a stage found in the
cache is noted "reused". merge=True sums repeated stages as the command line's summary.)doc")
      .def("stage_runs", &Session::stage_runs,
           "Every stage-cache request so far: [{\"stage\", \"key\", \"seconds\", \"reused\"}].");
}

}  // namespace colonray::python
