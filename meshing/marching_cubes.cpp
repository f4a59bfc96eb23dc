#include "meshing/marching_cubes.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <glm/gtc/matrix_inverse.hpp>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/first_touch.h"
#include "src/core/progress.h"

// Hand-written rather than taken from a library: VTK is not a dependency of colonray,
// and neither OpenMesh, CGAL nor TBB has a marching cubes whose ambiguous-face rule,
// sample classification and output order we control (see LIBS.md: the peers' tools
// produced rejected or zero-area faces at iso-values equal to sample values).

namespace colonray {
namespace {

// ---------------------------------------------------------------------------------
// Cube geometry. Corner c sits at (c & 1, (c >> 1) & 1, c >> 2) in the cell.
// Edge e: axis e / 4; its lower corner's offset is the voxel that owns it.
// ---------------------------------------------------------------------------------

constexpr int kEdgeCorners[12][2] = {
    {0, 1}, {2, 3}, {4, 5}, {6, 7},  // x edges
    {0, 2}, {1, 3}, {4, 6}, {5, 7},  // y edges
    {0, 4}, {1, 5}, {2, 6}, {3, 7},  // z edges
};

// Face f lies at coordinate (f & 1) of axis f / 2; its corners are listed
// counter-clockwise seen from outside the cube (checked when the table is built).
constexpr int kFaceCorners[6][4] = {
    {0, 4, 6, 2},  // x = 0
    {1, 3, 7, 5},  // x = 1
    {0, 1, 5, 4},  // y = 0
    {2, 6, 7, 3},  // y = 1
    {0, 2, 3, 1},  // z = 0
    {4, 5, 7, 6},  // z = 1
};

glm::ivec3 corner_position(int c) {
  return {c & 1, (c >> 1) & 1, (c >> 2) & 1};
}

int edge_between(int a, int b) {
  for (int e = 0; e < 12; ++e) {
    if ((kEdgeCorners[e][0] == a && kEdgeCorners[e][1] == b) ||
        (kEdgeCorners[e][0] == b && kEdgeCorners[e][1] == a)) {
      return e;
    }
  }
  CHECK(false, "corners ", a, " and ", b, " share no cube edge");
  return -1;
}

constexpr int kKeyCount = 256 << 6;  // 8 corner bits, one decision bit per face

// Triangles of every cell key as triples of cube edges, and per corner case the crossed
// edges and the ambiguous faces.
struct CaseTable {
  std::array<std::uint16_t, 256> crossed_edges{};    // bit e: cube edge e is crossed
  std::array<std::uint8_t, 256> ambiguous_faces{};   // bit f: face f has 4 crossings
  std::array<std::uint32_t, kKeyCount + 1> first{};  // key -> index into triangles
  std::vector<std::array<std::uint8_t, 3>> triangles;

