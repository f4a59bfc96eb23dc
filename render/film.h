// The film: linear RGB colour plus optional named float channels (AOVs).
//
// AOV channel names are those of the EXR file (DESIGN.md): "depth" (mm along the unit
// ray from the camera position, +inf on a miss), "normal.x/y/z" (world shading
// normal), "position.x/y/z" (world mm); later stages add more ("ao", ...).
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>

#include "src/core/colormap.h"  // linear_to_srgb
#include "src/core/image_view.h"

namespace colonray {

struct FilmChannel {
  std::string name;
  std::vector<float> data;  // one value a pixel, row 0 at the top
};

class Film {
 public:
  // Throws InvalidInput unless both sizes are positive and the pixel count fits memory
  // limits (at most 16384 x 16384).
  Film(int width, int height);

  int width() const { return width_; }
  int height() const { return height_; }
  std::size_t pixel_count() const { return color_.size(); }
  std::size_t pixel_index(int x, int y) const {
    return static_cast<std::size_t>(y) * static_cast<std::size_t>(width_) +
           static_cast<std::size_t>(x);
  }

  std::vector<glm::vec3>& color() { return color_; }
  const std::vector<glm::vec3>& color() const { return color_; }

  // Adds a channel filled with `fill` (or returns the existing one's index).
  int add_channel(std::string_view name, float fill = 0.0f);
  // Index of the channel, or -1.
  int find_channel(std::string_view name) const;
  FilmChannel& channel(int index) { return channels_.at(static_cast<std::size_t>(index)); }
  const FilmChannel& channel(int index) const { return channels_.at(static_cast<std::size_t>(index)); }
  const std::vector<FilmChannel>& channels() const { return channels_; }
  // Views for the image writers (src/io/image_io.h); valid while the film lives unchanged.
  RgbImageView color_view() const { return {width_, height_, color_}; }
  ChannelsView channels_view() const;

  // Adds the channels of a named AOV group: "depth" (depth), "normal" (normal.x/y/z),
  // "position" (position.x/y/z), or any other name as one scalar channel. Depth starts
  // at +inf, everything else at 0.
  void add_aov(std::string_view aov);

 private:
  int width_ = 0;
  int height_ = 0;
  std::vector<glm::vec3> color_;
  std::vector<FilmChannel> channels_;
};

}  // namespace colonray
