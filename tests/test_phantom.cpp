#include "src/phantom/phantom.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <numbers>
#include <optional>
#include <queue>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "src/core/errors.h"
#include "src/core/parallel.h"
#include "src/core/random.h"
#include "src/phantom/phantom_anatomy.h"
#include "src/phantom/tube_index.h"

namespace colonray {
namespace {

constexpr double kIsoHu = -650.0;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

std::string str(const glm::dvec3& v) {
  return concat("(", v.x, ", ", v.y, ", ", v.z, ")");
}

PhantomParams small_params(std::uint64_t seed = 1,
                           PatientPosition position = PatientPosition::kSupine) {
  PhantomParams p;
  p.size = PhantomSize::kSmall;
  p.seed = seed;
  p.position = position;
  return p;
}

std::string describe(const PhantomParams& p) {
  return concat("size ", phantom_size_name(p.size), ", seed ", p.seed, ", ",
                patient_position_name(p.position), ", noise ", p.noise_sigma_hu, " HU, blur ",
                p.blur_sigma_mm, " mm, spacing ", str(p.spacing));
}

double hu_at(const Volume& v, const glm::dvec3& world) {
  return v.sample_trilinear(v.geometry().voxel_from_world(world));
}

bool inside(const VolumeGeometry& g, const glm::ivec3& c) {
  return c.x >= 0 && c.y >= 0 && c.z >= 0 && c.x < g.dims.x && c.y < g.dims.y && c.z < g.dims.z;
}

glm::ivec3 nearest_voxel(const VolumeGeometry& g, const glm::dvec3& world) {
  return glm::ivec3(glm::round(g.voxel_from_world(world)));
}

// The 6-connected component of voxels satisfying `pred` that contains `seed`.
template <typename Pred>
std::vector<glm::ivec3> component(const Volume& v, const glm::ivec3& seed, Pred pred) {
  const VolumeGeometry& g = v.geometry();
  std::vector<glm::ivec3> out;
  if (!inside(g, seed) || !pred(v.at(seed.x, seed.y, seed.z))) return out;
  std::vector<char> seen(v.size(), 0);
  std::queue<glm::ivec3> queue;
  queue.push(seed);
  seen[v.index(seed.x, seed.y, seed.z)] = 1;
  const glm::ivec3 steps[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  while (!queue.empty()) {
    const glm::ivec3 c = queue.front();
    queue.pop();
    out.push_back(c);
    for (const glm::ivec3& d : steps) {
      const glm::ivec3 n = c + d;
      if (!inside(g, n)) continue;
      const std::size_t id = v.index(n.x, n.y, n.z);
      if (seen[id] || !pred(v.at(n.x, n.y, n.z))) continue;
      seen[id] = 1;
      queue.push(n);
    }
  }
  return out;
}

// The brightest voxel within 2 voxels of `world`: a seed inside a bright blob.
glm::ivec3 brightest_near(const Volume& v, const glm::dvec3& world) {
  const glm::ivec3 c = nearest_voxel(v.geometry(), world);
  glm::ivec3 best = c;
  for (int k = -2; k <= 2; ++k)
    for (int j = -2; j <= 2; ++j)
      for (int i = -2; i <= 2; ++i) {
        const glm::ivec3 q = c + glm::ivec3(i, j, k);
        if (inside(v.geometry(), q) &&
            (!inside(v.geometry(), best) || v.at(q.x, q.y, q.z) > v.at(best.x, best.y, best.z)))
          best = q;
      }
  return best;
}

// Voxels above `threshold` within `radius` of `center`, and the largest value there.
struct LocalCluster {
  int count = 0;
  float peak = -1e30f;
};
LocalCluster cluster_near(const Volume& v, const glm::dvec3& center, double radius,
                          double threshold) {
  const VolumeGeometry& g = v.geometry();
  LocalCluster out;
  const glm::ivec3 c = nearest_voxel(g, center);
  const glm::ivec3 r = glm::ivec3(glm::ceil(radius / g.spacing)) + 1;
  for (int k = c.z - r.z; k <= c.z + r.z; ++k)
    for (int j = c.y - r.y; j <= c.y + r.y; ++j)
      for (int i = c.x - r.x; i <= c.x + r.x; ++i) {
        if (!inside(g, {i, j, k})) continue;
        if (glm::length(g.world_from_voxel(glm::dvec3(i, j, k)) - center) > radius) continue;
        const float value = v.at(i, j, k);
        if (value > threshold) ++out.count;
        out.peak = std::max(out.peak, value);
      }
  return out;
}

// First distance along `dir` from `origin` where the trilinear value drops below the
// iso-value (the lumen boundary seen from the tissue side), or NaN.
double first_drop_below_iso(const Volume& v, const glm::dvec3& origin, const glm::dvec3& dir,
                            double max_t) {
  double prev_t = 0.0, prev = hu_at(v, origin);
  for (double t = 0.02; t <= max_t; t += 0.02) {
    const double value = hu_at(v, origin + t * dir);
    if (prev >= kIsoHu && value < kIsoHu)
      return prev_t + (t - prev_t) * (prev - kIsoHu) / (prev - value);
    prev_t = t;
    prev = value;
  }
  return kNaN;
}

// First distance along `dir` from `origin` where the value rises above the iso-value
// (the wall seen from the lumen), or NaN.
double first_rise_above_iso(const Volume& v, const glm::dvec3& origin, const glm::dvec3& dir,
                            double max_t) {
  double prev_t = 0.0, prev = hu_at(v, origin);
  for (double t = 0.02; t <= max_t; t += 0.02) {
    const double value = hu_at(v, origin + t * dir);
    if (prev < kIsoHu && value >= kIsoHu)
      return prev_t + (t - prev_t) * (kIsoHu - prev) / (value - prev);
    prev_t = t;
    prev = value;
  }
  return kNaN;
}

// Phantoms shared by the tests of this suite, generated once.
class SmallPhantom : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    supine_ = std::make_unique<Phantom>(make_phantom(small_params(1)));
    prone_ = std::make_unique<Phantom>(make_phantom(small_params(1, PatientPosition::kProne)));
  }
  static void TearDownTestSuite() {
    supine_.reset();
    prone_.reset();
  }
  static const Phantom& supine() { return *supine_; }
  static const Phantom& prone() { return *prone_; }

