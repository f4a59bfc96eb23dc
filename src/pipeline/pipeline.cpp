#include "src/pipeline/pipeline.h"

#include <filesystem>
#include <iomanip>
#include <sstream>

#include "render/implicit_tracer.h"
#include "render/integrator.h"
#include "render/mesh_tracer.h"
#include "render/phong_shader.h"
#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/io/volume_io.h"

namespace colonray {

namespace fs = std::filesystem;

namespace {

// Doubles in keys are printed exactly (17 significant digits), so a key changes
// whenever the value does.
std::string key_number(double v) {
  std::ostringstream out;
  out << std::setprecision(17) << v;
  return out.str();
}

std::string key_vec3(const glm::dvec3& v) {
  return concat("(", key_number(v.x), ",", key_number(v.y), ",", key_number(v.z), ")");
}

}  // namespace

Pipeline::Pipeline(Scene scene, StageCache& cache, Timings& timings)
    : scene_(std::move(scene)), cache_(cache), timings_(timings) {}

std::string Pipeline::volume_key() const {
  const VolumeSpec& v = scene_.volume;
  if (v.phantom) {
    const PhantomParams& p = *v.phantom;
    return concat("phantom size=", phantom_size_name(p.size), " seed=", p.seed,
                  " noise=", key_number(p.noise_sigma_hu), " blur=", key_number(p.blur_sigma_mm),
                  " spacing=", key_vec3(p.spacing), " position=", patient_position_name(p.position));
  }
  // A file is identified by its absolute path, size and modification time, so an
  // edited file is read again.
  std::error_code ec;
  const fs::path abs = fs::absolute(v.path, ec);
  const auto size = fs::is_regular_file(v.path, ec) ? fs::file_size(v.path, ec) : 0;
  const auto mtime = fs::last_write_time(v.path, ec).time_since_epoch().count();
  return concat("file ", abs.string(), " size=", size, " mtime=", mtime, " series=", v.series,
                " resample=", v.resample_uneven_slices, " replace=",
                v.replace_non_finite ? key_number(*v.replace_non_finite) : std::string("none"));
}

std::string Pipeline::implicit_key() const {
  const ImplicitOptions& o = scene_.implicit;
  return concat(volume_key(), " | implicit iso=", key_number(scene_.surface.iso), " mode=", root_mode_name(o.mode),
                " subdivisions=", o.isvr_subdivisions, " regula_falsi=", o.regula_falsi_iterations,
                " tolerance=", key_number(o.tolerance_vox), " bricks=", o.brick_cells,
                " skipping=", o.empty_space_skipping);
}

std::string Pipeline::mesh_key() const {
  return concat(volume_key(), " | marching cubes iso=", key_number(scene_.surface.iso));
}

std::shared_ptr<const VolumeStage> Pipeline::volume_stage() {
  return cache_.get<VolumeStage>(
      stage::kVolume, volume_key(),
      [this]() -> std::shared_ptr<const VolumeStage> {
        auto result = std::make_shared<VolumeStage>();
        if (scene_.volume.phantom) {
          Progress progress("phantom", 100);
          auto phantom = std::make_shared<const Phantom>(make_phantom(*scene_.volume.phantom, &progress));
          result->volume = std::shared_ptr<const Volume>(phantom, &phantom->volume);
          result->truth = std::shared_ptr<const PhantomTruth>(phantom, &phantom->truth);
        } else {
          VolumeReadOptions options;
          options.series_uid = scene_.volume.series;
          options.resample_uneven_slices = scene_.volume.resample_uneven_slices;
          options.replace_non_finite = scene_.volume.replace_non_finite;
          result->volume = std::make_shared<const Volume>(read_volume(scene_.volume.path, options));
        }
        return result;
      },
      &timings_);
}

std::shared_ptr<const Volume> Pipeline::volume() { return volume_stage()->volume; }

std::shared_ptr<const PhantomTruth> Pipeline::phantom_truth() { return volume_stage()->truth; }

std::shared_ptr<const IsoSurface> Pipeline::iso_surface() {
  return cache_.get<IsoSurface>(
      stage::kMarchingCubes, mesh_key(),
      [this]() -> std::shared_ptr<const IsoSurface> {
        const std::shared_ptr<const Volume> v = volume();
        MarchingCubesOptions options;
        options.iso = scene_.surface.iso;
        Progress progress("marching cubes", marching_cubes_work_units(v->geometry()));
        return std::make_shared<const IsoSurface>(marching_cubes(*v, options, &progress));
      },
      &timings_);
}

std::shared_ptr<const SurfaceMesh> Pipeline::surface_mesh() {
  return cache_.get<SurfaceMesh>(
      stage::kMeshBuild, mesh_key() + " | openmesh",
      [this]() -> std::shared_ptr<const SurfaceMesh> {
        const std::shared_ptr<const IsoSurface> surface = iso_surface();
        MeshBuildReport report;
        auto mesh = std::make_shared<SurfaceMesh>(to_surface_mesh(*surface, &report));
        CHECK(report.rejected_faces == 0, "OpenMesh refused ", report.rejected_faces, " of ",
              surface->triangle_count(), " marching-cubes faces");
        return mesh;
      },
      &timings_);
}

std::shared_ptr<const SurfaceTracer> Pipeline::tracer(RenderPath path) {
  switch (path) {
    case RenderPath::kMesh:
      return cache_.get<SurfaceTracer>(
          stage::kBvh, mesh_key() + " | embree",
          [this]() -> std::shared_ptr<const SurfaceTracer> {
            const std::shared_ptr<const SurfaceMesh> mesh = surface_mesh();
            return std::make_shared<const MeshTracer>(*mesh);
          },
          &timings_);
    case RenderPath::kImplicit:
      return cache_.get<SurfaceTracer>(
          stage::kBricks, implicit_key(),
          [this]() -> std::shared_ptr<const SurfaceTracer> {
            return std::make_shared<const ImplicitTracer>(volume(), scene_.surface.iso, scene_.implicit);
          },
          &timings_);
  }
  throw InternalError("unknown render path");
}

std::unique_ptr<Camera> Pipeline::make_camera() const {
  return std::make_unique<PinholeCamera>(scene_.camera);
}

std::unique_ptr<Shader> Pipeline::make_shader() const {
  return make_viewforum_shader(scene_.shading.viewforum);
}

Film Pipeline::render() { return render(scene_.render.path); }

Film Pipeline::render(RenderPath path) {
  const std::shared_ptr<const SurfaceTracer> surface_tracer = tracer(path);
  const std::unique_ptr<Camera> camera = make_camera();
  const std::unique_ptr<Shader> shader = make_shader();
  Film film(camera->width(), camera->height());
  for (const std::string& aov : scene_.output.aovs) film.add_aov(aov);
  ShadingServices services;
  services.tracer = surface_tracer.get();
  services.seed = scene_.render.seed;
  RenderSettings settings;
  ScopedTiming timing(timings_, std::string(stage::kRender));
  timing.note(concat(film.width(), " x ", film.height(), ", ", to_string(path), " path"));
  Progress progress("render", film.pixel_count());
  render_frame(*camera, *surface_tracer, *shader, services, film, settings, &progress);
  return film;
}

}  // namespace colonray
