// Read-only views of images in memory: what the image writers (src/io/image_io.h) take,
// so writing a file needs no renderer. A view borrows its pixels; the owner (a render's
// Film, a legend, a comparison's difference image) must outlive it.
#pragma once

#include <span>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>

namespace colonray {

// Linear RGB, width × height pixels, row 0 at the top, x fastest.
struct RgbImageView {
  int width = 0;
  int height = 0;
  std::span<const glm::vec3> linear_rgb;
};

// One named float channel of width × height values, laid out as RgbImageView.
struct ChannelView {
  std::string_view name;
  std::span<const float> values;
};

// Several channels of one size (the AOVs of a render).
struct ChannelsView {
  int width = 0;
  int height = 0;
  std::vector<ChannelView> channels;
};

}  // namespace colonray
