// The mesh ray path: Embree over the colon surface mesh (DESIGN.md, "The two ray paths").
//
// The mesh is copied into Embree in a LOCAL frame, world minus an anchor (the centre of
// the mesh's bounding box, kept in double), so float precision holds for volumes far
// from the world origin: a float has 24 bits, i.e. 8e-3 mm resolution at 1e5 mm but
// 1.5e-5 mm at 200 mm. Ray origins are moved into the same frame; results come back in
// world coordinates. Rays are traced as 16-wide packets (rtcIntersect16 /
// rtcOccluded16): callers pass coherent batches, typically one 4 x 4 pixel block.
//
// Hit record (render/ray.h): t in mm along the unit ray; the position is recomputed in
// double from the barycentrics and the double mesh points, (1 - u - v)·p0 + u·p1 + v·p2
// (more accurate than origin + t·direction, LIBS.md), and t is its distance along the
// ray; the geometric normal is the unit face normal (p1 - p0) × (p2 - p0), which points
// into the lumen because triangles wind counter-clockwise seen from the lumen (the
// mesh's contract); the shading normal is the barycentric blend of the vertex normals,
// renormalised, or the geometric normal where that blend degenerates. The primitive id
// is the OpenMesh face index, and the barycentrics refer to the face's corners in the
// order the face was added (the corner after halfedge_handle(face) first): u weights
// the second corner, v the third.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>

#include "meshing/surface_mesh.h"
#include "render/embree_device.h"
#include "render/ray.h"
#include "render/ray_reach.h"
#include "render/tracer.h"

namespace colonray {

// Secondary rays (shadow, AO) start at hit.position + offset · normal, with offset
//   max(kMinSecondaryRayOffsetMm,
//       kSecondaryRayOffsetPerExtent · extent + kSecondaryRayOffsetUlps · ulp(max |local|)),
// where extent is the bounding-box diagonal and max |local| the largest local-frame
// coordinate magnitude. The floor is the distance LIBS.md measured as free of self-hits
// at 300 mm coordinates; the extent term keeps a fixed relative margin for larger
// scenes; the ulp term covers the rounding of float vertices and origins in the local
// frame. For a 300 mm colon this is about 3.7e-4 mm, far below a 0.5 mm wall.
inline constexpr double kMinSecondaryRayOffsetMm = 1e-4;
inline constexpr double kSecondaryRayOffsetPerExtent = 1e-6;
inline constexpr double kSecondaryRayOffsetUlps = 4.0;

// The formula above; extent_mm and max_abs_local_mm >= 0.
double secondary_ray_offset_for(double extent_mm, double max_abs_local_mm);

// Which vertex property feeds which hit attribute. Float properties are interpolated
// with the barycentrics; Attribute::kContrast reads an int property (cluster label) and
// takes the label of the vertex nearest to the hit.
struct AttributeBinding {
  Attribute attribute = Attribute::kShapeIndex;
  std::string property;  // vertex property name, see meshing/surface_mesh.h
};

// The property name meshing/surface_mesh.h uses for each attribute
// (vertex_property::kShapeIndex for Attribute::kShapeIndex, ...).
const char* default_vertex_property(Attribute attribute);
// One binding with the default property name for every attribute in `mask` (as
// Shader::required_attributes()), in the order of Attribute.
std::vector<AttributeBinding> default_attribute_bindings(AttributeMask mask);

struct IsoSurface;
struct PartialIsoSurface;

// The BVH over one surface and the vertex records hit records are made from: what the
// surface alone determines. Tracers whose hits carry different attributes share one
// (Pipeline::tracer), so changing the shading never rebuilds the BVH.
class MeshBvh {
 public:
  // From the OpenMesh surface: points, vertex normals and faces as
  // MeshTracer(const SurfaceMesh&) describes. Throws InvalidInput if the mesh holds
  // deleted faces or a point is not finite; EmbreeError if Embree fails. A null
  // `device` makes one with Embree's defaults.
  MeshBvh(const SurfaceMesh& mesh, const EmbreeSceneOptions& options,
          std::shared_ptr<const EmbreeDevice> device = nullptr);
  // Straight from marching-cubes output, with no OpenMesh surface in between: the same
  // vertices, normals and triangles in the same order, hence the same primitive ids
  // and hits as to_surface_mesh(surface) would give. Throws InvalidInput for a
  // non-finite point or a triangle naming a vertex out of range.
  // With a `reach` (render/ray_reach.h), Embree gets only the triangles whose bounding
  // box the region does not exclude: every ray inside the region has the same hits and
  // primitive ids as over the whole surface, and a BVH for one frame is built in a
  // fraction of the time. Rays leaving the region may miss what lies outside it.
  MeshBvh(const IsoSurface& surface, const EmbreeSceneOptions& options,
          std::shared_ptr<const EmbreeDevice> device = nullptr, const RayReach* reach = nullptr);
  // The same BVH as MeshBvh(whole, options, device, &reach) from the part of the
  // surface marching_cubes_within wrote for `reach` (its excludes_box as the test):
  // the same triangles in the same order, vertex records, anchor and offset.
  MeshBvh(const PartialIsoSurface& surface, const EmbreeSceneOptions& options,
          std::shared_ptr<const EmbreeDevice> device, const RayReach& reach);

