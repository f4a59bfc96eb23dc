// Precomputed ambient occlusion (thesis §5.2.2: "a light-independent technique which
// allows it to be pre-calculated"): the AO of render/ambient_occlusion.h evaluated once
// per mesh vertex and stored as the float vertex property vertex_property::kAmbientOcclusion
// ("ao", [0, 1], 1 = open), which the mesh path interpolates at hits with the
// barycentrics (Attribute::kAmbientOcclusion) and `colonray mesh --attributes ao` exports.
//
// Each vertex samples the dome of its vertex normal (the shading and the geometric
// normal at a vertex), from vertex + offset · normal, seeded by (seed, vertex index), so
// the result does not depend on the thread count. A vertex whose normal is zero or not
// finite uses the normalised sum of its faces' normals; one with neither gets 1.
#pragma once

#include <cstdint>

#include "meshing/surface_mesh.h"
#include "render/ambient_occlusion.h"
#include "render/tracer.h"

namespace colonray {

class Progress;

// Writes (adding it if needed) the "ao" vertex property of `mesh`, tracing through
// `tracer` (normally a MeshTracer of the same mesh). `progress` advances by one a vertex.
void bake_vertex_ao(SurfaceMesh& mesh, const SurfaceTracer& tracer, const AoSampler& sampler,
                    std::uint64_t seed, Progress* progress = nullptr);

}  // namespace colonray
