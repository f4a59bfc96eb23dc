// The pipeline's lighting stages: lights of [lighting] for one
// frame, the shadow light of [shadows], per-pixel or baked AO of [ao], and the
// centerline index they share. DESIGN.md: no AO rays without AO, and the AO bake is
// keyed by the mesh and the AO sampling parameters only, so light changes re-use it.
#include <cmath>

#include "render/ao_bake.h"
#include "render/curvature_shader.h"
#include "render/lights.h"
#include "render/phong_shader.h"
#include "render/unfolded_cube_camera.h"
#include "src/core/errors.h"
#include "src/pipeline/pipeline.h"
#include "src/pipeline/behind_wall_shading.h"
#include "src/pipeline/stage_fields.h"
#include "src/pipeline/stage_key.h"

namespace colonray {

namespace {

// Position and forward of the cameras that have one.
struct CameraPose {
  glm::dvec3 position{0.0};
  glm::dvec3 forward{0.0, 0.0, 1.0};
  glm::dvec3 up{0.0, -1.0, 0.0};
};

std::optional<CameraPose> pose_of(const Camera& camera) {
  if (const auto* pinhole = dynamic_cast<const PinholeCamera*>(&camera)) {
    return CameraPose{pinhole->params().position, pinhole->forward(), pinhole->up()};
  }
  if (const auto* cube = dynamic_cast<const UnfoldedCubeCamera*>(&camera)) {
    const UnfoldedCubeCameraParams& p = cube->params();
    const glm::dvec3 forward = glm::normalize(p.look_at - p.position);
    const glm::dvec3 up = glm::normalize(p.up - glm::dot(p.up, forward) * forward);
    return CameraPose{p.position, forward, up};
  }
  return std::nullopt;
}

}  // namespace

std::string Pipeline::ao_key() const {
  using A = AoParams;
  // The bake turns AO on and reads neither the mode nor the strength (applied when shading).
  return StageKey("ao")
      .params(ignoring(scene_.ao, &A::enabled, &A::mode, &A::strength))
      .value("seed", scene_.render.seed)
      .str();
}

std::string Pipeline::ao_bake_key() const { return StageKey("ao bake").input(surface_key()).input(ao_key()).str(); }

double Pipeline::ao_max_distance_mm() {
  const AoSpec& a = scene_.ao;
  if (a.unit == AoUnit::kMm) return a.max_distance;
  const glm::dvec3 spacing = volume()->geometry().spacing;
  return a.max_distance * (spacing.x + spacing.y + spacing.z) / 3.0;
}

std::shared_ptr<const PolylineNearest> Pipeline::centerline_index() {
  return cache_.get<PolylineNearest>(
      stage::kCenterlineIndex, StageKey("nearest").input(centerline_key()).str(),
      [this]() -> std::shared_ptr<const PolylineNearest> {
        const std::vector<glm::dvec3> points = centerline()->positions();
        if (points.empty()) {
          throw SceneError(concat(scene_.where("lighting.model").str(), ": the centerline is empty; the tube ",
                                  "light and the shadow light need one ([centerline])"));
        }
        return std::make_shared<const PolylineNearest>(points);
      },
      &timings_);
}

std::shared_ptr<const SurfaceMesh> Pipeline::ao_baked_mesh() {
  return cache_.get<SurfaceMesh>(
      stage::kAoBake, ao_bake_key(),
      [this]() -> std::shared_ptr<const SurfaceMesh> {
        const std::shared_ptr<const SurfaceTracer> plain = tracer(RenderPath::kMesh);
        auto mesh = std::make_shared<SurfaceMesh>(*surface_mesh());
        AoParams params = scene_.ao;
        params.enabled = true;
        const AoSampler sampler(params, ao_max_distance_mm());
        Progress progress("ao bake", mesh->n_vertices(), progress_lines_ && stderr_is_terminal());
        bake_vertex_ao(*mesh, *plain, sampler, scene_.render.seed, &progress);
        return mesh;
      },
      &timings_);
}

std::unique_ptr<Shader> Pipeline::make_shader(const Camera& camera, RenderPath path) {
  const LightingSpec& l = scene_.lighting;
  ViewForumParams viewforum = scene_.shading.viewforum;
  if (l.shininess) viewforum.shininess = *l.shininess;
  const glm::vec3 intensity = l.color.value_or(viewforum.light_color) * l.intensity.value_or(viewforum.light_intensity);
  const std::optional<CameraPose> pose = pose_of(camera);
  auto need_pose = [&](const char* key, const char* what) {
    if (!pose) {
      throw SceneError(concat(scene_.where(key).str(), ": ", what, " needs a pinhole or unfolded_cube camera (",
                              "one camera position), not a ", to_string(scene_.camera.type), " camera"));
    }
  };

  // 1. The lighting model's lights.
  std::vector<std::shared_ptr<const Light>> lights;
  switch (l.model) {
    case LightingModel::kViewForum:
    case LightingModel::kDirectional: {
      DirectionalLightParams d;
      if (l.model == LightingModel::kDirectional) d.direction = l.direction;
      d.intensity = intensity;
      lights.push_back(std::make_shared<DirectionalLight>(d));
      break;
    }
    case LightingModel::kPoint: {
      PointLightParams p;
      p.position = l.position;
      p.intensity = intensity;
      p.falloff_distance_mm = l.falloff_distance_mm;
      lights.push_back(std::make_shared<PointLight>(p));
      break;
    }
    case LightingModel::kTube:
      lights.push_back(std::make_shared<TubeLight>(centerline_index(), intensity, l.falloff_distance_mm));
      break;
    case LightingModel::kThreePoint: {
      need_pose("lighting.model", "three-point lighting");
      ThreePointParams t;
      t.camera_position = pose->position;
      t.forward = pose->forward;
      t.up = pose->up;
      t.intensity = intensity;
      t.key_share = l.key_share;
      t.fill_share = l.fill_share;
      t.back_intensity = l.back_intensity;
      t.back_light = l.back_light;
      if (l.light_distance_mm) {
        t.light_distance_mm = *l.light_distance_mm;
      } else {
        // A quarter of the wall distance: the lumen radius at the centerline point
        // nearest to the camera (§5.1.4).
        const std::shared_ptr<const Centerline> c = centerline();
        const PolylinePoint near = centerline_index()->nearest(pose->position);
        const std::size_t i = std::min(near.segment, c->points.size() - 1);
        const double radius = c->points[i].radius_mm;
        t.light_distance_mm = l.wall_distance_fraction * (radius > 0.0 ? radius : near.distance_mm);
        if (!(t.light_distance_mm > 0.0)) t.light_distance_mm = 1.0;  // camera on a zero-radius axis
      }
      // The point back light ahead on the view axis: by default 4 × the key/fill distance
      // (the wall distance at the default fraction ¼), inside the lumen of a camera that
      // looks along it.
      t.back_distance_mm = l.back_distance_mm.value_or(4.0 * t.light_distance_mm);
      lights = make_three_point_lights(t);
      break;
    }
  }

  // 2. Shadows: by default one point light distance_ahead down the centerline (§5.2.1).
  PhongOcclusion occlusion;
  if (scene_.shadows.enabled) {
    occlusion.shadows = true;
    if (!scene_.shadows.model_lights) {
      need_pose("shadows.enabled", "the shadow light ahead of the camera");
      const std::shared_ptr<const PolylineNearest> index = centerline_index();
      const PolylinePoint near = index->nearest(pose->position);
      const double sign = glm::dot(index->tangent_at(near.arc_length_mm), pose->forward) >= 0.0 ? 1.0 : -1.0;
      PointLightParams p;
      p.position = index->position_at(near.arc_length_mm + sign * scene_.shadows.distance_ahead_mm);
      p.intensity = intensity;
      lights.clear();
      lights.push_back(std::make_shared<PointLight>(p));
    }
  }

  // 3. Ambient occlusion.
  if (scene_.ao.enabled) {
    if (scene_.ao.mode == AoMode::kBaked) {
      if (path == RenderPath::kImplicit) {
        throw SceneError(concat(scene_.where("ao.mode").str(), ": ao.mode = \"baked\" stores AO on the mesh's ",
                                "vertices and needs the mesh path; use ao.mode = \"per_pixel\" with --path implicit"));
      }
      occlusion.baked_ao = true;
      occlusion.baked_strength = scene_.ao.strength;
    } else {
      occlusion.ao = std::make_shared<const AoSampler>(scene_.ao, ao_max_distance_mm());
    }
  }

  // 4. The wall colour of [shading] model on that lit Phong.
  if (scene_.shading.model == ShadingModel::kCurvature) {
    return make_viewforum_curvature_shader(scene_.shading.curvature, viewforum, std::move(lights), l.rim,
                                           std::move(occlusion));
  }
  if (is_lesion_model(scene_.shading.model)) {
    return make_viewforum_lesion_shader(scene_.shading.lesion, viewforum, std::move(lights), l.rim,
                                        std::move(occlusion));
  }
  std::unique_ptr<PhongShader> base = make_viewforum_shader(viewforum, std::move(lights), l.rim, std::move(occlusion));
  // Behind-the-wall models and candidate visualization read the volume behind the hit;
  // they keep the lit Phong for the shape.
  if (std::unique_ptr<Shader> s = make_behind_wall_shader(scene_, *base, camera.width(), camera.height())) return s;
  return base;
}

}  // namespace colonray
