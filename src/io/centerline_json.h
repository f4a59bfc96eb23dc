// The JSON file format of a centerline (features/centerline.h), docs/navigation.md.
#pragma once

#include <filesystem>

#include "features/centerline.h"

namespace colonray {

// JSON form:
//   {"space": "LPS", "units": "mm",
//    "points": [{"position": [x, y, z], "radius": r, "arc_length": s}, ...]}
// Written through AtomicOutput (the file appears whole or not at all); doubles
// round-trip exactly. Throws IoError if the file cannot be written.
void write_centerline_json(const Centerline& centerline, const std::filesystem::path& path);
// Throws IoError naming the file if it cannot be read, and InvalidInput naming the file
// if it is not JSON, or the file and the key (for example "points[3].radius") if a key is missing, has
// the wrong type, "space" is not "LPS", "units" not "mm", or arc lengths decrease.
Centerline read_centerline_json(const std::filesystem::path& path);

}  // namespace colonray
