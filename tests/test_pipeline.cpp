#include "src/pipeline/pipeline.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <span>

#include <gtest/gtest.h>

#include "features/dilation.h"
#include "meshing/marching_cubes.h"
#include "src/core/errors.h"
#include "render/mesh_tracer.h"
#include "src/io/volume_io.h"
#include "tests/temp_dir.h"

namespace colonray {
namespace {

// A small phantom scene looking along the colon; renders fast.
Scene small_scene(const std::vector<std::string>& overrides = {}) {
  return parse_scene(R"(
[volume.phantom]
size = "small"
seed = 2
[camera]
position = [0.0, 0.0, -20.0]
look_at = [0.0, 0.0, 20.0]
width = 32
height = 32
)",
                     "pipeline-test.toml", ".", overrides);
}

TEST(Pipeline, RenderPullsOnlyTheStagesOfItsPath) {
  StageCache cache;
  Timings timings;
  Pipeline pipeline(small_scene(), cache, timings);
  const Film film = pipeline.render();
  EXPECT_EQ(film.width(), 32);
  EXPECT_EQ(cache.computed(stage::kVolume), 1);
  EXPECT_EQ(cache.computed(stage::kMarchingCubes), 1);
  EXPECT_EQ(cache.computed(stage::kBvh), 1);
  EXPECT_TRUE(film.channels().empty()) << "no AOV was asked for";
  // And nothing else: a plausible bug is a stage pulled by every render (curvature or
  // masks computed "in case", bricks built for the mesh path, AO baked without AO).
  for (const std::string_view unneeded :
       {stage::kMeshBuild, stage::kHitAttributes, stage::kDecimate, stage::kBricks, stage::kAnnotate,
        stage::kCenterline, stage::kWallMasks,
        stage::kWallFilter, stage::kContrastClusters, stage::kDilatedVolume, stage::kDilatedSurface,
        stage::kCandidates, stage::kAoBake, stage::kCenterlineIndex}) {
    EXPECT_EQ(cache.requested(unneeded), 0) << unneeded << " was requested by a plain mesh-path render";
  }
}

TEST(Pipeline, AttributesAndDecimationBuildTheOpenMeshSurfaceAndShareTheBvh) {
  StageCache cache;
  Timings timings;
  Pipeline plain(small_scene({"output.aovs=[\"depth\"]"}), cache, timings);
  const Film a = plain.render();
  EXPECT_EQ(cache.requested(stage::kMeshBuild), 0);
  // The curvature shading reads shape index and curvedness off the vertices: the
  // OpenMesh surface and its attributes are built, the BVH is the plain render's.
  Pipeline curvature(small_scene({"shading.model=\"curvature\"", "output.aovs=[\"depth\"]"}), cache, timings);
  const Film b = curvature.render();
  EXPECT_EQ(cache.computed(stage::kMeshBuild), 1);
  EXPECT_EQ(cache.computed(stage::kAnnotate), 1);
  EXPECT_EQ(cache.computed(stage::kHitAttributes), 1);
  EXPECT_EQ(cache.computed(stage::kBvh), 1) << "a shading change must not rebuild the BVH";
  EXPECT_EQ(cache.requested(stage::kBvh), 2);
  // The same surface: depths are identical pixel for pixel.
  const std::vector<float>& da = a.channel(a.find_channel("depth")).data;
  const std::vector<float>& db = b.channel(b.find_channel("depth")).data;
  ASSERT_EQ(da.size(), db.size());
  for (std::size_t p = 0; p < da.size(); ++p) ASSERT_EQ(da[p], db[p]) << "pixel " << p;
  // Decimation needs the OpenMesh surface; its BVH is a new one over the decimated mesh.
  Pipeline decimated(small_scene({"surface.decimate=0.5"}), cache, timings);
  decimated.render();
  EXPECT_EQ(cache.computed(stage::kDecimate), 1);
  EXPECT_EQ(cache.computed(stage::kBvh), 2);
  EXPECT_EQ(cache.computed(stage::kMeshBuild), 1);
}

TEST(Pipeline, CachesThePhantomOnDiskOnlyInTheFolderItIsGiven) {
  namespace fs = std::filesystem;
  const auto entries = [](const fs::path& dir) {
    std::size_t n = 0;
    std::error_code ec;
    for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::recursive_directory_iterator();
         it.increment(ec)) {
      n += it->is_regular_file() ? 1 : 0;
    }
    return n;
  };
  TempDir given;
  TempDir environment;
  const char* old = std::getenv("XDG_CACHE_HOME");
  const std::string saved = old ? old : "";
  // The environment names a cache folder; the pipeline reads no environment.
  setenv("XDG_CACHE_HOME", environment.path().c_str(), 1);
  Timings timings;
  {
    StageCache cache;
    Pipeline(small_scene(), cache, timings, given.path()).volume();
  }
  {
    StageCache cache;
    Pipeline(small_scene(), cache, timings).volume();
  }
  if (old) {
    setenv("XDG_CACHE_HOME", saved.c_str(), 1);
  } else {
    unsetenv("XDG_CACHE_HOME");
  }
  EXPECT_EQ(entries(given.path()), 1u) << "one phantom file in the folder the pipeline was given";
  EXPECT_EQ(entries(environment.path()), 0u) << "nothing where only the environment points";
}

