#include "src/pipeline/pipeline.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "features/mesh_curvature.h"
#include "features/shape_index.h"
#include "render/attribute_tracer.h"
#include "render/behind_wall.h"
#include "render/cancellable_shader.h"
#include "src/pipeline/behind_wall_shading.h"
#include "src/pipeline/stage_fields.h"
#include "src/pipeline/stage_key.h"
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

// What the volume stage reads a file with: the key and the read take their options from here.
VolumeReadOptions read_options(const VolumeSpec& v) {
  VolumeReadOptions options;
  options.series_uid = v.series;
  options.resample_uneven_slices = v.resample_uneven_slices;
  options.replace_non_finite = v.replace_non_finite;
  options.max_bytes = v.max_memory_mib << 20;
  return options;
}

}  // namespace

Pipeline::Pipeline(Scene scene, StageCache& cache, Timings& timings, std::filesystem::path phantom_cache_dir)
    : scene_(std::move(scene)), phantom_cache_dir_(std::move(phantom_cache_dir)), cache_(cache), timings_(timings) {}

std::string Pipeline::volume_key() const {
  const std::optional<AnisotropicDiffusionParams>& f = scene_.volume.prefilter;
  if (!f) return source_volume_key();
  return StageKey("prefilter").input(source_volume_key()).params(*f).str();
}

std::string Pipeline::source_volume_key() const {
  const VolumeSpec& v = scene_.volume;
  if (v.memory) return StageKey("memory").value("id", v.memory_id).str();
  if (v.phantom) return StageKey("phantom").params(*v.phantom).str();
  // A file is identified by its absolute path, size and modification time, so an
  // edited file is read again.
  std::error_code ec;
  const fs::path abs = fs::absolute(v.path, ec);
  const std::uintmax_t size = fs::is_regular_file(v.path, ec) ? fs::file_size(v.path, ec) : 0;
  const auto mtime = fs::last_write_time(v.path, ec).time_since_epoch().count();
  return StageKey("file")
      .value("path", abs.string())
      .value("size", size)
      .value("mtime", mtime)
      .params(read_options(v))
      .str();
}

std::string Pipeline::implicit_key() const {
  return StageKey("implicit")
      .input(surface_volume_key())
      .value("iso", scene_.surface.iso)
      .params(scene_.implicit)
      .str();
}

std::string Pipeline::curvature_key() const {
  const CurvatureSpec& c = scene_.curvature;
  if (c.method == CurvatureMethod::kMesh) return StageKey("curvature mesh").params(c.mesh).str();
  return StageKey("curvature volume").params(c.volume).str();
}

std::string Pipeline::mesh_key() const {
  return StageKey("marching cubes")
      .input(surface_volume_key())
      .value("iso", scene_.surface.iso)
      .value("step", scene_.surface.step)
      .str();
}

std::string Pipeline::surface_key() const {
  if (scene_.surface.decimate == 1.0) return mesh_key();
  return StageKey("decimate").input(mesh_key()).value("fraction", scene_.surface.decimate).str();
}

std::string Pipeline::wall_masks_key() const {
  // The clusters' wall depth sets the least number of layers (wall_masks()).
  return StageKey("wall masks")
      .input(volume_key())
      .params(scene_.lesions.masks)
      .value("cluster_wall_depth_mm", scene_.lesions.clusters.wall_depth_mm)
      .str();
}

std::string Pipeline::wall_filter_key() const {
  using D = DilationParams;
  D d = ignoring(scene_.lesions.dilation, &D::threshold_hu, &D::amplitude, &D::splat, &D::contrast);
  if (!d.filter_wall) d = ignoring(d, &D::filter);
  return StageKey("wall filter").input(wall_masks_key()).params(d).str();
}

std::string Pipeline::clusters_key() const {
  return StageKey("clusters").input(wall_masks_key()).params(scene_.lesions.clusters).str();
}