  int triangle_count(int key) const { return static_cast<int>(first[key + 1] - first[key]); }
};

// Which of the two cells sharing an ambiguous face may lay a triangle diagonal in it,
// by the face's axis and whether its corner with the lowest index coordinates is above:
// true names the lower cell (the face is its face at coordinate 1). Both cells see the
// same axis and corner, so at most one of them lays diagonals there. Of the 2^12 rules
// of this form, 18 let every loop of every key be triangulated (found by exhaustive
// search; build_case_table CHECKs it); this is one of them.
constexpr bool kLowerCellMayLayDiagonals[3][2] = {{false, true}, {true, false}, {true, false}};

// Triangulates one loop of cube edges, given in traversal order, keeping its
// orientation. A diagonal between two vertices whose edges share a cube face would lie
// in that face; where the neighbour cell laid the same diagonal, that edge would have
// four triangles. So:
//  1. a fan from the earliest vertex whose fan has no diagonal in a face; else
//  2. the triangulation with the fewest diagonals in faces, found by dynamic
//     programming, where diagonals may lie only in the faces `diagonal_faces` (the
//     ambiguous faces this cell may lay diagonals in, kLowerCellMayLayDiagonals), so
//     shared faces stay watertight. No triangle may lie entirely in one face.
// Case 2 happens only for loops that cross one face twice: 140 of the 1026 loops of the
// 656 distinct keys (8, 9 or 12 vertices), of which 116 need a diagonal in a face.
void triangulate_loop(const std::vector<int>& loop, const std::array<int, 12>& edge_faces,
                      int diagonal_faces, std::vector<std::array<std::uint8_t, 3>>& out) {
  const int n = static_cast<int>(loop.size());
  CHECK(n >= 3, "a marching-cubes loop has ", n, " vertices");
  constexpr int kForbidden = 1 << 20;
  auto adjacent = [n](int a, int b) {
    const int d = std::abs(a - b);
    return d == 1 || d == n - 1;
  };
  // 0: a side or a diagonal through the cell; 1: a diagonal in a permitted face.
  auto cost = [&](int a, int b) {
    if (adjacent(a, b)) return 0;
    const int common = edge_faces[loop[a]] & edge_faces[loop[b]];
    if (common == 0) return 0;
    return (common & ~diagonal_faces) != 0 ? kForbidden : 1;
  };
  auto flat = [&](int a, int b, int c) {
    return (edge_faces[loop[a]] & edge_faces[loop[b]] & edge_faces[loop[c]]) != 0;
  };
  auto emit = [&](int a, int b, int c) {
    out.push_back({static_cast<std::uint8_t>(loop[a]), static_cast<std::uint8_t>(loop[b]),
                   static_cast<std::uint8_t>(loop[c])});
  };

  for (int s = 0; s < n; ++s) {
    bool ok = true;
    for (int d = 2; d <= n - 2 && ok; ++d) ok = cost(s, (s + d) % n) == 0;
    if (!ok) continue;
    for (int d = 1; d + 1 < n; ++d) emit(s, (s + d) % n, (s + d + 1) % n);
    return;
  }

  // best[a][b]: the least cost of triangulating the sub-polygon a, a+1, ..., b, whose
  // side (a, b) is given; apex[a][b] the vertex joined to that side (the first best).
  std::vector<std::vector<int>> best(n, std::vector<int>(n, kForbidden));
  std::vector<std::vector<int>> apex(n, std::vector<int>(n, -1));
  for (int a = 0; a + 1 < n; ++a) best[a][a + 1] = 0;
  for (int len = 2; len < n; ++len) {
    for (int a = 0; a + len < n; ++a) {
      const int b = a + len;
      for (int k = a + 1; k < b; ++k) {
        if (flat(a, k, b)) continue;
        const int c = best[a][k] + best[k][b] + cost(a, k) + cost(k, b);
        if (c < best[a][b]) {
          best[a][b] = c;
          apex[a][b] = k;
        }
      }
    }
  }
  CHECK(best[0][n - 1] < kForbidden, "no triangulation of a ", n,
        "-vertex loop keeps its diagonals out of the faces the neighbours may use");
  std::vector<std::array<int, 2>> stack{{0, n - 1}};
  while (!stack.empty()) {
    const auto [a, b] = stack.back();
    stack.pop_back();
    if (b - a < 2) continue;
    const int k = apex[a][b];
    emit(a, k, b);  // keeps the loop's orientation, as the fan's (v0, vi, vi+1)
    stack.push_back({k, b});
    stack.push_back({a, k});
  }
}

CaseTable build_case_table() {
  CaseTable table;

  // Face orientation: (q1 - q0) x (q2 - q1) must point out of the cube.
  std::array<int, 12> edge_faces{};                // bit f: the edge lies in face f
  std::array<std::array<int, 4>, 6> face_edges{};  // face edge k joins q_k and q_{k+1}
  for (int f = 0; f < 6; ++f) {
    const int axis = f / 2;
    glm::ivec3 outward(0);
    outward[axis] = (f & 1) ? 1 : -1;
    const glm::ivec3 p0 = corner_position(kFaceCorners[f][0]);
    const glm::ivec3 p1 = corner_position(kFaceCorners[f][1]);
    const glm::ivec3 p2 = corner_position(kFaceCorners[f][2]);
    const glm::ivec3 normal = glm::ivec3(glm::cross(glm::dvec3(p1 - p0), glm::dvec3(p2 - p1)));
    CHECK(normal == outward, "face ", f, " is not counter-clockwise seen from outside");
    for (int k = 0; k < 4; ++k) {
      const int c = kFaceCorners[f][k];
      CHECK(corner_position(c)[axis] == (f & 1), "corner ", c, " is not on face ", f);
      const int e = edge_between(c, kFaceCorners[f][(k + 1) % 4]);
      face_edges[f][k] = e;
      edge_faces[e] |= 1 << f;
    }
  }

  for (int corners = 0; corners < 256; ++corners) {
    for (int e = 0; e < 12; ++e) {
      const bool a = (corners >> kEdgeCorners[e][0]) & 1;
      const bool b = (corners >> kEdgeCorners[e][1]) & 1;
      if (a != b) table.crossed_edges[corners] |= static_cast<std::uint16_t>(1 << e);
    }
    for (int f = 0; f < 6; ++f) {
      int crossings = 0;
      for (int k = 0; k < 4; ++k)
        crossings += (table.crossed_edges[corners] >> face_edges[f][k]) & 1;
      if (crossings == 4) table.ambiguous_faces[corners] |= static_cast<std::uint8_t>(1 << f);
    }
  }

  std::vector<int> loop;
  for (int key = 0; key < kKeyCount; ++key) {
    table.first[key] = static_cast<std::uint32_t>(table.triangles.size());
    const int corners = key & 255;
    const int decisions = key >> 8;
    auto below = [corners](int c) { return ((corners >> c) & 1) == 0; };

    // 1. Oriented face segments: next[e] is the edge the segment starting at e ends at.
    std::array<int, 12> next;
    std::array<int, 12> incoming{};
    next.fill(-1);
    auto add_segment = [&](int from, int to) {
      CHECK(next[from] == -1, "edge ", from, " starts two segments (key ", key, ")");
      next[from] = to;
      ++incoming[to];
    };
    for (int f = 0; f < 6; ++f) {
      const int* q = kFaceCorners[f];
      const auto& fe = face_edges[f];
      if ((table.ambiguous_faces[corners] >> f) & 1) {
        const bool above_joined = (decisions >> f) & 1;
        for (int k = 0; k < 4; ++k) {
          const int prev = (k + 3) % 4;
          if (above_joined && below(q[k])) add_segment(fe[k], fe[prev]);    // cut off below q_k
          if (!above_joined && !below(q[k])) add_segment(fe[prev], fe[k]);  // cut off above q_k
        }
        continue;
      }
      int start = -1, end = -1;
      for (int k = 0; k < 4; ++k) {
        const bool b0 = below(q[k]);
        const bool b1 = below(q[(k + 1) % 4]);
        if (b0 && !b1) start = fe[k];
        if (!b0 && b1) end = fe[k];
      }
      if (start >= 0) add_segment(start, end);
    }
    for (int e = 0; e < 12; ++e) {
      const bool crossed = (table.crossed_edges[corners] >> e) & 1;
      CHECK((next[e] >= 0) == crossed && incoming[e] == (crossed ? 1 : 0), "edge ", e, " of key ",
            key, " is not on exactly one loop");
    }

    // 2. Chain the segments into loops, each starting at its lowest edge, and
    //    triangulate them.
    int diagonal_faces = 0;
    for (int f = 0; f < 6; ++f) {
      if (((table.ambiguous_faces[corners] >> f) & 1) == 0) continue;
      const int axis = f / 2;
      const bool lower_cell = (f & 1) == 1;  // this face is at coordinate 1 of the cell
      const bool origin_above = (corners >> ((f & 1) << axis)) & 1;
      if (kLowerCellMayLayDiagonals[axis][origin_above] == lower_cell) diagonal_faces |= 1 << f;
    }
    std::array<bool, 12> used{};
    for (int e = 0; e < 12; ++e) {
      if (next[e] < 0 || used[e]) continue;
      loop.clear();
      for (int v = e; !used[v]; v = next[v]) {
        used[v] = true;
        loop.push_back(v);
      }
      triangulate_loop(loop, edge_faces, diagonal_faces, table.triangles);
    }
  }
  table.first[kKeyCount] = static_cast<std::uint32_t>(table.triangles.size());
  return table;
}

// Derived once, when the library is loaded; immutable afterwards.
const CaseTable kCaseTable = build_case_table();

// ---------------------------------------------------------------------------------
// Classification bits: one bit per sample ("above"), rows of W 64-bit words, row
// r = j + ny * k. Bits past the end of a row are zero in every row.
// ---------------------------------------------------------------------------------

struct Grid {
  int nx = 0, ny = 0, nz = 0;
  std::size_t words = 0;     // W: words per row
  std::size_t rows = 0;      // ny * nz
  std::size_t stride_y = 0;  // samples
  std::size_t stride_z = 0;
  const float* data = nullptr;
  const std::uint64_t* bits = nullptr;
  std::vector<std::uint64_t> valid_x;  // per word: bits i < nx - 1 (cells, x edges)

