#include "render/image_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "src/core/errors.h"
#include "src/core/gaussian.h"

namespace colonray {

namespace {

void require_same_size(const Film& a, const Film& b) {
  if (a.width() != b.width() || a.height() != b.height()) {
    throw InvalidInput(concat("cannot compare a ", a.width(), " x ", a.height(), " render with a ", b.width(),
                              " x ", b.height(), " one"));
  }
}

// Rec. 709 luma of the display values.
std::vector<double> luma(const Film& f) {
  std::vector<double> y(f.pixel_count());
  for (std::size_t p = 0; p < y.size(); ++p) {
    const glm::vec3& c = f.color()[p];
    y[p] = 0.2126 * linear_to_srgb(c.r) + 0.7152 * linear_to_srgb(c.g) + 0.0722 * linear_to_srgb(c.b);
  }
  return y;
}

// Separable Gaussian blur with clamped borders (the SSIM window).
std::vector<double> blur(const std::vector<double>& in, int w, int h, const std::vector<double>& kernel) {
  const int r = static_cast<int>(kernel.size() / 2);
  std::vector<double> tmp(in.size()), out(in.size());
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      double acc = 0.0, wsum = 0.0;
      for (int k = -r; k <= r; ++k) {
        const int xx = x + k;
        if (xx < 0 || xx >= w) continue;
        acc += kernel[static_cast<std::size_t>(k + r)] * in[static_cast<std::size_t>(y * w + xx)];
        wsum += kernel[static_cast<std::size_t>(k + r)];
      }
      tmp[static_cast<std::size_t>(y * w + x)] = acc / wsum;
    }
  }
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      double acc = 0.0, wsum = 0.0;
      for (int k = -r; k <= r; ++k) {
        const int yy = y + k;
        if (yy < 0 || yy >= h) continue;
        acc += kernel[static_cast<std::size_t>(k + r)] * tmp[static_cast<std::size_t>(yy * w + x)];
        wsum += kernel[static_cast<std::size_t>(k + r)];
      }
      out[static_cast<std::size_t>(y * w + x)] = acc / wsum;
    }
  }
  return out;
}

}  // namespace

ImageErrorMetrics compare_images(const Film& a, const Film& b) {
  require_same_size(a, b);
  ImageErrorMetrics m;
  double sum_sq = 0.0;
  for (std::size_t p = 0; p < a.pixel_count(); ++p) {
    for (int c = 0; c < 3; ++c) {
      const double d = linear_to_srgb(a.color()[p][c]) - linear_to_srgb(b.color()[p][c]);
      sum_sq += d * d;
    }
  }
  m.rmse = std::sqrt(sum_sq / (3.0 * static_cast<double>(a.pixel_count())));
  m.psnr_db = m.rmse > 0.0 ? 20.0 * std::log10(1.0 / m.rmse) : std::numeric_limits<double>::infinity();

  const std::vector<double> kernel = gaussian_weights(5, 1.5);
  const int w = a.width(), h = a.height();
  const std::vector<double> x = luma(a), y = luma(b);
  std::vector<double> xx(x.size()), yy(x.size()), xy(x.size());
  for (std::size_t p = 0; p < x.size(); ++p) {
    xx[p] = x[p] * x[p];
    yy[p] = y[p] * y[p];
    xy[p] = x[p] * y[p];
  }
  const std::vector<double> mx = blur(x, w, h, kernel), my = blur(y, w, h, kernel);
  const std::vector<double> sxx = blur(xx, w, h, kernel), syy = blur(yy, w, h, kernel), sxy = blur(xy, w, h, kernel);
  constexpr double kC1 = 0.01 * 0.01, kC2 = 0.03 * 0.03;
  // The mean over the pixels whose whole window lies inside the image, as Wang et al. and
  // scikit-image (which crops (11 - 1) / 2 pixels at every edge); images narrower than the
  // window average every pixel, with the window cut at the border and renormalised.
  constexpr int kPad = 5;
  const bool crop = w > 2 * kPad && h > 2 * kPad;
  const int x0 = crop ? kPad : 0, x1 = crop ? w - kPad : w;
  const int y0 = crop ? kPad : 0, y1 = crop ? h - kPad : h;
  double ssim_sum = 0.0;
  for (int row = y0; row < y1; ++row) {
    for (int col = x0; col < x1; ++col) {
      const std::size_t p = static_cast<std::size_t>(row) * static_cast<std::size_t>(w) + static_cast<std::size_t>(col);
      const double vx = std::max(0.0, sxx[p] - mx[p] * mx[p]);
      const double vy = std::max(0.0, syy[p] - my[p] * my[p]);
      const double cov = sxy[p] - mx[p] * my[p];
      ssim_sum += ((2.0 * mx[p] * my[p] + kC1) * (2.0 * cov + kC2)) /
                  ((mx[p] * mx[p] + my[p] * my[p] + kC1) * (vx + vy + kC2));
    }
  }
  m.ssim = ssim_sum / (static_cast<double>(x1 - x0) * static_cast<double>(y1 - y0));
  return m;
}

