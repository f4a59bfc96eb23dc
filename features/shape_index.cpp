#include "features/shape_index.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/progress.h"

namespace colonray {

double shape_index(double k1, double k2) {
  if (k1 < k2) std::swap(k1, k2);
  if (curvedness(k1, k2) < kPlanarCurvedness) return 0.5;
  return 0.5 + std::atan2(k1 + k2, k1 - k2) / std::numbers::pi;
}

double curvedness(double k1, double k2) {
  return std::sqrt(0.5 * (k1 * k1 + k2 * k2));
}

namespace {

// Filters are truncated at this many standard deviations.
constexpr double kTruncationSigmas = 4.0;
// σ may be at most this many voxels (bounds the tap arrays below).
constexpr double kMaxSigmaVoxels = 16.0;
constexpr int kMaxRadius = static_cast<int>(kMaxSigmaVoxels * kTruncationSigmas);
constexpr int kMaxTaps = 2 * kMaxRadius + 2;

// The 1D filters along one index axis at one sub-voxel position: value (w0), first (w1)
// and second (w2) derivative with respect to the continuous index q, for the samples
// index[0 .. taps) (clamped to the grid).
struct AxisFilter {
  int taps = 0;
  bool contiguous = false;  // index[t] == index[0] + t (no clamping)
  std::array<int, kMaxTaps> index{};
  std::array<double, kMaxTaps> w0{};
  std::array<double, kMaxTaps> w1{};
  std::array<double, kMaxTaps> w2{};
};

// Samples n = floor(q) − r .. floor(q) + r + 1 with x = n − q, weights of
// G(x) = exp(−x²/2s²), ∂/∂q G(n − q) = x/s²·G and ∂²/∂q² G(n − q) = (x²/s⁴ − 1/s²)·G, then
// moment-normalised so that constant, linear and quadratic profiles come out exactly
// (the sampled Gaussian's sums ripple with the sub-voxel position, by 2·exp(−2π²s²)).
// Not gaussian_weights (src/core/gaussian.h): these taps sit at the sub-voxel offset
// x = n − q, and the derivative filters are built and normalised with them.
void make_axis_filter(double q, double s, int r, int n, AxisFilter& f) {
  const double base = std::floor(q);
  const int first = static_cast<int>(base) - r;
  f.taps = 2 * r + 2;
  f.contiguous = first >= 0 && first + f.taps - 1 <= n - 1;
  const double inv_s2 = 1.0 / (s * s);
  double m0 = 0.0;
  for (int t = 0; t < f.taps; ++t) {
    const int i = first + t;
    f.index[t] = std::clamp(i, 0, n - 1);
    const double x = static_cast<double>(i) - q;
    const double g = std::exp(-0.5 * x * x * inv_s2);
    f.w0[t] = g;
    f.w1[t] = x * inv_s2 * g;
    f.w2[t] = (x * x * inv_s2 - 1.0) * inv_s2 * g;
    m0 += g;
  }
  // Moments of the raw filters (x = first + t − q).
  double s1 = 0.0, s1x = 0.0;
  for (int t = 0; t < f.taps; ++t) {
    f.w0[t] /= m0;
    s1 += f.w1[t];
  }
  for (int t = 0; t < f.taps; ++t) {
    f.w1[t] -= s1 * f.w0[t];  // Σw1 = 0
    s1x += f.w1[t] * (static_cast<double>(first + t) - q);
  }
  double s2 = 0.0;
  for (int t = 0; t < f.taps; ++t) {
    f.w1[t] /= s1x;  // Σw1·x = 1
    s2 += f.w2[t];
  }
  double s2x = 0.0;
  for (int t = 0; t < f.taps; ++t) {
    f.w2[t] -= s2 * f.w0[t];  // Σw2 = 0
    s2x += f.w2[t] * (static_cast<double>(first + t) - q);
  }
  double s2xx = 0.0;
  for (int t = 0; t < f.taps; ++t) {
    f.w2[t] -= s2x * f.w1[t];  // Σw2·x = 0 (w1 has Σ = 0, Σ·x = 1)
    const double x = static_cast<double>(first + t) - q;
    s2xx += f.w2[t] * x * x;
  }
  const double scale2 = 2.0 / s2xx;  // Σw2·x² = 2
  for (int t = 0; t < f.taps; ++t) f.w2[t] *= scale2;
}

// Derivatives of f in index space: value, gradient, Hessian.
struct IndexJet {
  double f = 0.0;
  glm::dvec3 g{0.0};
  glm::dmat3 h{0.0};
};

// Pass 1: along x (contiguous in memory) for every (j, k) line, three sums (x-derivative
// order 0, 1, 2); pass 2 folds them with the y filters into six sums (orders with
// a + b <= 2); pass 3 folds those with the z filters into the ten derivatives of order <= 2.
IndexJet filter_at(const Volume& volume, const AxisFilter& fx, const AxisFilter& fy,
                   const AxisFilter& fz) {
  const float* samples = volume.samples().data();
  const std::size_t nx = static_cast<std::size_t>(volume.dims().x);
  const std::size_t ny = static_cast<std::size_t>(volume.dims().y);
  double u000 = 0, u100 = 0, u200 = 0, u010 = 0, u110 = 0, u020 = 0, u001 = 0, u101 = 0, u011 = 0,
         u002 = 0;
  for (int c = 0; c < fz.taps; ++c) {
    double t00 = 0, t10 = 0, t20 = 0, t01 = 0, t11 = 0, t02 = 0;
    const std::size_t plane = static_cast<std::size_t>(fz.index[c]) * ny;
    for (int b = 0; b < fy.taps; ++b) {
      const float* row = samples + (plane + static_cast<std::size_t>(fy.index[b])) * nx;
      double s0 = 0, s1 = 0, s2 = 0;
      if (fx.contiguous) {
        const float* p = row + fx.index[0];
        for (int a = 0; a < fx.taps; ++a) {
          const double v = p[a];
          s0 += v * fx.w0[a];
          s1 += v * fx.w1[a];
          s2 += v * fx.w2[a];
        }
      } else {
        for (int a = 0; a < fx.taps; ++a) {
          const double v = row[fx.index[a]];
          s0 += v * fx.w0[a];
          s1 += v * fx.w1[a];
          s2 += v * fx.w2[a];
        }
      }
      const double y0 = fy.w0[b], y1 = fy.w1[b], y2 = fy.w2[b];
      t00 += s0 * y0;
      t10 += s1 * y0;
      t20 += s2 * y0;
      t01 += s0 * y1;
      t11 += s1 * y1;
      t02 += s0 * y2;
    }
    const double z0 = fz.w0[c], z1 = fz.w1[c], z2 = fz.w2[c];
    u000 += t00 * z0;
    u100 += t10 * z0;
    u200 += t20 * z0;
    u010 += t01 * z0;
    u110 += t11 * z0;
    u020 += t02 * z0;
    u001 += t00 * z1;
    u101 += t10 * z1;
    u011 += t01 * z1;
    u002 += t00 * z2;
  }
  IndexJet jet;
  jet.f = u000;
  jet.g = glm::dvec3(u100, u010, u001);
  // glm is column-major: h[col][row]; symmetric anyway.
  jet.h = glm::dmat3(u200, u110, u101, u110, u020, u011, u101, u011, u002);
  return jet;
}

// A unit vector perpendicular to the unit vector n, chosen from n alone (deterministic).
glm::dvec3 any_tangent(const glm::dvec3& n) {
  const glm::dvec3 a = std::abs(n.x) <= std::abs(n.y) && std::abs(n.x) <= std::abs(n.z)
                           ? glm::dvec3(1, 0, 0)
                       : std::abs(n.y) <= std::abs(n.z) ? glm::dvec3(0, 1, 0)
                                                        : glm::dvec3(0, 0, 1);
  return glm::normalize(glm::cross(n, a));
}

bool all_finite(const glm::dvec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

// Curvature of the level set from world gradient and Hessian (the formulas of the header).
CurvatureSample curvature_from_jet(double value, const glm::dvec3& g, const glm::dmat3& hs) {
  CurvatureSample s;
  s.value = value;
  s.gradient = g;
  s.hessian = hs;
  const double gg = glm::dot(g, g);
  const double gl = std::sqrt(gg);
  bool finite = std::isfinite(value) && all_finite(g);
  for (int c = 0; c < 3; ++c) finite = finite && all_finite(hs[c]);
  if (!finite || !(gl > kMinCurvatureGradient)) return s;

  const double tr = hs[0][0] + hs[1][1] + hs[2][2];
  const double ghg = glm::dot(g, hs * g);
  // adj(Hs) of the symmetric Hessian (h[i][j] = h[j][i]).
  const double h00 = hs[0][0], h11 = hs[1][1], h22 = hs[2][2];
  const double h01 = hs[0][1], h02 = hs[0][2], h12 = hs[1][2];
  const glm::dmat3 adj(h11 * h22 - h12 * h12, h02 * h12 - h01 * h22, h01 * h12 - h02 * h11,
                       h02 * h12 - h01 * h22, h00 * h22 - h02 * h02, h01 * h02 - h00 * h12,
                       h01 * h12 - h02 * h11, h01 * h02 - h00 * h12, h00 * h11 - h01 * h01);
  const double mean = -(gg * tr - ghg) / (2.0 * gg * gl);
  const double gauss = glm::dot(g, adj * g) / (gg * gg);
  const double root = std::sqrt(std::max(mean * mean - gauss, 0.0));
  const double k1 = mean + root;
  const double k2 = mean - root;
  if (!std::isfinite(k1) || !std::isfinite(k2)) return s;

  s.defined = true;
  s.normal = -g / gl;
  const double cv = curvedness(k1, k2);
  if (cv >= kPlanarCurvedness) {
    s.k1 = k1;
    s.k2 = k2;
    s.curvedness = cv;
    s.shape_index = shape_index(k1, k2);
  }
  // Principal directions: the shape operator S_ab = −e_aᵀ·Hs·e_b / |g| in the tangent
  // basis (e1, e2); its larger eigenvalue's eigenvector is at θ = ½·atan2(2·S12, S11 − S22).
  const glm::dvec3 e1 = any_tangent(s.normal);
  const glm::dvec3 e2 = glm::cross(s.normal, e1);
  const double s11 = -glm::dot(e1, hs * e1) / gl;
  const double s22 = -glm::dot(e2, hs * e2) / gl;
  const double s12 = -glm::dot(e1, hs * e2) / gl;
  const double theta = 0.5 * std::atan2(2.0 * s12, s11 - s22);
  s.k1_direction = std::cos(theta) * e1 + std::sin(theta) * e2;
  s.k2_direction = glm::cross(s.normal, s.k1_direction);
  return s;
}

void check_options(const Volume& volume, const VolumetricCurvatureOptions& options) {
  if (volume.empty()) throw InvalidInput("volumetric curvature: the volume is empty");
  const glm::dvec3 sp = volume.geometry().spacing;
  const double largest = std::max({sp.x, sp.y, sp.z});
  const double smallest = volume.geometry().min_spacing();
  const double sigma = options.sigma_mm;
  if (!std::isfinite(sigma) || !(sigma >= 0.5 * largest) ||
      !(sigma <= kMaxSigmaVoxels * smallest)) {
    throw InvalidInput(concat("volumetric curvature: sigma ", sigma, " mm for spacing ", sp.x,
                              " x ", sp.y, " x ", sp.z, " mm; expected a finite value in [",
                              0.5 * largest, ", ", kMaxSigmaVoxels * smallest,
                              "] mm (at least half the largest spacing, at most ", kMaxSigmaVoxels,
                              " times the smallest)"));
  }
}

}  // namespace

VolumetricCurvature::VolumetricCurvature(const Volume& volume,
                                         const VolumetricCurvatureOptions& options)
    : volume_(&volume), sigma_mm_(options.sigma_mm) {
  check_options(volume, options);
  const VolumeGeometry& g = volume.geometry();
  for (int a = 0; a < 3; ++a) {
    sigma_vox_[a] = sigma_mm_ / g.spacing[a];
    radius_[a] = static_cast<int>(std::ceil(kTruncationSigmas * sigma_vox_[a]));
    CHECK(radius_[a] >= 2 && radius_[a] <= kMaxRadius, "radius ", radius_[a], " axis ", a);
  }
  voxel_from_world_ = glm::inverse(g.linear_world_from_voxel());
  world_from_index_grad_ = glm::transpose(voxel_from_world_);
}

CurvatureSample VolumetricCurvature::at(const glm::dvec3& world) const {
  if (!all_finite(world)) {
    throw InvalidInput(concat("volumetric curvature: the point (", world.x, ", ", world.y, ", ",
                              world.z, ") is not finite"));
  }
  const VolumeGeometry& geometry = volume_->geometry();
  const glm::dvec3 q = voxel_from_world_ * (world - geometry.origin);
  // Far outside the grid every tap reads the border: nothing to measure, and the clamped
  // integer conversion below must stay in range.
  for (int a = 0; a < 3; ++a) {
    if (!(q[a] > -1e6 && q[a] < 1e6 + geometry.dims[a])) return CurvatureSample{};
  }
  AxisFilter fx, fy, fz;
  make_axis_filter(q.x, sigma_vox_.x, radius_.x, geometry.dims.x, fx);
  make_axis_filter(q.y, sigma_vox_.y, radius_.y, geometry.dims.y, fy);
  make_axis_filter(q.z, sigma_vox_.z, radius_.z, geometry.dims.z, fz);
  const IndexJet jet = filter_at(*volume_, fx, fy, fz);
  // index = M·(world − origin) with M = voxel_from_world_: ∇_w f = Mᵀ·∇_q f and
  // ∇²_w f = Mᵀ·∇²_q f·M.
  const glm::dvec3 g = world_from_index_grad_ * jet.g;
  const glm::dmat3 h = world_from_index_grad_ * jet.h * voxel_from_world_;
  // Symmetrise against rounding.
  const glm::dmat3 hs = 0.5 * (h + glm::transpose(h));
  return curvature_from_jet(jet.f, g, hs);
}

CurvatureSample volumetric_curvature(const Volume& volume, const glm::dvec3& world,
                                     const VolumetricCurvatureOptions& options) {
  return VolumetricCurvature(volume, options).at(world);
}

CurvatureOutputs curvature_outputs(SurfaceMesh& mesh, const std::string& suffix, bool principal_curvatures,
                                   bool principal_directions) {
  auto name = [&](const char* base) { return std::string(base) + suffix; };
  auto floats = [&](const char* base) {
    return &mesh.property(ensure_vertex_property<float>(mesh, name(base).c_str())).data_vector();
  };
  auto vectors = [&](const char* base) {
    return &mesh.property(ensure_vertex_property<OpenMesh::Vec3f>(mesh, name(base).c_str())).data_vector();
  };
  CurvatureOutputs out;
  out.shape_index = floats(vertex_property::kShapeIndex);
  out.curvedness = floats(vertex_property::kCurvedness);
  if (principal_curvatures) {
    out.k1 = floats(vertex_property::kK1);
    out.k2 = floats(vertex_property::kK2);
  }
  if (principal_directions) {
    out.k1_direction = vectors(vertex_property::kK1Direction);
    out.k2_direction = vectors(vertex_property::kK2Direction);
  }
  return out;
}

void CurvatureOutputs::write(std::size_t i, double si, double cv, double kappa1, double kappa2) const {
  (*shape_index)[i] = static_cast<float>(si);
  (*curvedness)[i] = static_cast<float>(cv);
  if (k1) {
    (*k1)[i] = static_cast<float>(kappa1);
    (*k2)[i] = static_cast<float>(kappa2);
  }
}

void CurvatureOutputs::write_directions(std::size_t i, const glm::dvec3& d1, const glm::dvec3& d2) const {
  if (!k1_direction) return;
  (*k1_direction)[i] = OpenMesh::Vec3f(static_cast<float>(d1.x), static_cast<float>(d1.y), static_cast<float>(d1.z));
  (*k2_direction)[i] = OpenMesh::Vec3f(static_cast<float>(d2.x), static_cast<float>(d2.y), static_cast<float>(d2.z));
}

CurvatureReport compute_volumetric_curvature(const Volume& volume, SurfaceMesh& mesh,
                                             const VolumetricCurvatureOptions& options,
                                             Progress* progress) {
  const VolumetricCurvature evaluator(volume, options);
  const std::size_t n = mesh.n_vertices();
  for (std::size_t i = 0; i < n; ++i) {
    const auto& p = mesh.point(mesh.vertex_handle(static_cast<unsigned>(i)));
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
      throw InvalidInput(concat("volumetric curvature: vertex ", i, " (", p[0], ", ", p[1], ", ",
                                p[2], ") is not finite"));
    }
  }
  // Properties are created before the parallel pass (adding one is not thread-safe);
  // the pass then writes disjoint elements of their arrays.
  const CurvatureOutputs out = curvature_outputs(mesh, options.property_suffix, options.write_principal_curvatures,
                                                 options.write_principal_directions);
  CHECK(out.shape_index->size() == n, "property size ", out.shape_index->size(), " for ", n, " vertices");