  const glm::dvec3& anchor() const { return anchor_; }
  double extent() const { return extent_; }
  double secondary_ray_offset() const { return secondary_ray_offset_; }
  std::size_t triangle_count() const { return surface_triangle_count_; }
  // The triangles Embree holds: triangle_count() unless a reach left some out.
  std::size_t traced_triangle_count() const { return triangles_.size(); }
  std::size_t vertex_count() const { return surface_vertex_count_; }
  // The surface vertices the traced triangles use, in the order of the BVH's vertex
  // records; empty when the BVH holds the whole surface.
  std::span<const std::uint32_t> traced_vertices() const { return vertex_of_; }
  const EmbreeScene& scene() const { return *scene_; }
  glm::vec3 local_from_world(const glm::dvec3& world) const { return glm::vec3(world - anchor_); }

 private:
  friend class MeshTracer;
  // Anchor, offset and the Embree scene, once vertices_ and triangles_ are filled;
  // [lo, hi] bounds every vertex of the surface (traced or not), so the local frame and
  // the secondary-ray offset do not depend on a reach.
  void build(const EmbreeSceneOptions& options, std::shared_ptr<const EmbreeDevice> device,
             const glm::dvec3& lo, const glm::dvec3& hi);

  glm::dvec3 anchor_{0.0};
  double extent_ = 0.0;
  double secondary_ray_offset_ = kMinSecondaryRayOffsetMm;
  // Position and normal side by side: a primary hit usually lands on a triangle no
  // neighbouring pixel touched, so hit records are bound by cache misses, and one
  // record a vertex halves them (bench_render).
  struct VertexRecord {
    glm::dvec3 position{0.0};  // world mm
    glm::vec3 normal{0.0f};    // unit, into the lumen (as given)
  };
  // What Embree holds: triangles_[Embree's primitive id] names three records of
  // vertices_. Over the whole surface these are its vertices and triangles in order;
  // with a reach, only the traced triangles and the vertices they use, and the maps
  // below lead back to the surface's ids (empty over the whole surface).
  std::vector<VertexRecord> vertices_;
  std::vector<std::array<std::uint32_t, 3>> triangles_;
  std::vector<std::uint32_t> primitive_of_;  // Embree's primitive id -> surface triangle
  std::vector<std::uint32_t> vertex_of_;     // record -> surface vertex (attribute values)
  std::size_t surface_vertex_count_ = 0;
  std::size_t surface_triangle_count_ = 0;
  std::unique_ptr<EmbreeScene> scene_;
};

struct MeshTracerOptions {
  EmbreeSceneOptions scene;
  std::vector<AttributeBinding> attributes;  // empty: no attributes on hits
  // Shared device; null makes a device of the tracer's own with Embree's defaults.
  std::shared_ptr<const EmbreeDevice> device;
};

class MeshTracer final : public SurfaceTracer {
 public:
  // Copies points, vertex normals, faces and the bound properties out of `mesh` (the
  // mesh may change or die afterwards) and builds the BVH. Vertex normals must point
  // into the lumen and faces wind counter-clockwise seen from the lumen. An empty mesh
  // is allowed: every ray misses. Throws InvalidInput if the mesh holds deleted faces
  // (call garbage_collection() first), a point is not finite, a bound property does not
  // exist or has the wrong type (float; int for kContrast), or an attribute is bound
  // twice; EmbreeError if Embree fails.
  explicit MeshTracer(const SurfaceMesh& mesh, const MeshTracerOptions& options = {});
  // Over a BVH built before, with the bound properties read from `attribute_mesh`,
  // whose vertices must be the BVH's (the same surface with vertex properties added;
  // may be null when `attributes` is empty). Throws InvalidInput for a null BVH, a
  // mesh with another vertex count, or a binding as above.
  MeshTracer(std::shared_ptr<const MeshBvh> bvh, const SurfaceMesh* attribute_mesh,
             const std::vector<AttributeBinding>& attributes);
  // The same with `attribute_mesh` holding only the traced vertices: its vertex i is
  // MeshBvh::traced_vertices()[i] of the surface (a point set, no faces needed), so the
  // attributes of a reach-limited BVH are computed for what it can hit and no more.
  // Throws InvalidInput if the BVH holds the whole surface or the vertex counts differ.
  struct TracedVertices {};
  MeshTracer(std::shared_ptr<const MeshBvh> bvh, const SurfaceMesh& traced_attribute_mesh,
             const std::vector<AttributeBinding>& attributes, TracedVertices);