  const std::uint64_t* row_bits(int j, int k) const {
    return bits + (static_cast<std::size_t>(j) + static_cast<std::size_t>(ny) * k) * words;
  }
  const float* row_data(int j, int k) const {
    return data + static_cast<std::size_t>(j) * stride_y + static_cast<std::size_t>(k) * stride_z;
  }
};

// Bit i + 1 of a row at position i.
inline std::uint64_t shifted(const std::uint64_t* a, std::size_t w, std::size_t words) {
  return (a[w] >> 1) | (w + 1 < words ? a[w + 1] << 63 : 0);
}

void classify_row(const float* p, int nx, float iso, std::uint64_t* out, std::size_t words) {
  for (std::size_t w = 0; w < words; ++w) {
    const int begin = static_cast<int>(w * 64);
    const int end = std::min(nx, begin + 64);
    std::uint64_t bits = 0;
    int i = begin;
#if defined(__SSE2__)
    // Four compares per instruction; this pass reads the whole volume.
    const __m128 iso4 = _mm_set1_ps(iso);
    for (; i + 4 <= end; i += 4) {
      const int m = _mm_movemask_ps(_mm_cmpge_ps(_mm_loadu_ps(p + i), iso4));  // NaN: below
      bits |= static_cast<std::uint64_t>(m) << (i - begin);
    }
#endif
    for (; i < end; ++i) {
      if (p[i] >= iso) bits |= std::uint64_t{1} << (i - begin);
    }
    out[w] = bits;
  }
}

// Edge masks of row (j, k): bit i is set if the +x, +y or +z edge of voxel (i, j, k) is
// crossed (and exists).
void row_edge_masks(const Grid& g, int j, int k, std::uint64_t* xm, std::uint64_t* ym,
                    std::uint64_t* zm) {
  const std::uint64_t* a = g.row_bits(j, k);
  const std::uint64_t* ay = j + 1 < g.ny ? g.row_bits(j + 1, k) : nullptr;
  const std::uint64_t* az = k + 1 < g.nz ? g.row_bits(j, k + 1) : nullptr;
  for (std::size_t w = 0; w < g.words; ++w) {
    xm[w] = (a[w] ^ shifted(a, w, g.words)) & g.valid_x[w];
    ym[w] = ay ? a[w] ^ ay[w] : 0;
    zm[w] = az ? a[w] ^ az[w] : 0;
  }
}

// Cells of cell row (j, k) whose 8 corners are not all alike.
void crossed_cells(const Grid& g, int j, int k, std::uint64_t* cm, std::uint64_t* scratch) {
  const std::uint64_t* a00 = g.row_bits(j, k);
  const std::uint64_t* a10 = g.row_bits(j + 1, k);
  const std::uint64_t* a01 = g.row_bits(j, k + 1);
  const std::uint64_t* a11 = g.row_bits(j + 1, k + 1);
  std::uint64_t* d = scratch;
  for (std::size_t w = 0; w < g.words; ++w)
    d[w] = (a00[w] ^ a10[w]) | (a00[w] ^ a01[w]) | (a00[w] ^ a11[w]);
  for (std::size_t w = 0; w < g.words; ++w) {
    cm[w] = (d[w] | shifted(d, w, g.words) | (a00[w] ^ shifted(a00, w, g.words))) & g.valid_x[w];
  }
}

// Bits i and i + 1 of a row.
inline int two_bits(const std::uint64_t* a, int i) {
  const std::size_t w = static_cast<std::size_t>(i) >> 6;
  const int b = i & 63;
  std::uint64_t v = a[w] >> b;
  if (b == 63) v |= a[w + 1] << 1;
  return static_cast<int>(v & 3);
}

struct CellRow {
  const std::uint64_t* a[4];    // rows (j, k), (j + 1, k), (j, k + 1), (j + 1, k + 1)
  const float* data = nullptr;  // sample (0, j, k)
  std::size_t corner_offset[8];
};

inline int cell_case(const CellRow& row, int i) {
  return two_bits(row.a[0], i) | two_bits(row.a[1], i) << 2 | two_bits(row.a[2], i) << 4 |
         two_bits(row.a[3], i) << 6;
}

// The table key of cell i: corner bits plus the asymptotic decider of each ambiguous
// face. Both cells on a face compute the same two products of the same doubles, so
// they always take the same decision.
inline int cell_key(const CellRow& row, int i, int corners, double iso) {
  const int ambiguous = kCaseTable.ambiguous_faces[corners];
  if (ambiguous == 0) return corners;
  const float* p = row.data + i;
  double g[8];
  for (int c = 0; c < 8; ++c) g[c] = static_cast<double>(p[row.corner_offset[c]]) - iso;
  int key = corners;
  for (int f = 0; f < 6; ++f) {
    if (((ambiguous >> f) & 1) == 0) continue;
    const int* q = kFaceCorners[f];
    const double p02 = g[q[0]] * g[q[2]];
    const double p13 = g[q[1]] * g[q[3]];
    const bool q0_above = (corners >> q[0]) & 1;
    const double above = q0_above ? p02 : p13;
    const double below = q0_above ? p13 : p02;
    if (below <= above) key |= 1 << (8 + f);  // the above corners are joined
  }
  return key;
}

// Vertex ids of the edges owned by one row: the row's first id plus the rank of the
// edge among the row's crossed edges (voxels in x order; x, y, z edges per voxel).
struct RowRank {
  std::uint64_t base = 0;
  const std::uint64_t* m[3] = {nullptr, nullptr, nullptr};
  const std::uint32_t* prefix = nullptr;  // crossed edges in the words before w

