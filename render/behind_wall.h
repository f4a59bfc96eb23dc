// Behind-the-wall probes and shaders (thesis §5.3, §6.3, §6.4.1, §3.3.3): what the CT
// volume holds behind the colon surface, shown on the wall.
//
// These read the HU volume (ShadingServices::volume) from the hit, so they work on both
// ray paths and with every camera (the march follows the primary ray, whichever camera
// made it). Units: mm and HU; directions are world LPS unit vectors; N is the hit's
// shading normal, which points into the lumen, so −N points into the tissue.
//
// The lighting the shaders compose is render/lit_wall_shader.h. This header gathers the
// pieces: the probes (render/behind_wall_probes.h), the transfer function
// (render/transfer_function.h), the depth shaders (render/depth_shaders.h), the
// transparency shader (render/transparency_shader.h) and the magic lens
// (render/magic_lens.h).
#pragma once

#include "render/behind_wall_probes.h"
#include "render/depth_shaders.h"
#include "render/lit_wall_shader.h"
#include "render/magic_lens.h"
#include "render/transfer_function.h"
#include "render/transparency_shader.h"