  std::vector<std::uint8_t> undefined(n, 0);
  const SurfaceMesh& cmesh = mesh;
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, n, 512),
      [&](const tbb::blocked_range<std::size_t>& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
          const auto vh = cmesh.vertex_handle(static_cast<unsigned>(i));
          const auto& p = cmesh.point(vh);
          const CurvatureSample s = evaluator.at(glm::dvec3(p[0], p[1], p[2]));
          undefined[i] = s.defined ? 0 : 1;
          out.write(i, s.shape_index, s.curvedness, s.k1, s.k2);
          if (out.k1_direction) {
            const auto& nv = cmesh.normal(vh);
            glm::dvec3 n_vertex(nv[0], nv[1], nv[2]);
            const double len = glm::length(n_vertex);
            glm::dvec3 a(0.0), b(0.0);
            if (len > 0.0 && std::isfinite(len)) {
              n_vertex /= len;
              glm::dvec3 t = s.k1_direction - glm::dot(s.k1_direction, n_vertex) * n_vertex;
              const double tl = glm::length(t);
              a = (s.defined && tl > 1e-6) ? t / tl : any_tangent(n_vertex);
              b = glm::cross(n_vertex, a);
            } else if (s.defined) {
              a = s.k1_direction;
              b = s.k2_direction;
            }
            out.write_directions(i, a, b);
          }
        }
        if (progress) progress->advance(range.size());
      });
  CurvatureReport report;
  report.vertices = n;
  for (const std::uint8_t u : undefined) report.undefined += u;
  return report;
}

}  // namespace colonray
