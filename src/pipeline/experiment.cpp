#include "src/pipeline/experiment.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <iomanip>
#include <iostream>
#include <limits>
#include <numbers>
#include <set>
#include <sstream>

#include <tbb/parallel_for.h>

#include "src/core/check.h"
#include "src/core/errors.h"
#include "src/core/user_cache.h"
#include "src/io/plot.h"
#include "src/phantom/phantom.h"
#include "src/pipeline/reference_cache.h"
#include "src/pipeline/report_format.h"
#include "src/scene/behind_wall_spec.h"

namespace colonray {

namespace fs = std::filesystem;
using namespace report;

namespace {

// Bumped whenever what a cached reference holds or how it converges changes.
constexpr int kReferenceFormat = 3;
// The channels of an experiment, in the order of tables and sweep.csv columns.
const std::vector<std::string>& channel_names() {
  static const std::vector<std::string> names = {"ao", "shadow", "image", "depth", "normal", "behind_wall", "probe_depth"};
  return names;
}
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool starts_with_any(std::string_view key, std::initializer_list<std::string_view> prefixes) {
  return std::any_of(prefixes.begin(), prefixes.end(), [&](std::string_view p) { return key.starts_with(p); });
}

// Keys that only sample a technique the reference converges (or a knob of the
// candidate path alone): they never reach the reference.
bool sampling_key(std::string_view key) {
  static const std::set<std::string_view> keys = {
      "ao.samples",     "ao.first_sample",     "ao.sequence",    "ao.mode",          "render.seed",      "render.path",
      "render.threads", "surface.step",        "surface.decimate", "threshold_projection.step",
      "wall_thickness.step", "transparency.step", "transparency.step_vox"};
  return keys.count(key) > 0 || key.starts_with("implicit.") || key.starts_with("output.");
}

std::string key_of(const std::string& set) { return set.substr(0, set.find('=')); }

std::string number_text(double v) {
  std::ostringstream s;
  s << std::setprecision(17) << v;
  return s.str();
}

bool hit(const Film& f, int depth, std::size_t i) { return std::isfinite(f.channel(depth).data[i]); }

// Summary of signed errors: RMSE, mean, p99 and max of |e|.
ChannelError summarize(const std::vector<double>& signed_errors) {
  ChannelError e;
  e.count = signed_errors.size();
  if (signed_errors.empty()) return e;
  std::vector<double> abs_errors(signed_errors.size());
  double sum = 0.0, sum2 = 0.0;
  for (std::size_t i = 0; i < signed_errors.size(); ++i) {
    sum += signed_errors[i];
    sum2 += signed_errors[i] * signed_errors[i];
    abs_errors[i] = std::abs(signed_errors[i]);
  }
  const double n = static_cast<double>(signed_errors.size());
  e.rmse = std::sqrt(sum2 / n);
  e.bias = sum / n;
  const ErrorStats s = error_stats(std::move(abs_errors));
  e.p99 = s.p99;
  e.max = s.max;
  return e;
}

// Per-pixel value of a scalar channel ("ao", "shadow", "depth") or of the image (mean of
// the three display values); NaN where the film misses (all pixels count for the image).
std::vector<double> channel_values(const Film& film, const std::string& channel) {
  std::vector<double> v(film.pixel_count(), kNaN);
  const int depth = film.find_channel("depth");
  if (channel == "image") {
    for (std::size_t i = 0; i < v.size(); ++i) {
      const glm::vec3& c = film.color()[i];
      v[i] = (linear_to_srgb(c.x) + linear_to_srgb(c.y) + linear_to_srgb(c.z)) / 3.0;
    }
    return v;
  }
  const int index = film.find_channel(channel);
  if (index < 0 || depth < 0) return v;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (hit(film, depth, i)) v[i] = film.channel(index).data[i];
  }
  return v;
}

// Channel errors of `c` against `r` (same size; both with depth and normals).
std::map<std::string, ChannelError> channel_errors(const Film& c, const Film& r, const CompareMetrics& m,
                                                   bool ao, bool shadow, bool behind_wall) {
  std::map<std::string, ChannelError> out;
  const int dc = c.find_channel("depth"), dr = r.find_channel("depth");
  const std::size_t n = c.pixel_count();
  auto scalar = [&](const std::string& name) {
    const int ic = c.find_channel(name), ir = r.find_channel(name);
    if (ic < 0 || ir < 0) return;
    std::vector<double> e;
    for (std::size_t i = 0; i < n; ++i) {
      if (hit(c, dc, i) && hit(r, dr, i)) e.push_back(double(c.channel(ic).data[i]) - double(r.channel(ir).data[i]));
    }
    out[name] = summarize(e);
  };
  if (ao) {
    scalar("ao");
    // The converged reference's own noise adds its mean square to the measured MSE (the
    // candidate's samples are independent of the reference's streams): removing the mean
    // of the reference's per-pixel squared standard error leaves an unbiased estimate of
    // the candidate's MSE against the exact AO factor.
    const int ic = c.find_channel("ao"), ir = r.find_channel("ao"), is = r.find_channel("ao_se");
    if (ic >= 0 && ir >= 0 && is >= 0 && out.count("ao") && out["ao"].count > 0) {
      double v = 0.0;
      for (std::size_t i = 0; i < n; ++i) {
        if (hit(c, dc, i) && hit(r, dr, i)) v += double(r.channel(is).data[i]) * double(r.channel(is).data[i]);
      }
      ChannelError& e = out["ao"];
      e.reference_variance = v / static_cast<double>(e.count);
      e.rmse_raw = e.rmse;
      e.rmse = std::sqrt(std::max(0.0, e.rmse_raw * e.rmse_raw - e.reference_variance));
    }
  }
  if (shadow) scalar("shadow");
  scalar("depth");
  {
    std::vector<double> e;
    e.reserve(n * 3);
    std::vector<double> wall;
    for (std::size_t i = 0; i < n; ++i) {
      const bool both = hit(c, dc, i) && hit(r, dr, i);
      for (int a = 0; a < 3; ++a) {
        const double d = double(linear_to_srgb(c.color()[i][a])) - double(linear_to_srgb(r.color()[i][a]));
        e.push_back(d);
        if (both) wall.push_back(d);
      }
    }
    ChannelError image = summarize(e);
    image.psnr_db = m.image.psnr_db;
    image.ssim = m.image.ssim;
    out["image"] = image;
    if (behind_wall) out["behind_wall"] = summarize(wall);
  }
  // The probed depth of behind-the-wall models: over the pixels both hit where both
  // probes found something; the pixels where only one did are counted apart.
  if (behind_wall) {
    const int ic = c.find_channel("probe_depth"), ir = r.find_channel("probe_depth");
    if (ic >= 0 && ir >= 0) {
      std::vector<double> e;
      std::size_t only_c = 0, only_r = 0;
      for (std::size_t i = 0; i < n; ++i) {
        if (!(hit(c, dc, i) && hit(r, dr, i))) continue;
        const float a = c.channel(ic).data[i], b = r.channel(ir).data[i];
        const bool fa = std::isfinite(a), fb = std::isfinite(b);
        if (fa && fb) {
          e.push_back(double(a) - double(b));
        } else if (fa) {
          ++only_c;
        } else if (fb) {
          ++only_r;
        }
      }
      ChannelError pd = summarize(e);
      pd.only_candidate = only_c;
      pd.only_reference = only_r;
      out["probe_depth"] = pd;
    }
  }
  {
    const int nc = c.find_channel("normal.x"), nr = r.find_channel("normal.x");
    if (nc >= 0 && nr >= 0) {
      std::vector<double> e;
      for (std::size_t i = 0; i < n; ++i) {
        if (!(hit(c, dc, i) && hit(r, dr, i))) continue;
        glm::dvec3 a, b;
        for (int k = 0; k < 3; ++k) {
          a[k] = c.channel(nc + k).data[i];
          b[k] = r.channel(nr + k).data[i];
        }
        const double la = glm::length(a), lb = glm::length(b);
        if (!(la > 0.0 && lb > 0.0)) continue;
        e.push_back(std::acos(std::clamp(glm::dot(a, b) / (la * lb), -1.0, 1.0)) * 180.0 / std::numbers::pi);
      }
      out["normal"] = summarize(e);
    }
  }
  return out;
}

// Distances of a film's hit positions to the phantom's iso-surface, on a pixel lattice
// of at most about 16 000 points (the field costs microseconds a point).
TruthError truth_error(const Film& film, const PhantomField& field, double iso, double voxel_mm) {
  TruthError t;
  const int depth = film.find_channel("depth"), px = film.find_channel("position.x");
  if (depth < 0 || px < 0) return t;
  const int stride = std::max(1, static_cast<int>(std::ceil(std::sqrt(double(film.pixel_count()) / 16000.0))));
  std::vector<std::size_t> pixels;
  for (int y = stride / 2; y < film.height(); y += stride) {
    for (int x = stride / 2; x < film.width(); x += stride) {
      const std::size_t i = film.pixel_index(x, y);
      if (hit(film, depth, i)) pixels.push_back(i);
    }
  }
  std::vector<double> d(pixels.size(), kNaN);
  tbb::parallel_for(std::size_t{0}, pixels.size(), [&](std::size_t k) {
    const std::size_t i = pixels[k];
    const glm::dvec3 p(film.channel(px).data[i], film.channel(px + 1).data[i], film.channel(px + 2).data[i]);
    d[k] = field.iso_distance_mm(p, iso);
  });
  std::vector<double> mm, vox;
  double signed_sum = 0.0;
  for (double v : d) {
    if (!std::isfinite(v)) continue;
    mm.push_back(std::abs(v));
    vox.push_back(std::abs(v) / voxel_mm);
    signed_sum += v;
  }
  if (mm.empty()) return t;
  t.available = true;
  t.mean_signed_mm = signed_sum / static_cast<double>(mm.size());
  t.mm = error_stats(std::move(mm));
  t.vox = error_stats(std::move(vox));
  return t;
}

nlohmann::json truth_json(const TruthError& t) {
  if (!t.available) return nullptr;
  return {{"mm", stats_json(t.mm)}, {"vox", stats_json(t.vox)}, {"mean_signed_mm", t.mean_signed_mm}};
}

nlohmann::json channel_json(const ChannelError& e) {
  nlohmann::json j = {{"rmse", e.rmse}, {"bias", e.bias}, {"p99", e.p99}, {"max", e.max}, {"count", e.count}};
  if (e.only_candidate || e.only_reference) {
    j["only_candidate"] = e.only_candidate;
    j["only_reference"] = e.only_reference;
  }
  if (!std::isnan(e.rmse_raw)) {
    j["rmse_raw"] = e.rmse_raw;
    j["reference_variance"] = e.reference_variance;
  }
  if (!std::isnan(e.ssim)) {
    j["psnr_db"] = finite_or_null(e.psnr_db);
    j["ssim"] = e.ssim;
  }
  return j;
}

nlohmann::json values_json(const std::vector<std::pair<std::string, std::string>>& values) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [k, v] : values) j[k] = v;
  return j;
}

