#include "render/film.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "src/core/errors.h"

namespace colonray {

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
  } else if (aov == "probe_depth") {
    add_channel("probe_depth", std::numeric_limits<float>::quiet_NaN());
  } else if (aov == "normal" || aov == "position") {
    for (const char* axis : {".x", ".y", ".z"}) add_channel(std::string(aov) + axis, 0.0f);
  } else {
    add_channel(aov, 0.0f);
  }
}

ChannelsView Film::channels_view() const {
  ChannelsView view{width_, height_, {}};
  for (const FilmChannel& c : channels_) view.channels.push_back({c.name, c.data});
  return view;
}

}  // namespace colonray
