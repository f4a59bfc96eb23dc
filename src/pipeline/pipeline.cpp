#include "src/pipeline/pipeline.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <sstream>

#include "features/mesh_curvature.h"
#include "features/shape_index.h"
#include "render/attribute_tracer.h"
#include "render/behind_wall.h"
#include "render/cancellable_shader.h"
#include "src/pipeline/behind_wall_shading.h"
#include "render/curvature_shader.h"
#include "render/lesion_shader.h"
#include "features/dilation.h"
#include "features/masked_filter.h"
#include "render/flattened_wall_camera.h"
#include "render/implicit_tracer.h"
#include "render/unfolded_cube_camera.h"
#include "render/integrator.h"
#include "render/mesh_tracer.h"
#include "render/phong_shader.h"
#include "meshing/mesh_resolution.h"
#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/io/volume_io.h"
#include "src/phantom/phantom_cache.h"
#include "src/io/centerline_json.h"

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
    : scene_(std::move(scene)), phantom_cache_dir_(default_phantom_cache_dir()), cache_(cache), timings_(timings) {}

std::string Pipeline::volume_key() const {
  const std::optional<AnisotropicDiffusionParams>& f = scene_.volume.prefilter;
  if (!f) return source_volume_key();
  return concat(source_volume_key(), " | prefilter ", to_string(f->method), " iterations=", f->iterations,
                " conductance=", key_number(f->conductance), " time_step=", key_number(f->time_step_mm));
}

std::string Pipeline::source_volume_key() const {
  const VolumeSpec& v = scene_.volume;
  if (v.memory) return concat("memory ", v.memory_id);
  if (v.phantom) {
    const PhantomParams& p = *v.phantom;
    return concat("phantom size=", phantom_size_name(p.size), " seed=", p.seed,
                  " noise=", key_number(p.noise_sigma_hu), " blur=", key_number(p.blur_sigma_mm),
                  " spacing=", key_vec3(p.spacing), " position=", patient_position_name(p.position),
                  " family=", p.family);
  }
  // A file is identified by its absolute path, size and modification time, so an
  // edited file is read again.
  std::error_code ec;
  const fs::path abs = fs::absolute(v.path, ec);
  const auto size = fs::is_regular_file(v.path, ec) ? fs::file_size(v.path, ec) : 0;
  const auto mtime = fs::last_write_time(v.path, ec).time_since_epoch().count();
  return concat("file ", abs.string(), " size=", size, " mtime=", mtime, " series=", v.series,
                " resample=", v.resample_uneven_slices, " replace=",
                v.replace_non_finite ? key_number(*v.replace_non_finite) : std::string("none"),
                " max_memory_mib=", v.max_memory_mib);
}

std::string Pipeline::implicit_key() const {
  const ImplicitOptions& o = scene_.implicit;
  return concat(surface_volume_key(), " | implicit iso=", key_number(scene_.surface.iso), " mode=", root_mode_name(o.mode),
                " subdivisions=", o.isvr_subdivisions, " regula_falsi=", o.regula_falsi_iterations,
                " tolerance=", key_number(o.tolerance_vox), " bricks=", o.brick_cells,
                " skipping=", o.empty_space_skipping);
}

std::string Pipeline::curvature_key() const {
  const CurvatureSpec& c = scene_.curvature;
  if (c.method == CurvatureMethod::kMesh) {
    return concat("curvature mesh rings=", c.mesh.rings, " degree=", c.mesh.fitting_degree);
  }
  return concat("curvature volume sigma=", key_number(c.volume.sigma_mm));
}

std::string Pipeline::mesh_key() const {
  std::string key = concat(surface_volume_key(), " | marching cubes iso=", key_number(scene_.surface.iso));
  if (scene_.surface.step != 1) key += concat(" step=", scene_.surface.step);
  return key;
}

std::string Pipeline::surface_key() const {
  if (scene_.surface.decimate == 1.0) return mesh_key();
  return concat(mesh_key(), " | decimate=", key_number(scene_.surface.decimate));
}