  std::uint64_t id(int i, int axis) const {
    const std::size_t w = static_cast<std::size_t>(i) >> 6;
    const int b = i & 63;
    const std::uint64_t lower = (std::uint64_t{1} << b) - 1;
    std::uint64_t n = prefix[w];
    n +=
        static_cast<std::uint64_t>(std::popcount(m[0][w] & lower) + std::popcount(m[1][w] & lower) +
                                   std::popcount(m[2][w] & lower));
    for (int a = 0; a < axis; ++a) n += (m[a][w] >> b) & 1;
    DCHECK((m[axis][w] >> b) & 1, "edge ", axis, " of voxel ", i, " is not crossed");
    return base + n;
  }
};

// The count and write passes are built twice, with and without the POPCNT instruction,
// and the loader picks one for the CPU (GCC/Clang function multiversioning); the
// x86-64 baseline would call a library routine for every std::popcount.
#if defined(__x86_64__) && defined(__GNUC__) && defined(__linux__)
#define COLONRAY_POPCNT_CLONES __attribute__((target_clones("popcnt", "default")))
#else
#define COLONRAY_POPCNT_CLONES
#endif


class Extractor {
 public:
  Extractor(const Volume& volume, float iso, Progress* progress) : iso_(iso), progress_(progress) {
    const VolumeGeometry& geo = volume.geometry();
    g_.nx = geo.dims.x;
    g_.ny = geo.dims.y;
    g_.nz = geo.dims.z;
    g_.words = (static_cast<std::size_t>(g_.nx) + 63) / 64;
    g_.rows = static_cast<std::size_t>(g_.ny) * static_cast<std::size_t>(g_.nz);
    g_.stride_y = static_cast<std::size_t>(g_.nx);
    g_.stride_z = g_.stride_y * static_cast<std::size_t>(g_.ny);
    g_.data = volume.samples().data();
    g_.valid_x.assign(g_.words, 0);
    for (int i = 0; i + 1 < g_.nx; ++i) g_.valid_x[i >> 6] |= std::uint64_t{1} << (i & 63);
    world_from_index_ = geo.linear_world_from_voxel();
    gradient_to_world_ = glm::inverseTranspose(world_from_index_);
    origin_ = geo.origin;
    flip_winding_ = glm::determinant(world_from_index_) < 0.0;
    for (int c = 0; c < 8; ++c) {
      corner_offset_[c] = static_cast<std::size_t>(c & 1) + ((c >> 1) & 1) * g_.stride_y +
                          ((c >> 2) & 1) * g_.stride_z;
    }
    // Rows per task: about 64 k samples, so the tasks are coarse but both threads stay busy.
    grain_ = std::max<std::size_t>(1, 65536 / static_cast<std::size_t>(g_.nx));
  }

  void run(IsoSurface& out) {
    classify();
    count();
    const auto [vertices, triangles] = prefix_sums();
    resize_for_first_touch(out.positions, vertices);
    resize_for_first_touch(out.normals, vertices);
    resize_for_first_touch(out.triangles, triangles);
    write(out.positions.data(), out.normals.data(), out.triangles.data());
  }

  void run_within(const WorldBoxExcluded& excluded, PartialIsoSurface& out) {
    partial_ = true;
    classify();
    mark_chunks(excluded);
    count();
    const auto [vertices, triangles] = prefix_sums();
    out.vertex_count = vertices;
    out.triangle_count = triangles;
    // Not value-initialised: the pages of cells no ray reaches are never touched.
    out.positions = std::make_unique_for_overwrite<glm::dvec3[]>(vertices);
    out.normals = std::make_unique_for_overwrite<glm::vec3[]>(vertices);
    out.triangles = std::make_unique_for_overwrite<std::array<std::uint32_t, 3>[]>(triangles);
    write(out.positions.get(), out.normals.get(), out.triangles.get());
    out.lo = lo_;
    out.hi = hi_;
    out.written.clear();
    for (std::size_t r = 0; r < g_.rows; ++r) {
      if (!row_cells_in_[r]) continue;
      for (std::size_t c = 0; c < chunks_; ++c) {
        if (!cell_in_[r * chunks_ + c]) continue;
        const std::size_t begin = triangle_count_[r] + chunk_first_[r * chunks_ + c];
        const std::size_t end =
            c + 1 < chunks_ ? triangle_count_[r] + chunk_first_[r * chunks_ + c + 1] : triangle_count_[r + 1];
        if (begin == end) continue;
        if (!out.written.empty() && out.written.back()[1] == begin) {
          out.written.back()[1] = end;
        } else {
          out.written.push_back({begin, end});
        }
      }
    }
  }

 private:
  int row_j(std::size_t r) const { return static_cast<int>(r % static_cast<std::size_t>(g_.ny)); }
  int row_k(std::size_t r) const { return static_cast<int>(r / static_cast<std::size_t>(g_.ny)); }
  bool is_cell_row(int j, int k) const { return j + 1 < g_.ny && k + 1 < g_.nz; }

