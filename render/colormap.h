// The colour maps live below render and io (src/core/colormap.h), so writing a legend
// image needs no renderer; the shaders include them through this header.
#pragma once

#include "src/core/colormap.h"
