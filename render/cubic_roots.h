// Root finding along a ray segment through one cell: the per-cell kernel of the
// implicit iso-surface caster (DESIGN.md, "The two ray paths"; thesis §2.3.3).
//
// Inside a cell the trilinear interpolant restricted to a ray is a cubic in the ray
// parameter (Marmitt et al. 2004, "Fast and accurate ray-voxel intersection techniques
// for iso-surface ray tracing"). These functions find where that cubic, g = f − iso,
// first changes side on a segment [0, length]:
//   "inside" (tissue) is g >= 0, the marching-cubes classification; "outside" (lumen)
//   is g < 0 (and NaN). A segment that starts outside crosses where g first reaches 0;
//   one that starts inside crosses where g first drops below 0.
// All quantities are in the caller's parameter units (the implicit tracer uses mm along
// the ray); nothing here knows about volumes.
#pragma once

#include <array>
#include <string_view>

#include <glm/glm.hpp>

namespace colonray {

// g(s) = c3·s³ + c2·s² + c1·s + c0.
struct Cubic {
  double c3 = 0.0, c2 = 0.0, c1 = 0.0, c0 = 0.0;

  double operator()(double s) const { return ((c3 * s + c2) * s + c1) * s + c0; }
  double derivative(double s) const { return (3.0 * c3 * s + 2.0 * c2) * s + c1; }
};

// The trilinear interpolant of a cell along a line, as a cubic in s:
//   g(s) = trilinear(corners, origin + s·direction),
// where corners[x + 2y + 4z] are the corner values (typically sample − iso, so that the
// root of g is the iso-surface), origin is in the cell's local coordinates ([0, 1]³
// inside the cell) and direction is in cell units per unit of s. Exact expansion of
// the product form Σ u_i(s) v_j(s) w_k(s) c_ijk (as in Marmitt et al. 2004); values
// outside [0, 1]³ are the same polynomial extended.
Cubic trilinear_cubic(const std::array<double, 8>& corners, const glm::dvec3& origin,
                      const glm::dvec3& direction);

// Real roots of a·s² + b·s + c = 0 in ascending order, computed without cancellation
// (q = −(b + sign(b)·√(b² − 4ac))/2, roots q/a and c/q). Degenerate cases: a = 0 gives
// the linear root −c/b; a = b = 0 gives no root (also for c = 0: every s is a root, none
// is isolated). A double root is returned twice. Returns the count, 0 to 2.
int solve_quadratic(double a, double b, double c, std::array<double, 2>& roots);

// How the first crossing inside a cell segment is found (DESIGN.md lists the modes).
enum class RootMode {
  // Marmitt et al. 2004: split [0, length] at the real extrema of the cubic (roots of
  // g', solve_quadratic), so that every piece is monotone; the first piece whose end
  // has changed side holds the first crossing, which is refined by Newton's method
  // safeguarded by bisection to the tolerance. No crossing is missed, even when the
  // segment enters and leaves the surface. A touching segment (a double root,
  // tangency) counts as a crossing only if g reaches the inside (g >= 0 from outside,
  // g < 0 from inside) at the extremum as evaluated in double precision.
  kExact,
  // Bescós' iso-surface volume rendering (thesis §2.3.3): `isvr_subdivisions` times,
  // halve the segment and keep the first half whose end has changed side (at the first
  // level the midpoint is also tried when the segment's end has not changed side, so a
  // double crossing that straddles the midpoint is found), then Regula Falsi (Illinois
  // variant, so it cannot stall on one end) for `regula_falsi_iterations` evaluations,
  // returning the final linear estimate in the bracket.
  kIsvr,
  // DVR-style estimates (thesis §2.3.3, "Direct Volume Rendering"): g at the segment's
  // ends only; on a change of side the crossing is the segment's midpoint (kMidpoint)
  // or the root of the line through the two end values (kLinear). Two crossings within
  // one segment are missed: that is what the comparison with kExact shows.
  kMidpoint,
  kLinear,
};

// "exact", "isvr", "midpoint", "linear".
std::string_view root_mode_name(RootMode mode);
// The inverse of root_mode_name; throws InvalidInput naming the value and the choices.
RootMode parse_root_mode(std::string_view name);

struct CrossingParams {
  RootMode mode = RootMode::kExact;
  int isvr_subdivisions = 4;        // >= 0
  int regula_falsi_iterations = 4;  // >= 0
  double tolerance = 1e-6;          // kExact: bracket / Newton step tolerance in s, > 0
};

// The first s in [0, length] (length >= 0) at which g leaves the side it has at s = 0
// (start_inside: g(0) >= 0 is assumed by the caller; the tracer tracks it across cells).
// If g(0) is already on the other side (the caller's side came from a neighbouring
// cell's polynomial and rounding differs) the crossing is at s = 0. Returns false when
// the mode finds no crossing; `s` is then unchanged. Never produces NaN for finite
// coefficients; non-finite coefficients give false.
bool first_crossing(const Cubic& g, double length, bool start_inside, const CrossingParams& params,
                    double& s);

// Whether first_crossing would return true, without locating the crossing (occlusion
// queries: no refinement).
bool has_crossing(const Cubic& g, double length, bool start_inside, const CrossingParams& params);

}  // namespace colonray
