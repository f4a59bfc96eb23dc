// The volume most benchmarks run on: the built-in `full` phantom (512 x 512 x 450 at
// 0.7 x 0.7 x 1.0 mm, the size of a clinical scan), seed 1, generated once per program
// (about 10 s on 2 cores).
#pragma once

#include "src/core/volume.h"
#include "src/phantom/phantom.h"

namespace colonray {

inline const Volume& full_phantom_volume() {
  static const Volume volume = [] {
    PhantomParams params;
    params.size = PhantomSize::kFull;
    params.seed = 1;
    return make_phantom(params).volume;
  }();
  return volume;
}

}  // namespace colonray
