// Root finding inside one cell (render/cubic_roots.h): cubics with known roots for
// every mode, the stable quadratic, and the trilinear-to-cubic expansion.
#include "render/cubic_roots.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "src/core/random.h"

namespace colonray {
namespace {

constexpr RootMode kAllModes[] = {RootMode::kExact, RootMode::kIsvr, RootMode::kMidpoint,
                                  RootMode::kLinear};

// k·(s − r0)(s − r1)(s − r2) expanded.
Cubic from_roots(double k, double r0, double r1, double r2) {
  Cubic g;
  g.c3 = k;
  g.c2 = -k * (r0 + r1 + r2);
  g.c1 = k * (r0 * r1 + r0 * r2 + r1 * r2);
  g.c0 = -k * r0 * r1 * r2;
  return g;
}

// k·(s − r0)(s − r1), a cubic with c3 = 0.
Cubic quadratic_from_roots(double k, double r0, double r1) {
  Cubic g;
  g.c2 = k;
  g.c1 = -k * (r0 + r1);
  g.c0 = k * r0 * r1;
  return g;
}

std::string describe(const Cubic& g, double length, bool inside) {
  char buf[200];
  std::snprintf(buf, sizeof buf, "g = %.17g s^3 + %.17g s^2 + %.17g s + %.17g on [0, %.17g], start %s",
                g.c3, g.c2, g.c1, g.c0, length, inside ? "inside" : "outside");
  return buf;
}

CrossingParams params_for(RootMode mode, double tolerance = 1e-9) {
  CrossingParams p;
  p.mode = mode;
  p.tolerance = tolerance;
  return p;
}

// Runs first_crossing and checks has_crossing agrees.
bool find(const Cubic& g, double length, bool inside, const CrossingParams& p, double& s) {
  const bool found = first_crossing(g, length, inside, p, s);
  EXPECT_EQ(found, has_crossing(g, length, inside, p))
      << root_mode_name(p.mode) << ": " << describe(g, length, inside);
  return found;
}

TEST(SolveQuadratic, KnownRootsAscending) {
  std::array<double, 2> r{};
  ASSERT_EQ(solve_quadratic(2.0, -6.0, 4.0, r), 2);  // 2(s − 1)(s − 2)
  EXPECT_DOUBLE_EQ(r[0], 1.0);
  EXPECT_DOUBLE_EQ(r[1], 2.0);
  ASSERT_EQ(solve_quadratic(-1.0, 0.0, 9.0, r), 2);  // −(s − 3)(s + 3)
  EXPECT_DOUBLE_EQ(r[0], -3.0);
  EXPECT_DOUBLE_EQ(r[1], 3.0);
}

TEST(SolveQuadratic, DegenerateCases) {
  std::array<double, 2> r{};
  EXPECT_EQ(solve_quadratic(1.0, 0.0, 1.0, r), 0);  // s² + 1: no real root
  ASSERT_EQ(solve_quadratic(0.0, 4.0, -2.0, r), 1);  // linear
  EXPECT_DOUBLE_EQ(r[0], 0.5);
  EXPECT_EQ(solve_quadratic(0.0, 0.0, 3.0, r), 0);   // constant
  EXPECT_EQ(solve_quadratic(0.0, 0.0, 0.0, r), 0);   // zero: no isolated root
  ASSERT_EQ(solve_quadratic(1.0, -2.0, 1.0, r), 2);  // double root at 1
  EXPECT_DOUBLE_EQ(r[0], 1.0);
  EXPECT_DOUBLE_EQ(r[1], 1.0);
  ASSERT_EQ(solve_quadratic(5.0, 0.0, 0.0, r), 2);   // 5 s²
  EXPECT_EQ(r[0], 0.0);
  EXPECT_EQ(r[1], 0.0);
}

TEST(SolveQuadratic, NoCancellationForATinyLeadingCoefficient) {
  // 1e-20 s² + s − 1: roots about 1 − 1e-20 and −1e20. The textbook formula
  // (−b + √(b² − 4ac)) / 2a returns 0 for the small root here.
  std::array<double, 2> r{};
  ASSERT_EQ(solve_quadratic(1e-20, 1.0, -1.0, r), 2);
  EXPECT_NEAR(r[0], -1e20, 1e6);
  EXPECT_NEAR(r[1], 1.0, 1e-15);
  // Huge and tiny scale: the same roots.
  for (double scale : {1e-30, 1e30}) {
    ASSERT_EQ(solve_quadratic(2.0 * scale, -6.0 * scale, 4.0 * scale, r), 2) << "scale " << scale;
    EXPECT_NEAR(r[0], 1.0, 1e-14) << "scale " << scale;
    EXPECT_NEAR(r[1], 2.0, 1e-14) << "scale " << scale;
  }
}

TEST(TrilinearCubic, MatchesTheTrilinearInterpolantAlongTheLine) {
  Rng rng(42);
  for (int trial = 0; trial < 500; ++trial) {
    std::array<double, 8> c{};
    for (double& v : c) v = rng.uniform(-1000.0, 1000.0);
    const glm::dvec3 o(rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0, 1));
    const glm::dvec3 d(rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-2, 2));
    const Cubic g = trilinear_cubic(c, o, d);
    for (double s : {0.0, 0.1, 0.37, 0.5, 1.0}) {
      const glm::dvec3 q = o + s * d;  // may leave the cell: the same polynomial
      double f = 0.0;
      for (int k = 0; k < 8; ++k) {
        const double wx = (k & 1) ? q.x : 1.0 - q.x;
        const double wy = (k & 2) ? q.y : 1.0 - q.y;
        const double wz = (k & 4) ? q.z : 1.0 - q.z;
        f += wx * wy * wz * c[static_cast<std::size_t>(k)];
      }
      EXPECT_NEAR(g(s), f, 1e-9 * (1.0 + std::abs(f)))
          << "trial " << trial << " s " << s << " origin " << o.x << "," << o.y << "," << o.z;
    }
  }
}

