// Analytic CT-like fields with known curvature, for the volumetric and mesh curvature
// tests (STYLE.md, pattern 12: fixtures built in code).
//
// Each shape gives a signed distance d (mm, positive in tissue) and the principal
// curvatures (DESIGN.md signs: positive bending away from the lumen, k1 >= k2) of the
// level set of d through any point, so the answer is exact at every mesh vertex wherever
// marching cubes placed it. The field is HU = −1000 + 1040·Φ(d / 0.6 mm): air −1000, soft
// tissue +40, a blurred edge like CT's, the −650 HU iso-surface 0.25 mm into the air.
#pragma once

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "meshing/marching_cubes.h"
#include "meshing/surface_mesh.h"
#include "src/core/volume.h"

namespace colonray::testing {

struct Curvatures {
  double k1 = 0.0;
  double k2 = 0.0;
};

class AnalyticShape {
 public:
  virtual ~AnalyticShape() = default;
  virtual std::string name() const = 0;
  // mm, positive in tissue; its level sets are the shape's offset surfaces.
  virtual double signed_distance(const glm::dvec3& p) const = 0;
  // Curvatures of the level set of signed_distance through p.
  virtual Curvatures curvatures(const glm::dvec3& p) const = 0;
};

inline Curvatures sorted(double a, double b) {
  return a >= b ? Curvatures{a, b} : Curvatures{b, a};
}

// A ball of tissue of radius r in air (a polyp seen from the air): SI 1, CV 1/|p − c|.
class TissueSphere final : public AnalyticShape {
 public:
  TissueSphere(const glm::dvec3& c, double r) : c_(c), r_(r) {}
  std::string name() const override { return "tissue sphere R=" + std::to_string(r_); }
  double signed_distance(const glm::dvec3& p) const override { return r_ - glm::length(p - c_); }
  Curvatures curvatures(const glm::dvec3& p) const override {
    const double k = 1.0 / glm::length(p - c_);
    return {k, k};
  }

 private:
  glm::dvec3 c_;
  double r_;
};

// A ball of air of radius r in tissue, seen from inside: SI 0, CV 1/|p − c|.
class AirSphere final : public AnalyticShape {
 public:
  AirSphere(const glm::dvec3& c, double r) : c_(c), r_(r) {}
  std::string name() const override { return "air sphere R=" + std::to_string(r_); }
  double signed_distance(const glm::dvec3& p) const override { return glm::length(p - c_) - r_; }
  Curvatures curvatures(const glm::dvec3& p) const override {
    const double k = -1.0 / glm::length(p - c_);
    return {k, k};
  }

 private:
  glm::dvec3 c_;
  double r_;
};

// An air tube of radius r in tissue along the unit axis through c (the colon wall seen
// from inside): k1 = 0 along the axis, k2 = −1/ρ around it; SI 0.25, CV 1/(ρ√2).
class AirCylinder final : public AnalyticShape {
 public:
  AirCylinder(const glm::dvec3& c, const glm::dvec3& axis, double r)
      : c_(c), axis_(glm::normalize(axis)), r_(r) {}
  std::string name() const override { return "air cylinder R=" + std::to_string(r_); }
  double rho(const glm::dvec3& p) const {
    const glm::dvec3 v = p - c_;
    return glm::length(v - glm::dot(v, axis_) * axis_);
  }
  double signed_distance(const glm::dvec3& p) const override { return rho(p) - r_; }
  Curvatures curvatures(const glm::dvec3& p) const override { return {0.0, -1.0 / rho(p)}; }

 private:
  glm::dvec3 c_, axis_;
  double r_;
};

// A tissue torus in air (a ring fold seen from outside), centre c, unit axis, ring radius
// big_r, tube radius small_r: k_tube = 1/a', k_ring = cos φ / ρ with a' the tube radius
// through p, φ its angle from the outer equator and ρ the distance from the axis.
class TissueTorus final : public AnalyticShape {
 public:
  TissueTorus(const glm::dvec3& c, const glm::dvec3& axis, double big_r, double small_r)
      : c_(c), axis_(glm::normalize(axis)), big_r_(big_r), small_r_(small_r) {}
  std::string name() const override {
    return "tissue torus R=" + std::to_string(big_r_) + " a=" + std::to_string(small_r_);
  }
  void local(const glm::dvec3& p, double& rho, double& h) const {
    const glm::dvec3 v = p - c_;
    h = glm::dot(v, axis_);
    rho = glm::length(v - h * axis_);
  }
  double signed_distance(const glm::dvec3& p) const override {
    double rho, h;
    local(p, rho, h);
    return small_r_ - std::hypot(rho - big_r_, h);
  }
  Curvatures curvatures(const glm::dvec3& p) const override {
    double rho, h;
    local(p, rho, h);
    const double a = std::hypot(rho - big_r_, h);
    const double cos_phi = (rho - big_r_) / a;
    return sorted(1.0 / a, cos_phi / rho);
  }