 private:
  inline static std::unique_ptr<Phantom> supine_;
  inline static std::unique_ptr<Phantom> prone_;
};

// ---------------------------------------------------------------------------------

TEST(PhantomParams, ParsesNamesAndRejectsOthers) {
  EXPECT_EQ(parse_phantom_size("small"), PhantomSize::kSmall);
  EXPECT_EQ(parse_phantom_size("default"), PhantomSize::kDefault);
  EXPECT_EQ(parse_phantom_size("full"), PhantomSize::kFull);
  EXPECT_EQ(phantom_size_name(PhantomSize::kFull), "full");
  EXPECT_EQ(parse_patient_position("prone"), PatientPosition::kProne);
  EXPECT_EQ(patient_position_name(PatientPosition::kSupine), "supine");
  for (const char* bad : {"", "Small", "huge", "default "}) {
    try {
      parse_phantom_size(bad);
      ADD_FAILURE() << "accepted size \"" << bad << "\"";
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("\"") + bad + "\""), std::string::npos)
          << e.what();
      EXPECT_NE(std::string(e.what()).find("small, default or full"), std::string::npos)
          << e.what();
    }
  }
  EXPECT_THROW(parse_patient_position("upright"), InvalidInput);
}

TEST(PhantomParams, DimsPerSizeComeWithoutGenerating) {
  PhantomParams p;
  const std::map<PhantomSize, glm::ivec3> expected = {{PhantomSize::kSmall, {128, 128, 110}},
                                                      {PhantomSize::kDefault, {256, 256, 200}},
                                                      {PhantomSize::kFull, {512, 512, 450}}};
  for (const auto& [size, dims] : expected) {
    p.size = size;
    const VolumeGeometry g = phantom_geometry(p);
    EXPECT_EQ(g.dims, dims) << describe(p);
    EXPECT_EQ(g.direction, glm::dmat3(1.0));
    for (int a = 0; a < 3; ++a) {
      EXPECT_DOUBLE_EQ(g.origin[a], -0.5 * (dims[a] - 1) * p.spacing[a])
          << describe(p) << " axis " << a;
    }
    // Centred on the world origin.
    glm::dvec3 lo, hi;
    g.world_bounds(lo, hi);
    EXPECT_NEAR(glm::length(lo + hi), 0.0, 1e-9) << describe(p);
  }
  p.size = PhantomSize::kSmall;
  EXPECT_LT(phantom_geometry(p).voxel_count(), 2'000'000u);
  // The field of view is fixed: a coarser spacing means fewer samples.
  p.spacing = {1.4, 1.4, 2.0};
  EXPECT_EQ(phantom_geometry(p).dims, glm::ivec3(64, 64, 55)) << describe(p);
  p.spacing = {0.5, 0.9, 1.3};
  EXPECT_EQ(phantom_geometry(p).dims, glm::ivec3(179, 100, 85))
      << describe(p);  // round(89.6/0.5) = 179
}

TEST(PhantomParams, RejectsInvalidValuesNamingTheParameter) {
  auto expect_rejected = [](const PhantomParams& p, const std::string& word) {
    try {
      phantom_geometry(p);
      ADD_FAILURE() << "accepted " << describe(p);
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(word), std::string::npos) << e.what();
    }
    EXPECT_THROW(make_phantom(p), InvalidInput) << describe(p);
  };
  PhantomParams p = small_params();
  for (double bad : {0.0, -0.7, kNaN, kInf}) {
    p.spacing = {0.7, bad, 1.0};
    expect_rejected(p, "spacing");
  }
  p = small_params();
  for (double bad : {-1.0, kNaN, kInf}) {
    p.noise_sigma_hu = bad;
    expect_rejected(p, "noise");
  }
  p = small_params();
  for (double bad : {-0.1, kNaN, kInf}) {
    p.blur_sigma_mm = bad;
    expect_rejected(p, "blur");
  }
  // 512 x 512 x 450 at 0.7 x 0.7 x 1.0 mm; at 0.3 mm the x axis would need 1195 samples.
  p = PhantomParams{};
  p.size = PhantomSize::kFull;
  p.spacing = {0.3, 0.7, 1.0};
  expect_rejected(p, "spacing");
  p.spacing = {0.7, 0.7, 0.4};  // 1125 along z
  expect_rejected(p, "1024");
  p.spacing = {0.35, 0.35, 0.44};  // exactly 1024, 1024, 1023: accepted
  EXPECT_NO_THROW(phantom_geometry(p));
}