// The grid: every combination of the sweeps' values, the first key outermost.
std::vector<std::vector<std::pair<std::string, std::string>>> grid(const std::vector<SweepSpec>& sweeps) {
  std::vector<std::vector<std::pair<std::string, std::string>>> rows(1);
  for (const SweepSpec& s : sweeps) {
    std::vector<std::vector<std::pair<std::string, std::string>>> next;
    for (const auto& row : rows) {
      for (const std::string& v : s.values) {
        auto r = row;
        r.emplace_back(s.key, v);
        next.push_back(std::move(r));
      }
    }
    rows = std::move(next);
  }
  return rows;
}

std::vector<std::string> sets_of(const std::vector<std::pair<std::string, std::string>>& values) {
  std::vector<std::string> sets;
  for (const auto& [k, v] : values) sets.push_back(concat(k, "=", v));
  return sets;
}

RenderPath candidate_path(const Scene& scene, const std::vector<SweepSpec>& sweeps) {
  bool implicit = false;
  for (const SweepSpec& s : sweeps) {
    if (s.key == "render.path") return scene.render.path;
    implicit = implicit || s.key.starts_with("implicit.");
  }
  return implicit ? RenderPath::kImplicit : RenderPath::kMesh;
}

// How the reference of a row converges, and the overrides that make it.
struct ReferencePlan {
  std::vector<std::string> sets;  // the row's reaching sets, then the convergence overrides
  std::string technique = "deterministic";
  bool progressive_ao = false;
};

ReferencePlan plan_reference(const Scene& row_scene, const std::vector<std::string>& row_sets, RenderPath path,
                             const ConvergenceOptions& c) {
  ReferencePlan plan;
  for (const std::string& set : row_sets) {
    if (!sampling_key(key_of(set))) plan.sets.push_back(set);
  }
  if (path == RenderPath::kImplicit) {
    plan.sets.emplace_back("implicit.mode=exact");
  } else {
    plan.sets.emplace_back("surface.step=1");
    plan.sets.emplace_back("surface.decimate=1");
  }
  const ShadingModel model = row_scene.shading.model;
  if (is_behind_wall_model(model)) {
    plan.technique = "fine step";
    if (model == ShadingModel::kThresholdProjection) plan.sets.push_back(concat("threshold_projection.step=", number_text(c.fine_step_mm)));
    if (model == ShadingModel::kWallThickness) plan.sets.push_back(concat("wall_thickness.step=", number_text(c.fine_step_mm)));
    if (model == ShadingModel::kTransparency || model == ShadingModel::kTransparencyColor) {
      plan.sets.push_back(row_scene.locations.count("transparency.step_vox")
                              ? concat("transparency.step_vox=", number_text(c.fine_step_vox))
                              : concat("transparency.step=", number_text(c.fine_step_mm)));
    }
  }
  if (row_scene.ao.enabled) {
    plan.progressive_ao = true;
    plan.technique = plan.technique == "fine step" ? "fine step, ao progressive" : "ao progressive";
    plan.sets.emplace_back("ao.mode=per_pixel");
    plan.sets.emplace_back("ao.sequence=sobol");
  }
  return plan;
}