TEST(Pipeline, EveryCenterlineOptionReachesTheCenterlineKey) {
  // The stage key is built from every field of CenterlineOptions: centering_rays (never
  // named by the key code) still tells two extractions apart, and equal options share one.
  StageCache cache;
  Timings timings;
  const Scene a = small_scene();
  Scene b = a;
  b.centerline.options.centering_rays = a.centerline.options.centering_rays / 2;
  Pipeline pa(a, cache, timings);
  Pipeline pa2(a, cache, timings);
  Pipeline pb(b, cache, timings);
  const std::shared_ptr<const Centerline> ca = pa.centerline();
  EXPECT_EQ(pa2.centerline().get(), ca.get());
  pb.centerline();
  EXPECT_EQ(cache.computed(stage::kCenterline), 2);
  EXPECT_EQ(cache.computed(stage::kVolume), 1);
}

TEST(Pipeline, BvhQualityIsAKeyOfTheBvhAloneAndKeepsTheSurface) {
  StageCache cache;
  Timings timings;
  Pipeline medium(small_scene({"output.aovs=[\"depth\"]"}), cache, timings);
  Pipeline low(small_scene({"render.bvh_quality=\"low\"", "output.aovs=[\"depth\"]"}), cache, timings);
  EXPECT_EQ(low.scene().render.bvh_quality, BvhQuality::kLow);
  EXPECT_FALSE(medium.scene().render.bvh_quality.has_value()) << "the default is auto";
  EXPECT_EQ(medium.bvh_quality(), BvhQuality::kMedium) << "auto, not a single view";
  const Film a = medium.render();
  const Film b = low.render();
  EXPECT_EQ(cache.computed(stage::kMarchingCubes), 1);
  EXPECT_EQ(cache.computed(stage::kBvh), 2);
  // Another BVH over the same triangles: the same hits, to float rounding of the
  // traversal (ties on shared edges may pick the neighbouring triangle at equal t).
  const std::vector<float>& da = a.channel(a.find_channel("depth")).data;
  const std::vector<float>& db = b.channel(b.find_channel("depth")).data;
  int hits = 0;
  for (std::size_t p = 0; p < da.size(); ++p) {
    ASSERT_EQ(std::isfinite(da[p]), std::isfinite(db[p])) << "pixel " << p;
    if (!std::isfinite(da[p])) continue;
    ++hits;
    EXPECT_NEAR(da[p], db[p], 1e-4f) << "pixel " << p;
  }
  EXPECT_GT(hits, 900);
  try {
    small_scene({"render.bvh_quality=\"fast\""});
    FAIL() << "an unknown quality must be refused";
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("render.bvh_quality"), std::string::npos) << e.what();
  }
}