std::string Pipeline::wall_masks_key() const {
  const WallMaskParams& m = scene_.lesions.masks;
  return concat(volume_key(), " | wall masks threshold=", key_number(m.lumen_threshold_hu), " layers=", m.layers,
                " cluster_depth=", key_number(scene_.lesions.clusters.wall_depth_mm),
                " border_air=", m.exclude_border_air, " first=", connectivity_name(m.first_connectivity));
}

std::string Pipeline::wall_filter_key() const {
  const DilationParams& d = scene_.lesions.dilation;
  if (!d.filter_wall) return concat(wall_masks_key(), " | wall filter none");
  return concat(wall_masks_key(), " | wall filter kind=", d.filter.kind == MaskedFilterKind::kGaussian ? "gaussian" : "mean",
                " size=", d.filter.size_vox, " sigma=", key_number(d.filter.sigma_vox));
}

std::string Pipeline::clusters_key() const {
  const PhysicalClusterParams& c = scene_.lesions.clusters;
  return concat(wall_masks_key(), " | clusters threshold=", key_number(c.threshold_hu),
                " min=", key_number(c.min_volume_mm3), " max=", key_number(c.max_volume_mm3),
                " ceiling=", key_number(c.ceiling_mm3), " floor=", c.min_voxels_floor, " keep_large=", c.keep_large,
                " connectivity=", connectivity_name(c.connectivity));
}

std::string Pipeline::surface_volume_key() const {
  const GaussianSplatParams& g = scene_.lesions.dilation.splat;
  const ContrastSplatParams& cg = scene_.lesions.dilation.contrast;
  const std::string splat =
      scene_.lesions.dilation.amplitude == DilationAmplitude::kPerSeed
          ? concat(" gaussian per_seed size=", g.size_vox, " sigma=", key_number(g.sigma_vox), " peak=",
                   key_number(g.peak_hu))
          : concat(" gaussian contrast sigma_mm=", key_number(cg.sigma_mm), " reach=", key_number(cg.reach_sigmas),
                   " gain=", key_number(cg.gain));
  switch (scene_.surface.source) {
    case SurfaceSource::kOriginal: return volume_key();
    case SurfaceSource::kDilatedLesions:
      return concat(wall_filter_key(), " | dilated lesions threshold=", key_number(scene_.lesions.dilation.threshold_hu),
                    splat);
    case SurfaceSource::kDilatedClusters: return concat(clusters_key(), " | dilated clusters", splat);
  }
  throw InternalError("unknown surface source");
}

std::string Pipeline::lesion_attributes_key(const std::vector<std::string>& properties) const {
  std::string key;
  for (const std::string& p : properties) {
    if (p == vertex_property::kDisplacement) {
      key += concat(" displacement max=", key_number(scene_.lesions.displacement.max_distance_mm),
                    " step=", key_number(scene_.lesions.displacement.step_mm));
    } else if (p == vertex_property::kContrast || p == vertex_property::kContrastPeak) {
      key += concat(" ", p, " radius=", key_number(scene_.lesions.contrast_radius_mm), " [", clusters_key(), "]");
    }
  }
  return key;
}

std::shared_ptr<const WallMasks> Pipeline::wall_masks() {
  return cache_.get<WallMasks>(
      stage::kWallMasks, wall_masks_key(),
      [this]() -> std::shared_ptr<const WallMasks> {
        const std::shared_ptr<const Volume> v = volume();
        // Deep enough for the contrast clusters' wall depth on this volume's spacing.
        WallMaskParams params = scene_.lesions.masks;
        params.layers = std::max(params.layers, resolve_cluster_params(scene_.lesions.clusters, v->geometry()).wall_layers);
        return std::make_shared<const WallMasks>(layered_wall_masks(*v, params));
      },
      &timings_);
}

std::shared_ptr<const std::vector<float>> Pipeline::wall_filter() {
  return cache_.get<std::vector<float>>(
      stage::kWallFilter, wall_filter_key(),
      [this]() -> std::shared_ptr<const std::vector<float>> {
        const DilationParams& d = scene_.lesions.dilation;
        if (!d.filter_wall) return std::make_shared<const std::vector<float>>();
        const std::shared_ptr<const WallMasks> masks = wall_masks();
        return std::make_shared<const std::vector<float>>(masked_wall_filter_values(*volume(), *masks, d.filter));
      },
      &timings_);
}