std::string reference_key(const ExperimentOptions& o, const ReferencePlan& plan, RenderPath path) {
  const ConvergenceOptions& c = o.convergence;
  std::ostringstream k;
  k << "colonray reference format " << kReferenceFormat << "\npath " << to_string(path) << "\nconvergence "
    << number_text(c.ao_standard_error) << ' ' << c.ao_pass_samples << ' ' << c.ao_streams << ' '
    << c.ao_max_samples << ' ' << c.ao_seed_base << ' ' << number_text(c.fine_step_mm) << ' ' << number_text(c.fine_step_vox) << "\nscene\n"
    << o.scene_identity << "\nsets\n"
    << join(plan.sets, "\n");
  return k.str();
}

nlohmann::json reference_meta(const Reference& r) {
  return {{"label", r.label},          {"technique", r.technique}, {"render_s", r.render_seconds},
          {"cpu_s", r.cpu_seconds},    {"passes", r.passes},       {"rounds", r.rounds},
          {"samples_per_pixel", r.samples_per_pixel},
          {"se_p99", r.se_p99},        {"se_rms", r.se_rms},       {"se_max", r.se_max},
          {"bound_met", r.bound_met},  {"ao_mean", finite_or_null(r.ao_mean)},
          {"samples_per_pixel_min", r.samples_per_pixel_min}, {"samples_per_pixel_max", r.samples_per_pixel_max}};
}

// Per-pixel squared standard error, smoothed: its mean over the hit pixels of a
// (2r + 1)² window (each pixel's own estimate has streams − 1 degrees of freedom, one
// with two streams; its neighbours vary alike, and deciding on a window keeps a pixel's
// stop nearly independent of its own noise, so the stopped pixels' own standard errors
// are not biased low).
std::vector<double> smoothed_variance(const std::vector<double>& variance, const std::vector<std::uint8_t>& is_hit,
                                      int width, int height, int r) {
  // Summed-area tables of the variance and of the hit count.
  const std::size_t w1 = static_cast<std::size_t>(width) + 1;
  std::vector<double> sum(w1 * (static_cast<std::size_t>(height) + 1), 0.0);
  std::vector<int> count(sum.size(), 0);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x);
      const std::size_t a = (static_cast<std::size_t>(y) + 1) * w1 + static_cast<std::size_t>(x) + 1;
      sum[a] = (is_hit[i] ? variance[i] : 0.0) + sum[a - 1] + sum[a - w1] - sum[a - w1 - 1];
      count[a] = (is_hit[i] ? 1 : 0) + count[a - 1] + count[a - w1] - count[a - w1 - 1];
    }
  }
  std::vector<double> out(variance.size(), 0.0);
  for (int y = 0; y < height; ++y) {
    const std::size_t y0 = static_cast<std::size_t>(std::max(0, y - r)), y1 = static_cast<std::size_t>(std::min(height, y + r + 1));
    for (int x = 0; x < width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x);
      if (!is_hit[i]) continue;
      const std::size_t x0 = static_cast<std::size_t>(std::max(0, x - r)), x1 = static_cast<std::size_t>(std::min(width, x + r + 1));
      const double s = sum[y1 * w1 + x1] - sum[y0 * w1 + x1] - sum[y1 * w1 + x0] + sum[y0 * w1 + x0];
      const int n = count[y1 * w1 + x1] - count[y0 * w1 + x1] - count[y1 * w1 + x0] + count[y0 * w1 + x0];
      out[i] = n > 0 ? s / n : 0.0;
    }
  }
  return out;
}

// The stream lengths a pixel extends to: `first` (the first pass) times 1, 1.5, 2, 3, 4,
// 6, ..., capped at `most`. Few distinct lengths keep the passes of a round few.
int stream_level_at_least(int samples, int first, int most) {
  long long level = first, power = first;  // power: first·2^k, the level or the one above it
  while (level < samples && level < most) {
    level = level == power ? std::max(power + 1, power * 3 / 2) : (power *= 2);
  }
  return static_cast<int>(std::min<long long>(level, most));
}

// Exponent of the squared standard error of randomised QMC on a visibility edge against
// the samples of a stream, SE² ∝ N^-1.5 (Owen 1997's rate for a 2D integrand with a
// discontinuity along a curve); it guides the allocation only, the bound is checked on
// the measured spread.
constexpr double kQmcVarianceRate = 1.5;

// The samples a stream of each hit pixel should reach so that the RMS standard error
// meets `bound` at the least total of samples, from the smoothed squared standard errors
// s_i at the current lengths n_i: with SE_i²(m) = s_i·(n_i/m)^β, minimising Σ m_i subject
// to mean(SE_i²(m_i)) ≤ bound² gives m_i = (t·s_i·n_i^β)^(1/(1+β)) (a Neyman allocation
// for a rate β), clamped to [n_i, most] and rounded up to a stream level; t by
// bisection on its logarithm.
std::vector<int> stream_targets(const std::vector<double>& s, const std::vector<int>& have,
                                const std::vector<std::size_t>& hits, double bound, int first, int most) {
  const double budget = bound * bound * static_cast<double>(hits.size());
  const double b = kQmcVarianceRate;
  auto target = [&](double log_t, std::size_t i) {
    if (!(s[i] > 0.0)) return have[i];
    const double m = std::exp((log_t + std::log(s[i]) + b * std::log(double(have[i]))) / (1.0 + b));
    const int wanted = m >= double(most) ? most : std::max(have[i], static_cast<int>(std::ceil(m)));
    return std::max(have[i], stream_level_at_least(wanted, first, most));
  };
  auto predicted = [&](double log_t) {
    double e = 0.0;
    for (std::size_t i : hits) e += s[i] * std::pow(double(have[i]) / target(log_t, i), b);
    return e;
  };
  double lo = -200.0, hi = 200.0;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (predicted(mid) > budget ? lo : hi) = mid;
  }
  std::vector<int> t(have);
  for (std::size_t i : hits) t[i] = target(hi, i);
  return t;
}