TEST(TrilinearCubic, AxisAlignedAndDegenerateLines) {
  // Along x at y = z = 0 the interpolant is the edge's line: a linear "cubic".
  const std::array<double, 8> c{-3.0, 5.0, 1.0, 2.0, 7.0, -1.0, 4.0, 0.5};
  const Cubic g = trilinear_cubic(c, {0.0, 0.0, 0.0}, {1.0, 0.0, 0.0});
  EXPECT_EQ(g.c3, 0.0);
  EXPECT_EQ(g.c2, 0.0);
  EXPECT_DOUBLE_EQ(g.c1, 8.0);
  EXPECT_DOUBLE_EQ(g.c0, -3.0);
  // A zero direction gives the constant value at the origin.
  const Cubic h = trilinear_cubic(c, {1.0, 1.0, 1.0}, {0.0, 0.0, 0.0});
  EXPECT_EQ(h.c3, 0.0);
  EXPECT_EQ(h.c2, 0.0);
  EXPECT_EQ(h.c1, 0.0);
  EXPECT_DOUBLE_EQ(h.c0, 0.5);
}

// ---- cubics with known roots ---------------------------------------------------------

TEST(FirstCrossing, ThreeRootsInOneSegment) {
  // Outside at 0 (g(0) = −k·r0·r1·r2 < 0 for k > 0): the first root is the crossing.
  const Cubic g = from_roots(1.0, 0.2, 0.5, 0.8);
  double s = -1.0;
  ASSERT_TRUE(find(g, 1.0, false, params_for(RootMode::kExact), s));
  EXPECT_NEAR(s, 0.2, 1e-9);
  // ISVR: g(1) > 0, so the segment brackets a crossing; the bisection keeps [0, 0.5]
  // (g(0.5) = 0 is inside) then [0, 0.25]: the first root.
  ASSERT_TRUE(find(g, 1.0, false, params_for(RootMode::kIsvr), s));
  EXPECT_NEAR(s, 0.2, 1e-3);
  // The end-point modes see only g(0) < 0 < g(1): one crossing, somewhere.
  ASSERT_TRUE(find(g, 1.0, false, params_for(RootMode::kMidpoint), s));
  EXPECT_DOUBLE_EQ(s, 0.5);
  ASSERT_TRUE(find(g, 1.0, false, params_for(RootMode::kLinear), s));
  const double g0 = g(0.0), g1 = g(1.0);
  EXPECT_NEAR(s, g0 / (g0 - g1), 1e-15);
}