  // Closest hits, 16 rays a packet. Rays with tnear > tfar miss. Throws InternalError
  // for a non-finite origin or direction or a negative tnear (a caller's bug).
  void intersect(std::span<const Ray> rays, std::span<SurfaceHit> hits) const override;
  void occluded(std::span<const Ray> rays, std::span<std::uint8_t> occluded) const override;
  // With Embree's coherent hint: the shadowed frame is about 10 % cheaper with it, while
  // AO rays (one point's directions, sorted into cones) are 1.1x slower (bench_render,
  // bench_lighting).
  void occluded_coherent(std::span<const Ray> rays, std::span<std::uint8_t> occluded) const override;
  double secondary_ray_offset() const override { return bvh_->secondary_ray_offset(); }
  std::string_view name() const override { return "mesh"; }

  // World position (mm) of the local frame's origin: the bounding-box centre.
  const glm::dvec3& anchor() const { return bvh_->anchor(); }
  // Bounding-box diagonal of the mesh points, mm (0 for an empty mesh).
  double extent() const { return bvh_->extent(); }
  std::size_t triangle_count() const { return bvh_->triangle_count(); }
  std::size_t vertex_count() const { return bvh_->vertex_count(); }
  // The Embree scene, in the local frame, for callers that trace it directly (the
  // benchmark's bare-Embree baseline).
  const EmbreeScene& scene() const { return bvh_->scene(); }
  const std::shared_ptr<const MeshBvh>& bvh() const { return bvh_; }
  glm::vec3 local_from_world(const glm::dvec3& world) const { return bvh_->local_from_world(world); }

 private:
  struct BoundAttribute {
    Attribute attribute = Attribute::kShapeIndex;
    bool nearest_vertex = false;  // label (kContrast) rather than interpolated value
    std::vector<float> values;    // one per vertex
  };

  void trace_occluded(std::span<const Ray> rays, std::span<std::uint8_t> occluded, bool coherent) const;
  void bind_attributes(const SurfaceMesh& mesh, const std::vector<AttributeBinding>& attributes);
  void fill_hit(const Ray& ray, std::uint32_t primitive, float u, float v, const glm::vec3& ng,
                SurfaceHit& hit) const;

  std::shared_ptr<const MeshBvh> bvh_;
  std::vector<BoundAttribute> attributes_;
  bool attributes_per_record_ = false;  // values indexed by vertex record, not surface vertex
};

}  // namespace colonray