// The reference of one plan: one render, or AO streams extended until the bound holds.
//
// AO: every hit pixel has ao_streams independent Sobol' streams, stream j rendered with
// render.seed = ao_seed_base + 1 + j (its own Cranley–Patterson rotation), so the
// streams' estimates of a pixel are independent and unbiased; their mean is the
// converged factor and their spread gives its standard error. The first pass renders
// ao_pass_samples samples of every stream of every hit pixel; each later round extends
// the streams of only the pixels below their share (stream_targets on the smoothed
// squared standard error) by rendering the next index range of the same streams
// (ao.first_sample; CompareSession::run with a pixel mask, one pass a range), until the
// RMS over the hit pixels of the per-pixel standard error of the mean is at most the
// bound, or every pixel has the cap. A stream continued keeps converging at the QMC
// rate, where a new pass would restart it: this is why the streams are extended rather
// than passes added.
Reference compute_reference(CompareSession& session, const ReferencePlan& plan, RenderPath path,
                            const ConvergenceOptions& c) {
  Reference ref;
  ref.path = path;
  ref.technique = plan.technique;
  if (!plan.progressive_ao) {
    PathRun run = session.run(session.load(plan.sets), path);
    ref.label = run.label;
    ref.render_seconds = run.render_seconds;
    ref.cpu_seconds = run.render_cpu_seconds;
    ref.film = std::make_shared<const Film>(std::move(run.film));
    return ref;
  }
  const int streams = c.ao_streams;
  const int first_samples = c.ao_pass_samples;
  const int most = std::max(first_samples, c.ao_max_samples / streams);  // samples a stream
  std::shared_ptr<Film> film;
  std::vector<std::vector<double>> unoccluded(static_cast<std::size_t>(streams));  // Σ ao × samples, per stream
  std::vector<glm::dvec3> color;  // Σ colour × samples over the streams
  std::vector<int> length;        // samples every stream of the pixel has
  std::vector<std::uint8_t> is_hit;
  std::vector<std::size_t> hits;
  // Renders samples [first, first + count) of stream j of the pixels of `mask` (null: all).
  auto render = [&](int j, int first, int count, const std::vector<std::uint8_t>* mask) {
    std::vector<std::string> sets = plan.sets;
    sets.push_back(concat("render.seed=", c.ao_seed_base + static_cast<std::uint64_t>(j) + 1u));
    sets.push_back(concat("ao.first_sample=", first));
    sets.push_back(concat("ao.samples=", count));
    PathRun run = session.run(session.load(sets), path, mask);
    ref.label = run.label;
    ref.render_seconds += run.render_seconds;
    ref.cpu_seconds += run.render_cpu_seconds;
    ++ref.passes;
    const int ao = run.film.find_channel("ao");
    CHECK(ao >= 0, "the reference pass has no ao channel");
    const bool initial = !film;
    if (initial) {
      film = std::make_shared<Film>(std::move(run.film));
      const std::size_t n = film->pixel_count();
      for (auto& u : unoccluded) u.assign(n, 0.0);
      color.assign(n, glm::dvec3(0.0));
      length.assign(n, 0);
      is_hit.assign(n, 0);
      const int depth = film->find_channel("depth");
      for (std::size_t i = 0; i < n; ++i) {
        if (hit(*film, depth, i)) {
          hits.push_back(i);
          is_hit[i] = 1;
        }
      }
    }
    const Film& f = initial ? *film : run.film;
    const std::vector<float>& a = f.channel(ao).data;
    std::vector<double>& u = unoccluded[static_cast<std::size_t>(j)];
    for (std::size_t i : hits) {
      if (mask && !(*mask)[i]) continue;
      u[i] += double(a[i]) * count;
      color[i] += glm::dvec3(f.color()[i]) * double(count);
    }
  };
  // Extends the streams of the pixels of `mask` from `from` to `to` samples, in passes of
  // at most 4096 samples (the sampler's limit).
  auto extend = [&](int from, int to, const std::vector<std::uint8_t>* mask) {
    for (int first = from; first < to; first += 4096) {
      for (int j = 0; j < streams; ++j) render(j, first, std::min(4096, to - first), mask);
    }
  };
  ref.passes = 0;
  extend(0, first_samples, nullptr);
  for (std::size_t i : hits) length[i] = first_samples;
  int rounds = 1;
  std::vector<double> variance(length.size(), 0.0);  // squared standard error of the pixel's mean
  for (;;) {
    double se2 = 0.0;
    bool capped = true;
    for (std::size_t i : hits) {
      const double n = length[i];
      double mean = 0.0, m2 = 0.0;
      for (const auto& u : unoccluded) mean += u[i] / n;
      mean /= streams;
      for (const auto& u : unoccluded) m2 += (u[i] / n - mean) * (u[i] / n - mean);
      variance[i] = m2 / (double(streams) * (streams - 1.0));
      se2 += variance[i];
      capped = capped && length[i] >= most;
    }
    ref.se_rms = hits.empty() ? 0.0 : std::sqrt(se2 / static_cast<double>(hits.size()));
    ref.bound_met = ref.se_rms <= c.ao_standard_error;
    if (ref.bound_met || capped) break;
    if (stderr_is_terminal()) {
      std::cerr << "reference: round " << rounds << ", standard error rms " << fixed(ref.se_rms, 5) << " (bound "
                << c.ao_standard_error << ")\n";
    }
    const std::vector<double> smooth = smoothed_variance(variance, is_hit, film->width(), film->height(), 2);
    std::vector<int> target = stream_targets(smooth, length, hits, c.ao_standard_error, first_samples, most);
    bool any = false;
    for (std::size_t i : hits) any = any || target[i] > length[i];
    // The smoothed prediction met the bound but the pixels' own estimates do not: the
    // streams of the pixels under the cap with the largest own standard error go one level up.
    if (!any) {
      std::vector<double> own;
      for (std::size_t i : hits) {
        if (length[i] < most) own.push_back(variance[i]);
      }
      if (own.empty()) break;
      std::nth_element(own.begin(), own.begin() + static_cast<std::ptrdiff_t>(own.size() / 2), own.end());
      const double median = own[own.size() / 2];
      for (std::size_t i : hits) {
        if (length[i] < most && variance[i] >= median) {
          target[i] = stream_level_at_least(length[i] + 1, first_samples, most);
        }
      }
    }
    // One group of passes for each (current, target) pair of lengths.
    std::map<std::pair<int, int>, std::vector<std::uint8_t>> groups;
    for (std::size_t i : hits) {
      if (target[i] <= length[i]) continue;
      std::vector<std::uint8_t>& mask = groups[{length[i], target[i]}];
      if (mask.empty()) mask.assign(length.size(), 0);
      mask[i] = 1;
    }
    for (const auto& [range, mask] : groups) extend(range.first, range.second, &mask);
    for (std::size_t i : hits) length[i] = std::max(length[i], target[i]);
    ++rounds;
  }
  // The converged film: per pixel the mean AO and colour of its streams (the colour is
  // linear in the AO factor), the geometry of the first pass (identical in all), the
  // per-pixel standard error.
  std::vector<double> se;
  se.reserve(hits.size());
  std::vector<float>& a = film->channel(film->find_channel("ao")).data;
  std::vector<float>& se_channel = film->channel(film->add_channel("ao_se", 0.0f)).data;
  double ao_sum = 0.0, samples_sum = 0.0;
  int shortest = most, longest = 0;
  for (std::size_t i : hits) {
    const double n = double(length[i]) * streams;
    double u = 0.0;
    for (const auto& s : unoccluded) u += s[i];
    ao_sum += u / n;
    samples_sum += n;
    shortest = std::min(shortest, length[i]);
    longest = std::max(longest, length[i]);
    se.push_back(std::sqrt(variance[i]));
    a[i] = static_cast<float>(u / n);
    film->color()[i] = glm::vec3(color[i] / n);
    se_channel[i] = static_cast<float>(std::sqrt(variance[i]));
  }
  const ErrorStats st = error_stats(se);
  ref.se_p99 = st.p99;
  ref.se_max = st.max;
  ref.rounds = rounds;
  ref.ao_mean = hits.empty() ? kNaN : ao_sum / static_cast<double>(hits.size());
  ref.samples_per_pixel = hits.empty() ? 0 : static_cast<int>(std::lround(samples_sum / static_cast<double>(hits.size())));
  ref.samples_per_pixel_min = hits.empty() ? 0 : shortest * streams;
  ref.samples_per_pixel_max = longest * streams;
  ref.film = std::move(film);
  return ref;
}

