// The Python module colonray (docs/python.md): exceptions, volumes, the phantom and
// scenes here; the Session in session.cpp. A thin layer: every value is validated and
// every result computed by the pipeline, exactly as for the command line.
#include <cmath>
#include <fstream>
#include <sstream>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "src/core/cancel.h"
#include "src/core/errors.h"
#include "src/io/volume_io.h"
#include "src/phantom/phantom.h"
#include "src/python/bindings.h"
#include "src/python/native_call.h"

namespace py = pybind11;
namespace fs = std::filesystem;

namespace colonray::python {

// --- scenes ---

SceneSource SceneSource::default_scene() {
  SceneSource s;
  s.kind_ = Kind::kDefault;
  s.text_ = std::string(colonray::default_scene_text());
  s.name_ = "<built-in default scene>";
  s.scene_ = s.parse({});
  return s;
}

SceneSource SceneSource::from_file(const fs::path& path) {
  // load_scene's own reading, so a missing file says what the command line says.
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(concat(path.string(), ": cannot open the scene file"));
  std::ostringstream text;
  text << in.rdbuf();
  SceneSource s;
  s.kind_ = Kind::kFile;
  s.text_ = text.str();
  s.name_ = path.string();
  s.directory_ = path.has_parent_path() ? path.parent_path() : fs::path(".");
  s.scene_ = s.parse({});
  return s;
}

SceneSource SceneSource::from_toml(std::string text, std::string name, fs::path directory) {
  SceneSource s;
  s.kind_ = Kind::kText;
  s.text_ = std::move(text);
  s.name_ = std::move(name);
  s.directory_ = std::move(directory);
  s.scene_ = s.parse({});
  return s;
}

Scene SceneSource::parse(const std::vector<std::string>& overrides) const {
  Scene scene = kind_ == Kind::kDefault ? colonray::default_scene(overrides)
                                        : parse_scene(text_, name_, directory_, overrides);
  scene.volume.memory = memory_;
  scene.volume.memory_id = memory_id_;
  return scene;
}

void SceneSource::attach_volume(std::shared_ptr<const Volume> volume) {
  memory_id_ = memory_volume_id(*volume);
  memory_ = std::move(volume);
  scene_ = parse(overrides_);
}

void SceneSource::set(const std::string& assignment) {
  std::vector<std::string> next = overrides_;
  next.push_back(assignment);
  scene_ = parse(next);  // throws before anything changes
  overrides_ = std::move(next);
}

Scene SceneSource::with(const std::vector<std::string>& extra) const {
  if (extra.empty()) return scene_;
  std::vector<std::string> all = overrides_;
  all.insert(all.end(), extra.begin(), extra.end());
  return parse(all);
}

std::string SceneSource::identity() const {
  // The same text as scene_identity() in src/app/compare_commands.cpp.
  std::ostringstream id;
  switch (kind_) {
    case Kind::kDefault: id << name_ << '\n' << text_; break;
    case Kind::kFile: id << fs::absolute(name_).string() << '\n' << text_; break;
    case Kind::kText: id << name_ << '\n' << text_; break;
  }
  id << "\ndirectory " << fs::absolute(scene_.directory).string();
  if (memory_) {
    id << "\nvolume memory " << memory_id_;
  } else if (!scene_.volume.path.empty()) {
    std::error_code ec;
    const auto size = fs::file_size(scene_.volume.path, ec);
    const auto time = fs::last_write_time(scene_.volume.path, ec);
    id << "\nvolume " << fs::absolute(scene_.volume.path).string() << ' ' << (ec ? 0 : size) << ' '
       << (ec ? 0 : time.time_since_epoch().count());
  }
  for (const std::string& set : overrides_) id << "\n--set " << set;
  return id.str();
}

namespace {

std::string toml_string(const std::string& text) {
  std::string out = "\"";
  for (const char c : text) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
          out += buf;
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

}  // namespace

std::string toml_value(const std::string& key, py::handle handle) {
  const py::object value = py::reinterpret_borrow<py::object>(handle);
  const py::module_ numbers = py::module_::import("numbers");
  const std::string type_name = py::str(py::type::of(value).attr("__name__")).cast<std::string>();
  if (PyBool_Check(value.ptr()) || type_name == "bool_") {  // numpy.bool_ is no Integral
    return py::cast<bool>(py::bool_(value)) ? "true" : "false";
  }
  if (py::isinstance(value, numbers.attr("Integral"))) return py::str(py::int_(value)).cast<std::string>();
  if (py::isinstance(value, numbers.attr("Real"))) {
    // repr() is the shortest text that reads back as the same double; TOML spells
    // the non-finite values inf, -inf and nan as Python does.
    return py::repr(py::float_(value)).cast<std::string>();
  }
  if (py::isinstance<py::str>(value)) return toml_string(value.cast<std::string>());
  if (py::isinstance<py::dict>(value)) {
    std::string out = "{";
    bool first = true;
    for (const auto& [k, v] : value.cast<py::dict>()) {
      const std::string name = py::str(k).cast<std::string>();
      out += concat(first ? " " : ", ", toml_string(name), " = ", toml_value(key + "." + name, v));
      first = false;
    }
    return out + " }";
  }
  py::object sequence = value;
  if (py::hasattr(sequence, "tolist")) sequence = sequence.attr("tolist")();  // numpy arrays
  if (py::isinstance<py::list>(sequence) || py::isinstance<py::tuple>(sequence)) {
    std::string out = "[";
    bool first = true;
    for (const py::handle item : sequence) {
      out += concat(first ? "" : ", ", toml_value(key, item));
      first = false;
    }
    return out + "]";
  }
  throw InvalidInput(concat(key, ": cannot set a value of Python type ",
                            py::str(py::type::of(value).attr("__name__")).cast<std::string>(),
                            "; expected bool, int, float, str, a sequence or a dict"));
}

std::string assignment(const std::string& key, py::handle value) {
  if (value.is_none()) {
    if (key.find('=') == std::string::npos) {
      throw InvalidInput(concat(key, ": expected a value (set(\"section.key\", value) or set(\"section.key=value\"))"));
    }
    return key;
  }
  return concat(key, "=", toml_value(key, value));
}

py::object to_python(const nlohmann::json& json) {
  return py::module_::import("json").attr("loads")(json.dump());
}

// --- volumes ---

namespace {

py::array read_only(py::array a) {
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

// A read-only (z, y, x) view of the samples; the array keeps the volume alive.
py::array samples_view(const std::shared_ptr<const Volume>& v) {
  const glm::ivec3 d = v->dims();
  auto* keep = new std::shared_ptr<const Volume>(v);
  py::capsule base(keep, [](void* p) { delete static_cast<std::shared_ptr<const Volume>*>(p); });
  const auto f = static_cast<py::ssize_t>(sizeof(float));
  return read_only(py::array(py::dtype::of<float>(), {d.z, d.y, d.x}, {f * d.x * d.y, f * d.x, f},
                             v->samples().data(), base));
}

glm::dvec3 vec3_arg(const char* name, py::handle value) {
  const std::vector<double> v = py::cast<std::vector<double>>(value);
  if (v.size() != 3) throw InvalidInput(concat(name, ": expected 3 numbers (x, y, z), got ", v.size()));
  return {v[0], v[1], v[2]};
}

std::shared_ptr<const Volume> volume_from_array(const py::array& array, py::handle spacing, py::handle origin,
                                                py::handle direction) {
  if (array.ndim() != 3) {
    throw InvalidInput(concat("Volume: expected a 3-D array indexed (z, y, x), got ", array.ndim(), " dimensions"));
  }
  const auto samples = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(array);
  if (!samples) throw InvalidInput("Volume: the array cannot be converted to float32");
  VolumeGeometry g;
  g.dims = glm::ivec3(static_cast<int>(samples.shape(2)), static_cast<int>(samples.shape(1)),
                      static_cast<int>(samples.shape(0)));
  g.spacing = vec3_arg("spacing", spacing);
  g.origin = vec3_arg("origin", origin);
  if (!direction.is_none()) {
    const auto rows = py::cast<std::vector<std::vector<double>>>(direction);
    if (rows.size() != 3 || rows[0].size() != 3 || rows[1].size() != 3 || rows[2].size() != 3) {
      throw InvalidInput("direction: expected a 3 x 3 matrix whose columns are the x, y, z index axes");
    }
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) g.direction[c][r] = rows[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)];
    }
  }
  std::vector<float> data(samples.data(), samples.data() + samples.size());
  return std::make_shared<const Volume>(g, std::move(data));
}

py::tuple tuple3(const glm::dvec3& v) { return py::make_tuple(v.x, v.y, v.z); }

}  // namespace