TEST(Phantom, IsDeterministicForAnyThreadCount) {
  const PhantomParams p = small_params(7);
  auto generate = [&](int threads) {
    const ThreadLimit limit(threads);
    return make_phantom(p);
  };
  const Phantom one = generate(1);
  const Phantom two = generate(2);
  ASSERT_EQ(one.volume.size(), two.volume.size());
  EXPECT_EQ(std::memcmp(one.volume.samples().data(), two.volume.samples().data(),
                        one.volume.size() * sizeof(float)),
            0)
      << describe(p) << ": volumes differ between 1 and 2 threads";
  EXPECT_EQ(truth_to_json(one.truth).dump(), truth_to_json(two.truth).dump()) << describe(p);

  const Phantom other = make_phantom(small_params(8));
  std::size_t differing = 0;
  for (std::size_t n = 0; n < other.volume.size(); ++n)
    differing += other.volume.samples()[n] != one.volume.samples()[n];
  EXPECT_GT(differing, other.volume.size() / 2) << "seeds 7 and 8 give nearly the same volume";
  EXPECT_NE(truth_to_json(one.truth).dump(), truth_to_json(other.truth).dump());
  // The hero lesion does not move with the seed.
  const LesionTruth* hero7 = one.truth.find_lesion("hero");
  const LesionTruth* hero8 = other.truth.find_lesion("hero");
  ASSERT_NE(hero7, nullptr);
  ASSERT_NE(hero8, nullptr);
  EXPECT_EQ(hero7->center, hero8->center) << str(hero7->center) << " vs " << str(hero8->center);
  EXPECT_EQ(hero7->normal, hero8->normal);
}

// Parallel generation (the voxel and body passes on two threads) against the serial one
// (one thread), bit for bit, over seeds, positions and the randomized family.
TEST(Phantom, ParallelEqualsSerialBitForBitForEverySeed) {
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    PhantomParams p = small_params(seed, seed % 2 ? PatientPosition::kSupine : PatientPosition::kProne);
    p.family = seed >= 4;
    auto generate = [&](int threads) {
      ThreadLimit limit(threads);
      return limit.run([&] { return make_phantom(p); });
    };
    const Phantom serial = generate(1);
    const Phantom parallel = generate(2);
    ASSERT_EQ(serial.volume.size(), parallel.volume.size()) << describe(p);
    std::size_t differing = 0;
    for (std::size_t n = 0; n < serial.volume.size(); ++n) {
      differing += std::memcmp(&serial.volume.samples()[n], &parallel.volume.samples()[n], sizeof(float)) != 0;
    }
    EXPECT_EQ(differing, 0u) << describe(p) << (p.family ? ", family" : "") << ": voxels differ between 1 and 2 threads";
    EXPECT_EQ(truth_to_json(serial.truth).dump(), truth_to_json(parallel.truth).dump()) << describe(p);
  }
}

TEST_F(SmallPhantom, PolypCentresAreTissueWithAirBeyondTheirTops) {
  const Phantom& ph = supine();
  int polyps = 0;
  for (const LesionTruth& l : ph.truth.lesions) {
    if (l.kind == LesionKind::kFlat) continue;
    ++polyps;
    const double at_center = hu_at(ph.volume, l.center);
    EXPECT_GT(at_center, -100.0) << l.id << " centre " << str(l.center) << " is not tissue";
    const glm::dvec3 beyond = l.wall_point + (l.height_mm + 2.0) * l.normal;
    EXPECT_LT(hu_at(ph.volume, beyond), -850.0)
        << l.id << ": 2 mm beyond the top " << str(beyond) << " is not air";
    // The top along the normal: the wall seen from the centre.
    const double top = first_drop_below_iso(ph.volume, l.center, l.normal, 15.0);
    EXPECT_NEAR(glm::dot(l.center - l.wall_point, l.normal) + top, l.height_mm, 0.7)
        << l.id << " (" << lesion_kind_name(l.kind) << ", diameter " << l.diameter_mm << " mm)";
    EXPECT_NEAR(glm::length(l.normal), 1.0, 1e-12);
  }
  EXPECT_EQ(polyps, 2);
}

TEST_F(SmallPhantom, FlatLesionTopsLieAtTheirHeightAlongTheNormal) {
  for (const Phantom* ph : {&supine(), &prone()}) {
    int flats = 0;
    for (const LesionTruth& l : ph->truth.lesions) {
      if (l.kind != LesionKind::kFlat) continue;
      ++flats;
      // From the un-lesioned wall point the lesion is tissue, then (film and) air.
      const double expected = l.height_mm + (l.contrast ? l.contrast_thickness_mm : 0.0);
      const double crossing =
          first_drop_below_iso(ph->volume, l.wall_point, l.normal, expected + 4.0);
      EXPECT_NEAR(crossing, expected, 0.7)
          << l.id << " at " << str(l.wall_point) << " normal " << str(l.normal) << ", height "
          << l.height_mm << " mm, film " << l.contrast_thickness_mm << " mm, "
          << describe(ph->truth.params);
      EXPECT_GT(l.height_mm, 0.9);
      EXPECT_LT(l.height_mm, 4.1);
      EXPECT_NEAR(glm::distance(l.center, l.wall_point), l.height_mm, 1e-9);
    }
    EXPECT_EQ(flats, 2);
  }
}

// Distance from `p` to the segment [a, b].
double segment_distance(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b) {
  const glm::dvec3 ab = b - a;
  const double t = std::clamp(glm::dot(p - a, ab) / glm::dot(ab, ab), 0.0, 1.0);
  return glm::distance(p, a + t * ab);
}