  template <typename Body>
  void for_rows(Body body) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, g_.rows, grain_),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        body(range);
                        if (progress_) progress_->advance(range.size());
                      });
  }

  CellRow cell_row(int j, int k) const {
    CellRow row;
    row.a[0] = g_.row_bits(j, k);
    row.a[1] = g_.row_bits(j + 1, k);
    row.a[2] = g_.row_bits(j, k + 1);
    row.a[3] = g_.row_bits(j + 1, k + 1);
    row.data = g_.row_data(j, k);
    std::copy(std::begin(corner_offset_), std::end(corner_offset_), row.corner_offset);
    return row;
  }

  // Cells are tested in runs of kChunk along x: a row's run is one box test, fine enough
  // that a viewing pyramid keeps a small part of the volume.
  static constexpr int kChunk = 16;

  // Which runs of cells the region may reach, and which runs of voxels own the edges
  // of those cells (a voxel's edges belong to the cells at i - 1..i, j - 1..j, k - 1..k).
  void mark_chunks(const WorldBoxExcluded& excluded) {
    chunks_ = (static_cast<std::size_t>(g_.nx - 1) + kChunk - 1) / kChunk;
    vchunks_ = (static_cast<std::size_t>(g_.nx) + kChunk - 1) / kChunk;
    cell_in_.assign(g_.rows * chunks_, 0);
    voxel_in_.assign(g_.rows * vchunks_, 0);
    row_cells_in_.assign(g_.rows, 0);
    row_voxels_in_.assign(g_.rows, 0);
    // Boxes of index-space boxes: centre and half extent through |M|, padded so that
    // rounding never leaves a vertex (placed as make_vertex places it) outside its
    // cells' box; a larger box only keeps more.
    glm::dmat3 abs_m;
    for (int col = 0; col < 3; ++col) abs_m[col] = glm::abs(world_from_index_[col]);
    const auto world_box = [&](const glm::dvec3& a, const glm::dvec3& b, glm::dvec3& lo, glm::dvec3& hi) {
      const glm::dvec3 c = origin_ + world_from_index_ * (0.5 * (a + b));
      const glm::dvec3 h = abs_m * (0.5 * (b - a));
      const glm::dvec3 pad = 1e-9 * (glm::abs(c) + h) + glm::dvec3(1e-9);
      lo = c - h - pad;
      hi = c + h + pad;
    };
    // Tiles of kTile x kTile cell rows first: one test rules out the runs of all their
    // rows, and only the tiles the region meets are tested row by row.
    constexpr int kTile = 8;
    const int cell_ny = g_.ny - 1, cell_nz = g_.nz - 1;
    const int tiles_j = (cell_ny + kTile - 1) / kTile, tiles_k = (cell_nz + kTile - 1) / kTile;
    tbb::parallel_for(0, tiles_j * tiles_k, [&](int tile) {
      const int j0 = (tile % tiles_j) * kTile, k0 = (tile / tiles_j) * kTile;
      const int j1 = std::min(j0 + kTile, cell_ny), k1 = std::min(k0 + kTile, cell_nz);
      for (std::size_t c = 0; c < chunks_; ++c) {
        const double i0 = static_cast<double>(c * kChunk);
        const double i1 = std::min(static_cast<double>((c + 1) * kChunk), static_cast<double>(g_.nx - 1));
        glm::dvec3 lo, hi;
        world_box(glm::dvec3(i0, j0, k0), glm::dvec3(i1, j1, k1), lo, hi);
        if (excluded(lo, hi)) continue;
        for (int k = k0; k < k1; ++k) {
          for (int j = j0; j < j1; ++j) {
            world_box(glm::dvec3(i0, j, k), glm::dvec3(i1, j + 1, k + 1), lo, hi);
            if (excluded(lo, hi)) continue;
            const std::size_t r = static_cast<std::size_t>(j) + static_cast<std::size_t>(g_.ny) * static_cast<std::size_t>(k);
            cell_in_[r * chunks_ + c] = 1;
            row_cells_in_[r] = 1;
          }
        }
      }
    });
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, g_.rows, grain_), [&](const tbb::blocked_range<std::size_t>& range) {
      for (std::size_t r = range.begin(); r != range.end(); ++r) {
        const int j = row_j(r), k = row_k(r);
        for (int dk = -1; dk <= 0; ++dk) {
          for (int dj = -1; dj <= 0; ++dj) {
            const int cj = j + dj, ck = k + dk;
            if (cj < 0 || ck < 0 || !is_cell_row(cj, ck)) continue;
            const std::size_t cr = static_cast<std::size_t>(cj) + static_cast<std::size_t>(g_.ny) * static_cast<std::size_t>(ck);
            if (!row_cells_in_[cr]) continue;
            for (std::size_t c = 0; c < vchunks_; ++c) {
              const bool here = c < chunks_ && cell_in_[cr * chunks_ + c];
              const bool before = c > 0 && cell_in_[cr * chunks_ + c - 1];
              if (here || before) {
                voxel_in_[r * vchunks_ + c] = 1;
                row_voxels_in_[r] = 1;
              }
            }
          }
        }
      }
    });
  }

  // Pass 1: classify every sample (the only pass that reads the whole volume).
  void classify() {
    resize_for_first_touch(bits_, g_.rows * g_.words);
    g_.bits = bits_.data();
    for_rows([&](const tbb::blocked_range<std::size_t>& range) {
      for (std::size_t r = range.begin(); r != range.end(); ++r) {
        classify_row(g_.row_data(row_j(r), row_k(r)), g_.nx, iso_, bits_.data() + r * g_.words,
                     g_.words);
      }
    });
  }

  // Pass 2: vertices owned by each row and triangles of each cell row.
  void count() {
    vertex_count_.assign(g_.rows + 1, 0);
    triangle_count_.assign(g_.rows + 1, 0);
    if (partial_) chunk_first_.assign(g_.rows * chunks_, 0);
    for_rows([&](const tbb::blocked_range<std::size_t>& range) { count_rows(range); });
  }

  COLONRAY_POPCNT_CLONES void count_rows(const tbb::blocked_range<std::size_t>& range) {
    {
      glm::dvec3 lo(std::numeric_limits<double>::infinity()), hi(-std::numeric_limits<double>::infinity());
      std::vector<std::uint64_t> scratch(5 * g_.words);  // per task, not per cell
      std::uint64_t* xm = scratch.data();
      std::uint64_t* ym = xm + g_.words;
      std::uint64_t* zm = ym + g_.words;
      std::uint64_t* cm = zm + g_.words;
      std::uint64_t* tmp = cm + g_.words;
      for (std::size_t r = range.begin(); r != range.end(); ++r) {
        const int j = row_j(r), k = row_k(r);
        row_edge_masks(g_, j, k, xm, ym, zm);
        std::uint64_t nv = 0;
        for (std::size_t w = 0; w < g_.words; ++w) {
          nv += static_cast<std::uint64_t>(std::popcount(xm[w]) + std::popcount(ym[w]) +
                                           std::popcount(zm[w]));
        }
        vertex_count_[r] = nv;
        if (partial_) bound_row_vertices(j, k, xm, ym, zm, lo, hi);
        if (!is_cell_row(j, k)) continue;
        crossed_cells(g_, j, k, cm, tmp);
        const CellRow row = cell_row(j, k);
        std::uint64_t nt = 0;
        std::uint32_t* chunk_first = partial_ ? chunk_first_.data() + r * chunks_ : nullptr;
        for (std::size_t w = 0; w < g_.words; ++w) {
          for (std::uint64_t m = cm[w]; m != 0; m &= m - 1) {
            const int i = static_cast<int>(w * 64) + std::countr_zero(m);
            const int corners = cell_case(row, i);
            const int n = kCaseTable.triangle_count(cell_key(row, i, corners, iso_));
            nt += static_cast<std::uint64_t>(n);
            // Counted into the next run's slot; the running sum below makes it the
            // triangles of the row before each run.
            if (chunk_first && static_cast<std::size_t>(i / kChunk) + 1 < chunks_) {
              chunk_first[i / kChunk + 1] += static_cast<std::uint32_t>(n);
            }
          }
        }
        if (chunk_first) {
          for (std::size_t c = 1; c < chunks_; ++c) chunk_first[c] += chunk_first[c - 1];
        }
        triangle_count_[r] = nt;
      }
      if (partial_) {
        const std::lock_guard<std::mutex> lock(bounds_mutex_);
        lo_ = glm::min(lo_, lo);
        hi_ = glm::max(hi_, hi);
      }
    }
  }

  // Bounds of the vertices row (j, k) owns, placed as make_vertex places them.
  void bound_row_vertices(int j, int k, const std::uint64_t* xm, const std::uint64_t* ym, const std::uint64_t* zm,
                          glm::dvec3& lo, glm::dvec3& hi) const {
    for (std::size_t w = 0; w < g_.words; ++w) {
      const std::uint64_t axis_mask[3] = {xm[w], ym[w], zm[w]};
      for (int axis = 0; axis < 3; ++axis) {
        for (std::uint64_t m = axis_mask[axis]; m != 0; m &= m - 1) {
          const int i = static_cast<int>(w * 64) + std::countr_zero(m);
          const glm::dvec3 p = vertex_position(i, j, k, axis);
          lo = glm::min(lo, p);
          hi = glm::max(hi, p);
        }
      }
    }
  }

  // Pass 3: exclusive prefix sums, turning counts into each row's first id.
  std::pair<std::size_t, std::size_t> prefix_sums() {
    std::uint64_t nv = 0, nt = 0;
    for (std::size_t r = 0; r <= g_.rows; ++r) {
      const std::uint64_t v = vertex_count_[r], t = triangle_count_[r];
      vertex_count_[r] = nv;
      triangle_count_[r] = nt;
      nv += v;
      nt += t;
    }
    if (nv > std::numeric_limits<std::uint32_t>::max()) {
      throw InvalidInput(concat("marching cubes: the surface at iso ", iso_, " HU needs ", nv,
                                " vertices; at most 2^32 - 1 fit the 32-bit triangle indices"));
    }
    return {static_cast<std::size_t>(nv), static_cast<std::size_t>(nt)};
  }

  // Index-space gradient at a sample: the same central / one-sided differences as
  // Volume::gradient_at_voxel (inlined here because that call maps every gradient to
  // world space separately; a linear map commutes with the interpolation along the
  // edge, so we map once per vertex).
  glm::dvec3 index_gradient(int i, int j, int k) const {
    const float* p = g_.data + static_cast<std::size_t>(i) +
                     static_cast<std::size_t>(j) * g_.stride_y +
                     static_cast<std::size_t>(k) * g_.stride_z;
    auto diff = [](int c, int n, const float* q, std::size_t stride) -> double {
      if (c == 0) return static_cast<double>(q[stride]) - static_cast<double>(q[0]);
      if (c == n - 1)
        return static_cast<double>(q[0]) -
               static_cast<double>(q[-static_cast<std::ptrdiff_t>(stride)]);
      return 0.5 * (static_cast<double>(q[stride]) -
                    static_cast<double>(q[-static_cast<std::ptrdiff_t>(stride)]));
    };
    return {diff(i, g_.nx, p, 1), diff(j, g_.ny, p, g_.stride_y), diff(k, g_.nz, p, g_.stride_z)};
  }

  // The edge's two samples and where along it the vertex lies.
  struct EdgeCrossing {
    double v0 = 0.0, v1 = 0.0, t = 0.5;
  };
  EdgeCrossing edge_crossing(int i, int j, int k, int axis) const {
    const std::size_t stride = axis == 0 ? 1 : axis == 1 ? g_.stride_y : g_.stride_z;
    const float* p = g_.data + static_cast<std::size_t>(i) +
                     static_cast<std::size_t>(j) * g_.stride_y +
                     static_cast<std::size_t>(k) * g_.stride_z;
    EdgeCrossing e;
    e.v0 = p[0];
    e.v1 = p[stride];
    double t = (static_cast<double>(iso_) - e.v0) / (e.v1 - e.v0);
    if (!std::isfinite(t)) t = 0.5;  // a NaN sample: it is "below", place the vertex mid-edge
    e.t = std::clamp(t, kMinEdgeFraction, 1.0 - kMinEdgeFraction);
    return e;
  }

  glm::dvec3 vertex_position(int i, int j, int k, int axis, double t) const {
    glm::dvec3 index(i, j, k);
    index[axis] += t;
    return origin_ + world_from_index_ * index;  // as VolumeGeometry::world_from_voxel
  }
  glm::dvec3 vertex_position(int i, int j, int k, int axis) const {
    return vertex_position(i, j, k, axis, edge_crossing(i, j, k, axis).t);
  }

  void make_vertex(int i, int j, int k, int axis, glm::dvec3& position, glm::vec3& normal) const {
    glm::ivec3 p0(i, j, k);
    glm::ivec3 p1 = p0;
    p1[axis] += 1;
    const EdgeCrossing e = edge_crossing(i, j, k, axis);
    const double v0 = e.v0, v1 = e.v1, t = e.t;
    position = vertex_position(i, j, k, axis, t);

    const glm::dvec3 g0 = index_gradient(p0.x, p0.y, p0.z);
    const glm::dvec3 g1 = index_gradient(p1.x, p1.y, p1.z);
    const glm::dvec3 g = gradient_to_world_ * (g0 + t * (g1 - g0));
    const double length = glm::length(g);
    const glm::dvec3 edge = world_from_index_[axis];  // world vector of the edge, mm
    const double edge_length = glm::length(edge);
    const double along_edge = std::abs(v1 - v0) / edge_length;  // HU/mm
    if (std::isfinite(length) && length > 1e-6 * along_edge) {
      normal = glm::vec3(-g / length);
    } else {
      // No usable gradient: point along the edge towards the lower sample.
      normal = glm::vec3((v1 < v0 ? edge : -edge) / edge_length);
    }
  }

  // Pass 4: every row writes its own vertices and its cells' triangles into the ranges
  // the prefix sums gave it: no locks, the same output for any partition.
  void write(glm::dvec3* positions, glm::vec3* normals, std::array<std::uint32_t, 3>* triangles) {
    for_rows([&](const tbb::blocked_range<std::size_t>& range) { write_rows(range, positions, normals, triangles); });
  }

  // With partial_, only the runs mark_chunks kept are written; the ids stay the whole
  // surface's (a skipped run's vertices are counted, its triangles skipped by the
  // per-run counts).
  COLONRAY_POPCNT_CLONES void write_rows(const tbb::blocked_range<std::size_t>& range, glm::dvec3* positions,
                                         glm::vec3* normals, std::array<std::uint32_t, 3>* triangles) const {
    {
      const std::size_t words = g_.words;
      // Per task: edge masks of the four rows around a cell row, their word prefixes,
      // the crossed-cell mask.
      std::vector<std::uint64_t> masks(14 * words);
      std::vector<std::uint32_t> prefixes(4 * words);
      std::uint64_t* cm = masks.data() + 12 * words;
      std::uint64_t* tmp = cm + words;
      std::array<RowRank, 4> ranks;
      for (std::size_t r = range.begin(); r != range.end(); ++r) {
        const int j = row_j(r), k = row_k(r);
        if (partial_ && !row_voxels_in_[r] && !row_cells_in_[r]) continue;
        std::uint64_t* xm = masks.data();
        std::uint64_t* ym = xm + words;
        std::uint64_t* zm = ym + words;
        row_edge_masks(g_, j, k, xm, ym, zm);

        // 4a. Vertices of the edges this row owns, voxel by voxel, x then y then z.
        std::size_t v = static_cast<std::size_t>(vertex_count_[r]);
        const std::uint8_t* voxel_in = partial_ ? voxel_in_.data() + r * vchunks_ : nullptr;
        for (std::size_t w = 0; w < words; ++w) {
          for (std::uint64_t m = xm[w] | ym[w] | zm[w]; m != 0; m &= m - 1) {
            const int b = std::countr_zero(m);
            const int i = static_cast<int>(w * 64) + b;
            const std::uint64_t axis_mask[3] = {xm[w], ym[w], zm[w]};
            const bool wanted = !voxel_in || voxel_in[i / kChunk];
            for (int axis = 0; axis < 3; ++axis) {
              if (((axis_mask[axis] >> b) & 1) == 0) continue;
              if (wanted) make_vertex(i, j, k, axis, positions[v], normals[v]);
              ++v;
            }
          }
        }
        CHECK(v == vertex_count_[r + 1], "row ", r, " wrote ", v, " vertices, expected ",
              vertex_count_[r + 1]);

        // 4b. Triangles of the cells in this row.
        if (!is_cell_row(j, k)) continue;
        if (partial_ && !row_cells_in_[r]) continue;
        std::size_t t = static_cast<std::size_t>(triangle_count_[r]);
        if (t == triangle_count_[r + 1]) continue;  // no crossed cell
        crossed_cells(g_, j, k, cm, tmp);
        const int owner_j[4] = {j, j + 1, j, j + 1};
        const int owner_k[4] = {k, k, k + 1, k + 1};
        for (int o = 0; o < 4; ++o) {
          std::uint64_t* oxm = masks.data() + 3 * words * static_cast<std::size_t>(o);
          if (o > 0) row_edge_masks(g_, owner_j[o], owner_k[o], oxm, oxm + words, oxm + 2 * words);
          std::uint32_t* prefix = prefixes.data() + words * static_cast<std::size_t>(o);
          std::uint32_t sum = 0;
          for (std::size_t w = 0; w < words; ++w) {
            prefix[w] = sum;
            sum +=
                static_cast<std::uint32_t>(std::popcount(oxm[w]) + std::popcount(oxm[words + w]) +
                                           std::popcount(oxm[2 * words + w]));
          }
          const std::size_t owner_row =
              static_cast<std::size_t>(owner_j[o]) + static_cast<std::size_t>(g_.ny) * owner_k[o];
          ranks[o].base = vertex_count_[owner_row];
          ranks[o].m[0] = oxm;
          ranks[o].m[1] = oxm + words;
          ranks[o].m[2] = oxm + 2 * words;
          ranks[o].prefix = prefix;
        }
        const CellRow row = cell_row(j, k);
        const std::uint8_t* cell_in = partial_ ? cell_in_.data() + r * chunks_ : nullptr;
        int chunk = -1;
        for (std::size_t w = 0; w < words; ++w) {
          for (std::uint64_t m = cm[w]; m != 0; m &= m - 1) {
            const int i = static_cast<int>(w * 64) + std::countr_zero(m);
            if (cell_in) {
              const std::size_t c = static_cast<std::size_t>(i / kChunk);
              if (!cell_in[c]) continue;
              if (static_cast<int>(c) != chunk) {
                chunk = static_cast<int>(c);
                t = static_cast<std::size_t>(triangle_count_[r] + chunk_first_[r * chunks_ + c]);
              }
            }
            const int corners = cell_case(row, i);
            const int key = cell_key(row, i, corners, iso_);
            std::uint32_t ids[12];
            for (std::uint32_t e_mask = kCaseTable.crossed_edges[corners]; e_mask != 0;
                 e_mask &= e_mask - 1) {
              const int e = std::countr_zero(e_mask);
              const int c = kEdgeCorners[e][0];
              const int owner = ((c >> 1) & 1) | (((c >> 2) & 1) << 1);
              ids[e] = static_cast<std::uint32_t>(ranks[owner].id(i + (c & 1), e >> 2));
            }
            for (std::uint32_t n = kCaseTable.first[key]; n != kCaseTable.first[key + 1]; ++n) {
              const auto& tri = kCaseTable.triangles[n];
              auto& dst = triangles[t++];
              dst = {ids[tri[0]], ids[tri[1]], ids[tri[2]]};
              if (flip_winding_) std::swap(dst[1], dst[2]);
            }
          }
        }
        CHECK(partial_ || t == triangle_count_[r + 1], "row ", r, " wrote ", t, " triangles, expected ",
              triangle_count_[r + 1]);
      }
    }
  }

  float iso_;
  Progress* progress_;
  Grid g_;
  glm::dmat3 world_from_index_{1.0};
  glm::dmat3 gradient_to_world_{1.0};
  glm::dvec3 origin_{0.0};
  bool flip_winding_ = false;
  std::size_t corner_offset_[8] = {};
  std::size_t grain_ = 1;
  std::vector<std::uint64_t> bits_;
  std::vector<std::uint64_t> vertex_count_;    // after pass 3: first vertex id of each row
  std::vector<std::uint64_t> triangle_count_;  // after pass 3: first triangle id of each row
  // marching_cubes_within: runs of kChunk cells (and of voxels) per row to write.
  bool partial_ = false;
  std::size_t chunks_ = 0;   // runs of cells per row
  std::size_t vchunks_ = 0;  // runs of voxels per row
  std::vector<std::uint8_t> cell_in_, voxel_in_;            // rows x runs
  std::vector<std::uint8_t> row_cells_in_, row_voxels_in_;  // any run of the row
  std::vector<std::uint32_t> chunk_first_;  // rows x runs: the row's triangles before each run
  std::mutex bounds_mutex_;
  glm::dvec3 lo_{std::numeric_limits<double>::infinity()};
  glm::dvec3 hi_{-std::numeric_limits<double>::infinity()};
};

