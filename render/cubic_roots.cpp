#include "render/cubic_roots.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "src/core/errors.h"

namespace colonray {

namespace {

// Has g left the side the segment started on? Inside is g >= 0; NaN counts as outside.
inline bool changed(double g, bool start_inside) { return start_inside ? !(g >= 0.0) : g >= 0.0; }

inline bool finite(const Cubic& g) {
  return std::isfinite(g.c3) && std::isfinite(g.c2) && std::isfinite(g.c1) && std::isfinite(g.c0);
}

// The root of the line through (lo, glo) and (hi, ghi), clamped into [lo, hi]. The
// caller guarantees glo and ghi lie on different sides, so glo != ghi.
inline double linear_root(double lo, double glo, double hi, double ghi) {
  const double x = lo + (hi - lo) * (glo / (glo - ghi));
  return std::clamp(x, lo, hi);
}

// Newton's method safeguarded by bisection (rtsafe, Press et al., "Numerical Recipes"
// §9.4) on a monotone bracket: g(lo) on the start side, g(hi) on the other. A Newton
// step that leaves the bracket or does not at least halve the previous step (a double
// root, a flat start) is replaced by bisection, so the bracket keeps shrinking;
// near a simple root convergence is quadratic. Landing on a bracket end is allowed, so
// a root within rounding of lo (a crossing on a cell face) converges at once instead
// of being bisected down to the tolerance.
double refine_newton(const Cubic& g, double lo, double hi, bool start_inside, double tolerance) {
  const double glo = g(lo);
  const double ghi = g(hi);
  // From outside, g(hi) = 0 on a monotone piece that is negative at lo: hi is the root
  // (a tangent touch at an extremum lands here exactly).
  if (ghi == 0.0) return hi;
  double x = linear_root(lo, glo, hi, ghi);
  double step_before_last = hi - lo;
  double last_step = step_before_last;
  // 200 steps: enough for bisection alone to go from any double interval to one ulp.
  for (int iteration = 0; iteration < 200; ++iteration) {
    const double gx = g(x);
    if (gx == 0.0) return x;
    if (changed(gx, start_inside)) {
      hi = x;
    } else {
      lo = x;
    }
    if (hi - lo <= tolerance) break;
    const double dg = g.derivative(x);
    double next = x - gx / dg;
    step_before_last = last_step;
    if (!(next >= lo && next <= hi) || std::abs(2.0 * gx) > std::abs(step_before_last * dg)) {
      next = 0.5 * (lo + hi);  // also taken for NaN or inf steps
    } else if (next == x) {
      return x;  // a Newton fixed point: converged to rounding
    }
    last_step = next - x;
    if (std::abs(last_step) <= tolerance) return next;
    x = next;
  }
  return 0.5 * (lo + hi);
}

template <bool kLocate>
bool exact_crossing(const Cubic& g, double length, bool start_inside, double tolerance, double& s) {
  if (changed(g.c0, start_inside)) {
    s = 0.0;
    return true;
  }
  // Piece ends: the extrema of g strictly inside (0, length), then the segment's end.
  std::array<double, 2> roots{};
  const int n = solve_quadratic(3.0 * g.c3, 2.0 * g.c2, g.c1, roots);
  std::array<double, 3> ends{};
  int count = 0;
  for (int i = 0; i < n; ++i) {
    const double r = roots[static_cast<std::size_t>(i)];
    if (r > 0.0 && r < length && (count == 0 || r > ends[static_cast<std::size_t>(count - 1)])) {
      ends[static_cast<std::size_t>(count++)] = r;
    }
  }
  ends[static_cast<std::size_t>(count++)] = length;
  double lo = 0.0;
  for (int i = 0; i < count; ++i) {
    const double end = ends[static_cast<std::size_t>(i)];
    if (changed(g(end), start_inside)) {
      // g is monotone on [lo, end] and changes side there: exactly one crossing.
      if constexpr (kLocate) s = refine_newton(g, lo, end, start_inside, tolerance);
      return true;
    }
    lo = end;
  }
  return false;
}

template <bool kLocate>
bool isvr_crossing(const Cubic& g, double length, bool start_inside, int subdivisions,
                   int regula_falsi_iterations, double& s) {
  double lo = 0.0, hi = length;
  double glo = g.c0;
  if (changed(glo, start_inside)) {
    s = 0.0;
    return true;
  }
  double ghi = g(hi);
  int level = 0;
  if (!changed(ghi, start_inside)) {
    // The end has not changed side: only the first midpoint can reveal a crossing pair.
    if (subdivisions == 0) return false;
    const double mid = 0.5 * length;
    const double gm = g(mid);
    if (!changed(gm, start_inside)) return false;
    hi = mid;
    ghi = gm;
    level = 1;
  }
  if constexpr (!kLocate) return true;
  // 1. Bisection: keep the first half whose end has changed side.
  for (; level < subdivisions; ++level) {
    const double mid = 0.5 * (lo + hi);
    const double gm = g(mid);
    if (changed(gm, start_inside)) {
      hi = mid;
      ghi = gm;
    } else {
      lo = mid;
      glo = gm;
    }
  }
  // 2. Regula Falsi, Illinois variant: when the same end is kept twice in a row, the
  // function value at the other end is halved, so the bracket shrinks from both sides.
  int kept = 0;  // +1: the last step moved hi, -1: it moved lo
  for (int iteration = 0; iteration < regula_falsi_iterations; ++iteration) {
    const double x = linear_root(lo, glo, hi, ghi);
    const double gx = g(x);
    if (gx == 0.0) {
      s = x;
      return true;
    }
    if (changed(gx, start_inside)) {
      hi = x;
      ghi = gx;
      if (kept == +1) glo *= 0.5;
      kept = +1;
    } else {
      lo = x;
      glo = gx;
      if (kept == -1) ghi *= 0.5;
      kept = -1;
    }
  }
  s = linear_root(lo, glo, hi, ghi);
  return true;
}

template <bool kLocate>
bool end_point_crossing(const Cubic& g, double length, bool start_inside, RootMode mode, double& s) {
  const double g0 = g.c0;
  if (changed(g0, start_inside)) {
    s = 0.0;
    return true;
  }
  const double g1 = g(length);
  if (!changed(g1, start_inside)) return false;
  if constexpr (kLocate) s = mode == RootMode::kMidpoint ? 0.5 * length : linear_root(0.0, g0, length, g1);
  return true;
}

template <bool kLocate>
bool crossing(const Cubic& g, double length, bool start_inside, const CrossingParams& params,
              double& s) {
  if (!finite(g) || !(length >= 0.0)) return false;
  switch (params.mode) {
    case RootMode::kExact:
      return exact_crossing<kLocate>(g, length, start_inside, params.tolerance, s);
    case RootMode::kIsvr:
      return isvr_crossing<kLocate>(g, length, start_inside, params.isvr_subdivisions,
                                    params.regula_falsi_iterations, s);
    case RootMode::kMidpoint:
    case RootMode::kLinear:
      return end_point_crossing<kLocate>(g, length, start_inside, params.mode, s);
  }
  return false;
}

}  // namespace

Cubic trilinear_cubic(const std::array<double, 8>& c, const glm::dvec3& o, const glm::dvec3& d) {
  // Interpolate along x, then y, then z, keeping each stage as a polynomial in s. The
  // lerp form a + x·(b − a) is the same polynomial as Marmitt's product form
  // Σ u_i v_j w_k c_ijk but subtracts neighbouring corners first, which keeps the small
  // coefficients accurate when the corner values are large (1e30 HU stays finite).
  // Stage 1 (x): four lines L_m(s) = a_m + b_m s, m = y + 2z.
  double a[4], b[4];
  for (int m = 0; m < 4; ++m) {
    const double c0 = c[static_cast<std::size_t>(2 * m)];
    const double dc = c[static_cast<std::size_t>(2 * m + 1)] - c0;
    a[m] = c0 + o.x * dc;
    b[m] = d.x * dc;
  }
  // Stage 2 (y): two quadratics Q_z(s) = L_0z + (o.y + d.y s)(L_1z − L_0z).
  double q0[2], q1[2], q2[2];
  for (int z = 0; z < 2; ++z) {
    const double da = a[2 * z + 1] - a[2 * z];
    const double db = b[2 * z + 1] - b[2 * z];
    q0[z] = a[2 * z] + o.y * da;
    q1[z] = b[2 * z] + o.y * db + d.y * da;
    q2[z] = d.y * db;
  }
  // Stage 3 (z): the cubic Q_0 + (o.z + d.z s)(Q_1 − Q_0).
  const double e0 = q0[1] - q0[0];
  const double e1 = q1[1] - q1[0];
  const double e2 = q2[1] - q2[0];
  Cubic g;
  g.c0 = q0[0] + o.z * e0;
  g.c1 = q1[0] + o.z * e1 + d.z * e0;
  g.c2 = q2[0] + o.z * e2 + d.z * e1;
  g.c3 = d.z * e2;
  return g;
}

int solve_quadratic(double a, double b, double c, std::array<double, 2>& roots) {
  if (a == 0.0) {
    if (b == 0.0) return 0;
    roots[0] = -c / b;
    return 1;
  }
  const double disc = b * b - 4.0 * a * c;
  if (disc < 0.0) return 0;
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  if (q == 0.0) {
    // b = 0 and a·c = 0 with a != 0: c = 0, a double root at 0.
    roots[0] = roots[1] = 0.0;
    return 2;
  }
  double r0 = q / a;
  double r1 = c / q;
  if (r0 > r1) std::swap(r0, r1);
  roots[0] = r0;
  roots[1] = r1;
  return 2;
}

std::string_view root_mode_name(RootMode mode) {
  switch (mode) {
    case RootMode::kExact: return "exact";
    case RootMode::kIsvr: return "isvr";
    case RootMode::kMidpoint: return "midpoint";
    case RootMode::kLinear: return "linear";
  }
  return "unknown";
}

RootMode parse_root_mode(std::string_view name) {
  for (RootMode mode : {RootMode::kExact, RootMode::kIsvr, RootMode::kMidpoint, RootMode::kLinear}) {
    if (name == root_mode_name(mode)) return mode;
  }
  throw InvalidInput(concat("root-finding mode \"", std::string(name),
                            "\"; expected one of exact, isvr, midpoint, linear"));
}

bool first_crossing(const Cubic& g, double length, bool start_inside, const CrossingParams& params,
                    double& s) {
  double found = 0.0;
  if (!crossing<true>(g, length, start_inside, params, found)) return false;
  s = found;
  return true;
}

bool has_crossing(const Cubic& g, double length, bool start_inside, const CrossingParams& params) {
  double unused = 0.0;
  return crossing<false>(g, length, start_inside, params, unused);
}

}  // namespace colonray