std::string path_name(RenderPath p) { return std::string(to_string(p)); }

}  // namespace

Reference converged_reference(CompareSession& session, const std::vector<std::string>& sets, RenderPath path,
                              const ConvergenceOptions& convergence) {
  const ReferencePlan plan = plan_reference(session.load(sets), sets, path, convergence);
  return compute_reference(session, plan, path, convergence);
}

fs::path default_reference_cache_dir() {
  const fs::path root = user_cache_dir();
  return root.empty() ? fs::path() : root / "references";
}

std::string primary_channel(const std::vector<SweepSpec>& sweeps) {
  for (const SweepSpec& s : sweeps) {
    if (s.key.starts_with("render.")) continue;
    if (s.key.starts_with("ao.")) return "ao";
    if (s.key.starts_with("shadows.")) return "shadow";
    if (starts_with_any(s.key, {"surface.", "implicit."})) return "depth";
    return "image";
  }
  return "image";
}

std::vector<bool> pareto_front(const std::vector<glm::dvec2>& p) {
  std::vector<bool> front(p.size(), false);
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!(std::isfinite(p[i].x) && std::isfinite(p[i].y))) continue;
    bool dominated = false;
    for (std::size_t j = 0; j < p.size() && !dominated; ++j) {
      if (j == i || !(std::isfinite(p[j].x) && std::isfinite(p[j].y))) continue;
      dominated = p[j].x <= p[i].x && p[j].y <= p[i].y && (p[j].x < p[i].x || p[j].y < p[i].y);
    }
    front[i] = !dominated;
  }
  return front;
}

double log_log_slope(const std::vector<glm::dvec2>& points) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (const glm::dvec2& p : points) {
    if (!(p.x > 0.0 && p.y > 0.0 && std::isfinite(p.x) && std::isfinite(p.y))) continue;
    const double x = std::log10(p.x), y = std::log10(p.y);
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
    ++n;
  }
  const double den = n * sxx - sx * sx;
  if (n < 2 || !(std::abs(den) > 1e-12)) return kNaN;
  return (n * sxy - sx * sy) / den;
}

void validate_experiment_options(const ExperimentOptions& o) {
  if (o.sweeps.empty()) throw InvalidInput("an experiment needs at least one --sweep");
  if (o.seeds < 1) throw InvalidInput(concat("--seeds ", o.seeds, ": expected at least 1"));
  if (o.target_error && !(*o.target_error > 0.0 && std::isfinite(*o.target_error))) {
    throw InvalidInput(concat("--target-error ", *o.target_error, ": expected a positive number"));
  }
  const ConvergenceOptions& conv = o.convergence;
  if (!(conv.ao_standard_error > 0.0) || conv.ao_pass_samples < 1 || conv.ao_pass_samples > 4096 ||
      conv.ao_streams < 2 || conv.ao_streams > 64 || conv.ao_max_samples < conv.ao_streams * conv.ao_pass_samples || !(conv.fine_step_mm > 0.0) ||
      !(conv.fine_step_vox > 0.0)) {
    throw InvalidInput("convergence options: expected a positive standard-error bound and fine steps, 1 to 4096 "
                       "samples a stream's first pass, 2 to 64 streams and a sample cap of at least the first pass of every "
                       "stream");
  }
  std::set<std::string> seen;
  for (const SweepSpec& s : o.sweeps) {
    if (!seen.insert(s.key).second) throw InvalidInput(concat("--sweep ", s.key, ": the key is swept twice"));
  }
}