TEST(FirstCrossing, TwoCrossingsInsideOneSegmentAreFoundOnlyByExactAndIsvr) {
  // Roots 0.3 and 0.6 inside, 5 outside: g(0) and g(1) both negative.
  const Cubic g = from_roots(1.0, 0.3, 0.6, 5.0);
  ASSERT_LT(g(0.0), 0.0);
  ASSERT_LT(g(1.0), 0.0);
  ASSERT_GT(g(0.45), 0.0);
  double s = -1.0;
  ASSERT_TRUE(find(g, 1.0, false, params_for(RootMode::kExact), s));
  EXPECT_NEAR(s, 0.3, 1e-9);
  // The pair straddles the midpoint 0.5: ISVR's first level sees it.
  ASSERT_TRUE(find(g, 1.0, false, params_for(RootMode::kIsvr), s));
  EXPECT_NEAR(s, 0.3, 1e-3);
  EXPECT_FALSE(find(g, 1.0, false, params_for(RootMode::kMidpoint), s));
  EXPECT_FALSE(find(g, 1.0, false, params_for(RootMode::kLinear), s));
  // A pair that does not straddle the midpoint: only the exact mode finds it.
  const Cubic early = from_roots(1.0, 0.1, 0.3, 5.0);
  ASSERT_TRUE(find(early, 1.0, false, params_for(RootMode::kExact), s));
  EXPECT_NEAR(s, 0.1, 1e-9);
  EXPECT_FALSE(find(early, 1.0, false, params_for(RootMode::kIsvr), s));
  EXPECT_FALSE(find(early, 1.0, false, params_for(RootMode::kMidpoint), s));
}

TEST(FirstCrossing, TangencyCountsOnlyWhereTheCubicReachesIso) {
  // −(s − 0.5)²(s + 1) = −s³ + 0.75 s − 0.25, exactly representable: its maximum on
  // [0, 1] is exactly 0 at s = 0.5 (a double root).
  Cubic touch;
  touch.c3 = -1.0;
  touch.c1 = 0.75;
  touch.c0 = -0.25;
  ASSERT_EQ(touch(0.5), 0.0);
  double s = -1.0;
  ASSERT_TRUE(find(touch, 1.0, false, params_for(RootMode::kExact), s)) << "touching ray";
  EXPECT_EQ(s, 0.5);
  // Lowered by 1e-9: it never reaches iso, no crossing in any mode.
  Cubic below = touch;
  below.c0 -= 1e-9;
  for (RootMode mode : kAllModes) {
    EXPECT_FALSE(find(below, 1.0, false, params_for(mode), s)) << root_mode_name(mode);
  }
  // Raised by 1e-9: two roots at 0.5 ± √(1e-9 / 1.5), the first is found.
  Cubic above = touch;
  above.c0 += 1e-9;
  ASSERT_TRUE(find(above, 1.0, false, params_for(RootMode::kExact, 1e-12), s));
  EXPECT_NEAR(s, 0.5 - std::sqrt(1e-9 / 1.5), 1e-8);
}

TEST(FirstCrossing, DegenerateQuadraticLinearAndConstantCubics) {
  double s = -1.0;
  // Quadratic (c3 = 0) positive at 0 (inside), negative on (0.25, 0.75): crossing at 0.25.
  const Cubic q = quadratic_from_roots(1.0, 0.25, 0.75);
  ASSERT_TRUE(find(q, 1.0, true, params_for(RootMode::kExact), s));
  EXPECT_NEAR(s, 0.25, 1e-9);
  EXPECT_FALSE(find(q, 1.0, true, params_for(RootMode::kLinear), s));  // g(1) > 0 too
  // Nearly cubic: c3 = 1e-18 (a rounding leftover) changes nothing.
  Cubic q3 = q;
  q3.c3 = 1e-18;
  ASSERT_TRUE(find(q3, 1.0, true, params_for(RootMode::kExact), s));
  EXPECT_NEAR(s, 0.25, 1e-9);
  // Linear 2s − 1 from outside: root 0.5, exact for every mode but the midpoint (which
  // happens to be 0.5 on [0, 1]).
  Cubic line;
  line.c1 = 2.0;
  line.c0 = -1.0;
  for (RootMode mode : kAllModes) {
    ASSERT_TRUE(find(line, 1.0, false, params_for(mode), s)) << root_mode_name(mode);
    EXPECT_NEAR(s, 0.5, 1e-12) << root_mode_name(mode);
  }
  // On [0, 3] the midpoint is 1.5; the others stay exact.
  for (RootMode mode : kAllModes) {
    ASSERT_TRUE(find(line, 3.0, false, params_for(mode), s)) << root_mode_name(mode);
    EXPECT_NEAR(s, mode == RootMode::kMidpoint ? 1.5 : 0.5, 1e-12) << root_mode_name(mode);
  }
  // Constants: −3 from outside never crosses; 0 from inside (0 >= 0) never leaves.
  Cubic minus3;
  minus3.c0 = -3.0;
  const Cubic zero;
  for (RootMode mode : kAllModes) {
    EXPECT_FALSE(find(minus3, 1.0, false, params_for(mode), s)) << root_mode_name(mode);
    EXPECT_FALSE(find(zero, 1.0, true, params_for(mode), s)) << root_mode_name(mode);
  }
}