TEST_F(SmallPhantom, CenterlineIsAirWithTheWallAtTheRadius) {
  for (const Phantom* ph : {&supine(), &prone()}) {
    const PhantomTruth& t = ph->truth;
    const Volume& v = ph->volume;
    const double length = t.centerline.back().arc_length_mm;
    const double g = t.params.position == PatientPosition::kSupine ? 1.0 : -1.0;
    int checked = 0;
    for (const CenterlinePoint& c : t.centerline) {
      EXPECT_LT(hu_at(v, c.position), -850.0)
          << "centerline point at s = " << c.arc_length_mm << " " << str(c.position);
      if (c.arc_length_mm < 8.0 || c.arc_length_mm > length - 8.0) continue;
      // Away from folds (where the wall is not at the radius)...
      bool on_fold = false;
      for (const FoldTruth& f : t.folds)
        on_fold |= std::abs(c.arc_length_mm - f.arc_length_mm) < 0.75 * f.thickness_mm + 1.0;
      if (on_fold) continue;
      const glm::dvec3 v_axis = glm::cross(c.tangent, c.frame_u);
      for (int a = 0; a < 12; ++a) {
        const double angle = 2.0 * std::numbers::pi * a / 12.0;
        const glm::dvec3 dir = std::cos(angle) * c.frame_u + std::sin(angle) * v_axis;
        const glm::dvec3 wall = c.position + c.radius_mm * dir;
        // ... and from whatever lies on the way to the wall or on it.
        bool blocked = false;
        for (const LesionTruth& l : t.lesions) {
          blocked |= glm::distance(wall, l.wall_point) < 0.5 * l.diameter_mm + 3.0 ||
                     segment_distance(l.center, c.position, wall) < 0.5 * l.diameter_mm + 2.0;
        }
        for (const DistractorTruth& d : t.distractors) {
          if (d.kind == DistractorKind::kBlood) continue;  // behind the wall
          if (d.kind == DistractorKind::kContrastPool) {
            double lo = 0.0, hi = length;  // between the folds that hold it
            for (const FoldTruth& f : t.folds) {
              if (f.arc_length_mm <= d.arc_length_mm) lo = std::max(lo, f.arc_length_mm);
              if (f.arc_length_mm >= d.arc_length_mm) hi = std::min(hi, f.arc_length_mm);
            }
            blocked |= c.arc_length_mm > lo && c.arc_length_mm < hi &&
                       (wall.y - *d.fluid_level_y) * g > -1.5;
          } else {
            blocked |= segment_distance(d.center, c.position, wall) < 0.75 * d.size_mm + 2.0;
          }
        }
        if (blocked) continue;
        ++checked;
        const double crossing = first_rise_above_iso(v, c.position, dir, c.radius_mm + 6.0);
        EXPECT_NEAR(crossing, c.radius_mm, 0.7)
            << "s = " << c.arc_length_mm << ", angle " << angle * 180.0 / std::numbers::pi
            << " deg, radius " << c.radius_mm << " mm, " << describe(t.params);
      }
    }
    EXPECT_GT(checked, 100) << "too few plain directions to check, " << describe(t.params);
  }
}

TEST_F(SmallPhantom, LumenStaysInsideAndTheBodyHasOutsideAir) {
  const Volume& v = supine().volume;
  const VolumeGeometry& g = v.geometry();
  const PhantomTruth& t = supine().truth;
  const auto is_air = [](float value) { return value < kIsoHu; };
  const std::vector<glm::ivec3> lumen =
      component(v, nearest_voxel(g, t.centerline[t.centerline.size() / 2].position), is_air);
  ASSERT_GT(lumen.size(), 10000u);
  for (const glm::ivec3& c : lumen) {
    const bool on_border = c.x == 0 || c.y == 0 || c.z == 0 || c.x == g.dims.x - 1 ||
                           c.y == g.dims.y - 1 || c.z == g.dims.z - 1;
    ASSERT_FALSE(on_border) << "lumen voxel " << c.x << "," << c.y << "," << c.z
                            << " on the volume border";
  }
  // One closed tube: every centerline point lies in the same lumen.
  std::vector<char> in_lumen(v.size(), 0);
  for (const glm::ivec3& c : lumen) in_lumen[v.index(c.x, c.y, c.z)] = 1;
  for (const CenterlinePoint& c : t.centerline) {
    const glm::ivec3 q = nearest_voxel(g, c.position);
    EXPECT_TRUE(in_lumen[v.index(q.x, q.y, q.z)])
        << "centerline point s = " << c.arc_length_mm << " not in the lumen";
  }
  // Outside air touches the border and is not the lumen.
  const std::vector<glm::ivec3> outside = component(v, {0, 0, g.dims.z / 2}, is_air);
  EXPECT_GT(outside.size(), 50000u);
  EXPECT_FALSE(in_lumen[v.index(0, 0, g.dims.z / 2)]);
  // Soft tissue between the colon and the skin, on the x axis near the body's edge.
  const glm::dvec3 tissue(38.0, 0.0, 0.0);
  EXPECT_NEAR(hu_at(v, tissue), 40.0, 25.0) << str(tissue);
}

TEST(Phantom, FilmCoveredLesionsMakeThesisSizedClusters) {
  for (std::uint64_t seed : {1, 2, 3}) {
    const PhantomParams p = small_params(seed);
    const Phantom ph = make_phantom(p);
    int films = 0;
    for (const LesionTruth& l : ph.truth.lesions) {
      if (!l.contrast) continue;
      ++films;
      const LocalCluster c = cluster_near(ph.volume, l.center, 6.0, 100.0);
      EXPECT_GE(c.count, 20) << l.id << ", " << describe(p);
      EXPECT_LE(c.count, 100) << l.id << ", " << describe(p);
      EXPECT_GE(c.peak, 100.0f) << l.id << ", " << describe(p);
      EXPECT_LE(c.peak, 400.0f) << l.id << ", " << describe(p);
      EXPECT_GE(l.contrast_hu, 300.0);
      EXPECT_LE(l.contrast_hu, 600.0);
    }
    EXPECT_EQ(films, 1) << describe(p);
    // The small tagged stool is the realistic false positive: a cluster of the same size.
    for (const DistractorTruth& d : ph.truth.distractors) {
      if (d.kind != DistractorKind::kStoolTagged) continue;
      const auto blob = component(ph.volume, brightest_near(ph.volume, d.center),
                                  [](float x) { return x > 100.0f; });
      EXPECT_GE(blob.size(), 20u) << d.id << " (" << d.size_mm << " mm), " << describe(p);
      EXPECT_LE(blob.size(), 100u) << d.id << " (" << d.size_mm << " mm), " << describe(p);
    }
  }
}