ExperimentResult run_experiment(CompareSession& session, const ExperimentOptions& o) {
  validate_experiment_options(o);
  const ConvergenceOptions& conv = o.convergence;
  ExperimentResult result;
  result.sweeps = o.sweeps;
  result.reference_path = o.reference;
  result.convergence = conv;
  result.channel = primary_channel(o.sweeps);
  result.seeds = o.seeds;
  result.target_error = o.target_error;
  result.cache_dir = o.cache_dir;
  const ReferenceCache disk(o.cache_dir);

  // Every row's scene first: a bad value fails before anything renders.
  const auto cells = grid(o.sweeps);
  for (const auto& values : cells) (void)session.load(sets_of(values));

  std::map<std::string, std::size_t> reference_index;  // key -> index into result.references
  std::map<std::string, std::unique_ptr<PhantomField>> fields;
  std::map<std::size_t, std::size_t> last_use;  // reference -> last row that needs it
  std::vector<std::string> row_keys;
  // Plan first, so films are released after their last row.
  std::vector<ReferencePlan> plans;
  for (const auto& values : cells) {
    const std::vector<std::string> sets = sets_of(values);
    const Scene scene = session.load(sets);
    plans.push_back(plan_reference(scene, sets, o.reference, conv));
    row_keys.push_back(reference_key(o, plans.back(), o.reference));
  }
  for (std::size_t r = 0; r < cells.size(); ++r) {
    const std::vector<std::string> sets = sets_of(cells[r]);
    if (stderr_is_terminal()) std::cerr << "sweep " << join(sets, " ") << " (" << r + 1 << " of " << cells.size() << ")\n";
    const Scene scene = session.load(sets);
    ExperimentRow row;
    row.values = cells[r];
    const RenderPath path = candidate_path(scene, o.sweeps);
    row.candidate = session.run(scene, path);

    // The reference: from this run, the disk cache, or computed.
    const std::string& key = row_keys[r];
    if (const auto it = reference_index.find(key); it != reference_index.end()) {
      row.reference = it->second;
      row.reference_reused = true;
    } else {
      Reference ref;
      if (std::optional<ReferenceCache::Entry> e = disk.load(key)) {
        const nlohmann::json& m = e->meta;
        ref.path = o.reference;
        ref.label = m.value("label", std::string());
        ref.technique = m.value("technique", std::string());
        ref.render_seconds = m.value("render_s", 0.0);
        ref.cpu_seconds = m.value("cpu_s", 0.0);
        ref.passes = m.value("passes", 1);
        ref.rounds = m.value("rounds", 1);
        ref.samples_per_pixel = m.value("samples_per_pixel", 0);
        ref.samples_per_pixel_min = m.value("samples_per_pixel_min", 0);
        ref.samples_per_pixel_max = m.value("samples_per_pixel_max", 0);
        ref.se_p99 = m.value("se_p99", 0.0);
        ref.se_rms = m.value("se_rms", 0.0);
        ref.se_max = m.value("se_max", 0.0);
        ref.bound_met = m.value("bound_met", true);
        if (m.contains("ao_mean") && m["ao_mean"].is_number()) ref.ao_mean = m["ao_mean"].get<double>();
        ref.film = std::make_shared<const Film>(std::move(e->film));
        ref.from_disk = true;
        row.reference_reused = true;
        ++result.cache_hits;
      } else {
        ref = compute_reference(session, plans[r], o.reference, conv);
        if (disk.enabled()) {
          disk.store(key, *ref.film, reference_meta(ref));
          ++result.cache_misses;
        }
      }
      ref.key = key;
      reference_index[key] = result.references.size();
      row.reference = result.references.size();
      result.references.push_back(std::move(ref));
    }
    for (std::size_t later = r; later < cells.size(); ++later) {
      if (row_keys[later] == key) last_use[row.reference] = later;
    }
    Reference& ref = result.references[row.reference];
    const Film& rf = *ref.film;
    if (rf.width() != row.candidate.film.width() || rf.height() != row.candidate.film.height()) {
      throw InternalError(concat("the reference of ", join(sets, " "), " is ", rf.width(), " x ", rf.height(),
                                 ", the candidate ", row.candidate.film.width(), " x ", row.candidate.film.height()));
    }

    // Channels.
    const double voxel = session.voxel_mm(scene);
    row.metrics.voxel_mm = voxel;
    row.metrics.geometry = compare_geometry(row.candidate.film, rf, voxel);
    row.metrics.image = compare_images(row.candidate.film, rf);
    row.errors = channel_errors(row.candidate.film, rf, row.metrics, scene.ao.enabled, scene.shadows.enabled,
                                is_behind_wall_model(scene.shading.model));

    // Noise over seeds.
    if (o.seeds > 1) {
      const std::string& ch = result.channel == "normal" ? std::string("depth") : result.channel;
      std::vector<std::vector<double>> per_seed{channel_values(row.candidate.film, ch)};
      for (int k = 1; k < o.seeds; ++k) {
        std::vector<std::string> s = sets;
        s.push_back(concat("render.seed=", scene.render.seed + static_cast<std::uint64_t>(k)));
        PathRun extra = session.run(session.load(s), path);
        per_seed.push_back(channel_values(extra.film, ch));
      }
      const std::vector<double> reference_values = channel_values(rf, ch);
      NoiseStats noise;
      noise.seeds = o.seeds;
      double var_sum = 0.0, err2 = 0.0;
      std::size_t count = 0;
      const double K = o.seeds;
      for (std::size_t i = 0; i < reference_values.size(); ++i) {
        double s = 0.0, s2 = 0.0;
        bool ok = std::isfinite(reference_values[i]);
        for (const auto& v : per_seed) {
          ok = ok && std::isfinite(v[i]);
          s += v[i];
          s2 += v[i] * v[i];
        }
        if (!ok) continue;
        var_sum += std::max(0.0, (s2 - s * s / K) / (K - 1.0));
        err2 += (s / K - reference_values[i]) * (s / K - reference_values[i]);
        ++count;
      }
      if (count > 0) {
        noise.variance = var_sum / static_cast<double>(count);
        noise.std = std::sqrt(noise.variance);
        noise.rmse_of_mean = std::sqrt(err2 / static_cast<double>(count));
        noise.bias_rmse = std::sqrt(std::max(0.0, noise.rmse_of_mean * noise.rmse_of_mean - noise.variance / K));
      }
      row.noise = noise;
    }

    // The phantom's analytic surface.
    if (scene.volume.phantom && !scene.volume.memory && scene.surface.source == SurfaceSource::kOriginal) {
      const PhantomParams& pp = *scene.volume.phantom;
      const std::string field_key = concat(phantom_size_name(pp.size), ' ', pp.seed, ' ',
                                           patient_position_name(pp.position), ' ', number_text(pp.blur_sigma_mm));
      std::unique_ptr<PhantomField>& field = fields[field_key];
      if (!field) field = std::make_unique<PhantomField>(pp);
      row.truth = truth_error(row.candidate.film, *field, scene.surface.iso, voxel);
      if (!ref.truth.available) ref.truth = truth_error(rf, *field, scene.surface.iso, voxel);
    }

    // Rows keep numbers, not images; a reference goes after its last row.
    row.candidate.film = Film(1, 1);
    if (last_use[row.reference] == r) ref.film = std::make_shared<const Film>(1, 1);
    result.rows.push_back(std::move(row));
  }

  // Pareto front and the fastest row under the target, on the primary channel.
  std::vector<glm::dvec2> points;
  for (const ExperimentRow& row : result.rows) {
    const auto it = row.errors.find(result.channel);
    points.emplace_back(row.candidate.render_cpu_seconds, it == row.errors.end() ? kNaN : it->second.rmse);
  }
  const std::vector<bool> front = pareto_front(points);
  for (std::size_t i = 0; i < result.rows.size(); ++i) result.rows[i].pareto = front[i];
  if (o.target_error) {
    for (std::size_t i = 0; i < result.rows.size(); ++i) {
      if (!(points[i].y <= *o.target_error)) continue;
      const std::string p = path_name(result.rows[i].candidate.path);
      const auto it = result.fastest.find(p);
      if (it == result.fastest.end() || points[i].x < points[it->second].x) result.fastest[p] = i;
    }
  }
  // Convergence slopes over ao.samples.
  const auto samples_key = std::find_if(o.sweeps.begin(), o.sweeps.end(), [](const SweepSpec& s) {
    return s.key == "ao.samples";
  });
  if (samples_key != o.sweeps.end() && samples_key->values.size() >= 2) {
    std::map<std::vector<std::pair<std::string, std::string>>, std::vector<glm::dvec2>> groups;
    for (const ExperimentRow& row : result.rows) {
      std::vector<std::pair<std::string, std::string>> group;
      double samples = kNaN;
      for (const auto& [k, v] : row.values) {
        if (k == "ao.samples") {
          samples = std::strtod(v.c_str(), nullptr);
        } else {
          group.emplace_back(k, v);
        }
      }
      const auto it = row.errors.find("ao");
      if (it != row.errors.end()) groups[group].emplace_back(samples, it->second.rmse);
    }
    for (const auto& [group, pts] : groups) {
      SlopeFit fit;
      fit.group = group;
      fit.points = static_cast<int>(pts.size());
      fit.slope = log_log_slope(pts);
      result.slopes.push_back(fit);
    }
  }
  return result;
}

// ---- outputs -------------------------------------------------------------------------