// A single view builds its BVH over the triangles its rays can reach: fewer triangles,
// the same frame, for shadings with and without secondary rays.
TEST(Pipeline, SingleViewBvhHoldsOnlyTheReachableTrianglesAndRendersTheSameFrame) {
  const std::vector<std::vector<std::string>> cases = {
      {},
      {"ao.enabled=true", "ao.samples=8", "ao.max_distance=4.0", "ao.unit=\"mm\""},
      {"lighting.model=\"point\"", "shadows.enabled=true"},                            // the light ahead
      {"lighting.model=\"point\"", "shadows.enabled=true", "shadows.light=\"model\""},  // at the camera
      {"shading.model=\"curvature\""},  // vertex attributes, read by surface vertex id
  };
  for (const std::vector<std::string>& extra : cases) {
    std::vector<std::string> overrides = {"render.bvh_quality=\"medium\"", "output.aovs=[\"depth\", \"normal\"]"};
    overrides.insert(overrides.end(), extra.begin(), extra.end());
    std::string label;
    for (const std::string& o : extra) label += o + " ";
    StageCache cache;
    Timings timings;
    Pipeline whole(small_scene(overrides), cache, timings);
    Pipeline single(small_scene(overrides), cache, timings);
    single.set_single_view(true);
    const Film a = whole.render();
    const Film b = single.render();
    // The single view's marching cubes writes only the cells its reach may hold.
    EXPECT_EQ(cache.computed(stage::kMarchingCubes), 2) << label;
    ASSERT_EQ(cache.computed(stage::kBvh), 2) << label << ": the single view's BVH is its own";

    const std::unique_ptr<Camera> camera = single.make_camera();
    std::optional<RayReach> reach = camera->primary_reach();
    ASSERT_TRUE(reach.has_value());
    const std::shared_ptr<const MeshBvh> bvh = single.mesh_bvh(&*reach);
    EXPECT_LT(bvh->traced_triangle_count(), bvh->triangle_count()) << label;
    EXPECT_GT(bvh->traced_triangle_count(), 0u) << label;

    const std::vector<float>& da = a.channel(a.find_channel("depth")).data;
    const std::vector<float>& db = b.channel(b.find_channel("depth")).data;
    const std::vector<float>& na = a.channel(a.find_channel("normal.z")).data;
    const std::vector<float>& nb = b.channel(b.find_channel("normal.z")).data;
    int hits = 0, color_differs = 0;
    for (std::size_t p = 0; p < da.size(); ++p) {
      ASSERT_EQ(std::isfinite(da[p]), std::isfinite(db[p])) << label << "pixel " << p;
      if (std::isfinite(da[p])) {
        ++hits;
        EXPECT_NEAR(da[p], db[p], 1e-4f) << label << "pixel " << p;
        EXPECT_NEAR(na[p], nb[p], 1e-4f) << label << "pixel " << p;
      }
      const glm::vec3 d = glm::abs(a.color()[p] - b.color()[p]);
      if (std::max({d.x, d.y, d.z}) > 1e-4f) ++color_differs;
    }
    EXPECT_GT(hits, 900) << label;
    // Only a tie on a shared edge may pick the neighbouring triangle (another BVH).
    EXPECT_LE(color_differs, 2) << label;
  }
}

