// Volumetric shape index and curvedness (Yoshida & Näppi 2001, Yoshida et al. 2002; thesis
// §3.1.2 and §6.2), evaluated at arbitrary world points — the mesh vertices, or the hits
// of the implicit ray path — rather than over the whole volume.
//
// Conventions (DESIGN.md, binding): world LPS millimetres, HU values; the surface normal
// points into the lumen, n = −∇f/|∇f|; a principal curvature is positive where the surface
// bends away from the lumen-side viewer like a cap (a polyp); k1 ≥ k2;
//   SI = 1/2 + (1/π)·atan2(k1 + k2, k1 − k2) ∈ [0, 1]   (cup 0, rut 0.25, saddle 0.5,
//                                                          ridge 0.75, cap 1),
//   CV = sqrt((k1² + k2²)/2) in mm⁻¹.
// From the Gaussian-smoothed volume f (scale σ) with gradient g and Hessian Hs, both in
// physical units (HU/mm, HU/mm²):
//   H = −(|g|²·tr(Hs) − gᵀ·Hs·g) / (2|g|³),  K = gᵀ·adj(Hs)·g / |g|⁴,
//   k1,2 = H ± sqrt(max(H² − K, 0)).
// A tissue sphere of radius R seen from the air gives k1 = k2 = 1/R, SI 1, CV 1/R; the
// inside of an air tube SI 0.25.
//
// How f and its derivatives are obtained (a choice, and why). f is the convolution of the
// samples with a Gaussian of σ mm, f(q) = Σ_n V[n] G_σ(q − n), and its first and second
// derivatives are evaluated directly at the point by separable Gaussian-derivative
// filters on the raw samples (per axis: G, G′, G″ of σ/spacing voxels, truncated at 4σ).
// Smoothing the whole volume first (features/gaussian_smooth.h) and differencing would
// cost three full passes over ~10⁸ voxels for ~10⁶ surface points and add the error of
// finite differences on top of σ; the point filters cost ~(8σ/spacing)³ reads per point
// (about 2000 for σ = 1 mm on 0.7 × 0.7 × 1.0 mm) and are exact derivatives of f. The
// discrete 1D filters are moment-normalised (Σw = 1; Σw′ = 0, Σw′·x = 1; Σw″ = 0, Σw″·x = 0,
// Σw″·x² = 2), so constant, linear and quadratic profiles along an axis are differentiated
// exactly whatever the sub-voxel position; mixed terms keep the sampled Gaussian's ripple,
// 2·exp(−2π²s²) for s = σ/spacing voxels: 1.4e-2 at s = 0.5, 1.3e-4 at 0.7, 5e-9 at 1.
// The kernel is separable along the index axes with
// σ/spacing voxels per axis, which is the isotropic σ mm Gaussian in world space for any
// anisotropic spacing and any orthonormal direction matrix (all DICOM/ITK geometries);
// gradient and Hessian are mapped to world space through the full direction matrix.
// Outside the grid the border samples are repeated (as gaussian_smooth does).
//
// Bias of σ. f's level set through the point is what is measured, not the raw
// iso-surface: for spheres and cylinders (any σ) it is exactly the sphere or cylinder
// through the point, so there is no bias; where the curvature varies along the surface
// the smoothing perturbs the level set by about σ²·ΔH, a relative curvature change of
// order σ²/(2R²), under 1 % for σ = 1 mm at R = 8 mm (tests/test_shape_index.cpp measures
// a median curvedness error of 0.2 % on a torus with an 8 mm tube and 0.4 % on an
// ellipsoid, against the exact curvature of the level set through each vertex). Keep σ
// well below the radii of interest.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "meshing/surface_mesh.h"
#include "src/core/volume.h"

namespace colonray {

class Progress;

// Below this curvedness (mm⁻¹, a radius of curvature of 1 km) a point is planar: the
// shape index is undefined there (any rounding would pick an arbitrary angle), and is
// reported as 0.5 with curvedness 0, as DESIGN.md defines for planar points.
inline constexpr double kPlanarCurvedness = 1e-6;
// Below this gradient magnitude (HU/mm) there is no surface direction: the sample is
// undefined and gets the planar values (SI 0.5, CV 0, k1 = k2 = 0).
inline constexpr double kMinCurvatureGradient = 1e-9;

// SI from principal curvatures (either order; they are sorted first). Finite and in
// [0, 1] for finite input; 0.5 for a planar point (CV < kPlanarCurvedness).
double shape_index(double k1, double k2);
// CV = sqrt((k1² + k2²)/2), mm⁻¹ for curvatures in mm⁻¹.
double curvedness(double k1, double k2);

struct VolumetricCurvatureOptions {
  // Scale of the Gaussian, mm, the same along every axis. Must be finite, at least half
  // the largest spacing (coarser filters alias) and at most 16 × the smallest spacing
  // (beyond that, smooth the volume once and use a smaller σ).
  double sigma_mm = 1.0;
  // compute_volumetric_curvature writes k1 and k2 as well as shape_index and curvedness.
  bool write_principal_curvatures = true;
  // ... and k1_direction, k2_direction (OpenMesh::Vec3f, unit, tangent).
  bool write_principal_directions = false;
  // Appended to every property name ("_volume" gives "shape_index_volume", ...), so the
  // volumetric and mesh estimates can live side by side; empty: the names of
  // meshing/surface_mesh.h, which shaders and exports read by default.
  std::string property_suffix{};
};

// Curvature of the smoothed field's level set through one point.
struct CurvatureSample {
  // False where the gradient vanished (|g| <= kMinCurvatureGradient) or the samples
  // around the point are not finite: then k1 = k2 = 0, SI 0.5, CV 0 and the normal and
  // directions are zero.
  bool defined = false;
  double k1 = 0.0;           // mm⁻¹, k1 >= k2
  double k2 = 0.0;           // mm⁻¹
  double shape_index = 0.5;  // [0, 1]
  double curvedness = 0.0;   // mm⁻¹, >= 0
  glm::dvec3 normal{0.0};    // unit, into the lumen: −g/|g|
  // Unit tangents (eigenvectors of the shape operator in the tangent plane), with
  // (k1_direction, k2_direction, normal) right-handed. At umbilic and planar points any
  // tangent pair is principal; a fixed one (from the normal alone) is returned.
  glm::dvec3 k1_direction{0.0};
  glm::dvec3 k2_direction{0.0};
  double value = 0.0;        // f at the point, HU
  glm::dvec3 gradient{0.0};  // ∇f, HU/mm (world)
  glm::dmat3 hessian{0.0};   // ∇²f, HU/mm² (world), symmetric
};

// The evaluator behind volumetric_curvature(): the options checked and the geometry
// prepared once, then any number of points from any number of threads (the implicit ray
// path calls at() per hit). Holds a reference: `volume` must outlive it.
class VolumetricCurvature {
 public:
  // Throws InvalidInput if the volume is empty, sigma_mm is not finite or outside
  // [0.5 × largest spacing, 16 × smallest spacing] (the message names σ and the spacing).
  VolumetricCurvature(const Volume& volume, const VolumetricCurvatureOptions& options = {});