nlohmann::json experiment_json(const ExperimentResult& x) {
  nlohmann::json keys = nlohmann::json::array(), values = nlohmann::json::object();
  for (const SweepSpec& s : x.sweeps) {
    keys.push_back(s.key);
    values[s.key] = s.values;
  }
  const ConvergenceOptions& c = x.convergence;
  nlohmann::json refs = nlohmann::json::array();
  for (const Reference& r : x.references) {
    nlohmann::json j = reference_meta(r);
    j["from_disk"] = r.from_disk;
    j["truth"] = truth_json(r.truth);
    refs.push_back(j);
  }
  nlohmann::json rows = nlohmann::json::array();
  for (const ExperimentRow& row : x.rows) {
    nlohmann::json errors = nlohmann::json::object();
    for (const auto& [name, e] : row.errors) errors[name] = channel_json(e);
    const GeometryErrorMetrics& g = row.metrics.geometry;
    nlohmann::json noise = nullptr;
    if (row.noise) {
      noise = {{"channel", x.channel == "normal" ? "depth" : x.channel}, {"seeds", row.noise->seeds},
               {"variance", row.noise->variance}, {"std", row.noise->std},
               {"rmse_of_mean", row.noise->rmse_of_mean}, {"bias_rmse", row.noise->bias_rmse}};
    }
    nlohmann::json stages = path_json(row.candidate)["stages"];
    rows.push_back({{"values", values_json(row.values)},
                    {"candidate", row.candidate.label},
                    {"path", path_name(row.candidate.path)},
                    {"reference_index", row.reference},
                    {"reference_reused", row.reference_reused},
                    {"render_s", row.candidate.render_seconds},
                    {"cpu_s", row.candidate.render_cpu_seconds},
                    {"build_s", row.candidate.build_seconds()},
                    {"total_s", row.candidate.total_seconds()},
                    {"stages", stages},
                    {"hits", {{"both", g.both_hit}, {"only_candidate", g.only_a}, {"only_reference", g.only_b},
                              {"mismatch_fraction", g.mismatch_fraction}}},
                    {"errors", errors},
                    {"noise", noise},
                    {"truth", truth_json(row.truth)},
                    {"pareto", row.pareto}});
  }
  nlohmann::json slopes = nlohmann::json::array();
  for (const SlopeFit& s : x.slopes) {
    slopes.push_back({{"group", values_json(s.group)}, {"slope", finite_or_null(s.slope)}, {"points", s.points}});
  }
  nlohmann::json fastest = nlohmann::json::object();
  for (const auto& [p, i] : x.fastest) fastest[p] = {{"row", i}, {"values", values_json(x.rows[i].values)}};
  return {{"keys", keys},
          {"values", values},
          {"channel", x.channel},
          {"seeds", x.seeds},
          {"reference",
           {{"kind", "converged"},
            {"path", path_name(x.reference_path)},
            {"ao_standard_error", c.ao_standard_error},
            {"ao_pass_samples", c.ao_pass_samples},
            {"ao_streams", c.ao_streams},
            {"ao_max_samples", c.ao_max_samples},
            {"fine_step_mm", c.fine_step_mm},
            {"fine_step_vox", c.fine_step_vox},
            {"cache_dir", x.cache_dir.string()},
            {"cache_hits", x.cache_hits},
            {"cache_misses", x.cache_misses},
            {"renders", refs}}},
          {"rows", rows},
          {"slopes", slopes},
          {"target_error", x.target_error ? nlohmann::json(*x.target_error) : nlohmann::json(nullptr)},
          {"fastest", fastest}};
}

std::string experiment_csv(const ExperimentResult& x) {
  std::ostringstream out;
  out << std::setprecision(9);
  for (const SweepSpec& s : x.sweeps) out << csv_field(s.key) << ',';
  out << "candidate,path,reference_index,reference_reused,render_s,cpu_s,build_s,total_s,mismatch_fraction";
  for (const std::string& ch : channel_names()) out << ',' << ch << "_rmse," << ch << "_bias," << ch << "_p99," << ch << "_max";
  out << ",image_psnr_db,image_ssim,noise_variance,noise_std,noise_bias_rmse,truth_mm_rms,truth_mm_p99,truth_vox_rms,"
         "reference_se_rms,reference_samples,ao_rmse_raw,ao_reference_variance,pareto";
  for (std::string_view st : all_standard_stages()) out << ',' << snake(st) << "_s," << snake(st) << "_reused";
  out << '\n';
  auto opt = [](bool has, double v) { return has ? general(v) : std::string(); };
  for (const ExperimentRow& row : x.rows) {
    for (const auto& kv : row.values) out << csv_field(kv.second) << ',';
    out << row.candidate.label << ',' << path_name(row.candidate.path) << ',' << row.reference << ','
        << (row.reference_reused ? 1 : 0) << ',' << row.candidate.render_seconds << ','
        << row.candidate.render_cpu_seconds << ',' << row.candidate.build_seconds() << ','
        << row.candidate.total_seconds() << ',' << row.metrics.geometry.mismatch_fraction;
    for (const std::string& ch : channel_names()) {
      const auto it = row.errors.find(ch);
      const bool has = it != row.errors.end();
      const ChannelError e = has ? it->second : ChannelError{};
      out << ',' << opt(has, e.rmse) << ',' << opt(has, e.bias) << ',' << opt(has, e.p99) << ',' << opt(has, e.max);
    }
    const ChannelError& img = row.errors.at("image");
    const Reference& ref = x.references[row.reference];
    out << ',' << general(img.psnr_db) << ',' << general(img.ssim) << ',' << opt(bool(row.noise), row.noise ? row.noise->variance : 0)
        << ',' << opt(bool(row.noise), row.noise ? row.noise->std : 0) << ','
        << opt(bool(row.noise), row.noise ? row.noise->bias_rmse : 0) << ','
        << opt(row.truth.available, row.truth.mm.rms) << ',' << opt(row.truth.available, row.truth.mm.p99) << ','
        << opt(row.truth.available, row.truth.vox.rms) << ',' << general(ref.se_rms) << ',' << ref.samples_per_pixel;
    const auto ao = row.errors.find("ao");
    const bool corrected = ao != row.errors.end() && !std::isnan(ao->second.rmse_raw);
    out << ',' << opt(corrected, corrected ? ao->second.rmse_raw : 0.0) << ','
        << opt(corrected, corrected ? ao->second.reference_variance : 0.0) << ',' << (row.pareto ? 1 : 0);
    for (std::string_view st : all_standard_stages()) {
      bool reused = false;
      for (const StageCost& c : row.candidate.stages) reused = reused || (c.stage == st && c.reused);
      out << ',' << row.candidate.stage_seconds(st) << ',' << (reused ? 1 : 0);
    }
    out << '\n';
  }
  return out.str();
}

