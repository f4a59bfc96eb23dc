#include "render/film.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "src/core/errors.h"

namespace colonray {

float linear_to_srgb(float linear) {
  if (!std::isfinite(linear)) return 0.0f;
  const float c = std::clamp(linear, 0.0f, 1.0f);
  return c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
}

Film::Film(int width, int height) : width_(width), height_(height) {
  constexpr int kMaxSide = 16384;
  if (width <= 0 || height <= 0 || width > kMaxSide || height > kMaxSide) {
    throw InvalidInput(concat("image size ", width, " x ", height,
                              " is not allowed; expected 1 to ", kMaxSide, " pixels a side"));
  }
  color_.assign(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), glm::vec3(0.0f));
}

int Film::add_channel(std::string_view name, float fill) {
  if (const int existing = find_channel(name); existing >= 0) return existing;
  channels_.push_back({std::string(name), std::vector<float>(color_.size(), fill)});
  return static_cast<int>(channels_.size()) - 1;
}

int Film::find_channel(std::string_view name) const {
  for (std::size_t i = 0; i < channels_.size(); ++i) {
    if (channels_[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

void Film::add_aov(std::string_view aov) {
  if (aov == "depth") {
    add_channel("depth", std::numeric_limits<float>::infinity());
  } else if (aov == "normal" || aov == "position") {
    for (const char* axis : {".x", ".y", ".z"}) add_channel(std::string(aov) + axis, 0.0f);
  } else {
    add_channel(aov, 0.0f);
  }
}

}  // namespace colonray
