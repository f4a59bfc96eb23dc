#include "src/io/plot.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include "src/core/atomic_file.h"
#include "src/core/errors.h"

namespace colonray {

namespace fs = std::filesystem;
namespace IBA = OIIO::ImageBufAlgo;

namespace {

constexpr const char* kFont = "DejaVuSans";

std::string format_tick(double v, bool log_axis) {
  std::ostringstream out;
  const double value = log_axis ? std::pow(10.0, v) : v;
  out << std::setprecision(4) << value;
  return out.str();
}

void text(OIIO::ImageBuf& buf, int x, int y, const std::string& s, int size, IBA::TextAlignX ax,
          IBA::TextAlignY ay, const fs::path& path) {
  const float black[3] = {0.1f, 0.1f, 0.1f};
  if (!IBA::render_text(buf, x, y, s, size, kFont, black, ax, ay)) {
    throw IoError(concat(path.string(), ": cannot draw text (is the DejaVu font installed?): ", OIIO::geterror()));
  }
}

}  // namespace

void write_plot(const fs::path& path, const PlotSpec& spec) {
  // Data range in plot coordinates (log10 where asked).
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  auto to_plot = [&](glm::dvec2 p, glm::dvec2& out) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) return false;
    if ((spec.log_x && p.x <= 0) || (spec.log_y && p.y <= 0)) return false;
    out = {spec.log_x ? std::log10(p.x) : p.x, spec.log_y ? std::log10(p.y) : p.y};
    return true;
  };
  for (const PlotSeries& s : spec.series) {
    for (const glm::dvec2& p : s.points) {
      glm::dvec2 q;
      if (!to_plot(p, q)) continue;
      x0 = std::min(x0, q.x);
      x1 = std::max(x1, q.x);
      y0 = std::min(y0, q.y);
      y1 = std::max(y1, q.y);
    }
  }
  if (!std::isfinite(x0)) throw InvalidInput(concat(path.string(), ": the plot has no point to draw"));
  const std::vector<double> xt = nice_ticks(x0, x1), yt = nice_ticks(y0, y1);
  x0 = std::min(x0, xt.front());
  x1 = std::max(x1, xt.back());
  y0 = std::min(y0, yt.front());
  y1 = std::max(y1, yt.back());
  if (!(x1 > x0)) x1 = x0 + 1.0;
  if (!(y1 > y0)) y1 = y0 + 1.0;

  const int w = spec.width, h = spec.height;
  const int left = 90, right = 30, top = 50, bottom = 70;
  OIIO::ImageBuf buf(OIIO::ImageSpec(w, h, 3, OIIO::TypeDesc::FLOAT));
  const float white[3] = {1.0f, 1.0f, 1.0f};
  const float grid[3] = {0.88f, 0.88f, 0.88f};
  const float axis[3] = {0.2f, 0.2f, 0.2f};
  IBA::fill(buf, white);
  auto px = [&](double x) { return left + static_cast<int>(std::lround((x - x0) / (x1 - x0) * (w - left - right))); };
  auto py = [&](double y) { return h - bottom - static_cast<int>(std::lround((y - y0) / (y1 - y0) * (h - top - bottom))); };
  for (double t : xt) {
    IBA::render_line(buf, px(t), top, px(t), h - bottom, grid);
    text(buf, px(t), h - bottom + 20, format_tick(t, spec.log_x), 14, IBA::TextAlignX::Center, IBA::TextAlignY::Center, path);
  }
  for (double t : yt) {
    IBA::render_line(buf, left, py(t), w - right, py(t), grid);
    text(buf, left - 8, py(t), format_tick(t, spec.log_y), 14, IBA::TextAlignX::Right, IBA::TextAlignY::Center, path);
  }
  IBA::render_box(buf, left, top, w - right, h - bottom, axis, false);
  text(buf, w / 2, 28, spec.title, 18, IBA::TextAlignX::Center, IBA::TextAlignY::Center, path);
  text(buf, (left + w - right) / 2, h - 20, spec.x_label + (spec.log_x ? " (log scale)" : ""), 15,
       IBA::TextAlignX::Center, IBA::TextAlignY::Center, path);
  text(buf, 8, top - 14, spec.y_label + (spec.log_y ? " (log scale)" : ""), 15, IBA::TextAlignX::Left,
       IBA::TextAlignY::Center, path);

  int legend_y = top + 18;
  for (const PlotSeries& s : spec.series) {
    const float c[3] = {s.color.r, s.color.g, s.color.b};
    bool have_previous = false;
    int prev_x = 0, prev_y = 0;
    for (std::size_t i = 0; i < s.points.size(); ++i) {
      glm::dvec2 q;
      if (!to_plot(s.points[i], q)) continue;
      const int x = px(q.x), y = py(q.y);
      if (s.lines && have_previous) IBA::render_line(buf, prev_x, prev_y, x, y, c);
      IBA::render_box(buf, x - 3, y - 3, x + 3, y + 3, c, true);
      if (i < s.labels.size() && !s.labels[i].empty()) {
        text(buf, x + 7, y - 7, s.labels[i], 12, IBA::TextAlignX::Left, IBA::TextAlignY::Center, path);
      }
      have_previous = true;
      prev_x = x;
      prev_y = y;
    }
    if (!s.name.empty()) {
      IBA::render_box(buf, w - right - 200, legend_y - 5, w - right - 190, legend_y + 5, c, true);
      text(buf, w - right - 182, legend_y, s.name, 13, IBA::TextAlignX::Left, IBA::TextAlignY::Center, path);
      legend_y += 20;
    }
  }

  AtomicOutput out(path);
  if (!buf.write(out.temp_path().string(), OIIO::TypeDesc::UINT8)) {
    throw IoError(concat(path.string(), ": cannot write the plot: ", buf.geterror()));
  }
  out.commit();
}

}  // namespace colonray