void validate(const Volume& volume, const MarchingCubesOptions& options) {
  if (!std::isfinite(options.iso)) {
    throw InvalidInput(
        concat("marching cubes: iso-value is ", options.iso, "; expected a finite number of HU"));
  }
  const glm::ivec3 d = volume.dims();
  for (int a = 0; a < 3; ++a) {
    if (d[a] < 2) {
      throw InvalidInput(concat("marching cubes: the volume has ", d[a], " sample(s) along ",
                                "xyz"[a], " (", d.x, " x ", d.y, " x ", d.z,
                                "); expected at least 2 on every axis"));
    }
  }
  CHECK(volume.size() == volume.geometry().voxel_count());
}

}  // namespace

std::size_t marching_cubes_work_units(const VolumeGeometry& geometry) {
  return 3 * static_cast<std::size_t>(std::max(geometry.dims.y, 0)) *
         static_cast<std::size_t>(std::max(geometry.dims.z, 0));
}

void marching_cubes(const Volume& volume, const MarchingCubesOptions& options, IsoSurface& out,
                    Progress* progress) {
  validate(volume, options);
  out.positions.clear();
  out.normals.clear();
  out.triangles.clear();
  Extractor(volume, options.iso, progress).run(out);
}

PartialIsoSurface marching_cubes_within(const Volume& volume, const MarchingCubesOptions& options,
                                        const WorldBoxExcluded& excluded, Progress* progress) {
  validate(volume, options);
  PartialIsoSurface out;
  Extractor(volume, options.iso, progress).run_within(excluded, out);
  return out;
}

IsoSurface marching_cubes(const Volume& volume, const MarchingCubesOptions& options,
                          Progress* progress) {
  IsoSurface out;
  marching_cubes(volume, options, out, progress);
  return out;
}

}  // namespace colonray