std::shared_ptr<const ContrastClusters> Pipeline::contrast_clusters() {
  return cache_.get<ContrastClusters>(
      stage::kContrastClusters, clusters_key(),
      [this]() -> std::shared_ptr<const ContrastClusters> {
        const std::shared_ptr<const WallMasks> masks = wall_masks();
        return std::make_shared<const ContrastClusters>(
            find_contrast_clusters(*volume(), *masks, resolve_cluster_params(scene_.lesions.clusters, volume()->geometry())));
      },
      &timings_);
}

std::shared_ptr<const Volume> Pipeline::surface_volume() {
  if (scene_.surface.source == SurfaceSource::kOriginal) return volume();
  return cache_.get<Volume>(
      stage::kDilatedVolume, surface_volume_key(),
      [this]() -> std::shared_ptr<const Volume> {
        const std::shared_ptr<const Volume> v = volume();
        const DilationParams& d = scene_.lesions.dilation;
        if (scene_.surface.source == SurfaceSource::kDilatedClusters) {
          const std::shared_ptr<const ContrastClusters> clusters = contrast_clusters();
          if (d.amplitude == DilationAmplitude::kContrast) {
            return std::make_shared<const Volume>(dilate_clusters_by_contrast(*v, *clusters, d.contrast));
          }
          return std::make_shared<const Volume>(dilate_clusters(*v, *clusters, d.splat));
        }
        const std::shared_ptr<const std::vector<float>> filtered = wall_filter();
        const std::shared_ptr<const WallMasks> masks = wall_masks();
        std::vector<float> values;
        const std::vector<std::size_t> seeds =
            dilation_seeds(*v, *masks, *filtered, d.threshold_hu, nullptr,
                           d.amplitude == DilationAmplitude::kContrast ? &values : nullptr);
        auto out = std::make_shared<Volume>(*v);
        if (d.amplitude == DilationAmplitude::kContrast) {
          for (float& x : values) x -= d.threshold_hu;
          add_contrast_gaussians(*out, seeds, values, d.contrast);
        } else {
          add_gaussians(*out, seeds, d.splat);
        }
        return out;
      },
      &timings_);
}

std::shared_ptr<const std::vector<Candidate>> Pipeline::candidates() {
  return cache_.get<std::vector<Candidate>>(
      stage::kCandidates,
      concat(clusters_key(), " | candidates gravity=", key_vec3(scene_.lesions.gravity),
             " min_score=", key_number(scene_.lesions.min_score), " iso=", key_number(scene_.surface.iso)),
      [this]() -> std::shared_ptr<const std::vector<Candidate>> {
        const std::shared_ptr<const ContrastClusters> clusters = contrast_clusters();
        const std::shared_ptr<const WallMasks> masks = wall_masks();
        return std::make_shared<const std::vector<Candidate>>(candidates_from_clusters(
            *volume(), *masks, *clusters, scene_.lesions.candidate_params(scene_.surface.iso)));
      },
      &timings_);
}

std::shared_ptr<const VolumeStage> Pipeline::volume_stage() {
  return cache_.get<VolumeStage>(
      stage::kVolume, source_volume_key(),
      [this]() -> std::shared_ptr<const VolumeStage> {
        auto result = std::make_shared<VolumeStage>();
        if (scene_.volume.memory) {
          result->volume = scene_.volume.memory;
        } else if (scene_.volume.phantom) {
          Progress progress("phantom", static_cast<std::size_t>(phantom_geometry(*scene_.volume.phantom).dims.z),
                            progress_lines_ && stderr_is_terminal());
          auto phantom = std::make_shared<const Phantom>(
              make_phantom_cached(*scene_.volume.phantom, phantom_cache_dir_, &progress));
          result->volume = std::shared_ptr<const Volume>(phantom, &phantom->volume);
          result->truth = std::shared_ptr<const PhantomTruth>(phantom, &phantom->truth);
        } else {
          VolumeReadOptions options;
          options.series_uid = scene_.volume.series;
          options.resample_uneven_slices = scene_.volume.resample_uneven_slices;
          options.replace_non_finite = scene_.volume.replace_non_finite;
          options.max_bytes = scene_.volume.max_memory_mib << 20;
          result->volume = std::make_shared<const Volume>(read_volume(scene_.volume.path, options));
        }
        return result;
      },
      &timings_);
}

