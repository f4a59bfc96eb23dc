// The primary-ray integrator: one frame from a camera, a tracer and a shader.
//
// The image is cut into square tiles rendered in parallel (TBB); each tile is traced
// in 4 x 4 pixel blocks, one 16-ray batch a block, so the mesh path traces coherent
// rtcIntersect16 packets. Block boundaries are fixed by the image, not by the
// scheduler, and shaders seed per pixel, so every pixel is identical for any number of
// threads.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "render/camera.h"
#include "render/film.h"
#include "render/shading.h"
#include "render/tracer.h"

namespace colonray {

class CancelFlag;
class Progress;

// Where a frame's time went, summed over worker threads (CPU seconds): tracing primary
// rays (tracer.intersect) and shading hits (shader.shade, including any shadow or AO
// rays the shader traces).
struct RenderStats {
  double trace_seconds = 0.0;
  double shade_seconds = 0.0;
  std::size_t rays = 0;  // primary rays traced
  std::size_t hits = 0;
};

struct RenderSettings {
  // Tile side in pixels: a positive multiple of 4 (the block size). 16 keeps a tile's
  // 16 packets in cache and gives a 1024² frame 4096 tiles to balance.
  int tile_size = 16;
  // Polled once a tile when set: a requested cancellation stops the frame with
  // Interrupted (src/core/cancel.h); the film is then incomplete and must be dropped.
  const CancelFlag* cancel = nullptr;
  // When set (width × height entries, row-major like the film): only pixels whose entry
  // is non-zero are traced and shaded; the others are written as misses (background,
  // miss AOVs). A pixel renders exactly as in the full frame, so a progressive
  // reference can refine only the pixels that still need samples.
  const std::vector<std::uint8_t>* pixel_mask = nullptr;
};

// Renders `camera` into `film`: colour (the shader's background where the ray misses or
// the camera has no ray) and the AOV channels the film has (Film::add_aov):
//   "depth"            t, mm along the unit primary ray; +inf on a miss or no ray;
//   "normal.x/y/z"     world shading normal as the tracer stores it (into the lumen,
//                      not flipped towards the viewer); 0 on a miss;
//   "position.x/y/z"   world hit position, mm; 0 on a miss;
//   "ao"               the shader's unoccluded fraction (ShadingPoint::ao_out), 1 where
//                      the shader computes no AO, 0 on a miss;
//   "shadow"           the fraction of the shader's lights whose shadow ray is not
//                      blocked (ShadingPoint::shadow_out), 1 without shadows, 0 on a miss;
//   "probe_depth"      the depth (mm behind the hit) a behind-the-wall probe found
//                      (ShadingPoint::probe_depth_out); NaN where the shader probes
//                      nothing or its probe finds nothing, and on a miss.
// Pixel (x, y) uses the ray through its centre (x + 0.5, y + 0.5); row 0 is the top.
// `progress`, if given, advances by each tile's pixel count (create it with a total of
// width × height). `stats`, if given, receives the time split (measured per 4 x 4
// block, a few tens of nanoseconds each). Throws InvalidInput if the film size differs from the camera's or
// settings.tile_size is not a positive multiple of 4 or a pixel mask has another size; exceptions from the tracer or the
// shader propagate.
void render_frame(const Camera& camera, const SurfaceTracer& tracer, const Shader& shader,
                  const ShadingServices& services, Film& film, const RenderSettings& settings,
                  Progress* progress = nullptr, RenderStats* stats = nullptr);

}  // namespace colonray
