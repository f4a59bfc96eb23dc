#include "render/mesh_tracer.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "meshing/marching_cubes.h"
#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/geometry.h"

namespace colonray {

namespace {

constexpr int kPacketSize = 16;
constexpr float kInfinity = std::numeric_limits<float>::infinity();

const char* attribute_label(Attribute a) {
  switch (a) {
    case Attribute::kShapeIndex: return "shape index";
    case Attribute::kCurvedness: return "curvedness";
    case Attribute::kContrast: return "contrast";
    case Attribute::kContrastPeak: return "contrast peak";
    case Attribute::kAmbientOcclusion: return "ambient occlusion";
    case Attribute::kDisplacement: return "displacement";
    case Attribute::kWallThickness: return "wall thickness";
    case Attribute::kCount: break;
  }
  return "unknown attribute";
}

// The caller passed a ray no tracer can trace: a bug, reported with the ray.
[[noreturn]] void fail_ray(const Ray& ray) {
  throw InternalError(concat("ray with a non-finite origin (", ray.origin.x, ", ", ray.origin.y,
                             ", ", ray.origin.z, ") or direction (", ray.direction.x, ", ",
                             ray.direction.y, ", ", ray.direction.z, ") or a negative tnear (",
                             ray.tnear, ")"));
}

// Checks a ray the tracer is asked to trace; returns false for an empty interval.
inline bool check_ray(const Ray& ray) {
  if (!(finite3(ray.origin) && finite3(ray.direction) && ray.tnear >= 0.0)) [[unlikely]] {
    fail_ray(ray);
  }
  DCHECK(std::abs(glm::dot(ray.direction, ray.direction) - 1.0) < 1e-6,
         "ray direction is not unit");
  return ray.tnear <= ray.tfar;
}

float to_float_distance(double t) {
  if (t >= static_cast<double>(std::numeric_limits<float>::max())) return kInfinity;
  return static_cast<float>(t);
}

}  // namespace

double secondary_ray_offset_for(double extent_mm, double max_abs_local_mm) {
  // ulp of a float of magnitude m: 2^(exponent - 23).
  const double m = std::max(max_abs_local_mm, static_cast<double>(std::numeric_limits<float>::min()));
  const double ulp = std::ldexp(1.0, std::ilogb(m) - 23);
  return std::max(kMinSecondaryRayOffsetMm,
                  kSecondaryRayOffsetPerExtent * extent_mm + kSecondaryRayOffsetUlps * ulp);
}

const char* default_vertex_property(Attribute attribute) {
  switch (attribute) {
    case Attribute::kShapeIndex: return vertex_property::kShapeIndex;
    case Attribute::kCurvedness: return vertex_property::kCurvedness;
    case Attribute::kContrast: return vertex_property::kContrast;
    case Attribute::kContrastPeak: return vertex_property::kContrastPeak;
    case Attribute::kAmbientOcclusion: return vertex_property::kAmbientOcclusion;
    case Attribute::kDisplacement: return vertex_property::kDisplacement;
    case Attribute::kWallThickness: return vertex_property::kWallThickness;
    case Attribute::kCount: break;
  }
  throw InvalidInput(concat("attribute ", static_cast<int>(attribute),
                            " has no vertex property; expected one of the Attribute values"));
}

std::vector<AttributeBinding> default_attribute_bindings(AttributeMask mask) {
  std::vector<AttributeBinding> bindings;
  for (int i = 0; i < kAttributeCount; ++i) {
    const auto a = static_cast<Attribute>(i);
    if (mask.contains(a)) bindings.push_back({a, default_vertex_property(a)});
  }
  return bindings;
}

MeshBvh::MeshBvh(const SurfaceMesh& mesh, const EmbreeSceneOptions& options,
                 std::shared_ptr<const EmbreeDevice> device) {
  const std::size_t nv = mesh.n_vertices();
  const std::size_t nf = mesh.n_faces();
  CHECK(nv < std::numeric_limits<std::uint32_t>::max() && nf < std::numeric_limits<std::uint32_t>::max(),
        "mesh too large for 32-bit indices: ", nv, " vertices, ", nf, " faces");

  // Points in double (for hit positions), normals as given.
  vertices_.resize(nv);
  for (std::size_t i = 0; i < nv; ++i) {
    const auto vh = mesh.vertex_handle(static_cast<int>(i));
    const SurfaceMesh::Point& p = mesh.point(vh);
    vertices_[i].position = glm::dvec3(p[0], p[1], p[2]);
    if (!finite3(vertices_[i].position)) {
      throw InvalidInput(concat("surface mesh: vertex ", i, " is not finite (", p[0], ", ", p[1],
                                ", ", p[2], "); expected world coordinates in mm"));
    }
    if (mesh.has_vertex_normals()) {
      const SurfaceMesh::Normal& n = mesh.normal(vh);
      vertices_[i].normal = glm::vec3(n[0], n[1], n[2]);
    }
  }

  triangles_.reserve(nf);
  // By index, not mesh.faces(): that range silently skips deleted faces, which would
  // shift every primitive id after them.
  for (std::size_t f = 0; f < nf; ++f) {
    const auto fh = mesh.face_handle(static_cast<int>(f));
    if (mesh.has_face_status() && mesh.status(fh).deleted()) {
      throw InvalidInput(concat("surface mesh: face ", fh.idx(),
                                " is marked deleted; call garbage_collection() before tracing"));
    }
    // The face's halfedge loop keeps the winding the face was created with.
    const auto h0 = mesh.halfedge_handle(fh);
    const auto h1 = mesh.next_halfedge_handle(h0);
    const auto h2 = mesh.next_halfedge_handle(h1);
    CHECK(mesh.next_halfedge_handle(h2) == h0, "face ", fh.idx(), " is not a triangle");
    const std::array<std::uint32_t, 3> t{static_cast<std::uint32_t>(mesh.to_vertex_handle(h0).idx()),
                                         static_cast<std::uint32_t>(mesh.to_vertex_handle(h1).idx()),
                                         static_cast<std::uint32_t>(mesh.to_vertex_handle(h2).idx())};
    triangles_.push_back(t);
  }
  surface_vertex_count_ = nv;
  surface_triangle_count_ = triangles_.size();
  glm::dvec3 lo(std::numeric_limits<double>::infinity());
  glm::dvec3 hi(-std::numeric_limits<double>::infinity());
  for (const VertexRecord& r : vertices_) {
    lo = glm::min(lo, r.position);
    hi = glm::max(hi, r.position);
  }
  build(options, std::move(device), lo, hi);
}

MeshBvh::MeshBvh(const IsoSurface& surface, const EmbreeSceneOptions& options,
                 std::shared_ptr<const EmbreeDevice> device, const RayReach* reach) {
  const std::size_t nv = surface.positions.size();
  CHECK(nv < std::numeric_limits<std::uint32_t>::max() &&
            surface.triangles.size() < std::numeric_limits<std::uint32_t>::max(),
        "surface too large for 32-bit indices: ", nv, " vertices, ", surface.triangles.size(), " triangles");
  // Checked and bounded in place: with a reach, only the vertices of traced triangles
  // are copied.
  glm::dvec3 lo(std::numeric_limits<double>::infinity());
  glm::dvec3 hi(-std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < nv; ++i) {
    const glm::dvec3& p = surface.positions[i];
    if (!finite3(p)) {
      throw InvalidInput(concat("iso-surface: vertex ", i, " is not finite (", p.x, ", ", p.y, ", ", p.z,
                                "); expected world coordinates in mm"));
    }
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  for (std::size_t f = 0; f < surface.triangles.size(); ++f) {
    const std::array<std::uint32_t, 3>& t = surface.triangles[f];
    if (t[0] >= nv || t[1] >= nv || t[2] >= nv) {
      throw InvalidInput(concat("iso-surface: triangle ", f, " names vertex ", std::max({t[0], t[1], t[2]}), " of ",
                                nv));
    }
  }
  surface_vertex_count_ = nv;
  surface_triangle_count_ = surface.triangles.size();
  auto record = [&](std::uint32_t v) {
    return VertexRecord{surface.positions[v], v < surface.normals.size() ? surface.normals[v] : glm::vec3(0.0f)};
  };
  if (reach && !reach->planes.empty()) {
    // Only the triangles the reach does not exclude (the box test is exact in double):
    // a view inside the colon sees a few per cent of them.
    constexpr std::uint32_t kUnused = std::numeric_limits<std::uint32_t>::max();
    std::vector<std::uint32_t> compact(nv, kUnused);
    for (std::size_t f = 0; f < surface.triangles.size(); ++f) {
      const std::array<std::uint32_t, 3>& t = surface.triangles[f];
      const glm::dvec3& a = surface.positions[t[0]];
      const glm::dvec3& b = surface.positions[t[1]];
      const glm::dvec3& c = surface.positions[t[2]];
      if (reach->excludes_box(glm::min(a, glm::min(b, c)), glm::max(a, glm::max(b, c)))) continue;
      std::array<std::uint32_t, 3> k{};
      for (std::size_t corner = 0; corner < 3; ++corner) {
        std::uint32_t& id = compact[t[corner]];
        if (id == kUnused) {
          id = static_cast<std::uint32_t>(vertices_.size());
          vertices_.push_back(record(t[corner]));
          vertex_of_.push_back(t[corner]);
        }
        k[corner] = id;
      }
      triangles_.push_back(k);
      primitive_of_.push_back(static_cast<std::uint32_t>(f));
    }
  } else {
    vertices_.resize(nv);
    for (std::size_t i = 0; i < nv; ++i) vertices_[i] = record(static_cast<std::uint32_t>(i));
    triangles_ = surface.triangles;
  }
  build(options, std::move(device), lo, hi);
}

MeshBvh::MeshBvh(const PartialIsoSurface& surface, const EmbreeSceneOptions& options,
                 std::shared_ptr<const EmbreeDevice> device, const RayReach& reach) {
  const std::size_t nv = surface.vertex_count;
  CHECK(nv < std::numeric_limits<std::uint32_t>::max() &&
            surface.triangle_count < std::numeric_limits<std::uint32_t>::max(),
        "surface too large for 32-bit indices: ", nv, " vertices, ", surface.triangle_count, " triangles");
  if (nv > 0 && !(finite3(surface.lo) && finite3(surface.hi))) {
    throw InvalidInput("iso-surface: the bounds of its vertices are not finite; expected world coordinates in mm");
  }
  surface_vertex_count_ = nv;
  surface_triangle_count_ = surface.triangle_count;
  // The filter and compaction of the whole-surface constructor with a reach, over the
  // written ranges (which hold every triangle the reach does not exclude), so Embree
  // gets the same triangles in the same order.
  constexpr std::uint32_t kUnused = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> compact(nv, kUnused);
  for (const std::array<std::size_t, 2>& range : surface.written) {
    CHECK(range[0] <= range[1] && range[1] <= surface.triangle_count, "written triangles [", range[0], ", ",
          range[1], ") of ", surface.triangle_count);
    for (std::size_t f = range[0]; f < range[1]; ++f) {
      const std::array<std::uint32_t, 3>& t = surface.triangles[f];
      if (t[0] >= nv || t[1] >= nv || t[2] >= nv) {
        throw InvalidInput(concat("iso-surface: triangle ", f, " names vertex ", std::max({t[0], t[1], t[2]}), " of ",
                                  nv));
      }
      const glm::dvec3& a = surface.positions[t[0]];
      const glm::dvec3& b = surface.positions[t[1]];
      const glm::dvec3& c = surface.positions[t[2]];
      if (reach.excludes_box(glm::min(a, glm::min(b, c)), glm::max(a, glm::max(b, c)))) continue;
      std::array<std::uint32_t, 3> k{};
      for (std::size_t corner = 0; corner < 3; ++corner) {
        std::uint32_t& id = compact[t[corner]];
        if (id == kUnused) {
          const glm::dvec3& p = surface.positions[t[corner]];
          if (!finite3(p)) {
            throw InvalidInput(concat("iso-surface: vertex ", t[corner], " is not finite (", p.x, ", ", p.y, ", ", p.z,
                                      "); expected world coordinates in mm"));
          }
          id = static_cast<std::uint32_t>(vertices_.size());
          vertices_.push_back(VertexRecord{p, surface.normals[t[corner]]});
          vertex_of_.push_back(t[corner]);
        }
        k[corner] = id;
      }
      triangles_.push_back(k);
      primitive_of_.push_back(static_cast<std::uint32_t>(f));
    }
  }
  build(options, std::move(device), surface.lo, surface.hi);
}

void MeshBvh::build(const EmbreeSceneOptions& options, std::shared_ptr<const EmbreeDevice> device,
                    const glm::dvec3& lo, const glm::dvec3& hi) {
  // Local frame: anchor at the bounding-box centre. The largest local coordinate is
  // that of a vertex on the box, and rounding to float is monotonic, so the box gives
  // the same value as every vertex would.
  double max_abs_local = 0.0;
  if (surface_vertex_count_ > 0) {
    anchor_ = 0.5 * (lo + hi);
    extent_ = glm::length(hi - lo);
    const glm::vec3 low(lo - anchor_), high(hi - anchor_);
    for (int a = 0; a < 3; ++a) {
      max_abs_local = std::max({max_abs_local, std::abs(static_cast<double>(low[a])),
                                std::abs(static_cast<double>(high[a]))});
    }
  }
  secondary_ray_offset_ = secondary_ray_offset_for(extent_, max_abs_local);
  if (!device) device = std::make_shared<const EmbreeDevice>();
  scene_ = std::make_unique<EmbreeScene>(std::move(device), options);
  std::vector<glm::vec3> local(vertices_.size());
  for (std::size_t i = 0; i < vertices_.size(); ++i) local[i] = glm::vec3(vertices_[i].position - anchor_);
  scene_->add_triangle_mesh(local, triangles_);
  scene_->commit();
}

MeshTracer::MeshTracer(const SurfaceMesh& mesh, const MeshTracerOptions& options)
    : bvh_(std::make_shared<const MeshBvh>(mesh, options.scene, options.device)) {
  bind_attributes(mesh, options.attributes);
}

MeshTracer::MeshTracer(std::shared_ptr<const MeshBvh> bvh, const SurfaceMesh* attribute_mesh,
                       const std::vector<AttributeBinding>& attributes)
    : bvh_(std::move(bvh)) {
  if (!bvh_) throw InvalidInput("mesh tracer: the BVH is null");
  if (attributes.empty()) return;
  if (!attribute_mesh) throw InvalidInput("mesh tracer: attributes are bound but no mesh holds them");
  if (attribute_mesh->n_vertices() != bvh_->vertex_count()) {
    throw InvalidInput(concat("mesh tracer: the attribute mesh has ", attribute_mesh->n_vertices(),
                              " vertices but the BVH ", bvh_->vertex_count(), "; expected the BVH's surface"));
  }
  bind_attributes(*attribute_mesh, attributes);
}

MeshTracer::MeshTracer(std::shared_ptr<const MeshBvh> bvh, const SurfaceMesh& traced_attribute_mesh,
                       const std::vector<AttributeBinding>& attributes, TracedVertices)
    : bvh_(std::move(bvh)), attributes_per_record_(true) {
  if (!bvh_) throw InvalidInput("mesh tracer: the BVH is null");
  if (bvh_->traced_vertices().empty() && bvh_->traced_triangle_count() > 0) {
    throw InvalidInput("mesh tracer: attributes of the traced vertices only, but the BVH holds the whole surface");
  }
  if (traced_attribute_mesh.n_vertices() != bvh_->traced_vertices().size()) {
    throw InvalidInput(concat("mesh tracer: the attribute mesh has ", traced_attribute_mesh.n_vertices(),
                              " vertices but the BVH traces ", bvh_->traced_vertices().size()));
  }
  bind_attributes(traced_attribute_mesh, attributes);
}

void MeshTracer::bind_attributes(const SurfaceMesh& mesh, const std::vector<AttributeBinding>& attributes) {
  const std::size_t nv = mesh.n_vertices();
  // Attributes to carry: copy the property values so the mesh may change afterwards.
  AttributeMask bound_mask;
  for (const AttributeBinding& binding : attributes) {
    const int index = static_cast<int>(binding.attribute);
    if (index < 0 || index >= kAttributeCount) {
      throw InvalidInput(concat("attribute binding for property \"", binding.property,
                                "\": attribute ", index, " is not an Attribute value"));
    }
    if (bound_mask.contains(binding.attribute)) {
      throw InvalidInput(concat("attribute ", attribute_label(binding.attribute),
                                " is bound twice; expected one vertex property per attribute"));
    }
    bound_mask.insert(binding.attribute);
    BoundAttribute bound;
    bound.attribute = binding.attribute;
    bound.nearest_vertex = binding.attribute == Attribute::kContrast;
    bound.values.resize(nv);
    const char* expected_type = bound.nearest_vertex ? "int" : "float";
    auto missing = [&]() {
      const OpenMesh::BaseProperty* any = mesh._get_vprop(binding.property);
      return InvalidInput(concat(
          "surface mesh: ", attribute_label(binding.attribute), " needs the vertex property \"",
          binding.property, "\" of type ", expected_type, ", but the mesh ",
          any ? concat("has it with type ", any->internal_type_name()) : std::string("has none")));
    };
    if (bound.nearest_vertex) {
      const auto handle = find_vertex_property<int>(mesh, binding.property.c_str());
      if (!handle) throw missing();
      for (std::size_t i = 0; i < nv; ++i) {
        bound.values[i] = static_cast<float>(mesh.property(*handle, mesh.vertex_handle(static_cast<int>(i))));
      }
    } else {
      const auto handle = find_vertex_property<float>(mesh, binding.property.c_str());
      if (!handle) throw missing();
      for (std::size_t i = 0; i < nv; ++i) {
        bound.values[i] = mesh.property(*handle, mesh.vertex_handle(static_cast<int>(i)));
      }
    }
    attributes_.push_back(std::move(bound));
  }
}

void MeshTracer::fill_hit(const Ray& ray, std::uint32_t embree_primitive, float u, float v,
                          const glm::vec3& ng, SurfaceHit& hit) const {
  const MeshBvh& bvh = *bvh_;
  CHECK(embree_primitive < bvh.triangles_.size(), "Embree returned primitive ", embree_primitive, " of ",
        bvh.triangles_.size());
  const std::uint32_t primitive =
      bvh.primitive_of_.empty() ? embree_primitive : bvh.primitive_of_[embree_primitive];
  const std::array<std::uint32_t, 3>& tri = bvh.triangles_[embree_primitive];  // records
  const MeshBvh::VertexRecord& r0 = bvh.vertices_[tri[0]];
  const MeshBvh::VertexRecord& r1 = bvh.vertices_[tri[1]];
  const MeshBvh::VertexRecord& r2 = bvh.vertices_[tri[2]];
  const glm::dvec3& p0 = r0.position;
  const glm::dvec3& p1 = r1.position;
  const glm::dvec3& p2 = r2.position;
  const double bu = u;
  const double bv = v;
  const double bw = 1.0 - bu - bv;

  hit.hit = true;
  hit.primitive = primitive;
  hit.barycentric = glm::vec2(u, v);
  hit.position = bw * p0 + bu * p1 + bv * p2;
  hit.t = glm::dot(hit.position - ray.origin, ray.direction);

  // Geometric normal in double from the double points; Embree's float Ng (same formula,
  // same orientation) only if the triangle is too thin for that.
  glm::dvec3 g = glm::cross(p1 - p0, p2 - p0);
  double g_len = glm::length(g);
  if (!(g_len > 0.0 && std::isfinite(g_len))) {
    g = glm::dvec3(ng);
    g_len = glm::length(g);
  }
  hit.geometric_normal = g_len > 0.0 ? g * (1.0 / g_len) : -ray.direction;

  const glm::dvec3 n = bw * glm::dvec3(r0.normal) + bu * glm::dvec3(r1.normal) +
                       bv * glm::dvec3(r2.normal);
  const double n_len = glm::length(n);
  hit.normal = (n_len > 1e-6 && std::isfinite(n_len)) ? n * (1.0 / n_len) : hit.geometric_normal;

  hit.attributes = AttributeSet{};
  if (attributes_.empty()) return;
  // Nearest corner by distance, for labels.
  const double d0 = glm::dot(hit.position - p0, hit.position - p0);
  const double d1 = glm::dot(hit.position - p1, hit.position - p1);
  const double d2 = glm::dot(hit.position - p2, hit.position - p2);
  // Attribute values are per surface vertex, or per record when only the traced
  // vertices have them.
  const auto surface_vertex = [&bvh, this](std::uint32_t record) {
    return attributes_per_record_ || bvh.vertex_of_.empty() ? record : bvh.vertex_of_[record];
  };
  const std::array<std::uint32_t, 3> corner{surface_vertex(tri[0]), surface_vertex(tri[1]), surface_vertex(tri[2])};
  const std::uint32_t nearest = d0 <= d1 && d0 <= d2 ? corner[0] : (d1 <= d2 ? corner[1] : corner[2]);
  for (const BoundAttribute& a : attributes_) {
    if (a.nearest_vertex) {
      hit.attributes.set(a.attribute, a.values[nearest]);
    } else {
      const double value = bw * a.values[corner[0]] + bu * a.values[corner[1]] + bv * a.values[corner[2]];
      hit.attributes.set(a.attribute, static_cast<float>(value));
    }
  }
}

void MeshTracer::intersect(std::span<const Ray> rays, std::span<SurfaceHit> hits) const {
  CHECK(hits.size() == rays.size(), "intersect: ", rays.size(), " rays but ", hits.size(), " hits");
  if (bvh_->triangles_.empty()) {
    for (std::size_t i = 0; i < rays.size(); ++i) {
      check_ray(rays[i]);
      hits[i] = SurfaceHit{};
    }
    return;
  }
  RTCIntersectContext context = make_intersect_context(/*coherent=*/true);
  for (std::size_t first = 0; first < rays.size(); first += kPacketSize) {
    const int n = static_cast<int>(std::min<std::size_t>(kPacketSize, rays.size() - first));
    // RTCRayHit16 is declared 64-byte aligned; the valid mask must be too (AVX-512).
    RTCRayHit16 packet;
    alignas(64) int valid[kPacketSize];
    for (int lane = 0; lane < kPacketSize; ++lane) {
      if (lane < n && check_ray(rays[first + static_cast<std::size_t>(lane)])) {
        const Ray& r = rays[first + static_cast<std::size_t>(lane)];
        set_packet_ray(packet, lane, local_from_world(r.origin), glm::vec3(r.direction),
                       static_cast<float>(r.tnear), to_float_distance(r.tfar),
                       static_cast<unsigned>(lane));
        valid[lane] = -1;
      } else {
        set_packet_lane_inactive(packet, lane, valid);
      }
    }
    rtcIntersect16(valid, bvh_->scene_->handle(), &context, &packet);
    for (int lane = 0; lane < n; ++lane) {
      const std::size_t i = first + static_cast<std::size_t>(lane);
      SurfaceHit& hit = hits[i];
      if (valid[lane] == 0 || packet.hit.geomID[lane] == RTC_INVALID_GEOMETRY_ID) {
        hit = SurfaceHit{};
        continue;
      }
      fill_hit(rays[i], packet.hit.primID[lane], packet.hit.u[lane], packet.hit.v[lane],
               glm::vec3(packet.hit.Ng_x[lane], packet.hit.Ng_y[lane], packet.hit.Ng_z[lane]),
               hit);
    }
  }
  bvh_->scene_->device().check("rtcIntersect16");
}

void MeshTracer::occluded(std::span<const Ray> rays, std::span<std::uint8_t> occluded) const {
  trace_occluded(rays, occluded, /*coherent=*/false);
}

void MeshTracer::occluded_coherent(std::span<const Ray> rays, std::span<std::uint8_t> occluded) const {
  trace_occluded(rays, occluded, /*coherent=*/true);
}

void MeshTracer::trace_occluded(std::span<const Ray> rays, std::span<std::uint8_t> occluded, bool coherent) const {
  CHECK(occluded.size() == rays.size(), "occluded: ", rays.size(), " rays but ", occluded.size(),
        " results");
  if (bvh_->triangles_.empty()) {
    for (std::size_t i = 0; i < rays.size(); ++i) {
      check_ray(rays[i]);
      occluded[i] = 0;
    }
    return;
  }
  RTCIntersectContext context = make_intersect_context(coherent);
  for (std::size_t first = 0; first < rays.size(); first += kPacketSize) {
    const int n = static_cast<int>(std::min<std::size_t>(kPacketSize, rays.size() - first));
    RTCRay16 packet;
    alignas(64) int valid[kPacketSize];
    for (int lane = 0; lane < kPacketSize; ++lane) {
      if (lane < n && check_ray(rays[first + static_cast<std::size_t>(lane)])) {
        const Ray& r = rays[first + static_cast<std::size_t>(lane)];
        set_packet_ray(packet, lane, local_from_world(r.origin), glm::vec3(r.direction),
                       static_cast<float>(r.tnear), to_float_distance(r.tfar),
                       static_cast<unsigned>(lane));
        valid[lane] = -1;
      } else {
        set_packet_lane_inactive(packet, lane, valid);
      }
    }
    rtcOccluded16(valid, bvh_->scene_->handle(), &context, &packet);
    for (int lane = 0; lane < n; ++lane) {
      // Embree marks an occluded ray by setting tfar to -inf.
      occluded[first + static_cast<std::size_t>(lane)] =
          valid[lane] != 0 && packet.tfar[lane] == -kInfinity ? 1 : 0;
    }
  }
  bvh_->scene_->device().check("rtcOccluded16");
}

}  // namespace colonray