py::object to_python(std::shared_ptr<const Volume> volume) { return py::cast(PyVolume{std::move(volume)}); }

namespace {

PyObject* g_error = nullptr;
PyObject* g_invalid_input = nullptr;
PyObject* g_scene_error = nullptr;
PyObject* g_io_error = nullptr;
PyObject* g_internal_error = nullptr;

PyObject* new_exception(py::module_& m, const char* name, py::tuple bases, const char* doc) {
  PyObject* type = PyErr_NewExceptionWithDoc(concat("colonray.", name).c_str(), doc, bases.ptr(), nullptr);
  if (!type) throw py::error_already_set();
  m.add_object(name, py::reinterpret_borrow<py::object>(type));
  return type;  // the module and this reference keep it alive for the process
}

void bind_exceptions(py::module_& m) {
  g_error = new_exception(m, "Error", py::make_tuple(py::handle(PyExc_RuntimeError)),
                          "Base of every error colonray raises on purpose.");
  g_invalid_input = new_exception(m, "InvalidInput", py::make_tuple(py::handle(g_error), py::handle(PyExc_ValueError)),
                                  "A value given by the user (argument, scene value, data) is not acceptable.");
  g_scene_error = new_exception(m, "SceneError", py::make_tuple(py::handle(g_invalid_input)),
                                "A scene or an override is wrong; the message names the place and the key.");
  g_io_error = new_exception(m, "IoError", py::make_tuple(py::handle(g_error), py::handle(PyExc_OSError)),
                             "Reading or writing a file failed, or a file is malformed; the message names it.");
  g_internal_error = new_exception(m, "InternalError", py::make_tuple(py::handle(g_error)),
                                   "An internal invariant does not hold: a bug in colonray (please report).");
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const Interrupted& e) {
      PyErr_SetString(PyExc_KeyboardInterrupt, e.what());
    } catch (const SceneError& e) {
      PyErr_SetString(g_scene_error, e.what());
    } catch (const InvalidInput& e) {
      PyErr_SetString(g_invalid_input, e.what());
    } catch (const IoError& e) {
      PyErr_SetString(g_io_error, e.what());
    } catch (const Error& e) {
      PyErr_SetString(g_error, e.what());
    } catch (const InternalError& e) {
      PyErr_SetString(g_internal_error, e.what());
    }
  });
}