// A single view's attributes are computed for the vertices its BVH traces only, with no
// OpenMesh surface, and colour the frame exactly as the whole surface's attributes do;
// the magic lens bounds its rays as its two shaders do.
TEST(Pipeline, SingleViewComputesAttributesForTheTracedVerticesOnlyAndRendersTheSameFrame) {
  struct Case {
    std::vector<std::string> overrides;
    bool attributes;  // the shading reads vertex attributes
  };
  const std::vector<Case> cases = {
      {{"shading.model=\"curvature\"", "shading.coloring=\"shape_index\""}, true},
      {{"shading.model=\"curvature\"", "shading.coloring=\"curvedness\"", "shadows.enabled=true",
        "lighting.model=\"point\""},
       true},
      {{"shading.model=\"dilation\"", "surface.source=\"dilated_lesions\""}, true},
      {{"shading.model=\"contrast\"", "surface.source=\"dilated_clusters\""}, true},
      {{"shading.model=\"transparency\"", "magic_lens.shape=\"disc\"", "magic_lens.center_px=[16.0, 16.0]",
        "magic_lens.radius_px=8.0"},
       false},
  };
  for (const Case& c : cases) {
    std::vector<std::string> overrides = {"render.bvh_quality=\"medium\"", "output.aovs=[\"depth\"]"};
    overrides.insert(overrides.end(), c.overrides.begin(), c.overrides.end());
    std::string label;
    for (const std::string& o : c.overrides) label += o + " ";
    StageCache cache;
    Timings timings;
    Pipeline whole(small_scene(overrides), cache, timings);
    Pipeline single(small_scene(overrides), cache, timings);
    single.set_single_view(true);

    const std::unique_ptr<Camera> camera = single.make_camera();
    std::optional<RayReach> reach = camera->primary_reach();
    ASSERT_TRUE(reach.has_value()) << label;
    const std::unique_ptr<Shader> shader = single.make_shader(*camera, RenderPath::kMesh);
    ASSERT_TRUE(shader->extend_reach(*reach)) << label << ": the shader's rays are bounded";
    EXPECT_EQ(shader->required_attributes().empty(), !c.attributes) << label;

    const Film b = single.render();
    EXPECT_EQ(cache.computed(stage::kMeshBuild), 0) << label << ": one frame builds no OpenMesh surface";
    const std::shared_ptr<const MeshBvh> bvh = single.mesh_bvh(&*reach);
    EXPECT_LT(bvh->traced_triangle_count(), bvh->triangle_count()) << label;
    EXPECT_GT(bvh->traced_triangle_count(), 0u) << label;
    EXPECT_LT(bvh->traced_vertices().size(), bvh->vertex_count()) << label;
    const Film a = whole.render();
    EXPECT_EQ(cache.computed(stage::kMeshBuild), c.attributes ? 1 : 0) << label;

    const std::vector<float>& da = a.channel(a.find_channel("depth")).data;
    const std::vector<float>& db = b.channel(b.find_channel("depth")).data;
    int hits = 0, color_differs = 0;
    for (std::size_t p = 0; p < da.size(); ++p) {
      ASSERT_EQ(std::isfinite(da[p]), std::isfinite(db[p])) << label << "pixel " << p;
      if (std::isfinite(da[p])) ++hits;
      const glm::vec3 d = glm::abs(a.color()[p] - b.color()[p]);
      if (std::max({d.x, d.y, d.z}) > 0.0f) ++color_differs;
    }
    EXPECT_GT(hits, 900) << label;
    // Only a tie on a shared edge may pick the neighbouring triangle (another BVH).
    EXPECT_LE(color_differs, 2) << label;
  }
}

