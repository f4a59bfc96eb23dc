// The depth shaders behind the wall: threshold projection (thesis §5.3.1) and wall
// thickness (§6.3), a depth probed along −N shown as a colour map on the lit wall.
#pragma once

#include <cstddef>

#include "meshing/surface_mesh.h"
#include "render/colormap.h"
#include "render/lit_wall_shader.h"
#include "render/phong_shader.h"
#include "render/shading.h"
#include "src/core/volume.h"

namespace colonray {

// Shaders. Each needs ShadingServices::volume at shade time (InternalError without it).
// Each writes the depth its probe found to ShadingPoint::probe_depth_out when asked: the
// threshold depth, the wall thickness (only where the wall ends within max_depth), the
// composite's depth_mm; nothing where the probe finds nothing.

// Colour maps of the depth shaders (render/colormap.h): sequential, 0 mm … max_mm.
// Threshold depth: shallow dark red → deep light yellow (ColorBrewer YlOrRd reversed):
// tissue close to the wall stands out. Wall thickness: thin light grey-green → thick
// through green, red and blue (the colours of figure 6.6).
Colormap threshold_depth_colormap(double max_mm);
Colormap wall_thickness_colormap(double max_mm);

struct ThresholdProjectionParams {
  double threshold_hu = 40.0;  // the thesis's muscle value
  double max_depth_mm = 6.0;
  double step_mm = 0.25;
  float strength = 0.85f;      // C = mix(wall, map(depth), strength); wall where none found
};

class ThresholdProjectionShader final : public WallColorShader {
 public:
  // Throws InvalidInput for non-positive/non-finite lengths or a strength outside [0, 1].
  ThresholdProjectionShader(const ThresholdProjectionParams& params, const PhongShader& base);
  WallLook look(const ShadingPoint& point, const ShadingServices& services) const override;
  const Colormap& colormap() const { return colormap_; }

 private:
  ThresholdProjectionParams params_;
  Colormap colormap_;
};

struct WallThicknessParams {
  double threshold_hu = -30.0;  // between wall (~40 HU) and fat (~−100 HU)
  double max_depth_mm = 15.0;
  double step_mm = 0.1;
  double colormap_max_mm = 8.0;
  float strength = 0.85f;       // as ThresholdProjectionParams
};

// The same probe per vertex: writes `wall_thickness` (float, mm) on every vertex of `mesh`,
// probing the HU volume from the vertex along −normal (the mesh's normals point into the
// lumen) as WallThicknessShader does at a hit, max_depth_mm where the wall does not end
// within it. Returns the number of such vertices. Throws InvalidInput for the parameters
// WallThicknessShader rejects. Parallel over vertices; deterministic.
std::size_t compute_wall_thickness(const Volume& hu_volume, SurfaceMesh& mesh, const WallThicknessParams& params);

class WallThicknessShader final : public WallColorShader {
 public:
  WallThicknessShader(const WallThicknessParams& params, const PhongShader& base);
  WallLook look(const ShadingPoint& point, const ShadingServices& services) const override;
  const Colormap& colormap() const { return colormap_; }

 private:
  WallThicknessParams params_;
  Colormap colormap_;
};

}  // namespace colonray