void bind_volumes(py::module_& m) {
  py::class_<PyVolume>(m, "Volume", R"doc(
A float32 HU volume with LPS world geometry: world = origin + direction · (spacing ⊙ index).

The array is indexed (z, y, x), as numpy users (and SimpleITK's GetArrayFromImage)
expect; spacing and origin are given in (x, y, z) order, millimetres, and the columns of
`direction` are the world directions of the x, y and z index axes.
)doc")
      .def(py::init([](const py::array& array, py::object spacing, py::object origin, py::object direction) {
             return PyVolume{volume_from_array(array, spacing, origin, direction)};
           }),
           py::arg("array"), py::arg("spacing") = py::make_tuple(1.0, 1.0, 1.0),
           py::arg("origin") = py::make_tuple(0.0, 0.0, 0.0), py::arg("direction") = py::none(),
           R"doc(Copies `array` (z, y, x; converted to float32 C order) into a volume. Raises InvalidInput
for a non-3-D array or bad geometry (non-positive spacing, singular direction).)doc")
      .def_property_readonly("array", [](const PyVolume& v) { return samples_view(v.volume); },
                             "The samples, (z, y, x) float32, a read-only view without a copy.")
      .def_property_readonly("dims", [](const PyVolume& v) {
             const glm::ivec3 d = v.volume->dims();
             return py::make_tuple(d.x, d.y, d.z);
           }, "Samples along x, y, z (the array's shape reversed).")
      .def_property_readonly("shape", [](const PyVolume& v) {
             const glm::ivec3 d = v.volume->dims();
             return py::make_tuple(d.z, d.y, d.x);
           }, "The array's shape, (z, y, x).")
      .def_property_readonly("spacing", [](const PyVolume& v) { return tuple3(v.volume->geometry().spacing); },
                             "Millimetres between samples along x, y, z.")
      .def_property_readonly("origin", [](const PyVolume& v) { return tuple3(v.volume->geometry().origin); },
                             "World LPS position of sample (0, 0, 0), mm.")
      .def_property_readonly("direction", [](const PyVolume& v) {
             const glm::dmat3& d = v.volume->geometry().direction;
             py::array_t<double> out({3, 3});
             auto w = out.mutable_unchecked<2>();
             for (int r = 0; r < 3; ++r) {
               for (int c = 0; c < 3; ++c) w(r, c) = d[c][r];
             }
             return out;
           }, "3 x 3 matrix whose columns are the world directions of the x, y, z index axes.")
      .def("value_range", [](const PyVolume& v) {
             const auto [lo, hi] = v.volume->value_range();
             return py::make_tuple(lo, hi);
           }, "Smallest and largest sample (HU), NaNs ignored.")
      .def("write", [](const PyVolume& v, const fs::path& path, const std::string& type) {
             VolumeWriteOptions options;
             options.type = parse_sample_type(type);
             CancelFlag cancel;
             call_native(cancel, 0, [&]() { write_volume(*v.volume, path, options); return 0; });
           }, py::arg("path"), py::arg("type") = "float32",
           R"doc(Writes the volume (format by extension: .nii, .nii.gz, .nrrd, .nhdr, .mha, .mhd,
.json/.raw) with samples of `type` (uint8 ... float64). Raises IoError or InvalidInput.)doc")
      .def("__repr__", [](const PyVolume& v) {
        const VolumeGeometry& g = v.volume->geometry();
        return concat("<colonray.Volume ", g.dims.x, " x ", g.dims.y, " x ", g.dims.z, " voxels, spacing ",
                      g.spacing.x, " x ", g.spacing.y, " x ", g.spacing.z, " mm>");
      });

  m.def("read_volume",
        [](const fs::path& path, std::optional<std::string> series, bool resample_uneven_slices,
           std::optional<float> replace_non_finite, std::uint64_t max_memory_mib) {
          VolumeReadOptions options;
          options.series_uid = series.value_or("");
          options.resample_uneven_slices = resample_uneven_slices;
          options.replace_non_finite = replace_non_finite;
          options.max_bytes = max_memory_mib << 20;
          CancelFlag cancel;
          return PyVolume{call_native(cancel, 0, [&]() { return std::make_shared<const Volume>(read_volume(path, options)); })};
        },
        py::arg("path"), py::arg("series") = py::none(), py::arg("resample_uneven_slices") = false,
        py::arg("replace_non_finite") = py::none(), py::arg("max_memory_mib") = 0,
        R"doc(Reads a volume file (NIfTI, NRRD, MetaImage, colonray .json/.raw) or a DICOM folder (`series`:
the SeriesInstanceUID when it holds several), as the scene's [volume] keys of the same names do.
Raises IoError or InvalidInput with the command line's messages.)doc");

  m.def("phantom",
        [](const std::string& size, std::uint64_t seed, std::optional<double> noise, const std::string& position,
           bool family, std::optional<std::vector<double>> spacing) {
          PhantomParams params;
          params.size = parse_phantom_size(size);
          params.seed = seed;
          if (noise) {
            if (family) throw InvalidInput("noise: is drawn per seed with family=True");
            params.noise_sigma_hu = *noise;
          }
          params.position = parse_patient_position(position);
          params.family = family;
          if (spacing) {
            if (spacing->size() != 3) throw InvalidInput(concat("spacing: expected 3 numbers (x, y, z), got ", spacing->size()));
            params.spacing = {(*spacing)[0], (*spacing)[1], (*spacing)[2]};
          }
          CancelFlag cancel;
          auto phantom = call_native(cancel, 0, [&]() { return std::make_shared<const Phantom>(make_phantom(params)); });
          const nlohmann::json truth = truth_to_json(phantom->truth);
          return py::make_tuple(PyVolume{std::shared_ptr<const Volume>(phantom, &phantom->volume)}, to_python(truth));
        },
        py::arg("size") = "default", py::arg("seed") = 1, py::arg("noise") = py::none(), py::arg("position") = "supine",
        py::arg("family") = false, py::arg("spacing") = py::none(),
        R"doc(The built-in colon phantom (colonray phantom): returns (Volume, truth), the truth as the dict of
`colonray phantom --truth`. size: small | default | full; noise: HU (default 20; drawn per seed
with family=True); position: supine | prone; spacing: (x, y, z) mm (default 0.7, 0.7, 1.0).)doc");
}

