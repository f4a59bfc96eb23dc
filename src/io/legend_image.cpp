#include "src/io/legend_image.h"

#include <algorithm>
#include <cmath>

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include "src/core/atomic_file.h"
#include "src/core/errors.h"

namespace colonray {

namespace IBA = OIIO::ImageBufAlgo;

namespace {

constexpr const char* kFont = "DejaVuSans";
constexpr int kTitleBand = 28;
constexpr int kLabelBand = 24;

float encode_srgb(float linear) {
  const float c = std::clamp(linear, 0.0f, 1.0f);
  return c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
}

}  // namespace

void write_legend_png(const std::filesystem::path& path, const LegendImage& legend, const std::string& title) {
  if (legend.width <= 0 || legend.height <= 0 ||
      legend.linear_rgb.size() != static_cast<std::size_t>(legend.width) * static_cast<std::size_t>(legend.height)) {
    throw InvalidInput(concat(path.string(), ": the legend is empty or its pixels do not match its size"));
  }
  const int w = legend.width + 2 * kLegendMargin;
  const int h = kTitleBand + legend.height + kLabelBand;
  OIIO::ImageBuf buf(OIIO::ImageSpec(w, h, 3, OIIO::TypeDesc::FLOAT));
  const float white[3] = {1.0f, 1.0f, 1.0f};
  const float ink[3] = {0.1f, 0.1f, 0.1f};
  IBA::fill(buf, white);
  for (int y = 0; y < legend.height; ++y) {
    for (int x = 0; x < legend.width; ++x) {
      const glm::vec3 c = legend.linear_rgb[static_cast<std::size_t>(y) * legend.width + x];
      const float srgb[3] = {encode_srgb(c.r), encode_srgb(c.g), encode_srgb(c.b)};
      buf.setpixel(x + kLegendMargin, y + kTitleBand, srgb, 3);
    }
  }
  const auto draw = [&](int x, int y, const std::string& s, int size, IBA::TextAlignX ax) {
    if (!IBA::render_text(buf, x, y, s, size, kFont, ink, ax, IBA::TextAlignY::Center)) {
      throw IoError(concat(path.string(), ": cannot draw text (is the DejaVu font installed?): ", OIIO::geterror()));
    }
  };
  draw(kLegendMargin, kTitleBand / 2, title, 15, IBA::TextAlignX::Left);
  for (const LegendTick& t : legend.ticks) {
    draw(t.x + kLegendMargin, kTitleBand + legend.height + kLabelBand / 2, t.label, 13, IBA::TextAlignX::Center);
  }
  AtomicOutput out(path);
  if (!buf.write(out.temp_path().string(), OIIO::TypeDesc::UINT8)) {
    throw IoError(concat(path.string(), ": cannot write the legend: ", buf.geterror()));
  }
  out.commit();
}

}  // namespace colonray