// The pool's voxels above 100 HU: on the dependent side of the level, hundreds of them.
void expect_pool_below_level(const Phantom& ph, double gravity_y) {
  const DistractorTruth* pool = nullptr;
  for (const DistractorTruth& d : ph.truth.distractors)
    if (d.kind == DistractorKind::kContrastPool) pool = &d;
  ASSERT_NE(pool, nullptr);
  ASSERT_TRUE(pool->fluid_level_y.has_value());
  const double level = *pool->fluid_level_y;
  EXPECT_GT((pool->center.y - level) * gravity_y, 0.0)
      << "pool centre " << str(pool->center) << ", level y = " << level;
  const auto fluid = component(ph.volume, brightest_near(ph.volume, pool->center),
                               [](float x) { return x > 100.0f; });
  EXPECT_GE(fluid.size(), 300u) << describe(ph.truth.params);
  EXPECT_LE(fluid.size(), 20000u) << describe(ph.truth.params);
  double worst = -1e9;
  for (const glm::ivec3& c : fluid) {
    const double y = ph.volume.geometry().world_from_voxel(glm::dvec3(c)).y;
    worst = std::max(worst, (level - y) * gravity_y);  // > 0: on the non-dependent side
  }
  EXPECT_LT(worst, 1.5) << "a pool voxel lies " << worst
                        << " mm above the fluid level y = " << level << ", "
                        << describe(ph.truth.params);
}

TEST_F(SmallPhantom, PoolSitsOnTheDependentSideOfItsLevel) {
  expect_pool_below_level(supine(), +1.0);
  expect_pool_below_level(prone(), -1.0);
}

TEST_F(SmallPhantom, ProneMovesOnlyWhatGravityMoves) {
  const PhantomTruth& s = supine().truth;
  const PhantomTruth& p = prone().truth;
  ASSERT_EQ(s.lesions.size(), p.lesions.size());
  for (std::size_t n = 0; n < s.lesions.size(); ++n) {
    EXPECT_EQ(s.lesions[n].center, p.lesions[n].center) << s.lesions[n].id;
  }
  ASSERT_EQ(s.folds.size(), p.folds.size());
  ASSERT_EQ(s.centerline.size(), p.centerline.size());
  EXPECT_EQ(s.centerline[10].position, p.centerline[10].position);
  ASSERT_EQ(s.distractors.size(), p.distractors.size());
  for (std::size_t n = 0; n < s.distractors.size(); ++n) {
    const DistractorTruth& a = s.distractors[n];
    const DistractorTruth& b = p.distractors[n];
    ASSERT_EQ(a.id, b.id);
    // Relative to the centerline at their arc length, fluid and stool swap sides.
    auto centerline_at = [&](double arc) {
      const CenterlinePoint* best = &s.centerline.front();
      for (const CenterlinePoint& q : s.centerline)
        if (std::abs(q.arc_length_mm - arc) < std::abs(best->arc_length_mm - arc)) best = &q;
      return best->position;
    };
    if (a.kind == DistractorKind::kBlood) {
      EXPECT_EQ(a.center, b.center) << a.id;
    } else {
      const glm::dvec3 ca = centerline_at(a.arc_length_mm), cb = centerline_at(b.arc_length_mm);
      EXPECT_GT(a.center.y - ca.y, 2.0)
          << a.id << " supine " << str(a.center) << ", centerline " << str(ca);
      EXPECT_LT(b.center.y - cb.y, -2.0)
          << b.id << " prone " << str(b.center) << ", centerline " << str(cb);
    }
  }
}

TEST(Phantom, NoiseSigmaMatchesTheParameter) {
  for (double sigma : {0.0, 20.0, 35.0}) {
    PhantomParams p = small_params(3);
    p.noise_sigma_hu = sigma;
    p.spacing = {0.7, 0.7, 2.0};  // fewer slices: the corners are uniform air all along z
    const Phantom ph = make_phantom(p);
    const VolumeGeometry& g = ph.volume.geometry();
    double sum = 0.0, sum_sq = 0.0;
    std::size_t n = 0;
    for (int k = 0; k < g.dims.z; ++k)
      for (int j : {0, 1, 2, 3, 4, 5, g.dims.y - 6, g.dims.y - 5, g.dims.y - 4, g.dims.y - 3,
                    g.dims.y - 2, g.dims.y - 1})
        for (int i : {0, 1, 2, 3, 4, 5, g.dims.x - 6, g.dims.x - 5, g.dims.x - 4, g.dims.x - 3,
                      g.dims.x - 2, g.dims.x - 1}) {
          const double v = ph.volume.at(i, j, k);
          sum += v;
          sum_sq += v * v;
          ++n;
        }
    const double mean = sum / static_cast<double>(n);
    const double sd = std::sqrt(std::max(sum_sq / static_cast<double>(n) - mean * mean, 0.0));
    EXPECT_NEAR(mean, -1000.0, 0.05 * sigma + 1e-3)
        << describe(p) << " over " << n << " corner voxels";
    EXPECT_NEAR(sd, sigma, 0.04 * sigma + 1e-3) << describe(p) << " over " << n << " corner voxels";
  }
}