TEST(FirstCrossing, EqualToIsoAtTheEntry) {
  // g(0) = 0 exactly. Coming from outside, 0 is already inside: the crossing is at 0.
  const Cubic g = from_roots(1.0, 0.0, 0.4, 0.9);
  double s = -1.0;
  for (RootMode mode : kAllModes) {
    ASSERT_TRUE(find(g, 1.0, false, params_for(mode), s)) << root_mode_name(mode);
    EXPECT_EQ(s, 0.0) << root_mode_name(mode);
  }
  // From inside (g(0) = 0 counts as inside) the crossing is where g drops below 0: g > 0
  // on (0, 0.4) for k = 1, negative on (0.4, 0.9).
  ASSERT_TRUE(find(g, 1.0, true, params_for(RootMode::kExact), s));
  EXPECT_NEAR(s, 0.4, 1e-9);
  // A zero-length segment: only the entry value matters.
  EXPECT_TRUE(find(g, 0.0, false, params_for(RootMode::kExact), s));
  EXPECT_FALSE(find(from_roots(1.0, 0.2, 0.4, 0.9), 0.0, false, params_for(RootMode::kExact), s));
}

TEST(FirstCrossing, HugeAndTinyCoefficientsGiveTheSameRoots) {
  for (double scale : {1e-30, 1e-12, 1.0, 1e12, 1e30, 1e36}) {
    const Cubic g = from_roots(scale, 0.35, 0.55, 0.95);
    double s = -1.0;
    for (RootMode mode : kAllModes) {
      ASSERT_TRUE(find(g, 1.0, false, params_for(mode), s))
          << root_mode_name(mode) << " scale " << scale;
      EXPECT_TRUE(std::isfinite(s));
      EXPECT_GE(s, 0.0);
      EXPECT_LE(s, 1.0);
    }
    ASSERT_TRUE(find(g, 1.0, false, params_for(RootMode::kExact), s));
    EXPECT_NEAR(s, 0.35, 1e-9) << "scale " << scale;
  }
  // Non-finite coefficients: no crossing, no NaN out.
  Cubic bad = from_roots(1.0, 0.5, 2.0, 3.0);
  bad.c2 = std::nan("");
  double s = -1.0;
  for (RootMode mode : kAllModes) EXPECT_FALSE(find(bad, 1.0, false, params_for(mode), s));
  EXPECT_EQ(s, -1.0);
}

TEST(FirstCrossing, ExactModeMatchesTheSmallestRootOfRandomCubics) {
  Rng rng(2024);
  int checked = 0;
  double max_error = 0.0;
  for (int trial = 0; trial < 4000; ++trial) {
    std::array<double, 3> r{rng.uniform(-0.5, 1.5), rng.uniform(-0.5, 1.5), rng.uniform(-0.5, 1.5)};
    std::sort(r.begin(), r.end());
    if (r[1] - r[0] < 1e-3 || r[2] - r[1] < 1e-3) continue;  // keep roots simple
    const double k = (rng.uniform() < 0.5 ? -1.0 : 1.0) * std::pow(10.0, rng.uniform(-6, 6));
    const double length = rng.uniform(0.2, 1.7);
    const Cubic g = from_roots(k, r[0], r[1], r[2]);
    const bool inside = g(0.0) >= 0.0;
    std::optional<double> expected;
    for (double root : r) {
      if (root > 1e-9 && root <= length) {
        expected = root;
        break;
      }
    }
    if (r[0] > -1e-9 && r[0] <= 1e-9) continue;  // a root at the entry: tested elsewhere
    double s = -1.0;
    const bool found = find(g, length, inside, params_for(RootMode::kExact, 1e-10), s);
    ASSERT_EQ(found, expected.has_value()) << describe(g, length, inside);
    if (found) {
      ++checked;
      max_error = std::max(max_error, std::abs(s - *expected));
      ASSERT_NEAR(s, *expected, 1e-9) << describe(g, length, inside);
      // The default tolerance (1e-6) keeps the root within 1e-6.
      double s_default = -1.0;
      ASSERT_TRUE(find(g, length, inside, CrossingParams{}, s_default)) << describe(g, length, inside);
      ASSERT_NEAR(s_default, *expected, 1e-6) << describe(g, length, inside);
    }
  }
  EXPECT_GT(checked, 1000);
  std::printf("  exact mode: %d random cubics, max root error %.3g\n", checked, max_error);
}