void bind_scene(py::module_& m) {
  py::class_<SceneSource>(m, "Scene", R"doc(
A scene (docs/scene-reference.md): what to load, the surface, camera, shading and outputs.

Values are changed with set(), which re-parses the scene with the override exactly as
`colonray ... --set key=value` does, so the validation and the messages are the command
line's. A Scene is a value: a Session takes a copy.
)doc")
      .def(py::init([]() { return SceneSource::default_scene(); }), "The built-in default scene.")
      .def_static("default", &SceneSource::default_scene, "The built-in default scene (colonray render without a scene).")
      .def_static("from_file", &SceneSource::from_file, py::arg("path"),
                  "Reads a TOML scene file; relative paths in it resolve against its folder. Raises IoError or SceneError.")
      .def_static("from_toml", &SceneSource::from_toml, py::arg("text"), py::arg("name") = "<toml text>",
                  py::arg("directory") = fs::path("."),
                  "Parses TOML scene text; `name` appears in messages, relative paths resolve against `directory`.")
      .def("set",
           [](SceneSource& s, const std::string& key, py::object value) -> SceneSource& {
             s.set(assignment(key, value));
             return s;
           },
           py::arg("key"), py::arg("value") = py::none(),
           R"doc(Sets one scene key, as --set: scene.set("ao.samples", 64) or scene.set("ao.samples=64").
Python values become TOML (bool, int, float, str, sequences, dicts). Raises SceneError naming the
key (unknown key, wrong type, out of range) and leaves the scene unchanged. Returns the scene.)doc")
      .def("copy", [](const SceneSource& s) { return s; }, "An independent copy.")
      .def("__copy__", [](const SceneSource& s) { return s; })
      .def("__deepcopy__", [](const SceneSource& s, py::dict) { return s; })
      .def_property_readonly("name", [](const SceneSource& s) { return s.scene().name; },
                             "The scene file, or \"<built-in default scene>\".")
      .def_property_readonly("overrides", &SceneSource::overrides, "The set() assignments so far, in order (key=value).")
      .def_property_readonly("path", [](const SceneSource& s) { return std::string(to_string(s.scene().render.path)); },
                             "render.path: \"mesh\" or \"implicit\".")
      .def_property_readonly("image_size", [](const SceneSource& s) {
             const CameraSpec& c = s.scene().camera;
             return py::make_tuple(c.pinhole.width, c.pinhole.height);
           }, "(camera.width, camera.height) of a pinhole camera.")
      .def("__repr__", [](const SceneSource& s) {
        return concat("<colonray.Scene ", s.scene().name, s.overrides().empty() ? "" : concat(", ", s.overrides().size(), " overrides"), ">");
      });
}

}  // namespace

}  // namespace colonray::python

PYBIND11_MODULE(_native, m) {
  using namespace colonray::python;
  m.doc() = "colonray: rendering and analysis for CT colonography research (docs/python.md).";
  m.attr("__version__") = "0.1.0";
  bind_exceptions(m);
  bind_volumes(m);
  bind_scene(m);
  bind_session(m);
}
