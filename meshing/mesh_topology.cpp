#include "meshing/mesh_topology.h"

#include <algorithm>
#include <array>
#include <limits>
#include <numeric>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "meshing/marching_cubes.h"
#include "src/core/check.h"
#include "src/core/errors.h"

// Hand-written rather than CGAL's Polygon_mesh_processing (area, volume,
// is_outward_oriented, connected_components, ...): including CGAL here would pull its
// 1 GB / 20 s compile (LIBS.md) and -frounding-math into every consumer of meshing, and
// CGAL's functions need a valid halfedge mesh, whereas these counts must also describe
// soups that are not manifold (the very faults they are meant to find). OpenMesh's
// halfedge structure cannot hold such soups either.

namespace colonray {
namespace {

using Triangle = std::array<std::uint32_t, 3>;

// Compressed rows: for every vertex v, the entries of bucket v (an exclusive prefix
// sum over the bucket sizes gives each bucket's first slot).
class Buckets {
 public:
  explicit Buckets(std::size_t n) : first_(n + 1, 0) {}
  void count(std::uint32_t v) { ++first_[v + 1]; }
  void finish_counting() {
    std::partial_sum(first_.begin(), first_.end(), first_.begin());
    fill_ = std::vector<std::size_t>(first_.begin(), first_.end() - 1);
    entries_.resize(first_.back());
  }
  void add(std::uint32_t v, std::uint64_t entry) { entries_[fill_[v]++] = entry; }
  std::size_t size() const { return first_.size() - 1; }
  std::span<std::uint64_t> bucket(std::size_t v) {
    return std::span<std::uint64_t>(entries_.data() + first_[v], first_[v + 1] - first_[v]);
  }

 private:
  std::vector<std::size_t> first_;
  std::vector<std::size_t> fill_;
  std::vector<std::uint64_t> entries_;
};

class UnionFind {
 public:
  explicit UnionFind(std::size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0u); }
  std::uint32_t find(std::uint32_t v) {
    while (parent_[v] != v) {
      parent_[v] = parent_[parent_[v]];  // path halving
      v = parent_[v];
    }
    return v;
  }
  void unite(std::uint32_t a, std::uint32_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<std::uint32_t> parent_;
};

// `exists[v]` false marks a deleted vertex (empty: all exist).
MeshTopology analyze(std::span<const glm::dvec3> positions, const std::vector<char>& exists,
                     std::span<const Triangle> triangles) {
  MeshTopology out;
  const std::size_t nv = positions.size();
  out.vertices =
      exists.empty() ? nv : static_cast<std::size_t>(std::count(exists.begin(), exists.end(), 1));
  out.faces = triangles.size();
  for (std::size_t f = 0; f < triangles.size(); ++f) {
    for (std::uint32_t v : triangles[f]) {
      if (v >= nv || (!exists.empty() && !exists[v])) {
        throw InvalidInput(concat("mesh: triangle ", f, " uses vertex ", v, ", but the mesh has ",
                                  nv, " vertices"));
      }
    }
  }

  // Edges: every directed edge (a, b), a != b, goes to bucket min(a, b) as
  // (max(a, b) << 1) | (a < b); sorting a bucket groups the faces of each edge.
  Buckets edges(nv);
  for (const Triangle& t : triangles) {
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t a = t[c], b = t[(c + 1) % 3];
      if (a != b) edges.count(std::min(a, b));
    }
  }
  edges.finish_counting();
  for (const Triangle& t : triangles) {
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t a = t[c], b = t[(c + 1) % 3];
      if (a == b) continue;
      edges.add(std::min(a, b),
                (static_cast<std::uint64_t>(std::max(a, b)) << 1) | (a < b ? 1u : 0u));
    }
  }
  for (std::size_t v = 0; v < edges.size(); ++v) {
    auto bucket = edges.bucket(v);
    std::sort(bucket.begin(), bucket.end());
    for (std::size_t s = 0; s < bucket.size();) {
      std::size_t e = s, forward = 0, backward = 0;
      for (; e < bucket.size() && (bucket[e] >> 1) == (bucket[s] >> 1); ++e) {
        ((bucket[e] & 1) ? forward : backward) += 1;
      }
      const std::size_t uses = e - s;
      ++out.edges;
      if (uses == 1) ++out.boundary_edges;
      if (uses > 2) ++out.non_manifold_edges;
      if (forward >= 2 || backward >= 2) ++out.inconsistent_edges;
      s = e;
    }
  }

