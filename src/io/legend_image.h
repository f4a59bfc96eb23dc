// A colour-map legend (src/core/colormap.h, make_legend) as a labelled PNG: the title above
// the bar, the tick labels under the tick marks, drawn with OpenImageIO's text rendering
// (DejaVu Sans from Debian's fonts-dejavu-core), like src/io/plot.h.
#pragma once

#include <filesystem>
#include <string>

#include "src/core/colormap.h"

namespace colonray {

// Writes `legend` (linear RGB, sRGB-encoded on output) with a white margin of
// kLegendMargin pixels left and right, the title in a band above and the labels in a band
// below, as an 8-bit PNG through AtomicOutput. Throws IoError if the file cannot be
// written or the font is missing, InvalidInput for an empty legend.
inline constexpr int kLegendMargin = 32;
void write_legend_png(const std::filesystem::path& path, const LegendImage& legend, const std::string& title);

}  // namespace colonray