TEST(FirstCrossing, IsvrErrorShrinksWithIterations) {
  // One simple root at 0.3137 in [0, 1] on a strongly curved cubic.
  const Cubic g = from_roots(1.0, 0.3137, 1.9, -2.7);
  ASSERT_LT(g(0.0) * g(1.0), 0.0);
  const bool inside = g(0.0) >= 0.0;
  double previous = 1.0;
  std::printf("  ISVR, 4 subdivisions, error by Regula Falsi steps:");
  for (int iterations = 0; iterations <= 8; ++iterations) {
    CrossingParams p = params_for(RootMode::kIsvr);
    p.isvr_subdivisions = 4;
    p.regula_falsi_iterations = iterations;
    double s = -1.0;
    ASSERT_TRUE(find(g, 1.0, inside, p, s));
    const double error = std::abs(s - 0.3137);
    std::printf(" %.2g", error);
    EXPECT_LE(error, previous + 1e-15) << "iterations " << iterations;
    EXPECT_LE(error, 1.0 / 16.0) << "iterations " << iterations;  // within the bisected bracket
    previous = error;
  }
  std::printf("\n");
  EXPECT_LT(previous, 1e-9);
  // Bisection alone (linear estimate in the final bracket): error below the bracket.
  for (int subdivisions = 0; subdivisions <= 12; ++subdivisions) {
    CrossingParams p = params_for(RootMode::kIsvr);
    p.isvr_subdivisions = subdivisions;
    p.regula_falsi_iterations = 0;
    double s = -1.0;
    ASSERT_TRUE(find(g, 1.0, inside, p, s));
    EXPECT_LE(std::abs(s - 0.3137), std::ldexp(1.0, -subdivisions)) << "subdivisions " << subdivisions;
  }
}

TEST(FirstCrossing, IllinoisDoesNotStallOnAConvexCubic) {
  // Plain Regula Falsi on a convex function keeps one end fixed and converges linearly
  // and slowly; Illinois halves the stale end's value. g = s³ − 0.001, root 0.1.
  Cubic g;
  g.c3 = 1.0;
  g.c0 = -0.001;
  CrossingParams p = params_for(RootMode::kIsvr);
  p.isvr_subdivisions = 0;
  p.regula_falsi_iterations = 12;
  double s = -1.0;
  ASSERT_TRUE(find(g, 1.0, false, p, s));
  EXPECT_NEAR(s, 0.1, 1e-6);
}

TEST(FirstCrossing, StartInsideMirrorsStartOutside) {
  // −g from inside crosses where g crosses from outside (away from exact zeros).
  Rng rng(9);
  for (int trial = 0; trial < 500; ++trial) {
    const Cubic g = from_roots(rng.uniform(0.5, 2.0), rng.uniform(0.05, 0.95), rng.uniform(1.2, 2.0),
                               rng.uniform(-2.0, -1.2));
    const Cubic minus{-g.c3, -g.c2, -g.c1, -g.c0};
    for (RootMode mode : kAllModes) {
      double a = -1.0, b = -2.0;
      const bool fa = find(g, 1.0, g(0.0) >= 0.0, params_for(mode), a);
      const bool fb = find(minus, 1.0, minus(0.0) >= 0.0, params_for(mode), b);
      ASSERT_EQ(fa, fb) << root_mode_name(mode) << " " << describe(g, 1.0, false);
      if (fa) {
        EXPECT_NEAR(a, b, 1e-9) << root_mode_name(mode) << " " << describe(g, 1.0, false);
      }
    }
  }
}

TEST(RootMode, NamesRoundTripAndUnknownNamesThrow) {
  for (RootMode mode : kAllModes) EXPECT_EQ(parse_root_mode(root_mode_name(mode)), mode);
  try {
    parse_root_mode("newton");
    FAIL() << "unknown mode accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("newton"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("isvr"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace colonray