std::string experiment_table(const ExperimentResult& x) {
  std::ostringstream out;
  std::vector<std::string> keys;
  for (const SweepSpec& s : x.sweeps) keys.push_back(s.key);
  out << "experiment " << join(keys, " x ") << ": " << x.rows.size() << " rows, " << x.channel
      << " error against the converged " << path_name(x.reference_path) << " reference\n";
  for (std::size_t i = 0; i < x.references.size(); ++i) {
    const Reference& r = x.references[i];
    out << "  reference " << i << ": " << r.label << ", " << r.technique;
    if (r.samples_per_pixel > 0) {
      out << ", " << r.rounds << " rounds (" << r.passes << " passes), " << r.samples_per_pixel << " AO samples a hit pixel on average ("
          << r.samples_per_pixel_min << " to " << r.samples_per_pixel_max << "), standard error rms "
          << fixed(r.se_rms, 5) << " p99 " << fixed(r.se_p99, 5) << " (bound on the rms "
          << x.convergence.ao_standard_error
          << (r.bound_met ? ", met" : ", NOT met: sample cap") << ")";
    }
    out << ", " << fixed(r.render_seconds, 2) << " s" << (r.from_disk ? " (from the cache)" : "");
    if (r.truth.available) out << ", truth rms " << fixed(r.truth.mm.rms, 4) << " mm";
    out << '\n';
  }
  std::size_t w = join(keys, " ").size() + 2;
  for (const ExperimentRow& row : x.rows) {
    std::vector<std::string> v;
    for (const auto& kv : row.values) v.push_back(kv.second);
    w = std::max(w, join(v, " ").size() + 2);
  }
  const int vw = static_cast<int>(w);
  if (x.channel == "ao") {
    out << "  ao rmse: the reference's own noise removed, sqrt(raw rmse^2 - mean reference se^2) (raw: metrics.json, "
           "sweep.csv)\n";
  }
  out << "  " << std::left << std::setw(vw) << join(keys, " ") << std::setw(16) << "candidate" << std::setw(11)
      << "rmse" << std::setw(11) << "bias" << std::setw(11) << "p99" << std::setw(11) << "noise std" << std::setw(10)
      << "render s" << std::setw(9) << "cpu s" << std::setw(9) << "build s" << "pareto\n";
  for (const ExperimentRow& row : x.rows) {
    std::vector<std::string> v;
    for (const auto& kv : row.values) v.push_back(kv.second);
    const auto it = row.errors.find(x.channel);
    const ChannelError e = it == row.errors.end() ? ChannelError{} : it->second;
    out << "  " << std::left << std::setw(vw) << join(v, " ") << std::setw(16) << row.candidate.label << std::setw(11)
        << fixed(e.rmse, 6) << std::setw(11) << fixed(e.bias, 6) << std::setw(11) << fixed(e.p99, 5) << std::setw(11)
        << (row.noise ? fixed(row.noise->std, 6) : std::string("-")) << std::setw(10)
        << fixed(row.candidate.render_seconds, 3) << std::setw(9) << fixed(row.candidate.render_cpu_seconds, 2)
        << std::setw(9) << fixed(row.candidate.build_seconds(), 3) << (row.pareto ? "*" : "") << '\n';
  }
  for (const SlopeFit& s : x.slopes) {
    std::vector<std::string> g;
    for (const auto& kv : s.group) g.push_back(concat(kv.first, "=", kv.second));
    out << "  slope of log ao rmse against log ao.samples" << (g.empty() ? "" : " at ") << join(g, " ") << ": "
        << fixed(s.slope, 3) << " (" << s.points << " points)\n";
  }
  if (x.target_error) {
    for (const std::string p : {"mesh", "implicit"}) {
      const auto it = x.fastest.find(p);
      bool swept = false;
      for (const ExperimentRow& row : x.rows) swept = swept || path_name(row.candidate.path) == p;
      if (!swept) continue;
      out << "  fastest " << p << " setting with " << x.channel << " rmse <= " << *x.target_error << ": ";
      if (it == x.fastest.end()) {
        out << "none of the rows\n";
      } else {
        std::vector<std::string> v;
        for (const auto& kv : x.rows[it->second].values) v.push_back(concat(kv.first, "=", kv.second));
        out << join(v, " ") << " (" << fixed(x.rows[it->second].candidate.render_cpu_seconds, 2) << " CPU-s, "
            << fixed(x.rows[it->second].candidate.render_seconds, 2) << " s wall)\n";
      }
    }
  }
  return out.str();
}

void write_experiment_plot(const fs::path& file, const ExperimentResult& x) {
  // Curves: rows that agree on every key but the first numeric one (its values label the
  // points), per candidate path.
  std::string along;
  for (const SweepSpec& s : x.sweeps) {
    const bool numeric = std::all_of(s.values.begin(), s.values.end(), [](const std::string& v) {
      char* end = nullptr;
      std::strtod(v.c_str(), &end);
      return end && *end == '\0';
    });
    if (numeric && s.key != "render.path") {
      along = s.key;
      break;
    }
  }
  static const glm::vec3 palette[] = {{0.12f, 0.36f, 0.70f}, {0.80f, 0.30f, 0.10f}, {0.20f, 0.60f, 0.25f},
                                      {0.55f, 0.25f, 0.65f}, {0.65f, 0.50f, 0.10f}, {0.10f, 0.60f, 0.65f},
                                      {0.85f, 0.40f, 0.60f}, {0.40f, 0.40f, 0.40f}};
  std::map<std::string, std::size_t> curve_index;
  std::vector<PlotSeries> curves;
  bool positive = true;
  std::vector<std::pair<double, double>> front;
  for (const ExperimentRow& row : x.rows) {
    const auto it = row.errors.find(x.channel);
    if (it == row.errors.end()) continue;
    std::vector<std::string> name{path_name(row.candidate.path)};
    std::string label;
    for (const auto& [k, v] : row.values) {
      if (k == along) {
        label = v;
      } else if (k != "render.path") {
        name.push_back(concat(k, "=", v));
      }
    }
    const std::string n = join(name, " ");
    if (!curve_index.count(n)) {
      curve_index[n] = curves.size();
      curves.push_back(PlotSeries{n, {}, {}, palette[curves.size() % std::size(palette)], true});
    }
    PlotSeries& s = curves[curve_index[n]];
    const glm::dvec2 p(row.candidate.render_cpu_seconds, it->second.rmse);
    s.points.push_back(p);
    s.labels.push_back(label);
    positive = positive && p.x > 0.0 && p.y > 0.0;
    if (row.pareto) front.emplace_back(p.x, p.y);
  }
  std::sort(front.begin(), front.end());
  PlotSeries pareto{"Pareto front", {}, {}, {0.0f, 0.0f, 0.0f}, true};
  for (const auto& [t, e] : front) pareto.points.emplace_back(t, e);
  PlotSpec plot;
  plot.title = concat(x.channel, " error against run time, converged ", path_name(x.reference_path), " reference");
  plot.x_label = "render CPU time, s (all threads)";
  plot.y_label = concat(x.channel, " RMSE");
  plot.log_x = positive;
  plot.log_y = positive;
  plot.series = std::move(curves);
  if (!pareto.points.empty()) plot.series.push_back(std::move(pareto));
  write_plot(file, plot);
}

}  // namespace colonray