// The traced-vertex attributes are the whole surface's values at those vertices.
TEST(Pipeline, TracedVertexAttributesAreTheWholeSurfacesValuesThere) {
  StageCache cache;
  Timings timings;
  Pipeline single(small_scene({"shading.model=\"curvature\"", "shading.coloring=\"shape_index\""}), cache,
                  timings);
  single.set_single_view(true);
  const std::unique_ptr<Camera> camera = single.make_camera();
  std::optional<RayReach> reach = camera->primary_reach();
  ASSERT_TRUE(reach.has_value());
  const std::unique_ptr<Shader> shader = single.make_shader(*camera, RenderPath::kMesh);
  ASSERT_TRUE(shader->extend_reach(*reach));
  const std::shared_ptr<const SurfaceTracer> tracer =
      single.tracer(RenderPath::kMesh, shader->required_attributes(), &*reach);
  EXPECT_EQ(cache.computed(stage::kMeshBuild), 0);
  const auto* mesh_tracer = dynamic_cast<const MeshTracer*>(tracer.get());
  ASSERT_NE(mesh_tracer, nullptr);
  const std::span<const std::uint32_t> traced = mesh_tracer->bvh()->traced_vertices();
  ASSERT_GT(traced.size(), 10u);

  const std::shared_ptr<const SurfaceMesh> whole = single.annotated_mesh({"shape_index"});
  const std::shared_ptr<const IsoSurface> surface = single.iso_surface();
  const auto handle = find_vertex_property<float>(*whole, "shape_index");
  ASSERT_TRUE(handle.has_value());
  // Trace straight at a few traced vertices from the camera and compare the
  // interpolated attribute with the whole mesh's vertex values around the hit.
  const glm::dvec3 eye(0.0, 0.0, -20.0);
  int compared = 0;
  for (std::size_t i = 0; i < traced.size(); i += traced.size() / 50 + 1) {
    const auto vh = whole->vertex_handle(static_cast<int>(traced[i]));
    const auto& p = whole->point(vh);
    Ray ray;
    ray.origin = eye;
    ray.direction = glm::normalize(glm::dvec3(p[0], p[1], p[2]) - eye);
    ray.tnear = 0.0;
    ray.tfar = std::numeric_limits<double>::infinity();
    SurfaceHit hit;
    tracer->intersect(std::span<const Ray>(&ray, 1), std::span<SurfaceHit>(&hit, 1));
    if (!hit.hit) continue;
    // The hit's triangle as marching cubes numbered it (u weights the second corner).
    const std::array<std::uint32_t, 3>& t = surface->triangles[hit.primitive];
    std::array<float, 3> corner{};
    for (std::size_t j = 0; j < 3; ++j) corner[j] = whole->property(*handle, whole->vertex_handle(static_cast<int>(t[j])));
    const double u = hit.barycentric.x, v = hit.barycentric.y;
    const double expected = (1.0 - u - v) * corner[0] + u * corner[1] + v * corner[2];
    ASSERT_TRUE(hit.attributes.has(Attribute::kShapeIndex));
    EXPECT_EQ(hit.attributes.get(Attribute::kShapeIndex), static_cast<float>(expected)) << "vertex " << traced[i];
    ++compared;
  }
  EXPECT_GT(compared, 10);
}

TEST(StageCache, HandsResultsBackOnlyAsTheirTypeAndEvictsTheLeastRecentlyUsed) {
  StageCache cache;
  EXPECT_EQ(cache.capacity(), StageCache::kDefaultCapacity);
  auto make_int = [](int v) { return [v]() { return std::make_shared<const int>(v); }; };
  EXPECT_EQ(*cache.get<int>("s", "a", make_int(1), nullptr), 1);
  EXPECT_EQ(*cache.get<int>("s", "a", make_int(2), nullptr), 1) << "cached";
  EXPECT_THROW(cache.get<double>("s", "a", [] { return std::make_shared<const double>(0.5); }, nullptr),
               InternalError);
  cache.set_capacity(2);
  const auto b = cache.get<int>("s", "b", make_int(3), nullptr);
  (void)cache.get<int>("s", "a", make_int(4), nullptr);  // a is now more recent than b
  (void)cache.get<int>("s", "c", make_int(5), nullptr);  // over capacity: b goes
  EXPECT_EQ(cache.size(), 2u);
  EXPECT_EQ(*b, 3) << "a caller's result outlives its eviction";
  EXPECT_EQ(*cache.get<int>("s", "b", make_int(6), nullptr), 6) << "b was evicted and computed again";
  EXPECT_EQ(*cache.get<int>("s", "c", make_int(7), nullptr), 5) << "c was kept";
  EXPECT_EQ(cache.computed("s"), 4);
  EXPECT_THROW(cache.set_capacity(0), InvalidInput);
}

TEST(Pipeline, MeshExportNeverBuildsTheBvh) {
  StageCache cache;
  Timings timings;
  Pipeline pipeline(small_scene(), cache, timings);
  const auto mesh = pipeline.surface_mesh();
  EXPECT_GT(mesh->n_faces(), 1000u);
  EXPECT_EQ(cache.requested(stage::kBvh), 0);
  EXPECT_EQ(cache.computed(stage::kMeshBuild), 1);
}