 private:
  glm::dvec3 c_, axis_;
  double big_r_, small_r_;
};

// A tissue ellipsoid in air with semi-axes (a, b, c) along the columns of the rotation
// `frame`. The field is the pseudo-distance m·(1 − s), s = |diag(a, b, c)⁻¹·local(p)|, whose
// level sets are the ellipsoids scaled by s; curvatures of the ellipsoid with semi-axes
// s·(a, b, c) at p: K = h⁴/(ABC)², H = h³·(A² + B² + C² − |p|²)/(2(ABC)²),
// h = (x²/A⁴ + y²/B⁴ + z²/C⁴)^(−1/2).
class TissueEllipsoid final : public AnalyticShape {
 public:
  TissueEllipsoid(const glm::dvec3& c, const glm::dmat3& frame, const glm::dvec3& axes, double m)
      : c_(c), frame_(frame), axes_(axes), m_(m) {}
  std::string name() const override {
    return "tissue ellipsoid " + std::to_string(axes_.x) + " x " + std::to_string(axes_.y) + " x " +
           std::to_string(axes_.z);
  }
  glm::dvec3 local(const glm::dvec3& p) const { return glm::transpose(frame_) * (p - c_); }
  double scale(const glm::dvec3& p) const { return glm::length(local(p) / axes_); }
  double signed_distance(const glm::dvec3& p) const override { return m_ * (1.0 - scale(p)); }
  Curvatures curvatures(const glm::dvec3& p) const override {
    const glm::dvec3 x = local(p);
    const glm::dvec3 ax = scale(p) * axes_;
    const glm::dvec3 a2 = ax * ax;
    const double abc2 = a2.x * a2.y * a2.z;
    const double h = 1.0 / std::sqrt(x.x * x.x / (a2.x * a2.x) + x.y * x.y / (a2.y * a2.y) +
                                     x.z * x.z / (a2.z * a2.z));
    const double k_gauss = std::pow(h, 4) / abc2;
    const double k_mean = std::pow(h, 3) * (a2.x + a2.y + a2.z - glm::dot(x, x)) / (2.0 * abc2);
    const double root = std::sqrt(std::max(k_mean * k_mean - k_gauss, 0.0));
    return {k_mean + root, k_mean - root};
  }

 private:
  glm::dvec3 c_;
  glm::dmat3 frame_;
  glm::dvec3 axes_;
  double m_;
};

// Tissue on the side of the unit normal n (the lumen on the other): planar everywhere.
class TissueHalfSpace final : public AnalyticShape {
 public:
  TissueHalfSpace(const glm::dvec3& p0, const glm::dvec3& n) : p0_(p0), n_(glm::normalize(n)) {}
  std::string name() const override { return "plane"; }
  double signed_distance(const glm::dvec3& p) const override { return glm::dot(p - p0_, n_); }
  Curvatures curvatures(const glm::dvec3&) const override { return {0.0, 0.0}; }

 private:
  glm::dvec3 p0_, n_;
};

inline double ct_value(double d) {
  return -1000.0 + 1040.0 * 0.5 * std::erfc(-d / (0.6 * std::numbers::sqrt2));
}

// A rotation by `degrees` about the unit axis (Rodrigues).
inline glm::dmat3 rotation(const glm::dvec3& axis_in, double degrees) {
  const glm::dvec3 k = glm::normalize(axis_in);
  const double a = degrees * std::numbers::pi / 180.0;
  const glm::dmat3 kx(0.0, k.z, -k.y, -k.z, 0.0, k.x, k.y, -k.x, 0.0);  // columns
  return glm::dmat3(1.0) + std::sin(a) * kx + (1.0 - std::cos(a)) * (kx * kx);
}

// A grid of `spacing` with direction matrix `direction` whose sample box, centred on
// `centre`, covers a ball of `half_extent` mm in every index direction.
inline VolumeGeometry grid_around(const glm::dvec3& centre, double half_extent,
                                  const glm::dvec3& spacing = {0.7, 0.7, 1.0},
                                  const glm::dmat3& direction = glm::dmat3(1.0)) {
  VolumeGeometry g;
  g.spacing = spacing;
  g.direction = direction;
  for (int a = 0; a < 3; ++a)
    g.dims[a] = static_cast<int>(std::ceil(2.0 * half_extent / spacing[a])) + 1;
  const glm::dvec3 mid = glm::dvec3(g.dims - 1) * 0.5;
  g.origin = centre - g.linear_world_from_voxel() * mid;
  return g;
}

inline Volume make_ct_volume(const VolumeGeometry& g, const AnalyticShape& shape) {
  Volume v(g, 0.0f);
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i)
        v.at(i, j, k) = static_cast<float>(
            ct_value(shape.signed_distance(g.world_from_voxel(glm::dvec3(i, j, k)))));
  return v;
}

inline SurfaceMesh extract_surface(const Volume& v) {
  return to_surface_mesh(marching_cubes(v, MarchingCubesOptions{}));
}

// True if p lies at least `margin_mm` inside the sample box along every index axis
// (vertices near the border see the replicated border, not the shape).
inline bool inside_by(const VolumeGeometry& g, const glm::dvec3& p, double margin_mm) {
  const glm::dvec3 q = g.voxel_from_world(p);
  for (int a = 0; a < 3; ++a) {
    const double m = margin_mm / g.spacing[a];
    if (q[a] < m || q[a] > g.dims[a] - 1 - m) return false;
  }
  return true;
}

inline double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  return v[mid];
}

inline double percentile(std::vector<double> v, double p) {
  if (v.empty()) return std::nan("");
  const std::size_t at =
      std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(at), v.end());
  return v[at];
}

}  // namespace colonray::testing