std::shared_ptr<const Volume> Pipeline::volume() {
  const std::optional<AnisotropicDiffusionParams>& f = scene_.volume.prefilter;
  if (!f) return volume_stage()->volume;
  return cache_.get<Volume>(
      stage::kPrefilter, volume_key(),
      [this, &f]() -> std::shared_ptr<const Volume> {
        const std::shared_ptr<const Volume> source = volume_stage()->volume;
        const double limit = source->geometry().min_spacing() / 16.0;
        if (f->time_step_mm > limit) {
          throw SceneError(concat(scene_.where("volume.prefilter.time_step").str(), ": time step ", f->time_step_mm,
                                  " is above the stable limit ", limit, " (the smallest voxel spacing / 16)"));
        }
        Progress progress("anisotropic diffusion", static_cast<std::size_t>(f->iterations),
                          progress_lines_ && stderr_is_terminal());
        return std::make_shared<const Volume>(anisotropic_diffusion(*source, *f, &progress));
      },
      &timings_);
}

std::shared_ptr<const PhantomTruth> Pipeline::phantom_truth() { return volume_stage()->truth; }

std::shared_ptr<const IsoSurface> Pipeline::iso_surface() {
  return cache_.get<IsoSurface>(
      scene_.surface.source == SurfaceSource::kOriginal ? stage::kMarchingCubes : stage::kDilatedSurface, mesh_key(),
      [this]() -> std::shared_ptr<const IsoSurface> {
        const std::shared_ptr<const Volume> v = surface_volume();
        MarchingCubesOptions options;
        options.iso = scene_.surface.iso;
        Progress progress("marching cubes", marching_cubes_work_units(v->geometry()), progress_lines_ && stderr_is_terminal());
        return std::make_shared<const IsoSurface>(marching_cubes_stepped(*v, options, scene_.surface.step, &progress));
      },
      &timings_);
}

std::shared_ptr<const SurfaceMesh> Pipeline::surface_mesh() {
  if (scene_.surface.decimate == 1.0) return undecimated_mesh();
  return cache_.get<SurfaceMesh>(
      stage::kDecimate, surface_key() + " | openmesh",
      [this]() -> std::shared_ptr<const SurfaceMesh> {
        auto mesh = std::make_shared<SurfaceMesh>(*undecimated_mesh());
        Progress progress("decimate", decimation_work_units(mesh->n_faces(), scene_.surface.decimate),
                          progress_lines_ && stderr_is_terminal());
        decimate_mesh(*mesh, *surface_volume(), scene_.surface.decimate, &progress);
        return mesh;
      },
      &timings_);
}