TEST(Phantom, BoundariesCarryTheExactBlurOfAPlanarEdge) {
  // On the x axis the body's elliptical edge is at x = 42 mm with a first-order distance
  // that is exact there; the value is -1000 + 1040 Φ((42 - x) / σ).
  for (double blur : {0.0, 0.6, 1.2}) {
    PhantomParams p = small_params(1);
    p.noise_sigma_hu = 0.0;
    p.blur_sigma_mm = blur;
    p.spacing = {0.35, 89.6 / 91.0, 2.0};  // an odd number of rows: one at y = 0
    const Phantom ph = make_phantom(p);
    const VolumeGeometry& g = ph.volume.geometry();
    const int j = g.dims.y / 2;  // y = 0 (odd number of rows)
    ASSERT_NEAR(g.world_from_voxel(glm::dvec3(0, j, 0)).y, 0.0, 1e-9);
    for (int i = 0; i < g.dims.x; ++i) {
      const double x = g.world_from_voxel(glm::dvec3(i, j, 0)).x;
      if (x < 39.0) continue;
      const double expected =
          blur > 0.0 ? -1000.0 + 1040.0 * 0.5 * std::erfc(-(42.0 - x) / (blur * std::sqrt(2.0)))
                     : (x < 42.0 ? 40.0 : (x > 42.0 ? -1000.0 : -480.0));
      for (int k : {0, g.dims.z / 2, g.dims.z - 1}) {
        EXPECT_NEAR(ph.volume.at(i, j, k), expected, 0.01) << "x = " << x << " mm, " << describe(p);
      }
    }
  }
}

TEST(TubeIndex, FindsTheBruteForceClosestPoint) {
  const PhantomAnatomy a = make_phantom_anatomy(PhantomSize::kSmall, 2, PatientPosition::kSupine);
  PhantomParams p = small_params(2);
  const VolumeGeometry g = phantom_geometry(p);
  const double reach = anatomy_reach_mm(a, p.blur_sigma_mm);
  const TubeIndex index(a.curve, g, reach, anatomy_item_bounds(a, p.blur_sigma_mm));
  Rng rng(99);
  int near = 0;
  for (int n = 0; n < 20000; ++n) {
    const glm::ivec3 c(static_cast<int>(rng.uniform() * g.dims.x), static_cast<int>(rng.uniform() * g.dims.y),
                       static_cast<int>(rng.uniform() * g.dims.z));
    const glm::dvec3 w = g.world_from_voxel(glm::dvec3(c));
    const CenterlineProjection brute = a.curve.project(w);
    const std::size_t cell = index.cell_of(c.x, c.y, c.z);
    if (!index.near(cell)) {
      // A far cell: the whole cell is beyond reach.
      EXPECT_GT(std::sqrt(brute.distance_sq), reach) << "voxel " << c.x << "," << c.y << "," << c.z;
      continue;
    }
    ++near;
    const CenterlineProjection fast = index.closest(w, cell);
    EXPECT_EQ(fast.distance_sq, brute.distance_sq) << "voxel " << c.x << "," << c.y << "," << c.z;
    // Any hint gives the same answer.
    const CenterlineProjection hinted = index.closest(w, cell, (brute.segment + 37) % a.curve.segment_count());
    EXPECT_EQ(hinted.segment, fast.segment);
    EXPECT_EQ(hinted.t, fast.t);
  }
  EXPECT_GT(near, 2000);
}

TEST(Phantom, VoxelsEqualTheBruteForceModel) {
  // The volume (without noise) is the analytic model evaluated at the voxel centres:
  // the tube index and item binning change the speed, not the values.
  PhantomParams p = small_params(3);
  p.noise_sigma_hu = 0.0;
  p.spacing = {1.4, 1.4, 2.0};
  const Phantom ph = make_phantom(p);
  const PhantomAnatomy a = make_phantom_anatomy(p.size, p.seed, p.position);
  const VolumeGeometry& g = ph.volume.geometry();
  Rng rng(5);
  double worst = 0.0;
  for (int n = 0; n < 4000; ++n) {
    const glm::ivec3 c(static_cast<int>(rng.uniform() * g.dims.x), static_cast<int>(rng.uniform() * g.dims.y),
                       static_cast<int>(rng.uniform() * g.dims.z));
    const double expected = anatomy_hu(a, g.world_from_voxel(glm::dvec3(c)), p.blur_sigma_mm);
    const double error = std::abs(ph.volume.at(c.x, c.y, c.z) - expected);
    worst = std::max(worst, error);
    EXPECT_LT(error, 1e-3) << "voxel " << c.x << "," << c.y << "," << c.z << ": " << ph.volume.at(c.x, c.y, c.z)
                           << " HU, model " << expected << " HU";
  }
  // Along the hero's normal, every material of the flat lesion shows up in order.
  const LesionTruth& hero = *ph.truth.find_lesion("hero");
  EXPECT_NEAR(anatomy_hu(a, hero.wall_point - 1.5 * hero.normal, 0.0), 60.0, 1e-9);  // lesion tissue in the wall
  EXPECT_NEAR(anatomy_hu(a, hero.center - 0.3 * hero.normal, 0.0), 60.0, 1e-9);      // lesion top
  EXPECT_NEAR(anatomy_hu(a, hero.center + 0.5 * hero.contrast_thickness_mm * hero.normal, 0.0), hero.contrast_hu, 1e-9);
  EXPECT_NEAR(anatomy_hu(a, hero.center + (hero.contrast_thickness_mm + 0.5) * hero.normal, 0.0), -1000.0, 1e-9);
  EXPECT_NEAR(anatomy_hu(a, hero.wall_point - 4.5 * hero.normal, 0.0), -100.0, 1e-9);  // fat behind the wall
}