  // Curvature at a world point (LPS mm). Thread-safe, allocates nothing. Throws
  // InvalidInput if the point is not finite.
  CurvatureSample at(const glm::dvec3& world) const;

  const Volume& volume() const { return *volume_; }
  double sigma_mm() const { return sigma_mm_; }

 private:
  const Volume* volume_;
  double sigma_mm_;
  glm::dvec3 sigma_vox_{1.0};              // σ / spacing per index axis
  glm::ivec3 radius_{0};                   // ceil(4σ) in voxels per axis
  glm::dmat3 voxel_from_world_{1.0};       // (direction · diag(spacing))⁻¹
  glm::dmat3 world_from_index_grad_{1.0};  // its transpose: world gradient from index gradient
};

// One point; see VolumetricCurvature (build one evaluator when evaluating many points).
// Throws InvalidInput as VolumetricCurvature and VolumetricCurvature::at do.
CurvatureSample volumetric_curvature(const Volume& volume, const glm::dvec3& world,
                                     const VolumetricCurvatureOptions& options = {});

// How a curvature pass over a mesh went.
struct CurvatureReport {
  std::size_t vertices = 0;
  // Vertices that got the planar values because the estimate was undefined there (zero
  // gradient, non-finite samples; for the mesh estimate also too few neighbours). Counted,
  // never hidden: the caller reports them.
  std::size_t undefined = 0;
};

// The vertex property arrays a curvature pass writes (the volumetric and the mesh
// estimate write the same ones). Made before the parallel pass, because adding an
// OpenMesh property is not thread-safe; the pass then writes disjoint elements. k1/k2 and
// the directions are null unless asked for.
struct CurvatureOutputs {
  std::vector<float>* shape_index = nullptr;
  std::vector<float>* curvedness = nullptr;
  std::vector<float>* k1 = nullptr;
  std::vector<float>* k2 = nullptr;
  std::vector<OpenMesh::Vec3f>* k1_direction = nullptr;
  std::vector<OpenMesh::Vec3f>* k2_direction = nullptr;

  // Shape index, curvedness and (where kept) the principal curvatures of vertex i.
  void write(std::size_t i, double si, double cv, double kappa1, double kappa2) const;
  // The principal directions of vertex i, where kept.
  void write_directions(std::size_t i, const glm::dvec3& d1, const glm::dvec3& d2) const;
};

// Creates (ensure_vertex_property: persistent) the float properties shape_index and
// curvedness, k1 and k2 if `principal_curvatures`, the Vec3f properties k1_direction and
// k2_direction if `principal_directions` (names from meshing/surface_mesh.h plus
// `suffix`), sized for every vertex.
CurvatureOutputs curvature_outputs(SurfaceMesh& mesh, const std::string& suffix, bool principal_curvatures,
                                   bool principal_directions);

// Evaluates the volumetric curvature at every vertex of `mesh` (world LPS mm, the volume's
// frame) and writes the float vertex properties shape_index and curvedness, k1 and k2 if
// options.write_principal_curvatures, and the OpenMesh::Vec3f properties k1_direction and
// k2_direction if options.write_principal_directions (names from meshing/surface_mesh.h
// plus options.property_suffix; created with ensure_vertex_property, i.e. persistent).
// Directions are projected into the tangent plane of the mesh's vertex normal and
// re-orthonormalised, so they are unit and tangent to the exported surface; where the
// sample is undefined they are a fixed tangent pair of the vertex normal (zero if that
// normal is zero too). Runs in parallel over vertices; the result is identical for any
// thread count. `progress` (may be null) advances by one unit per vertex. Throws
// InvalidInput as VolumetricCurvature does, or if a vertex is not finite (naming it).
CurvatureReport compute_volumetric_curvature(const Volume& volume, SurfaceMesh& mesh,
                                             const VolumetricCurvatureOptions& options = {},
                                             Progress* progress = nullptr);

}  // namespace colonray
