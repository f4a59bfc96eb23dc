#include "src/study/svg_plot.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <iomanip>
#include <sstream>

namespace colonray::study {

namespace {

std::string escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else out += c;
  }
  return out;
}

std::vector<double> ticks(double lo, double hi) {
  const double span = hi - lo;
  const double raw = span / 5.0;
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  double step = power;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * power;
    if (span / step <= 6.0) break;
  }
  std::vector<double> out;
  for (double t = std::ceil(lo / step) * step; t <= hi + 1e-9 * span; t += step) out.push_back(std::abs(t) < 1e-12 * step ? 0.0 : t);
  return out;
}

std::string num(double v) {
  std::ostringstream out;
  out << std::setprecision(4) << v;
  return out.str();
}

}  // namespace

std::string svg_plot(const SvgPlot& plot) {
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const SvgSeries& s : plot.series) {
    for (const glm::dvec2& p : s.points) {
      if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;
      x0 = std::min(x0, p.x);
      x1 = std::max(x1, p.x);
      y0 = std::min(y0, p.y);
      y1 = std::max(y1, p.y);
    }
  }
  if (!std::isfinite(x0)) return {};
  auto widen = [](double& lo, double& hi) {
    if (hi - lo <= 1e-12 * std::max(1.0, std::abs(hi))) {
      const double pad = std::max(std::abs(hi) * 0.1, 1e-3);
      lo -= pad;
      hi += pad;
    } else {
      const double pad = 0.05 * (hi - lo);
      lo -= pad;
      hi += pad;
    }
  };
  widen(x0, x1);
  widen(y0, y1);
  const double left = 70, right = 170, top = 34, bottom = 50;
  const double w = plot.width - left - right;
  const double h = plot.height - top - bottom;
  auto sx = [&](double x) { return left + (x - x0) / (x1 - x0) * w; };
  auto sy = [&](double y) { return top + h - (y - y0) / (y1 - y0) * h; };
  std::ostringstream out;
  out << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << plot.width << "\" height=\"" << plot.height
      << "\" font-family=\"sans-serif\" font-size=\"12\">";
  out << "<text x=\"" << plot.width / 2 << "\" y=\"20\" text-anchor=\"middle\" font-size=\"14\">" << escape(plot.title)
      << "</text>";
  out << "<rect x=\"" << left << "\" y=\"" << top << "\" width=\"" << w << "\" height=\"" << h
      << "\" fill=\"none\" stroke=\"#333\"/>";
  for (double t : ticks(x0, x1)) {
    out << "<line x1=\"" << sx(t) << "\" y1=\"" << top << "\" x2=\"" << sx(t) << "\" y2=\"" << top + h
        << "\" stroke=\"#ddd\"/><text x=\"" << sx(t) << "\" y=\"" << top + h + 16 << "\" text-anchor=\"middle\">"
        << num(t) << "</text>";
  }
  for (double t : ticks(y0, y1)) {
    out << "<line x1=\"" << left << "\" y1=\"" << sy(t) << "\" x2=\"" << left + w << "\" y2=\"" << sy(t)
        << "\" stroke=\"#ddd\"/><text x=\"" << left - 6 << "\" y=\"" << sy(t) + 4 << "\" text-anchor=\"end\">"
        << num(t) << "</text>";
  }
  out << "<text x=\"" << left + w / 2 << "\" y=\"" << plot.height - 12 << "\" text-anchor=\"middle\">"
      << escape(plot.x_label) << "</text>";
  out << "<text transform=\"translate(16," << top + h / 2 << ") rotate(-90)\" text-anchor=\"middle\">"
      << escape(plot.y_label) << "</text>";
  int row = 0;
  for (const SvgSeries& s : plot.series) {
    std::ostringstream points;
    for (const glm::dvec2& p : s.points) {
      if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;
      points << sx(p.x) << "," << sy(p.y) << " ";
      out << "<circle cx=\"" << sx(p.x) << "\" cy=\"" << sy(p.y) << "\" r=\"3\" fill=\"" << s.color << "\"/>";
    }
    if (s.lines) {
      out << "<polyline fill=\"none\" stroke=\"" << s.color << "\" stroke-width=\"1.5\" points=\"" << points.str()
          << "\"/>";
    }
    const double ly = top + 14 + 18 * row++;
    out << "<rect x=\"" << left + w + 12 << "\" y=\"" << ly - 9 << "\" width=\"10\" height=\"10\" fill=\"" << s.color
        << "\"/><text x=\"" << left + w + 28 << "\" y=\"" << ly << "\">" << escape(s.name) << "</text>";
  }
  out << "</svg>";
  return out.str();
}

}  // namespace colonray::study