std::shared_ptr<const SurfaceMesh> Pipeline::undecimated_mesh() {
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

namespace {

// The vertex properties each Attribute is read from, and which stage produces them.
bool is_lesion_property(std::string_view name) {
  return name == vertex_property::kDisplacement || name == vertex_property::kContrast ||
         name == vertex_property::kContrastPeak;
}

bool is_curvature_property(std::string_view name) {
  for (const char* p : {vertex_property::kShapeIndex, vertex_property::kCurvedness, vertex_property::kK1,
                        vertex_property::kK2, vertex_property::kK1Direction, vertex_property::kK2Direction}) {
    if (name == p) return true;
  }
  return false;
}

std::string attribute_mask_key(std::uint32_t mask) { return concat("attributes=", mask); }

}  // namespace

std::shared_ptr<const SurfaceMesh> Pipeline::annotated_mesh(std::vector<std::string> properties) {
  std::sort(properties.begin(), properties.end());
  properties.erase(std::unique(properties.begin(), properties.end()), properties.end());
  if (properties.empty()) return surface_mesh();
  bool curvature = false;
  bool ao = false;  // baked ambient occlusion (lighting_stage.cpp)
  std::string key = surface_key() + " | annotate";
  for (const std::string& p : properties) {
    if (is_curvature_property(p)) {
      curvature = true;
    } else if (p == vertex_property::kAmbientOcclusion) {
      ao = true;
    } else if (!is_lesion_property(p) && p != vertex_property::kWallThickness) {
      throw InvalidInput(concat("mesh attribute '", p, "' is not one colonray computes; expected shape_index, ",
                                "curvedness, k1, k2, k1_direction, k2_direction, displacement, contrast, ",
                                "contrast_peak_hu, wall_thickness or ao"));
    }
    key += ' ';
    key += p;
  }
  if (curvature) {
    key += ' ';
    key += curvature_key();
  }
  if (std::find(properties.begin(), properties.end(), vertex_property::kWallThickness) != properties.end()) {
    const WallThicknessParams& w = scene_.behind_wall.wall_thickness;
    key += concat(" wall_thickness threshold=", key_number(w.threshold_hu), " max=", key_number(w.max_depth_mm),
                  " step=", key_number(w.step_mm));
  }
  const std::string lesion_key = lesion_attributes_key(properties);
  const bool thickness =
      std::find(properties.begin(), properties.end(), vertex_property::kWallThickness) != properties.end();
  if (ao && !curvature && !thickness && lesion_key.empty()) return ao_baked_mesh();
  key += lesion_key;
  if (ao) {
    key += ' ';
    key += ao_key();
  }
  return cache_.get<SurfaceMesh>(
      stage::kAnnotate, key,
      [this, curvature, ao, thickness, properties]() -> std::shared_ptr<const SurfaceMesh> {
        auto mesh = std::make_shared<SurfaceMesh>(ao ? *ao_baked_mesh() : *surface_mesh());
        if (curvature) {
          const auto wants = [&](const char* name) {
            return std::find(properties.begin(), properties.end(), name) != properties.end();
          };
          const bool directions = wants(vertex_property::kK1Direction) || wants(vertex_property::kK2Direction);
          Progress progress("curvature", mesh->n_vertices(), progress_lines_ && stderr_is_terminal());
          if (scene_.curvature.method == CurvatureMethod::kMesh) {
            MeshCurvatureOptions options = scene_.curvature.mesh;
            options.write_principal_directions = directions;
            compute_mesh_curvature(*mesh, options, &progress);
          } else {
            VolumetricCurvatureOptions options = scene_.curvature.volume;
            options.write_principal_directions = directions;
            compute_volumetric_curvature(*surface_volume(), *mesh, options, &progress);
          }
        }
        const auto wants_any = [&](std::initializer_list<const char*> names) {
          for (const char* n : names) {
            if (std::find(properties.begin(), properties.end(), n) != properties.end()) return true;
          }
          return false;
        };
        if (wants_any({vertex_property::kDisplacement})) {
          // Against the original volume: 0 everywhere on an undilated surface.
          compute_displacement(*volume(), *mesh, scene_.surface.iso, scene_.lesions.displacement);
        }
        if (wants_any({vertex_property::kContrast, vertex_property::kContrastPeak})) {
          const std::shared_ptr<const ContrastClusters> clusters = contrast_clusters();
          assign_contrast_properties(*mesh, *clusters, scene_.lesions.contrast_radius_mm);
        }
        if (thickness) {
          // The probe of the wall_thickness shader, into the HU volume the shaders read.
          compute_wall_thickness(*volume(), *mesh, scene_.behind_wall.wall_thickness);
        }
        return mesh;
      },
      &timings_);
}

BvhQuality Pipeline::bvh_quality() const {
  return scene_.render.bvh_quality.value_or(single_view_ ? BvhQuality::kLow : BvhQuality::kMedium);
}

std::shared_ptr<const SurfaceTracer> Pipeline::tracer(RenderPath path, std::uint32_t attribute_mask,
                                                      const RayReach* reach) {
  switch (path) {
    case RenderPath::kMesh: {
      const std::shared_ptr<const MeshBvh> bvh = mesh_bvh(reach);
      if (attribute_mask == 0) return std::make_shared<const MeshTracer>(bvh, nullptr, std::vector<AttributeBinding>{});
      std::vector<std::string> properties;
      const std::vector<AttributeBinding> bindings = default_attribute_bindings(attribute_mask);
      for (const AttributeBinding& b : bindings) properties.push_back(b.property);
      const bool curvature = attribute_mask & ((1u << static_cast<int>(Attribute::kShapeIndex)) |
                                               (1u << static_cast<int>(Attribute::kCurvedness)));
      const bool baked_ao = attribute_mask & (1u << static_cast<int>(Attribute::kAmbientOcclusion));
      return cache_.get<SurfaceTracer>(
          stage::kHitAttributes,
          concat(surface_key(), " | embree quality=", to_string(bvh_quality()), " ", reach ? reach->key() : std::string(), " ",
                 attribute_mask_key(attribute_mask), " ", curvature ? curvature_key() : std::string(),
                 lesion_attributes_key(properties), baked_ao ? concat(" ", ao_key()) : std::string()),
          [this, bvh, properties, bindings]() -> std::shared_ptr<const SurfaceTracer> {
            const std::shared_ptr<const SurfaceMesh> mesh = annotated_mesh(properties);
            return std::make_shared<const MeshTracer>(bvh, mesh.get(), bindings);
          },
          &timings_);
    }
    case RenderPath::kImplicit: {
      std::shared_ptr<const SurfaceTracer> caster = cache_.get<SurfaceTracer>(
          stage::kBricks, implicit_key(),
          [this]() -> std::shared_ptr<const SurfaceTracer> {
            return std::make_shared<const ImplicitTracer>(surface_volume(), scene_.surface.iso, scene_.implicit);
          },
          &timings_);
      if (attribute_mask == 0) return caster;
      // Attributes are evaluated at each hit: the volumetric shape index and curvedness,
      // the displacement (against the original volume) and the contrast label.
      const std::uint32_t curvature_bits = (1u << static_cast<int>(Attribute::kShapeIndex)) |
                                           (1u << static_cast<int>(Attribute::kCurvedness));
      if (attribute_mask & (1u << static_cast<int>(Attribute::kAmbientOcclusion))) {
        throw SceneError(concat(scene_.where("ao.mode").str(), ": ao.mode = \"baked\" stores AO on the mesh's ",
                                "vertices and needs the mesh path; use ao.mode = \"per_pixel\" with --path implicit"));
      }
      const std::uint32_t displacement_bit = 1u << static_cast<int>(Attribute::kDisplacement);
      const std::uint32_t contrast_bits = (1u << static_cast<int>(Attribute::kContrast)) |
                                          (1u << static_cast<int>(Attribute::kContrastPeak));
      if (attribute_mask & ~(curvature_bits | displacement_bit | contrast_bits)) {
        throw InvalidInput(concat(scene_.where("render.path").str(),
                                  ": the implicit path cannot provide the attributes this shading needs"));
      }
      std::shared_ptr<const VolumetricCurvature> curvature;
      if (attribute_mask & curvature_bits) {
        curvature = std::make_shared<const VolumetricCurvature>(*surface_volume(), scene_.curvature.volume);
      }
      std::shared_ptr<const ContrastLookup> contrast;
      if (attribute_mask & contrast_bits) {
        contrast = std::make_shared<const ContrastLookup>(*contrast_clusters(), scene_.lesions.contrast_radius_mm);
      }
      std::shared_ptr<const Volume> original = volume();
      const float iso = scene_.surface.iso;
      const DisplacementParams displacement = scene_.lesions.displacement;
      return std::make_shared<const AttributeEvaluatingTracer>(
          caster, [curvature, contrast, original, iso, displacement, attribute_mask](SurfaceHit& hit) {
            if (curvature) set_volumetric_curvature_attributes(*curvature, attribute_mask, hit);
            if (attribute_mask & (1u << static_cast<int>(Attribute::kDisplacement))) {
              hit.attributes.set(Attribute::kDisplacement,
                                 static_cast<float>(displacement_at(*original, hit.position, hit.normal, iso, displacement)));
            }
            if (contrast) {
              const ContrastLookup::Label label = contrast->at(hit.position);
              hit.attributes.set(Attribute::kContrast, static_cast<float>(label.id));
              hit.attributes.set(Attribute::kContrastPeak, label.peak_hu);
            }
          });
    }
  }
  throw InternalError("unknown render path");
}

std::shared_ptr<const MeshBvh> Pipeline::mesh_bvh(const RayReach* reach) {
  if (scene_.surface.decimate != 1.0) reach = nullptr;  // the decimated mesh is built whole
  return cache_.get<MeshBvh>(
      stage::kBvh, concat(surface_key(), " | embree quality=", to_string(bvh_quality()), " ", reach ? reach->key() : std::string()),
      [this, reach]() -> std::shared_ptr<const MeshBvh> {
        EmbreeSceneOptions options;
        options.quality = bvh_quality();
        // The OpenMesh build costs more than marching cubes and adds nothing the BVH
        // needs; it runs only when decimation (or an attribute, an export) asks for it.
        if (scene_.surface.decimate == 1.0) {
          return std::make_shared<const MeshBvh>(*iso_surface(), options, nullptr, reach);
        }
        return std::make_shared<const MeshBvh>(*surface_mesh(), options);
      },
      &timings_);
}

std::string Pipeline::centerline_key() const {
  if (!scene_.centerline.path.empty()) {
    std::error_code ec;
    const auto mtime = std::filesystem::last_write_time(scene_.centerline.path, ec).time_since_epoch().count();
    return concat("centerline file ", std::filesystem::absolute(scene_.centerline.path, ec).string(), " mtime=", mtime);
  }
  const CenterlineOptions& o = scene_.centerline.options;
  return concat(volume_key(), " | centerline threshold=", key_number(o.lumen.threshold_hu), " seed=",
                o.lumen.seed_world ? key_vec3(*o.lumen.seed_world) : std::string("none"),
                " connectivity=", static_cast<int>(o.lumen.connectivity), " inset=", key_number(o.end_inset_mm),
                " power=", key_number(o.wall_power), " smoothing=", key_number(o.smoothing_sigma_mm),
                " centering=", o.centering_iterations, " step=", key_number(o.step_mm));
}

std::shared_ptr<const Centerline> Pipeline::centerline() {
  return cache_.get<Centerline>(
      stage::kCenterline, centerline_key(),
      [this]() -> std::shared_ptr<const Centerline> {
        if (!scene_.centerline.path.empty()) {
          return std::make_shared<const Centerline>(read_centerline_json(scene_.centerline.path));
        }
        return std::make_shared<const Centerline>(extract_centerline(*volume(), scene_.centerline.options));
      },
      &timings_);
}

CameraPath Pipeline::camera_path() {
  const std::shared_ptr<const Centerline> c = centerline();
  const std::vector<glm::dvec3> points = c->positions();
  return CameraPath(points, scene_.camera.pinhole.up, scene_.flythrough.path);
}

std::unique_ptr<Camera> Pipeline::make_camera() {
  const CameraSpec& c = scene_.camera;
  if (c.type == CameraType::kFlattenedWall) {
    if (!c.flattened.bent_rays && !c.flattened.area_scaling) {
      return std::make_unique<FlattenedWallCamera>(camera_path(), c.flattened);
    }
    return std::make_unique<FlattenedWallCamera>(camera_path(), c.flattened,
                                                 FlattenedWallVolume{volume(), scene_.surface.iso});
  }
  if (!c.has_pose) {
    throw SceneError(concat(scene_.where("camera").str(), ": camera.position and camera.look_at are required for a ",
                            to_string(c.type), " camera"));
  }
  if (c.type == CameraType::kUnfoldedCube) {
    UnfoldedCubeCameraParams cube;
    cube.position = c.pinhole.position;
    cube.look_at = c.pinhole.look_at;
    cube.up = c.pinhole.up;
    cube.face_size = c.face_size;
    return std::make_unique<UnfoldedCubeCamera>(cube);
  }
  return std::make_unique<PinholeCamera>(c.pinhole);
}

std::optional<ShaderLegend> Pipeline::legend() const {
  switch (scene_.shading.model) {
    case ShadingModel::kCurvature: return curvature_legend(scene_.shading.curvature);
    case ShadingModel::kDilation:
    case ShadingModel::kContrast: return lesion_legend(scene_.shading.lesion);
    case ShadingModel::kThresholdProjection:
    case ShadingModel::kWallThickness:
      if (std::optional<BehindWallLegend> b = behind_wall_legend(scene_)) {
        return ShaderLegend{b->colormap, b->ticks, b->colormap.name()};
      }
      return std::nullopt;
    case ShadingModel::kViewForum:
    case ShadingModel::kTransparency:
    case ShadingModel::kTransparencyColor: return std::nullopt;
  }
  return std::nullopt;
}

Film Pipeline::render() { return render(scene_.render.path); }

Film Pipeline::render(RenderPath path, RenderStats* stats) {
  const std::unique_ptr<Camera> camera = make_camera();
  return render(*camera, path, stats);
}

Film Pipeline::render(const Camera& camera, RenderPath path, RenderStats* stats, const std::atomic<bool>* cancel) {
  const std::unique_ptr<Shader> scene_shader = make_shader(camera, path);
  std::optional<CancellableShader> cancellable;
  if (cancel) cancellable.emplace(*scene_shader, *cancel);
  const Shader* shader = cancellable ? &*cancellable : scene_shader.get();
  // One frame: the BVH need hold only what this frame's rays can reach.
  std::optional<RayReach> reach;
  if (single_view_ && path == RenderPath::kMesh) {
    reach = camera.primary_reach();
    if (reach && !shader->extend_reach(*reach)) reach.reset();
  }
  const std::shared_ptr<const SurfaceTracer> surface_tracer =
      tracer(path, shader->required_attributes(), reach ? &*reach : nullptr);
  Film film(camera.width(), camera.height());
  for (const std::string& aov : scene_.output.aovs) film.add_aov(aov);
  if (!scene_.output.ao_image.empty()) film.add_aov("ao");  // [output] ao_image
  ShadingServices services;
  services.tracer = surface_tracer.get();
  services.seed = scene_.render.seed;
  // Behind-the-wall shaders read the HU volume at the hit, on either path.
  const std::shared_ptr<const Volume> hu_volume = volume();
  services.volume = hu_volume.get();
  RenderSettings settings;
  settings.cancel = cancel_;
  ScopedTiming timing(timings_, std::string(stage::kRender));
  timing.note(concat(film.width(), " x ", film.height(), ", ", to_string(path), " path"));
  Progress progress("render", film.pixel_count(), progress_lines_ && stderr_is_terminal());
  RenderStats local;
  render_frame(camera, *surface_tracer, *shader, services, film, settings, &progress, &local);
  const double cpu = local.trace_seconds + local.shade_seconds;
  // How much of the surface a one-frame BVH holds (ray_reach.h).
  std::string traced;
  if (const auto* mesh = reach ? dynamic_cast<const MeshTracer*>(surface_tracer.get()) : nullptr) {
    traced = concat(", BVH over ", mesh->bvh()->traced_triangle_count(), " of ", mesh->triangle_count(), " triangles");
  }
  if (cpu > 0.0) {
    timing.note(concat(film.width(), " x ", film.height(), ", ", to_string(path), " path, trace ",
                       static_cast<int>(std::lround(100.0 * local.trace_seconds / cpu)), " % / shade ",
                       static_cast<int>(std::lround(100.0 * local.shade_seconds / cpu)), " %", traced));
  }
  if (stats) *stats = local;
  return film;
}

}  // namespace colonray