TEST(Phantom, AnatomyDoesNotDependOnSpacingBlurOrNoise) {
  PhantomParams a = small_params(5);
  PhantomParams b = a;
  b.spacing = {1.2, 1.0, 1.5};
  b.blur_sigma_mm = 1.0;
  b.noise_sigma_hu = 5.0;
  const PhantomTruth ta = make_phantom_truth(a);
  const PhantomTruth tb = make_phantom_truth(b);
  ASSERT_EQ(ta.lesions.size(), tb.lesions.size());
  for (std::size_t n = 0; n < ta.lesions.size(); ++n)
    EXPECT_EQ(ta.lesions[n].center, tb.lesions[n].center);
  EXPECT_NE(ta.geometry.dims, tb.geometry.dims);
  // make_phantom_truth is the truth make_phantom returns.
  PhantomParams c = a;
  c.spacing = {2.0, 2.0, 2.0};
  EXPECT_EQ(truth_to_json(make_phantom(c).truth).dump(),
            truth_to_json(make_phantom_truth(c)).dump());
}

// Layouts of every size (truth only, no volumes): counts, ranges and no overlaps.
TEST(PhantomLayout, EverySizeAndSeedMeetsItsContract) {
  struct Expect {
    PhantomSize size;
    int folds_min, folds_max, sessile, pedunculated, flat_film, flat_plain, pools, tagged, untagged,
        blood;
    double radius_lo, radius_hi;
  };
  const Expect expects[] = {
      {PhantomSize::kSmall, 3, 4, 1, 1, 1, 1, 1, 1, 1, 1, 15.0, 22.0},
      {PhantomSize::kDefault, 12, 18, 3, 3, 3, 2, 1, 3, 2, 4, 15.0, 25.0},
      {PhantomSize::kFull, 35, 50, 10, 7, 9, 5, 3, 9, 6, 11, 15.0, 30.0},
  };
  for (const Expect& e : expects) {
    std::optional<glm::dvec3> hero_center;
    for (std::uint64_t seed = 1; seed <= 6; ++seed) {
      std::vector<LesionTruth> supine_lesions;
      for (PatientPosition position : {PatientPosition::kSupine, PatientPosition::kProne}) {
        PhantomParams p;
        p.size = e.size;
        p.seed = seed;
        p.position = position;
        const PhantomTruth t = make_phantom_truth(p);
        const std::string where = describe(p);
        const int folds = static_cast<int>(t.folds.size());
        EXPECT_GE(folds, e.folds_min) << where;
        EXPECT_LE(folds, e.folds_max) << where;
        std::map<std::string, int> counts;
        for (const LesionTruth& l : t.lesions) {
          counts[l.kind == LesionKind::kFlat ? (l.contrast ? "flat-film" : "flat")
                                             : std::string(lesion_kind_name(l.kind))]++;
        }
        for (const DistractorTruth& d : t.distractors)
          counts[std::string(distractor_kind_name(d.kind))]++;
        EXPECT_EQ(counts["polyp-sessile"], e.sessile) << where;
        EXPECT_EQ(counts["polyp-pedunculated"], e.pedunculated) << where;
        EXPECT_EQ(counts["flat-film"], e.flat_film) << where;
        EXPECT_EQ(counts["flat"], e.flat_plain) << where;
        EXPECT_EQ(counts["contrast-pool"], e.pools) << where;
        EXPECT_EQ(counts["stool-tagged"], e.tagged) << where;
        EXPECT_EQ(counts["stool-untagged"], e.untagged) << where;
        EXPECT_EQ(counts["blood"], e.blood) << where;

        // The centerline: radii in range, the lumen inside the field of view.
        const glm::dvec3 half_fov = 0.5 * phantom_field_of_view_mm(e.size);
        for (const CenterlinePoint& c : t.centerline) {
          ASSERT_GE(c.radius_mm, e.radius_lo) << where << " s = " << c.arc_length_mm;
          ASSERT_LE(c.radius_mm, e.radius_hi) << where << " s = " << c.arc_length_mm;
          for (int a = 0; a < 3; ++a)
            ASSERT_LT(std::abs(c.position[a]) + c.radius_mm + 3.0, half_fov[a]) << where;
        }
        // The hero: a contrast-covered flat lesion on a side wall between two folds
        // 10-14 mm away, the same for every seed.
        ASSERT_FALSE(t.lesions.empty());
        const LesionTruth& hero = t.lesions.front();
        EXPECT_EQ(hero.id, "hero") << where;
        EXPECT_EQ(hero.kind, LesionKind::kFlat) << where;
        EXPECT_TRUE(hero.contrast) << where;
        EXPECT_LT(std::abs(hero.normal.y), 0.5)
            << "hero faces the dependent side: normal " << str(hero.normal) << ", " << where;
        double before = 1e9, after = 1e9;
        for (const FoldTruth& f : t.folds) {
          if (f.arc_length_mm < hero.arc_length_mm)
            before = std::min(before, hero.arc_length_mm - f.arc_length_mm);
          if (f.arc_length_mm > hero.arc_length_mm)
            after = std::min(after, f.arc_length_mm - hero.arc_length_mm);
        }
        EXPECT_GE(before, 10.0) << where;
        EXPECT_LE(before, 14.0) << where;
        EXPECT_GE(after, 10.0) << where;
        EXPECT_LE(after, 14.0) << where;
        if (!hero_center) hero_center = hero.center;
        EXPECT_EQ(*hero_center, hero.center) << where;
        // The anatomy does not depend on the position.
        if (position == PatientPosition::kSupine) {
          supine_lesions = t.lesions;
        } else {
          ASSERT_EQ(t.lesions.size(), supine_lesions.size()) << where;
          for (std::size_t n = 0; n < t.lesions.size(); ++n) {
            EXPECT_EQ(t.lesions[n].id, supine_lesions[n].id) << where;
            EXPECT_EQ(t.lesions[n].center, supine_lesions[n].center)
                << t.lesions[n].id << ", " << where;
          }
        }

        // Lesions: off the folds, apart from each other, clear of the fluid.
        for (std::size_t i = 0; i < t.lesions.size(); ++i) {
          const LesionTruth& l = t.lesions[i];
          EXPECT_NEAR(glm::length(l.normal), 1.0, 1e-9) << l.id;
          EXPECT_GE(l.diameter_mm, 3.0) << l.id;
          EXPECT_LE(l.diameter_mm, 10.0) << l.id;
          for (const FoldTruth& f : t.folds) {
            // (a footprint spans diameter / stretch of arc length; stretch <= 1.5)
            EXPECT_GT(std::abs(l.arc_length_mm - f.arc_length_mm),
                      0.75 * f.thickness_mm + 0.5 * l.diameter_mm / 1.5)
                << l.id << " overlaps the fold at s = " << f.arc_length_mm << ", " << where;
          }
          for (std::size_t j = i + 1; j < t.lesions.size(); ++j) {
            const LesionTruth& m = t.lesions[j];
            EXPECT_GT(glm::distance(l.wall_point, m.wall_point),
                      0.5 * (l.diameter_mm + m.diameter_mm))
                << l.id << " and " << m.id << " overlap, " << where;
          }
          for (const DistractorTruth& d : t.distractors) {
            if (d.kind != DistractorKind::kContrastPool) continue;
            // Wall points are above the fluid level in both positions.
            EXPECT_GT(glm::distance(l.wall_point, d.center), 0.5 * l.diameter_mm)
                << l.id << ", " << where;
            const double g = position == PatientPosition::kSupine ? 1.0 : -1.0;
            double lo = 0.0, hi = 1e9;  // the folds that hold the pool
            for (const FoldTruth& f : t.folds) {
              if (f.arc_length_mm <= d.arc_length_mm) lo = std::max(lo, f.arc_length_mm);
              if (f.arc_length_mm >= d.arc_length_mm) hi = std::min(hi, f.arc_length_mm);
            }
            if (l.arc_length_mm > lo - 0.5 * l.diameter_mm &&
                l.arc_length_mm < hi + 0.5 * l.diameter_mm) {
              EXPECT_LT((l.wall_point.y - *d.fluid_level_y) * g, -1.0)
                  << l.id << " is under " << d.id << ", " << where;
            }
          }
        }
      }
    }
  }
}