ErrorStats error_stats(std::vector<double> errors) {
  ErrorStats s;
  s.count = errors.size();
  if (errors.empty()) return s;
  double sum = 0.0, sum_sq = 0.0;
  for (double e : errors) {
    sum += e;
    sum_sq += e * e;
  }
  s.mean = sum / static_cast<double>(errors.size());
  s.rms = std::sqrt(sum_sq / static_cast<double>(errors.size()));
  const std::size_t rank = static_cast<std::size_t>(std::ceil(0.99 * static_cast<double>(errors.size()))) - 1;
  std::nth_element(errors.begin(), errors.begin() + static_cast<std::ptrdiff_t>(rank), errors.end());
  s.p99 = errors[rank];
  s.max = *std::max_element(errors.begin(), errors.end());
  return s;
}

GeometryErrorMetrics compare_geometry(const Film& a, const Film& b, double voxel_mm) {
  require_same_size(a, b);
  const int da = a.find_channel("depth"), db = b.find_channel("depth");
  if (da < 0 || db < 0) throw InvalidInput("comparing geometry needs the depth channel in both renders");
  const int nax = a.find_channel("normal.x"), nbx = b.find_channel("normal.x");
  const bool normals = nax >= 0 && nbx >= 0;
  GeometryErrorMetrics m;
  m.pixels = a.pixel_count();
  std::vector<double> depth_err, angle_err;
  for (std::size_t p = 0; p < a.pixel_count(); ++p) {
    const float za = a.channel(da).data[p], zb = b.channel(db).data[p];
    const bool ha = std::isfinite(za), hb = std::isfinite(zb);
    if (ha && !hb) ++m.only_a;
    if (hb && !ha) ++m.only_b;
    if (!(ha && hb)) continue;
    ++m.both_hit;
    depth_err.push_back(std::abs(static_cast<double>(za) - zb));
    if (normals) {
      const glm::dvec3 na(a.channel(nax).data[p], a.channel(nax + 1).data[p], a.channel(nax + 2).data[p]);
      const glm::dvec3 nb(b.channel(nbx).data[p], b.channel(nbx + 1).data[p], b.channel(nbx + 2).data[p]);
      const double la = glm::length(na), lb = glm::length(nb);
      if (la > 0.0 && lb > 0.0) {
        const double c = std::clamp(glm::dot(na, nb) / (la * lb), -1.0, 1.0);
        angle_err.push_back(std::acos(c) * 180.0 / std::numbers::pi);
      }
    }
  }
  m.mismatch_fraction = m.pixels ? static_cast<double>(m.only_a + m.only_b) / static_cast<double>(m.pixels) : 0.0;
  std::vector<double> vox(depth_err);
  for (double& v : vox) v /= voxel_mm;
  m.depth_mm = error_stats(std::move(depth_err));
  m.depth_vox = error_stats(std::move(vox));
  m.normal_deg = error_stats(std::move(angle_err));
  return m;
}

std::vector<float> depth_difference(const Film& a, const Film& b) {
  require_same_size(a, b);
  const int da = a.find_channel("depth"), db = b.find_channel("depth");
  if (da < 0 || db < 0) throw InvalidInput("a depth difference needs the depth channel in both renders");
  std::vector<float> out(a.pixel_count());
  for (std::size_t p = 0; p < out.size(); ++p) {
    const float za = a.channel(da).data[p], zb = b.channel(db).data[p];
    const bool ha = std::isfinite(za), hb = std::isfinite(zb);
    out[p] = ha && hb ? std::abs(za - zb) : (ha != hb ? std::numeric_limits<float>::infinity() : 0.0f);
  }
  return out;
}

}  // namespace colonray