TEST(Pipeline, ShadingAndCameraChangesReuseVolumeMeshAndBvh) {
  StageCache cache;
  Timings timings;
  Pipeline first(small_scene(), cache, timings);
  first.render();
  Pipeline second(small_scene({"camera.fov=40", "shading.ks=0.0", "output.aovs=[\"depth\"]"}), cache, timings);
  const Film film = second.render();
  EXPECT_EQ(cache.computed(stage::kVolume), 1);
  EXPECT_EQ(cache.computed(stage::kMarchingCubes), 1);
  EXPECT_EQ(cache.computed(stage::kBvh), 1);
  EXPECT_EQ(cache.requested(stage::kBvh), 2);
  EXPECT_GE(film.find_channel("depth"), 0);
  // A different iso-value is a different surface: marching cubes runs again, the
  // volume does not.
  Pipeline third(small_scene({"surface.iso=-500"}), cache, timings);
  third.surface_mesh();
  EXPECT_EQ(cache.computed(stage::kVolume), 1);
  EXPECT_EQ(cache.computed(stage::kMarchingCubes), 2);
}

TEST(Pipeline, FileVolumeNeverRunsThePhantomAndTruthIsAbsent) {
  TempDir dir;
  VolumeGeometry g;
  g.dims = {24, 24, 24};
  Volume v(g, -1000.0f);
  for (int k = 8; k < 16; ++k)
    for (int j = 8; j < 16; ++j)
      for (int i = 8; i < 16; ++i) v.at(i, j, k) = 40.0f;
  write_volume(v, dir.path() / "cube.json");
  const Scene scene = parse_scene(R"(
[volume]
path = "cube.json"
[camera]
position = [2.0, 3.0, 1.0]
look_at = [12.0, 12.0, 12.0]
width = 16
height = 16
)",
                                  "file-scene.toml", dir.path());
  StageCache cache;
  Timings timings;
  Pipeline pipeline(scene, cache, timings);
  EXPECT_EQ(pipeline.phantom_truth(), nullptr);
  const Film film = pipeline.render();
  EXPECT_EQ(cache.computed(stage::kVolume), 1);
  // The cube is in front of the camera: the centre pixel hits it.
  Pipeline with_depth(parse_scene(R"(
[volume]
path = "cube.json"
[camera]
position = [2.0, 3.0, 1.0]
look_at = [12.0, 12.0, 12.0]
width = 16
height = 16
[output]
aovs = ["depth"]
)",
                                  "file-scene.toml", dir.path()),
                      cache, timings);
  const Film depth = with_depth.render();
  const float d = depth.channel(depth.find_channel("depth")).data[depth.pixel_index(8, 8)];
  EXPECT_TRUE(std::isfinite(d));
  EXPECT_EQ(cache.computed(stage::kVolume), 1) << "the same file is read once";
}

TEST(Pipeline, MissingVolumeFileIsAnIoErrorNamingIt) {
  const Scene scene = parse_scene("[volume]\npath = \"nope.nii.gz\"\n[camera]\nposition=[0,0,0]\nlook_at=[0,0,1]\n",
                                  "s.toml", "/nonexistent");
  StageCache cache;
  Timings timings;
  Pipeline pipeline(scene, cache, timings);
  try {
    pipeline.render();
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("nope.nii.gz"), std::string::npos) << e.what();
  }
}


}  // namespace
}  // namespace colonray