TEST(PhantomTruth, JsonRoundTripsExactly) {
  const PhantomTruth t = make_phantom_truth(small_params(4, PatientPosition::kProne));
  const nlohmann::json j = truth_to_json(t);
  const PhantomTruth back = truth_from_json(nlohmann::json::parse(j.dump()));
  EXPECT_EQ(truth_to_json(back).dump(), j.dump());
  EXPECT_EQ(back.params.size, PhantomSize::kSmall);
  EXPECT_EQ(back.params.seed, 4u);
  EXPECT_EQ(back.params.position, PatientPosition::kProne);
  EXPECT_EQ(back.geometry.dims, t.geometry.dims);
  EXPECT_EQ(back.geometry.origin, t.geometry.origin);
  EXPECT_EQ(back.geometry.direction, t.geometry.direction);
  ASSERT_EQ(back.centerline.size(), t.centerline.size());
  EXPECT_EQ(back.centerline[7].position, t.centerline[7].position);
  EXPECT_EQ(back.centerline[7].frame_u, t.centerline[7].frame_u);
  ASSERT_EQ(back.lesions.size(), t.lesions.size());
  EXPECT_EQ(back.lesions[0].center, t.lesions[0].center);
  EXPECT_EQ(back.lesions[0].contrast_hu, t.lesions[0].contrast_hu);
  ASSERT_EQ(back.distractors.size(), t.distractors.size());
  EXPECT_EQ(back.distractors[0].fluid_level_y, t.distractors[0].fluid_level_y);
  EXPECT_EQ(j["lesions"][0]["id"], "hero");
  EXPECT_EQ(j["lesions"][0]["kind"], "flat");
  EXPECT_EQ(j["distractors"][0]["kind"], "contrast-pool");
}

TEST(PhantomTruth, MalformedJsonNamesTheKey) {
  const nlohmann::json good = truth_to_json(make_phantom_truth(small_params(1)));
  auto expect_error = [&](const nlohmann::json& j, const std::string& key) {
    try {
      truth_from_json(j);
      ADD_FAILURE() << "accepted JSON with a bad " << key;
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  };
  nlohmann::json j = good;
  j["lesions"][2].erase("normal");
  expect_error(j, "lesions[2].normal");
  j = good;
  j["params"]["size"] = "medium";
  expect_error(j, "params.size");
  j = good;
  j["centerline"][3]["radius"] = "wide";
  expect_error(j, "centerline[3].radius");
  j = good;
  j["distractors"][0].erase("fluid_level_y");
  expect_error(j, "distractors[0].fluid_level_y");
  j = good;
  j["geometry"]["dims"] = nlohmann::json::array({1, 2});
  expect_error(j, "geometry.dims");
  expect_error(nlohmann::json::array(), "<root>");
}

}  // namespace
}  // namespace colonray