std::string Pipeline::surface_volume_key() const {
  using D = DilationParams;
  // Each amplitude reads one of the two splats.
  D d = scene_.lesions.dilation;
  d = d.amplitude == DilationAmplitude::kPerSeed ? ignoring(d, &D::contrast) : ignoring(d, &D::splat);
  switch (scene_.surface.source) {
    case SurfaceSource::kOriginal: return volume_key();
    case SurfaceSource::kDilatedLesions: return StageKey("dilated lesions").input(wall_filter_key()).params(d).str();
    case SurfaceSource::kDilatedClusters:
      return StageKey("dilated clusters")
          .input(clusters_key())
          .params(ignoring(d, &D::filter_wall, &D::filter, &D::threshold_hu))
          .str();
  }
  throw InternalError("unknown surface source");
}

std::string Pipeline::lesion_attributes_key(const std::vector<std::string>& properties) const {
  std::string key;
  for (const std::string& p : properties) {
    if (p == vertex_property::kDisplacement) {
      key += ' ';
      key += StageKey("displacement").params(scene_.lesions.displacement).str();
    } else if (p == vertex_property::kContrast || p == vertex_property::kContrastPeak) {
      key += ' ';
      key += StageKey(p).input(clusters_key()).value("radius_mm", scene_.lesions.contrast_radius_mm).str();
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
        const WallMaskParams params =
            deep_enough(scene_.lesions.masks, v->geometry(), scene_.lesions.clusters.wall_depth_mm);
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
            find_contrast_clusters(*volume(), *masks, resolve_cluster_params(scene_.lesions.clusters, volume()->geometry(), scene_.lesions.masks)));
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
      StageKey("candidates").input(clusters_key()).params(scene_.lesions.candidate_params(scene_.surface.iso)).str(),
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
          result->volume = std::make_shared<const Volume>(read_volume(scene_.volume.path, read_options(scene_.volume)));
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
      stage::kDecimate, StageKey("openmesh").input(surface_key()).str(),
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
      stage::kMeshBuild, StageKey("openmesh").input(mesh_key()).str(),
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

// What annotated_mesh computes for a list of vertex properties.
struct Annotations {
  bool curvature = false;
  bool ao = false;  // baked ambient occlusion (lighting_stage.cpp)
  bool thickness = false;
  bool lesion = false;
};

// Throws InvalidInput naming a property colonray does not compute.
Annotations annotations_of(const std::vector<std::string>& properties) {
  Annotations a;
  for (const std::string& p : properties) {
    if (is_curvature_property(p)) {
      a.curvature = true;
    } else if (p == vertex_property::kAmbientOcclusion) {
      a.ao = true;
    } else if (p == vertex_property::kWallThickness) {
      a.thickness = true;
    } else if (is_lesion_property(p)) {
      a.lesion = true;
    } else {
      throw InvalidInput(concat("mesh attribute '", p, "' is not one colonray computes; expected shape_index, ",
                                "curvedness, k1, k2, k1_direction, k2_direction, displacement, contrast, ",
                                "contrast_peak_hu, wall_thickness or ao"));
    }
  }
  return a;
}

std::vector<std::string> sorted_unique(std::vector<std::string> v) {
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
  return v;
}

// Baked AO alone comes straight from the bake.
bool ao_only(const Annotations& a) { return a.ao && !a.curvature && !a.thickness && !a.lesion; }

}  // namespace

std::string Pipeline::annotated_mesh_key(const std::vector<std::string>& properties) const {
  if (properties.empty()) return surface_key();
  const Annotations a = annotations_of(properties);
  if (ao_only(a)) return ao_bake_key();
  std::string names;
  for (const std::string& p : properties) names += concat(names.empty() ? "" : ",", p);
  StageKey key("annotate");
  key.input(surface_key()).value("properties", names);
  if (a.curvature) key.input(curvature_key());
  if (a.thickness) {
    // The probe reads neither the colour map nor its strength.
    using W = WallThicknessParams;
    key.params("wall_thickness", ignoring(scene_.behind_wall.wall_thickness, &W::colormap_max_mm, &W::strength));
  }
  if (a.lesion) key.input(lesion_attributes_key(properties));
  if (a.ao) key.input(ao_key());
  return key.str();
}

std::shared_ptr<const SurfaceMesh> Pipeline::annotated_mesh(std::vector<std::string> requested) {
  const std::vector<std::string> properties = sorted_unique(std::move(requested));
  if (properties.empty()) return surface_mesh();
  const Annotations a = annotations_of(properties);
  if (ao_only(a)) return ao_baked_mesh();
  const bool ao = a.ao;
  return cache_.get<SurfaceMesh>(
      stage::kAnnotate, annotated_mesh_key(properties),
      [this, ao, properties]() -> std::shared_ptr<const SurfaceMesh> {
        auto mesh = std::make_shared<SurfaceMesh>(ao ? *ao_baked_mesh() : *surface_mesh());
        annotate(*mesh, properties);
        return mesh;
      },
      &timings_);
}

bool Pipeline::pointwise_properties(const std::vector<std::string>& properties) const {
  const Annotations a = annotations_of(properties);
  // The jet fit reads a ring of neighbours; every other estimate probes the volume from
  // the vertex alone.
  return !a.ao && !(a.curvature && scene_.curvature.method == CurvatureMethod::kMesh);
}

std::shared_ptr<const SurfaceMesh> Pipeline::traced_annotated_mesh(const MeshBvh& bvh, const RayReach* reach,
                                                                   AttributeMask attributes,
                                                                   const std::vector<std::string>& requested) {
  const std::vector<std::string> properties = sorted_unique(requested);
  return cache_.get<SurfaceMesh>(
      stage::kAnnotate, StageKey("annotate traced").input(bvh_key(reach)).input(annotated_mesh_key(properties)).str(),
      [this, &bvh, reach, attributes, properties]() -> std::shared_ptr<const SurfaceMesh> {
        auto mesh = std::make_shared<SurfaceMesh>();
        const std::span<const std::uint32_t> traced = bvh.traced_vertices();
        mesh->reserve(traced.size(), 0, 0);
        // The points and normals to_surface_mesh would give these vertices, from the
        // surface the BVH was built from.
        const auto add = [&](const glm::dvec3& p, const glm::vec3& n) {
          const auto vh = mesh->add_vertex(SurfaceMesh::Point(p.x, p.y, p.z));
          mesh->set_normal(vh, SurfaceMesh::Normal(n.x, n.y, n.z));
        };
        if (reach && reached_surface_only(reach, attributes)) {
          const std::shared_ptr<const PartialIsoSurface> surface = reached_iso_surface(*reach);
          for (const std::uint32_t v : traced) add(surface->positions[v], surface->normals[v]);
        } else {
          const std::shared_ptr<const IsoSurface> surface = iso_surface();
          for (const std::uint32_t v : traced) {
            add(surface->positions[v], v < surface->normals.size() ? surface->normals[v] : glm::vec3(0.0f));
          }
        }
        annotate(*mesh, properties);
        return mesh;
      },
      &timings_);
}

void Pipeline::annotate(SurfaceMesh& mesh, const std::vector<std::string>& properties) {
  const Annotations a = annotations_of(properties);
  if (a.curvature) {
    const auto wants = [&](const char* name) {
      return std::find(properties.begin(), properties.end(), name) != properties.end();
    };
    const bool directions = wants(vertex_property::kK1Direction) || wants(vertex_property::kK2Direction);
    Progress progress("curvature", mesh.n_vertices(), progress_lines_ && stderr_is_terminal());
    if (scene_.curvature.method == CurvatureMethod::kMesh) {
      MeshCurvatureOptions options = scene_.curvature.mesh;
      options.write_principal_directions = directions;
      compute_mesh_curvature(mesh, options, &progress);
    } else {
      VolumetricCurvatureOptions options = scene_.curvature.volume;
      options.write_principal_directions = directions;
      compute_volumetric_curvature(*surface_volume(), mesh, options, &progress);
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
    compute_displacement(*volume(), mesh, scene_.surface.iso, scene_.lesions.displacement);
  }
  if (wants_any({vertex_property::kContrast, vertex_property::kContrastPeak})) {
    const std::shared_ptr<const ContrastClusters> clusters = contrast_clusters();
    assign_contrast_properties(mesh, *clusters, scene_.lesions.contrast_radius_mm);
  }
  if (a.thickness) {
    // The probe of the wall_thickness shader, into the HU volume the shaders read.
    compute_wall_thickness(*volume(), mesh, scene_.behind_wall.wall_thickness);
  }
}

BvhQuality Pipeline::bvh_quality() const {
  return scene_.render.bvh_quality.value_or(single_view_ ? BvhQuality::kLow : BvhQuality::kMedium);
}

std::shared_ptr<const SurfaceTracer> Pipeline::tracer(RenderPath path, AttributeMask attribute_mask,
                                                      const RayReach* reach) {
  switch (path) {
    case RenderPath::kMesh: {
      const std::shared_ptr<const MeshBvh> bvh = mesh_bvh(reach, attribute_mask);
      if (attribute_mask.empty()) return std::make_shared<const MeshTracer>(bvh, nullptr, std::vector<AttributeBinding>{});
      std::vector<std::string> properties;
      const std::vector<AttributeBinding> bindings = default_attribute_bindings(attribute_mask);
      for (const AttributeBinding& b : bindings) properties.push_back(b.property);
      return cache_.get<SurfaceTracer>(
          stage::kHitAttributes,
          StageKey("hit attributes")
              .input(bvh_key(reach))
              .input(annotated_mesh_key(sorted_unique(properties)))
              .value("attributes", attribute_mask.bits())
              .str(),
          [this, bvh, reach, attribute_mask, properties, bindings]() -> std::shared_ptr<const SurfaceTracer> {
            // A reach-limited BVH hits only its traced vertices: properties that each
            // vertex's position and normal determine are computed for those alone.
            const bool limited = !bvh->traced_vertices().empty() || bvh->traced_triangle_count() == 0;
            if (limited && reach && pointwise_properties(properties)) {
              const std::shared_ptr<const SurfaceMesh> traced = traced_annotated_mesh(*bvh, reach, attribute_mask, properties);
              return std::make_shared<const MeshTracer>(bvh, *traced, bindings, MeshTracer::TracedVertices{});
            }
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
      if (attribute_mask.empty()) return caster;
      // Attributes are evaluated at each hit: the volumetric shape index and curvedness,
      // the displacement (against the original volume) and the contrast label.
      const AttributeMask curvature_attributes{Attribute::kShapeIndex, Attribute::kCurvedness};
      if (attribute_mask.contains(Attribute::kAmbientOcclusion)) {
        throw SceneError(concat(scene_.where("ao.mode").str(), ": ao.mode = \"baked\" stores AO on the mesh's ",
                                "vertices and needs the mesh path; use ao.mode = \"per_pixel\" with --path implicit"));
      }
      const AttributeMask contrast_attributes{Attribute::kContrast, Attribute::kContrastPeak};
      if (!attribute_mask.without(curvature_attributes | contrast_attributes | AttributeMask{Attribute::kDisplacement})
               .empty()) {
        throw InvalidInput(concat(scene_.where("render.path").str(),
                                  ": the implicit path cannot provide the attributes this shading needs"));
      }
      std::shared_ptr<const VolumetricCurvature> curvature;
      if (attribute_mask.intersects(curvature_attributes)) {
        curvature = std::make_shared<const VolumetricCurvature>(*surface_volume(), scene_.curvature.volume);
      }
      std::shared_ptr<const ContrastLookup> contrast;
      if (attribute_mask.intersects(contrast_attributes)) {
        contrast = std::make_shared<const ContrastLookup>(*contrast_clusters(), scene_.lesions.contrast_radius_mm);
      }
      std::shared_ptr<const Volume> original = volume();
      const float iso = scene_.surface.iso;
      const DisplacementParams displacement = scene_.lesions.displacement;
      return std::make_shared<const AttributeEvaluatingTracer>(
          caster, [curvature, contrast, original, iso, displacement, attribute_mask](SurfaceHit& hit) {
            if (curvature) set_volumetric_curvature_attributes(*curvature, attribute_mask, hit);
            if (attribute_mask.contains(Attribute::kDisplacement)) {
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

std::string Pipeline::bvh_key(const RayReach* reach) const {
  if (scene_.surface.decimate != 1.0) reach = nullptr;  // the decimated mesh is built whole
  return StageKey("bvh")
      .input(surface_key())
      .value("quality", bvh_quality())
      .value("reach", reach ? reach->key() : std::string("all"))
      .str();
}

bool Pipeline::reached_surface_only(const RayReach* reach, AttributeMask attributes) const {
  if (!single_view_ || !reach || reach->planes.empty()) return false;
  // Sub-sampling re-fits every vertex normal and decimation edits the whole mesh.
  if (scene_.surface.decimate != 1.0 || scene_.surface.step != 1) return false;
  if (attributes.empty()) return true;
  std::vector<std::string> properties;
  for (const AttributeBinding& b : default_attribute_bindings(attributes)) properties.push_back(b.property);
  return pointwise_properties(properties);
}

std::shared_ptr<const PartialIsoSurface> Pipeline::reached_iso_surface(const RayReach& reach) {
  return cache_.get<PartialIsoSurface>(
      scene_.surface.source == SurfaceSource::kOriginal ? stage::kMarchingCubes : stage::kDilatedSurface,
      StageKey("marching cubes within").input(mesh_key()).value("reach", reach.key()).str(),
      [this, &reach]() -> std::shared_ptr<const PartialIsoSurface> {
        const std::shared_ptr<const Volume> v = surface_volume();
        MarchingCubesOptions options;
        options.iso = scene_.surface.iso;
        Progress progress("marching cubes", marching_cubes_work_units(v->geometry()), progress_lines_ && stderr_is_terminal());
        return std::make_shared<const PartialIsoSurface>(marching_cubes_within(
            *v, options, [&reach](const glm::dvec3& lo, const glm::dvec3& hi) { return reach.excludes_box(lo, hi); },
            &progress));
      },
      &timings_);
}

std::shared_ptr<const MeshBvh> Pipeline::mesh_bvh(const RayReach* reach, AttributeMask attributes) {
  if (scene_.surface.decimate != 1.0) reach = nullptr;  // the decimated mesh is built whole
  return cache_.get<MeshBvh>(
      stage::kBvh, bvh_key(reach),
      [this, reach, attributes]() -> std::shared_ptr<const MeshBvh> {
        EmbreeSceneOptions options;
        options.quality = bvh_quality();
        // One frame that needs nothing of the surface beyond its reach: marching cubes
        // writes only the cells the reach may hold (the same triangles, the same BVH).
        if (reached_surface_only(reach, attributes)) {
          return std::make_shared<const MeshBvh>(*reached_iso_surface(*reach), options, nullptr, *reach);
        }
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
    return StageKey("centerline file")
        .value("path", std::filesystem::absolute(scene_.centerline.path, ec).string())
        .value("mtime", mtime)
        .str();
  }
  return StageKey("centerline").input(volume_key()).params(scene_.centerline.options).str();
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
  settings.pixel_mask = pixel_mask_;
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