namespace colonray {
namespace {

TEST(Pipeline, ImplicitPathNeedsNoMeshAndNoBvh) {
  StageCache cache;
  Timings timings;
  Pipeline pipeline(small_scene({"render.path=\"implicit\"", "implicit.mode=\"isvr\""}), cache, timings);
  const Film film = pipeline.render();
  EXPECT_EQ(cache.computed(stage::kVolume), 1);
  EXPECT_EQ(cache.computed(stage::kBricks), 1);
  EXPECT_EQ(cache.requested(stage::kMarchingCubes), 0);
  EXPECT_EQ(cache.requested(stage::kMeshBuild), 0);
  EXPECT_EQ(cache.requested(stage::kBvh), 0);
  // Both paths see the same colon: the centre pixels agree closely in depth.
  Pipeline implicit_depth(small_scene({"render.path=\"implicit\"", "output.aovs=[\"depth\"]"}), cache, timings);
  Pipeline mesh_depth(small_scene({"output.aovs=[\"depth\"]"}), cache, timings);
  const Film a = implicit_depth.render();
  const Film b = mesh_depth.render();
  const int ca = a.find_channel("depth"), cb = b.find_channel("depth");
  int both = 0, far_apart = 0;
  for (std::size_t p = 0; p < a.pixel_count(); ++p) {
    const float da = a.channel(ca).data[p], db = b.channel(cb).data[p];
    if (std::isfinite(da) && std::isfinite(db)) {
      ++both;
      // Only fold silhouettes, where one path grazes past what the other hits, differ
      // by more than a fraction of a voxel.
      far_apart += std::abs(static_cast<double>(da) - db) > 0.5 ? 1 : 0;
    }
  }
  EXPECT_GT(both, 900);
  EXPECT_LE(far_apart, both / 50) << far_apart << " of " << both << " pixels differ by more than 0.5 mm";
}


// ---- lesion stages ----------------------------------------------------------

int lesion_stage_requests(const StageCache& cache) {
  int n = 0;
  for (const std::string_view s : {stage::kWallMasks, stage::kWallFilter, stage::kContrastClusters,
                                   stage::kDilatedVolume, stage::kDilatedSurface, stage::kCandidates}) {
    n += cache.requested(s);
  }
  return n;
}

TEST(Pipeline, TheOriginalSurfaceRunsNoLesionStage) {
  StageCache cache;
  Timings timings;
  Pipeline pipeline(small_scene(), cache, timings);
  pipeline.render();
  pipeline.annotated_mesh({"shape_index"});
  EXPECT_EQ(lesion_stage_requests(cache), 0);
}

TEST(Pipeline, DilatedLesionSurfacePullsMasksFilterAndDilationButNoClusters) {
  StageCache cache;
  Timings timings;
  Pipeline pipeline(small_scene({"surface.source=\"dilated_lesions\""}), cache, timings);
  const auto mesh = pipeline.surface_mesh();
  EXPECT_GT(mesh->n_faces(), 1000u);
  EXPECT_EQ(cache.computed(stage::kWallMasks), 1);
  EXPECT_EQ(cache.computed(stage::kWallFilter), 1);
  EXPECT_EQ(cache.computed(stage::kDilatedVolume), 1);
  EXPECT_EQ(cache.computed(stage::kDilatedSurface), 1);
  EXPECT_EQ(cache.requested(stage::kMarchingCubes), 0) << "the original surface is not extracted";
  EXPECT_EQ(cache.requested(stage::kContrastClusters), 0);
  EXPECT_EQ(cache.requested(stage::kBvh), 0);
  // The dilated volume equals dilate_lesions on the same volume (the stages split it).
  const Volume reference = dilate_lesions(*pipeline.volume(), *pipeline.wall_masks(), pipeline.scene().lesions.dilation);
  const auto dilated = pipeline.surface_volume();
  ASSERT_EQ(dilated->size(), reference.size());
  std::size_t differ = 0;
  for (std::size_t i = 0; i < reference.size(); ++i) differ += dilated->samples()[i] != reference.samples()[i];
  EXPECT_EQ(differ, 0u);
  // Displacement: >= 0 everywhere, positive somewhere (the small phantom has lesions over
  // the 100 HU threshold), and at most the search depth.
  const auto annotated = pipeline.annotated_mesh({"displacement"});
  const auto h = find_vertex_property<float>(*annotated, vertex_property::kDisplacement);
  ASSERT_TRUE(h);
  float lo = 1e9f, hi = -1e9f;
  for (const auto vh : annotated->vertices()) {
    lo = std::min(lo, annotated->property(*h, vh));
    hi = std::max(hi, annotated->property(*h, vh));
  }
  EXPECT_GE(lo, 0.0f);
  EXPECT_GT(hi, 1.0f);
  EXPECT_LE(hi, 10.0f);
  EXPECT_EQ(cache.computed(stage::kDilatedVolume), 1) << "reused by the annotation";
}

TEST(Pipeline, DilatedClustersSkipTheFilterAndChangingTheSplatRedoesOnlyTheDilation) {
  StageCache cache;
  Timings timings;
  Pipeline a(small_scene({"surface.source=\"dilated_clusters\""}), cache, timings);
  a.surface_mesh();
  EXPECT_EQ(cache.computed(stage::kContrastClusters), 1);
  EXPECT_EQ(cache.requested(stage::kWallFilter), 0);
  Pipeline b(small_scene({"surface.source=\"dilated_clusters\"", "lesions.gaussian_gain=10"}), cache, timings);
  b.surface_mesh();
  EXPECT_EQ(cache.computed(stage::kWallMasks), 1);
  EXPECT_EQ(cache.computed(stage::kContrastClusters), 1);
  EXPECT_EQ(cache.computed(stage::kDilatedVolume), 2);
  EXPECT_EQ(cache.computed(stage::kDilatedSurface), 2);
}

TEST(Pipeline, ContrastAndDilationColouringRenderOnBothPaths) {
  for (const char* model : {"dilation", "contrast"}) {
    StageCache cache;
    Timings timings;
    const std::string source = std::string(model) == "dilation" ? "dilated_lesions" : "dilated_clusters";
    const std::vector<std::string> sets{concat("shading.model=\"", model, "\""),
                                        concat("surface.source=\"", source, "\"")};
    Pipeline mesh(small_scene(sets), cache, timings);
    std::vector<std::string> implicit_sets = sets;
    implicit_sets.push_back("render.path=\"implicit\"");
    Pipeline implicit(small_scene(implicit_sets), cache, timings);
    const Film a = mesh.render();
    const Film b = implicit.render();
    EXPECT_EQ(cache.computed(stage::kDilatedVolume), 1) << model << ": both paths share the dilated volume";
    // Same surface, same shading: the images agree but at silhouettes.
    double sum = 0.0;
    for (std::size_t p = 0; p < a.pixel_count(); ++p) {
      const glm::vec3 d = a.color()[p] - b.color()[p];
      sum += glm::dot(d, d) / 3.0;
    }
    EXPECT_LT(std::sqrt(sum / static_cast<double>(a.pixel_count())), 0.08) << model;
  }
}

TEST(Pipeline, ContrastLabelsOfTheMeshAreKeptClusters) {
  StageCache cache;
  Timings timings;
  Pipeline pipeline(small_scene(), cache, timings);
  const auto mesh = pipeline.annotated_mesh({"contrast", "contrast_peak_hu", "displacement"});
  const auto clusters = pipeline.contrast_clusters();
  const auto id = find_vertex_property<int>(*mesh, vertex_property::kContrast);
  const auto peak = find_vertex_property<float>(*mesh, vertex_property::kContrastPeak);
  const auto disp = find_vertex_property<float>(*mesh, vertex_property::kDisplacement);
  ASSERT_TRUE(id && peak && disp);
  std::size_t labelled = 0;
  for (const auto vh : mesh->vertices()) {
    const int c = mesh->property(*id, vh);
    ASSERT_GE(c, 0);
    ASSERT_LE(c, static_cast<int>(clusters->clusters.size()));
    if (c > 0) {
      ++labelled;
      EXPECT_FLOAT_EQ(mesh->property(*peak, vh), clusters->clusters[static_cast<std::size_t>(c - 1)].peak_hu);
    } else {
      EXPECT_EQ(mesh->property(*peak, vh), 0.0f);
    }
    // Vertices lie on the trilinear surface up to rounding; the root is found to 1e-4 mm
    // within the first bracketing step.
    EXPECT_NEAR(mesh->property(*disp, vh), 0.0f, 1e-3f) << "the original surface is not displaced";
  }
  // The small phantom of seed 2 has contrast-covered lesions: without clusters the loop
  // above would check nothing.
  ASSERT_FALSE(clusters->clusters.empty()) << "the fixture must have contrast clusters";
  EXPECT_GT(labelled, 0u);
  EXPECT_EQ(cache.requested(stage::kWallFilter), 0);
  EXPECT_EQ(cache.requested(stage::kDilatedVolume), 0);
}

}  // namespace
}  // namespace colonray