  // Duplicates: the sorted vertex triple of every face, in the bucket of its smallest
  // vertex as (middle << 32) | largest.
  Buckets sets(nv);
  std::vector<Triangle> sorted(triangles.begin(), triangles.end());
  for (Triangle& t : sorted) {
    std::sort(t.begin(), t.end());
    sets.count(t[0]);
  }
  sets.finish_counting();
  for (const Triangle& t : sorted) sets.add(t[0], (static_cast<std::uint64_t>(t[1]) << 32) | t[2]);
  for (std::size_t v = 0; v < sets.size(); ++v) {
    auto bucket = sets.bucket(v);
    std::sort(bucket.begin(), bucket.end());
    for (std::size_t s = 1; s < bucket.size(); ++s) {
      if (bucket[s] == bucket[s - 1]) ++out.duplicate_faces;
    }
  }

  // Components, isolated vertices, area and volume.
  UnionFind components(nv);
  std::vector<char> used(nv, 0);
  glm::dvec3 lo(std::numeric_limits<double>::infinity()),
      hi(-std::numeric_limits<double>::infinity());
  for (const Triangle& t : triangles) {
    components.unite(t[0], t[1]);
    components.unite(t[1], t[2]);
    for (std::uint32_t v : t) {
      used[v] = 1;
      lo = glm::min(lo, positions[v]);
      hi = glm::max(hi, positions[v]);
    }
  }
  for (std::size_t v = 0; v < nv; ++v) {
    if (!exists.empty() && !exists[v]) continue;
    if (!used[v]) {
      ++out.isolated_vertices;
    } else if (components.find(static_cast<std::uint32_t>(v)) == v) {
      ++out.components;
    }
  }
  const glm::dvec3 centre = triangles.empty() ? glm::dvec3(0.0) : 0.5 * (lo + hi);
  double area = 0.0, volume = 0.0;
  for (const Triangle& t : triangles) {
    const glm::dvec3 p0 = positions[t[0]] - centre;
    const glm::dvec3 p1 = positions[t[1]] - centre;
    const glm::dvec3 p2 = positions[t[2]] - centre;
    const double face_area = 0.5 * glm::length(glm::cross(p1 - p0, p2 - p0));
    area += face_area;
    volume += glm::dot(p0, glm::cross(p1, p2)) / 6.0;
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || !(face_area >= kDegenerateFaceArea)) {
      ++out.degenerate_faces;
    }
  }
  out.area_mm2 = area;
  out.enclosed_volume_mm3 = volume;
  out.euler_characteristic = static_cast<std::int64_t>(out.vertices) -
                             static_cast<std::int64_t>(out.edges) +
                             static_cast<std::int64_t>(out.faces);
  return out;
}

}  // namespace

MeshTopology analyze_topology(const IsoSurface& surface) {
  return analyze(surface.positions, {}, surface.triangles);
}

MeshTopology analyze_topology(const SurfaceMesh& mesh) {
  std::vector<glm::dvec3> positions(mesh.n_vertices());
  std::vector<char> exists(mesh.n_vertices(), 0);
  for (const auto vh : mesh.vertices()) {
    const SurfaceMesh::Point& p = mesh.point(vh);
    positions[static_cast<std::size_t>(vh.idx())] = glm::dvec3(p[0], p[1], p[2]);
    exists[static_cast<std::size_t>(vh.idx())] = 1;
  }
  std::vector<Triangle> triangles;
  triangles.reserve(mesh.n_faces());
  for (const auto fh : mesh.faces()) {
    Triangle t{};
    int c = 0;
    for (const auto vh : mesh.fv_range(fh)) {
      CHECK(c < 3, "face ", fh.idx(), " of a triangle mesh has more than 3 vertices");
      t[c++] = static_cast<std::uint32_t>(vh.idx());
    }
    CHECK(c == 3, "face ", fh.idx(), " has ", c, " vertices");
    triangles.push_back(t);
  }
  return analyze(positions, exists, triangles);
}

}  // namespace colonray
