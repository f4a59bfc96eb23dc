#include "features/candidates.h"

#include <algorithm>

#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "features/connected_components.h"
#include "features/dilation.h"
#include "features/evaluation.h"
#include "features/masked_filter.h"
#include "features/gaussian_smooth.h"
#include "src/core/errors.h"
#include "src/phantom/phantom.h"
#include "temp_dir.h"
#include "src/io/candidates_json.h"
#include "src/io/evaluation_json.h"

namespace colonray {
namespace {

std::string str(const glm::dvec3& v) { return concat("(", v.x, ", ", v.y, ", ", v.z, ")"); }

// ---- shape features on synthetic dependent walls ------------------------------------------

// A wall facing −y (the dependent wall of a supine patient: lumen at y < 16 mm, tissue
// beyond) with one object at the centre, blurred by σ 0.6 mm like the phantom.
enum class Bump { kFilmOnLesion, kFilmOnWall, kStool, kPool, kLargeFilmOnLesion, kLargeStool, kPuddle };

struct DependentWall {
  Volume volume;
  glm::dvec3 center;  // on the un-lesioned wall
};

// Nominal HU at p (sharp boundaries).
double dependent_wall_hu(Bump bump, const glm::dvec3& p, const glm::dvec3& c, double yw) {
  const double r = std::hypot(p.x - c.x, p.z - c.z);
  double hu = p.y > yw ? 40.0 : -1000.0;
  switch (bump) {
    case Bump::kFilmOnLesion:  // 2.5 mm plateau of 60 HU, 8 mm wide, 1.2 mm film of 450 HU
      if (r < 4.0 && p.y > yw - 2.5 && p.y <= yw) hu = 60.0;
      if (r < 3.0 && p.y > yw - 3.7 && p.y <= yw - 2.5) hu = 450.0;
      break;
    case Bump::kFilmOnWall:
      if (r < 3.0 && p.y > yw - 1.2 && p.y <= yw) hu = 450.0;
      break;
    case Bump::kStool: {  // a 4 mm ball of 600 HU resting on the wall, sunk 0.7 mm
      const glm::dvec3 s(c.x, yw - 1.3, c.z);
      if (glm::length(p - s) < 2.0) hu = 600.0;
      break;
    }
    case Bump::kPool:  // fluid over the whole wall, 2.5 mm deep, level y = 13.5
      if (p.y > yw - 2.5 && p.y <= yw) hu = 500.0;
      break;
    case Bump::kLargeFilmOnLesion:  // 2 mm plateau 15 mm wide under a 1.2 mm film 13 mm wide (159 mm³)
      if (r < 7.5 && p.y > yw - 2.0 && p.y <= yw) hu = 60.0;
      if (r < 6.5 && p.y > yw - 3.2 && p.y <= yw - 2.0) hu = 350.0;
      break;
    case Bump::kLargeStool: {  // a 7 mm ball of 350 HU (the HU of a film), sunk 1 mm
      const glm::dvec3 s(c.x, yw - 2.5, c.z);
      if (glm::length(p - s) < 3.5) hu = 350.0;
      break;
    }
    case Bump::kPuddle:  // a fragment of a pool: 1.5 mm of 450 HU fluid, 10 mm across, level
      if (r < 5.0 && p.y > yw - 1.5 && p.y <= yw) hu = 450.0;
      break;
  }
  return hu;
}

DependentWall dependent_wall(Bump bump) {
  VolumeGeometry g;
  g.dims = {50, 40, 34};
  g.spacing = {0.7, 0.7, 1.0};
  Volume v(g, 0.0f);
  const double yw = 16.0;
  const glm::dvec3 c(24.5 * 0.7, yw, 16.5);
  // Partial volume: the mean of 4 x 4 x 4 sub-samples per voxel, then the blur.
  for (int k = 0; k < g.dims.z; ++k)
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i) {
        double sum = 0.0;
        for (int s = 0; s < 64; ++s) {
          const glm::dvec3 sub((s & 3) * 0.25 - 0.375, ((s >> 2) & 3) * 0.25 - 0.375,
                               ((s >> 4) & 3) * 0.25 - 0.375);
          sum += dependent_wall_hu(bump, g.world_from_voxel(glm::dvec3(i, j, k) + sub), c, yw);
        }
        v.at(i, j, k) = static_cast<float>(sum / 64.0);
      }
  return {gaussian_smooth(v, 0.5), c};
}

CandidateParams synthetic_params() {
  CandidateParams p;
  p.masks.exclude_border_air = false;  // the lumen half-space reaches the grid's faces
  p.clusters.keep_large = true;        // the film sizes here are not tuned to 20-100 voxels
  p.clusters.ceiling_mm3 = 1e9;        // the pool covers the whole wall of the grid
  return p;
}

std::vector<Candidate> of_kind(const std::vector<Candidate>& all, CandidateKind kind) {
  std::vector<Candidate> out;
  for (const Candidate& c : all)
    if (c.kind == kind) out.push_back(c);
  return out;
}

TEST(Candidates, AFilmOnARaisedLesionIsElevatedEvenOnTheDependentWall) {
  const DependentWall w = dependent_wall(Bump::kFilmOnLesion);
  CandidateReport report;
  const std::vector<Candidate> all = find_candidates(w.volume, synthetic_params(), &report);
  const auto clusters = of_kind(all, CandidateKind::kContrastCluster);
  const auto elevated = of_kind(all, CandidateKind::kContrastElevated);
  ASSERT_EQ(clusters.size(), 1u);
  ASSERT_EQ(elevated.size(), 1u);
  const CandidateFeatures& f = elevated[0].features;
  // The lumen side is −y; the wall faces against gravity, like a pool's level would.
  EXPECT_NEAR(f.lumen_direction.y, -1.0, 0.02) << str(f.lumen_direction);
  ASSERT_TRUE(f.level_angle_deg && f.elevation_mm && f.tissue_elevation_mm);
  EXPECT_LT(*f.level_angle_deg, 5.0);
  EXPECT_FALSE(f.fluid_level);
  // 2.5 mm lesion + 1.2 mm film; the blurred −650 HU surface lies ~0.3 mm into the lumen.
  EXPECT_NEAR(*f.elevation_mm, 3.7 + 0.3, 0.4);
  // The 100 HU edge under the film lies in its blurred lower edge, below the lesion top.
  EXPECT_GT(*f.tissue_elevation_mm, 1.0);
  EXPECT_LT(*f.tissue_elevation_mm, 2.7);
  EXPECT_NEAR(elevated[0].score, 1.0, 1e-9);
  EXPECT_LT(glm::length(elevated[0].center - (w.center + glm::dvec3(0, -3.2, 0))), 1.0)
      << str(elevated[0].center);
  EXPECT_GE(*f.ring_rms_mm, 0.0);
  EXPECT_LT(*f.ring_rms_mm, 0.2);
  EXPECT_EQ(report.clusters, 1u);
  EXPECT_EQ(report.contrast_elevated, 1u);
}

TEST(Candidates, FilmOnAFlatWallAndStoolDoNotRise) {
  for (const Bump bump : {Bump::kFilmOnWall, Bump::kStool}) {
    const DependentWall w = dependent_wall(bump);
    const std::vector<Candidate> all = find_candidates(w.volume, synthetic_params());
    const auto clusters = of_kind(all, CandidateKind::kContrastCluster);
    ASSERT_EQ(clusters.size(), 1u) << "bump " << int(bump);
    EXPECT_TRUE(of_kind(all, CandidateKind::kContrastElevated).empty()) << "bump " << int(bump);
    const CandidateFeatures& f = clusters[0].features;
    ASSERT_TRUE(f.elevation_mm && f.tissue_elevation_mm);
    // The contrast reaches down to the wall: nothing under it rises.
    EXPECT_LT(*f.tissue_elevation_mm, 0.0) << "bump " << int(bump);
    // The elevation is the median of the probe at the centre and six 1.5 mm from it: on
    // the 2 mm ball those six see its top 1.3 + sqrt(2² − 1.5²) mm above the wall.
    const double expected = bump == Bump::kStool ? 1.3 + std::sqrt(4.0 - 2.25) + 0.3 : 1.2 + 0.3;
    EXPECT_NEAR(*f.elevation_mm, expected, 0.5) << "bump " << int(bump);
  }
}

TEST(Candidates, AGravityLevelledPoolIsAFluidLevel) {
  const DependentWall w = dependent_wall(Bump::kPool);
  CandidateReport report;
  const std::vector<Candidate> all = find_candidates(w.volume, synthetic_params(), &report);
  const auto clusters = of_kind(all, CandidateKind::kContrastCluster);
  ASSERT_EQ(clusters.size(), 1u);
  EXPECT_GT(clusters[0].voxels, 1000u);
  const CandidateFeatures& f = clusters[0].features;
  EXPECT_TRUE(f.fluid_level);
  ASSERT_TRUE(f.elevation_mm && f.level_angle_deg);
  EXPECT_NEAR(*f.elevation_mm, 0.0, 0.3);
  EXPECT_LT(*f.level_angle_deg, 2.0);
  EXPECT_TRUE(of_kind(all, CandidateKind::kContrastElevated).empty());
  EXPECT_EQ(report.fluid_levels, 1u);
  // A prone patient: gravity −y, the same surface is now the ceiling, not a fluid level.
  CandidateParams prone = synthetic_params();
  prone.elevation.gravity = {0.0, -1.0, 0.0};
  const auto flipped = find_candidates(w.volume, prone);
  EXPECT_FALSE(flipped.front().features.fluid_level);
  EXPECT_NEAR(*flipped.front().features.level_angle_deg, 180.0, 2.0);
}

TEST(Candidates, ScoresAreRampsOfTheFeatures) {
  ElevationParams p;
  CandidateFeatures f;
  EXPECT_EQ(elevated_score(f, 250.0, p), 0.0);  // unknown heights
  f.elevation_mm = 1.5;
  f.tissue_elevation_mm = -0.25;
  EXPECT_NEAR(elevated_score(f, 250.0, p), 0.5 * 0.5, 1e-12);
  EXPECT_NEAR(elevated_score(f, 900.0, p), 0.5 * 0.5 * 0.5, 1e-12);
  f.elevation_mm = 10.0;  // taller than a flat lesion: half way down the upper ramp
  f.tissue_elevation_mm = 8.0;
  EXPECT_NEAR(elevated_score(f, 250.0, p), 0.5, 1e-12);
  // Contrast 4.125 mm deep (stool-like): half way down the depth ramp; 4.5 mm: none.
  f.elevation_mm = 5.0;
  f.tissue_elevation_mm = 0.875;
  EXPECT_NEAR(elevated_score(f, 250.0, p), 0.5, 1e-12);
  f.tissue_elevation_mm = 0.5;
  EXPECT_EQ(elevated_score(f, 250.0, p), 0.0);
  f.fluid_level = true;
  EXPECT_EQ(elevated_score(f, 250.0, p), 0.0);
  EXPECT_EQ(contrast_peak_score(300.0), 1.0);
  EXPECT_NEAR(contrast_peak_score(700.0), 0.25, 1e-12);
  EXPECT_EQ(contrast_peak_score(900.0), 0.0);
}

// ---- the built-in phantom ---------------------------------------------------------------

PhantomParams small_phantom(std::uint64_t seed) {
  PhantomParams p;
  p.size = PhantomSize::kSmall;
  p.seed = seed;
  return p;
}

TEST(Candidates, SmallPhantomEveryContrastCoveredFlatLesionIsFound) {
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    const Phantom phantom = make_phantom(small_phantom(seed));
    CandidateReport report;
    const std::vector<Candidate> cands = find_candidates(phantom.volume, {}, &report);
    const EvaluationTruth truth = evaluation_truth_from_json(truth_to_json(phantom.truth));
    const EvaluationResult eval = evaluate(cands, truth);
    const DetectorEvaluation& cluster = eval.detector(CandidateKind::kContrastCluster);
    const DetectorEvaluation& elevated = eval.detector(CandidateKind::kContrastElevated);
    ASSERT_GE(cluster.contrast_flat.lesions, 1u) << "seed " << seed;
    EXPECT_EQ(cluster.contrast_flat.found, cluster.contrast_flat.lesions)
        << "seed " << seed << ", missed " << testing::PrintToString(cluster.contrast_flat.missed);
    EXPECT_EQ(elevated.contrast_flat.found, elevated.contrast_flat.lesions)
        << "seed " << seed << ", missed " << testing::PrintToString(elevated.contrast_flat.missed);
    EXPECT_LE(elevated.false_positives, cluster.false_positives) << "seed " << seed;
    // Sensitivity alone passes a detector that makes every noise blob a candidate: bound
    // the false positives by what docs/lesions.md promises (§8.3: at most 10 per scan for
    // the thesis method; at most 3 on average for contrast-elevated, here per scan).
    EXPECT_LE(cluster.false_positives, 10u) << "seed " << seed;
    EXPECT_LE(elevated.false_positives, 3u) << "seed " << seed;
    // The hero: 2.5 mm high under a 1.2 mm film; its measured elevation follows.
    const LesionTruth* hero = phantom.truth.find_lesion("hero");
    ASSERT_NE(hero, nullptr);
    bool seen = false;
    for (const Candidate& c : cands) {
      if (c.kind != CandidateKind::kContrastElevated || glm::length(c.center - hero->center) > 5.0) continue;
      seen = true;
      ASSERT_TRUE(c.features.elevation_mm);
      EXPECT_NEAR(*c.features.elevation_mm, hero->height_mm + hero->contrast_thickness_mm + 0.3, 0.5)
          << "seed " << seed << ", centre " << str(c.center);
      EXPECT_GE(c.score, 0.8);
      EXPECT_LE(c.peak_hu, 400.0);
      EXPECT_GE(c.voxels, 20u);
      EXPECT_LE(c.voxels, 100u);
    }
    EXPECT_TRUE(seen) << "seed " << seed;
    EXPECT_EQ(report.contrast_cluster, report.clusters);
  }
}

TEST(Candidates, SmallPhantomKeepLargeVariantFlagsThePoolAsAFluidLevel) {
  const Phantom phantom = make_phantom(small_phantom(1));
  CandidateParams p;
  p.clusters.keep_large = true;
  p.clusters.ceiling_mm3 = 1e9;  // figure 6.19: no cluster is too large
  const std::vector<Candidate> cands = find_candidates(phantom.volume, p);
  const DistractorTruth* pool = phantom.truth.find_distractor("pool-1");
  ASSERT_NE(pool, nullptr);
  std::size_t pools = 0;
  for (const Candidate& c : cands) {
    if (c.kind != CandidateKind::kContrastCluster || c.voxels < 500) continue;
    ++pools;
    EXPECT_TRUE(c.features.fluid_level) << "cluster of " << c.voxels << " voxels at " << str(c.center);
    EXPECT_LT(glm::length(c.center - pool->center), 10.0);
    for (const Candidate& e : cands) {
      EXPECT_FALSE(e.kind == CandidateKind::kContrastElevated && e.cluster == c.cluster);
    }
  }
  EXPECT_EQ(pools, 1u);
}

TEST(Candidates, AFilmLargerThanTheThesisWindowIsStillACandidate) {
  const DependentWall w = dependent_wall(Bump::kLargeFilmOnLesion);
  CandidateParams p;
  p.masks.exclude_border_air = false;
  const std::vector<Candidate> all = find_candidates(w.volume, p);
  const auto clusters = of_kind(all, CandidateKind::kContrastCluster);
  const auto elevated = of_kind(all, CandidateKind::kContrastElevated);
  ASSERT_EQ(clusters.size(), 1u);
  // Larger than the thesis's 20-100 voxels at its spacing (54.9 mm³), kept by default.
  EXPECT_GT(clusters[0].volume_mm3, p.clusters.max_volume_mm3);
  ASSERT_EQ(elevated.size(), 1u) << "elevation " << clusters[0].features.elevation_mm.value_or(-1.0)
                                 << " tissue " << clusters[0].features.tissue_elevation_mm.value_or(-1.0);
  ASSERT_TRUE(elevated[0].features.tissue_elevation_mm && elevated[0].features.elevation_mm);
  // It rises under its film (the quadric fitted on the ring close to a wide lesion's rim
  // lies a little high, so less than the 2 mm of the plateau).
  EXPECT_GT(*elevated[0].features.tissue_elevation_mm, 0.3);
  EXPECT_GT(*elevated[0].features.elevation_mm, 2.0);
  // The thesis's window drops it.
  CandidateParams thesis = p;
  thesis.clusters.keep_large = false;
  EXPECT_TRUE(find_candidates(w.volume, thesis).empty());
}

TEST(Candidates, StoolAndAPoolFragmentAreRejectedForTheDocumentedReasons) {
  const ElevationParams e;
  {
    // Tagged stool with the HU of a film: it rises, but its contrast fills its height and
    // reaches the wall (on the dependent wall that also makes it a fluid level).
    const DependentWall w = dependent_wall(Bump::kLargeStool);
    const std::vector<Candidate> all = find_candidates(w.volume, synthetic_params());
    const auto clusters = of_kind(all, CandidateKind::kContrastCluster);
    ASSERT_EQ(clusters.size(), 1u);
    EXPECT_TRUE(of_kind(all, CandidateKind::kContrastElevated).empty());
    const CandidateFeatures& f = clusters[0].features;
    ASSERT_TRUE(f.elevation_mm && f.tissue_elevation_mm);
    EXPECT_GT(*f.elevation_mm, e.full_elevation_mm) << "it rises";
    EXPECT_GE(*f.elevation_mm - *f.tissue_elevation_mm, e.max_contrast_depth_mm) << "contrast through its height";
    EXPECT_LE(*f.tissue_elevation_mm, 0.0) << "nothing rises under it (docs/lesions.md: tissue elevation <= 0)";
    EXPECT_TRUE(f.fluid_level) << "on the dependent wall it is a fluid level too";
    EXPECT_EQ(elevated_score(f, clusters[0].peak_hu, e), 0.0);
  }
  {
    // A fragment of a pool: level, and nothing rises under its contrast.
    const DependentWall w = dependent_wall(Bump::kPuddle);
    const std::vector<Candidate> all = find_candidates(w.volume, synthetic_params());
    const auto clusters = of_kind(all, CandidateKind::kContrastCluster);
    ASSERT_EQ(clusters.size(), 1u);
    EXPECT_TRUE(of_kind(all, CandidateKind::kContrastElevated).empty());
    const CandidateFeatures& f = clusters[0].features;
    ASSERT_TRUE(f.elevation_mm && f.tissue_elevation_mm && f.level_angle_deg);
    EXPECT_GT(*f.elevation_mm, e.min_elevation_mm) << "1.5 mm of fluid stands above the wall";
    EXPECT_LT(*f.level_angle_deg, e.level_angle_deg);
    EXPECT_LT(*f.tissue_elevation_mm, e.level_tissue_elevation_mm);
    EXPECT_TRUE(f.fluid_level);
  }
}

// The small phantom without noise (the grid alone differs) at 0.7 x 0.7 x 1.0 and 0.6 x 0.6 x
// 0.75 mm, its wall by distance (4.69 mm in layers of 0.78 mm).
struct TwoSpacings {
  std::vector<Phantom> phantoms;
  std::vector<WallMasks> masks;
};

const TwoSpacings& two_spacings() {
  static const TwoSpacings t = [] {
    TwoSpacings r;
    for (const glm::dvec3 spacing : {glm::dvec3(0.7, 0.7, 1.0), glm::dvec3(0.6, 0.6, 0.75)}) {
      PhantomParams pp;
      pp.size = PhantomSize::kSmall;
      pp.seed = 1;
      pp.noise_sigma_hu = 0.0;
      pp.spacing = spacing;
      r.phantoms.push_back(make_phantom(pp));
      r.masks.push_back(layered_wall_masks(r.phantoms.back().volume, WallMaskParams{}));
    }
    return r;
  }();
  return t;
}

// A region found at both spacings: its volumes (mm³) at the first and the second.
struct Matched {
  glm::dvec3 centroid;
  double a_mm3, b_mm3;
};

// Pairs every region of `a` with the region of `b` whose centroid lies within 2 mm (a
// failure if none); with same_count, the counts must agree.
template <typename Region, typename Centroid, typename Volume3>
std::vector<Matched> match_regions(const std::vector<Region>& a, const std::vector<Region>& b, Centroid centroid,
                                   Volume3 volume, const std::string& what, bool same_count = true) {
  std::vector<Matched> out;
  if (same_count) {
    EXPECT_EQ(a.size(), b.size()) << what;
  }
  for (const Region& ra : a) {
    const Region* match = nullptr;
    for (const Region& rb : b)
      if (glm::length(centroid(ra) - centroid(rb)) < 2.0) match = &rb;
    EXPECT_NE(match, nullptr) << what << " at " << str(centroid(ra));
    if (match) out.push_back({centroid(ra), volume(ra), volume(*match)});
  }
  return out;
}

// The same phantom at two spacings: the physical window gives the same clusters and
// candidates of both kinds, their volumes in mm³ within 20 % (partial volume at the film's
// edges differs with the grid; measured 0.3-11 %). Every contrast-elevated candidate of the
// coarser grid is one of the finer grid's; the finer grid has one more, the tagged stool:
// its fitted wall lies 10.0° from level there and 9.5° at 0.7 mm, on either side of the
// fluid-level test's 10°.
TEST(Candidates, ClusterVolumesInMm3DoNotDependOnTheSpacing) {
  const TwoSpacings& t = two_spacings();
  std::vector<ContrastClusters> found;
  std::vector<ContrastClusterParams> resolved;
  std::vector<std::vector<Candidate>> candidates;
  for (std::size_t s = 0; s < 2; ++s) {
    const PhysicalClusterParams physical;
    resolved.push_back(resolve_cluster_params(physical, t.phantoms[s].volume.geometry(), WallMaskParams{}));
    found.push_back(find_contrast_clusters(t.phantoms[s].volume, t.masks[s], resolved.back()));
    CandidateParams cp;
    candidates.push_back(candidates_from_clusters(t.phantoms[s].volume, t.masks[s], found.back(), cp));
  }
  // 11.0 mm³ is 22 voxels of 0.49 mm³ and 41 voxels of 0.27 mm³.
  EXPECT_EQ(resolved[0].min_voxels, 22u);
  EXPECT_EQ(resolved[1].min_voxels, 41u);
  // The wall depth is a distance: the same six layers of 0.78 mm on every grid.
  EXPECT_EQ(resolved[0].wall_layers, 6);
  EXPECT_EQ(resolved[1].wall_layers, 6);
  ASSERT_FALSE(found[0].clusters.empty());
  const auto clusters = match_regions(
      found[0].clusters, found[1].clusters, [](const ContrastCluster& c) { return c.centroid; },
      [](const ContrastCluster& c) { return c.volume_mm3; }, "cluster");
  for (const Matched& m : clusters) EXPECT_NEAR(m.b_mm3, m.a_mm3, 0.2 * m.a_mm3) << "cluster at " << str(m.centroid);
  for (const CandidateKind kind : {CandidateKind::kContrastCluster, CandidateKind::kContrastElevated}) {
    const std::vector<Candidate> a = of_kind(candidates[0], kind), b = of_kind(candidates[1], kind);
    ASSERT_FALSE(a.empty()) << candidate_kind_name(kind);
    const bool elevated = kind == CandidateKind::kContrastElevated;
    const auto matched = match_regions(
        a, b, [](const Candidate& c) { return c.center; }, [](const Candidate& c) { return c.volume_mm3; },
        std::string(candidate_kind_name(kind)), !elevated);
    if (elevated) {
      EXPECT_LE(b.size(), a.size() + 1);
    }
    bool hero = false;
    for (const Matched& m : matched) {
      EXPECT_NEAR(m.b_mm3, m.a_mm3, 0.2 * m.a_mm3) << candidate_kind_name(kind) << " candidate at " << str(m.centroid);
      hero = hero || glm::length(m.centroid - t.phantoms[0].truth.lesions.front().center) < 10.0;
    }
    EXPECT_TRUE(hero) << candidate_kind_name(kind) << ": the hero at both spacings";
  }
}

// The flat-lesion dilation's seeds (wall voxels whose masked mean is over 100 HU),
// labelled into 26-connected regions: the same regions at both spacings, their volumes in
// mm³ within 20 % (measured 1-10 %). The masked mean groups voxels by their depth under
// the iso-surface; grouped by voxel-centre distance or voxel steps, a film voxel was
// averaged with the air-to-tissue edge in proportions that follow the grid, and the seed
// regions came out 38 % (the hero's film) and 79 % (flat-1's) apart.
TEST(Candidates, DilationSeedVolumesInMm3DoNotDependOnTheSpacing) {
  const TwoSpacings& t = two_spacings();
  struct Region {
    glm::dvec3 centroid{0.0};
    double mm3 = 0.0;
  };
  std::vector<std::vector<Region>> regions(2);
  for (std::size_t s = 0; s < 2; ++s) {
    const Volume& v = t.phantoms[s].volume;
    const DilationParams d;  // the masked mean over a 3.9 mm box, 100 HU
    const std::vector<float> filtered = masked_wall_filter_values(v, t.masks[s], d.filter);
    const std::vector<std::size_t> seeds = dilation_seeds(v, t.masks[s], filtered, d.threshold_hu);
    std::vector<std::uint8_t> mask(v.size(), 0);
    for (const std::size_t i : seeds) mask[i] = 1;
    const Components c = connected_components(v.dims(), mask, Connectivity::k26);
    const std::vector<std::uint8_t> all(c.count(), 1);
    const glm::dvec3 sp = v.geometry().spacing;
    for (const std::vector<std::size_t>& voxels : component_voxel_lists(c, all)) {
      Region r;
      r.mm3 = static_cast<double>(voxels.size()) * sp.x * sp.y * sp.z;
      if (r.mm3 < 5.0) continue;  // single voxels at the rim of a region
      for (const std::size_t i : voxels) {
        const std::size_t nx = static_cast<std::size_t>(v.dims().x), ny = static_cast<std::size_t>(v.dims().y);
        r.centroid += v.geometry().world_from_voxel(
            glm::dvec3(static_cast<double>(i % nx), static_cast<double>(i / nx % ny), static_cast<double>(i / (nx * ny))));
      }
      r.centroid /= static_cast<double>(voxels.size());
      regions[s].push_back(r);
    }
  }
  // The hero's film, flat-1's film next to the tagged stool, and the pool.
  ASSERT_EQ(regions[0].size(), 3u);
  const LesionTruth& hero = t.phantoms[0].truth.lesions.front();
  bool hero_found = false;
  const auto matched = match_regions(
      regions[0], regions[1], [](const Region& r) { return r.centroid; }, [](const Region& r) { return r.mm3; },
      "seed region");
  for (const Matched& m : matched) {
    EXPECT_NEAR(m.b_mm3, m.a_mm3, 0.2 * m.a_mm3) << "seed region at " << str(m.centroid);
    if (glm::length(m.centroid - hero.center) < 3.0) hero_found = true;
  }
  EXPECT_TRUE(hero_found) << "the hero's film seeds the dilation";
}

// ---- JSON ---------------------------------------------------------------------------------

std::vector<Candidate> sample_candidates() {
  Candidate a;
  a.kind = CandidateKind::kContrastCluster;
  a.cluster = 3;
  a.center = {-19.5, 1.25, -3.5};
  a.voxels = 44;
  a.volume_mm3 = 21.56;
  a.peak_hu = 278.0;
  a.score = 1.0;
  a.features.lumen_direction = {1.0, 0.0, 0.0};
  a.features.elevation_mm = 4.0;
  a.features.tissue_elevation_mm = 1.6;
  a.features.surface_normal = glm::dvec3(0.99, 0.0, 0.141);
  a.features.level_angle_deg = 89.9;
  a.features.wall_offset_mm = 0.02;
  a.features.ring_probes = 95;
  a.features.ring_inliers = 90;
  a.features.ring_rms_mm = 0.12;
  Candidate b = a;
  b.kind = CandidateKind::kContrastElevated;
  b.score = 0.75;
  b.features = {};  // unknown heights become null
  return {a, b};
}

TEST(CandidatesJson, RoundTripsEveryField) {
  const std::vector<Candidate> in = sample_candidates();
  const nlohmann::json j = candidates_to_json(in);
  ASSERT_TRUE(j.at("candidates").is_array());
  EXPECT_EQ(j["candidates"][0]["kind"], "contrast-cluster");
  EXPECT_TRUE(j["candidates"][1]["features"]["elevation_mm"].is_null());
  const std::vector<Candidate> out = candidates_from_json(j);
  ASSERT_EQ(out.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(out[i].kind, in[i].kind);
    EXPECT_EQ(out[i].cluster, in[i].cluster);
    EXPECT_EQ(out[i].center, in[i].center);
    EXPECT_EQ(out[i].voxels, in[i].voxels);
    EXPECT_EQ(out[i].volume_mm3, in[i].volume_mm3);
    EXPECT_EQ(out[i].peak_hu, in[i].peak_hu);
    EXPECT_EQ(out[i].score, in[i].score);
    EXPECT_EQ(out[i].features.elevation_mm, in[i].features.elevation_mm);
    EXPECT_EQ(out[i].features.tissue_elevation_mm, in[i].features.tissue_elevation_mm);
    EXPECT_EQ(out[i].features.surface_normal, in[i].features.surface_normal);
    EXPECT_EQ(out[i].features.level_angle_deg, in[i].features.level_angle_deg);
    EXPECT_EQ(out[i].features.ring_probes, in[i].features.ring_probes);
    EXPECT_EQ(out[i].features.ring_inliers, in[i].features.ring_inliers);
    EXPECT_EQ(out[i].features.ring_rms_mm, in[i].features.ring_rms_mm);
    EXPECT_EQ(out[i].features.fluid_level, in[i].features.fluid_level);
  }
  TempDir dir;
  const auto path = dir.path() / "sub" / "candidates.json";
  write_candidates_json(in, path);
  const std::vector<Candidate> back = read_candidates_json(path);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].center, in[0].center);
}

void expect_rejected(const nlohmann::json& j, const std::string& where) {
  try {
    candidates_from_json(j);
    ADD_FAILURE() << "accepted: " << j.dump();
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find(where), std::string::npos)
        << "message \"" << e.what() << "\" should name " << where;
  }
}

TEST(CandidatesJson, RejectsMalformedInputNamingTheKey) {
  const nlohmann::json good = candidates_to_json(sample_candidates());
  expect_rejected(nlohmann::json::array(), "<root>");
  expect_rejected(nlohmann::json::object(), "candidates");
  expect_rejected({{"candidates", 3}}, "candidates");
  auto edit = [&](const std::string& key, const nlohmann::json& value) {
    nlohmann::json j = good;
    if (value.is_discarded()) {
      j["candidates"][1].erase(key);
    } else {
      j["candidates"][1][key] = value;
    }
    return j;
  };
  const nlohmann::json missing = nlohmann::json::value_t::discarded;
  expect_rejected(edit("kind", "polyp"), "candidates[1].kind");
  expect_rejected(edit("kind", missing), "candidates[1].kind");
  expect_rejected(edit("center", nlohmann::json::array({1.0, 2.0})), "candidates[1].center");
  expect_rejected(edit("center", nlohmann::json::array({1.0, "a", 2.0})), "candidates[1].center");
  expect_rejected(edit("size_voxels", -4), "candidates[1].size_voxels");
  expect_rejected(edit("size_voxels", 4.5), "candidates[1].size_voxels");
  expect_rejected(edit("size_mm3", -1.0), "candidates[1].size_mm3");
  expect_rejected(edit("peak_hu", "high"), "candidates[1].peak_hu");
  expect_rejected(edit("score", 1.5), "candidates[1].score");
  expect_rejected(edit("score", missing), "candidates[1].score");
  expect_rejected(edit("cluster", "x"), "candidates[1].cluster");
  nlohmann::json bad_features = good;
  bad_features["candidates"][0]["features"]["elevation_mm"] = "tall";
  expect_rejected(bad_features, "candidates[0].features.elevation_mm");

  TempDir dir;
  EXPECT_THROW(read_candidates_json(dir.path() / "missing.json"), IoError);
  const auto broken = dir.path() / "broken.json";
  std::ofstream(broken) << "{\"candidates\": [";
  EXPECT_THROW(read_candidates_json(broken), InvalidInput);  // malformed data: exit 2
}

// ---- evaluation ---------------------------------------------------------------------------

EvaluationTruth hand_truth() {
  EvaluationTruth t;
  t.lesions = {{"hero", "flat", {0, 0, 0}, true},
               {"flat-2", "flat", {50, 0, 0}, true},
               {"flat-3", "flat", {0, 50, 0}, false},
               {"polyp-1", "polyp-sessile", {0, 0, 50}, false}};
  t.distractors = {{"pool-1", "contrast-pool", {100, 0, 0}},
                   {"stool-tagged-1", "stool-tagged", {0, 100, 0}}};
  return t;
}

Candidate at(CandidateKind kind, const glm::dvec3& c) {
  Candidate x;
  x.kind = kind;
  x.center = c;
  x.score = 0.5;
  return x;
}

TEST(Evaluation, CountsOnHandMadeInputs) {
  using K = CandidateKind;
  const std::vector<Candidate> cands{
      at(K::kContrastCluster, {3, 4, 0}),       // 5 mm from the hero
      at(K::kContrastCluster, {0, 0, 40}),      // exactly 10 mm from polyp-1: a match
      at(K::kContrastCluster, {0, 0, 60.5}),    // 10.5 mm from polyp-1: no match
      at(K::kContrastCluster, {104, 0, 0}),     // at the pool
      at(K::kContrastCluster, {0, 96, 3}),      // at the stool
      at(K::kContrastElevated, {1, 0, 0}),      // the hero
      at(K::kContrastElevated, {-200, 0, 0}),   // nowhere
  };
  const EvaluationResult r = evaluate(cands, hand_truth(), 10.0);
  ASSERT_EQ(r.detectors.size(), 2u);
  const DetectorEvaluation& c = r.detector(K::kContrastCluster);
  EXPECT_EQ(c.candidates, 5u);
  EXPECT_EQ(c.true_positives, 2u);
  EXPECT_EQ(c.false_positives, 3u);
  EXPECT_EQ(c.contrast_flat.lesions, 2u);
  EXPECT_EQ(c.contrast_flat.found, 1u);
  EXPECT_EQ(c.contrast_flat.missed, (std::vector<std::string>{"flat-2"}));
  EXPECT_DOUBLE_EQ(*c.contrast_flat.value(), 0.5);
  EXPECT_EQ(c.per_lesion_kind.at("flat").lesions, 3u);
  EXPECT_EQ(c.per_lesion_kind.at("flat").found, 1u);
  EXPECT_EQ(c.per_lesion_kind.at("polyp-sessile").found, 1u);
  EXPECT_EQ(c.all_lesions.found, 2u);
  EXPECT_EQ(c.false_positives_by_distractor.at("contrast-pool"), 1u);
  EXPECT_EQ(c.false_positives_by_distractor.at("stool-tagged"), 1u);
  EXPECT_EQ(c.false_positives_by_distractor.at("none"), 1u);
  EXPECT_DOUBLE_EQ(r.false_positives_per_scan(K::kContrastCluster), 3.0);
  const DetectorEvaluation& e = r.detector(K::kContrastElevated);
  EXPECT_EQ(e.candidates, 2u);
  EXPECT_EQ(e.false_positives, 1u);
  EXPECT_EQ(e.contrast_flat.found, 1u);

  const nlohmann::json j = evaluation_to_json(r);
  EXPECT_EQ(j["scans"], 1);
  EXPECT_EQ(j["detectors"][0]["kind"], "contrast-cluster");
  EXPECT_EQ(j["detectors"][0]["false_positives_per_scan"], 3.0);
  EXPECT_EQ(j["detectors"][0]["sensitivity"]["contrast_flat"]["sensitivity"], 0.5);
  EXPECT_EQ(j["detectors"][0]["sensitivity"]["per_kind"]["flat"]["found"], 1);
  EXPECT_EQ(j["detectors"][1]["false_positives_by_distractor"]["none"], 1);
  EXPECT_NE(evaluation_summary(r).find("contrast-elevated"), std::string::npos);

  // Two scans: counts add, FP per scan is their mean.
  const EvaluationResult none = evaluate({}, hand_truth(), 10.0);
  EXPECT_EQ(none.detector(K::kContrastCluster).contrast_flat.found, 0u);
  EXPECT_TRUE(none.detector(K::kContrastCluster).false_positives_by_distractor.empty());
  const EvaluationResult both = merge_evaluations({r, none});
  EXPECT_EQ(both.scans, 2u);
  EXPECT_DOUBLE_EQ(both.false_positives_per_scan(K::kContrastCluster), 1.5);
  EXPECT_EQ(both.detector(K::kContrastCluster).contrast_flat.lesions, 4u);
  EXPECT_EQ(both.detector(K::kContrastCluster).contrast_flat.found, 1u);
  EXPECT_EQ(both.detector(K::kContrastCluster).contrast_flat.missed,
            (std::vector<std::string>{"scan 1: flat-2", "scan 2: hero", "scan 2: flat-2"}));
  EXPECT_THROW(merge_evaluations({}), InvalidInput);
  EXPECT_THROW(merge_evaluations({r, evaluate({}, hand_truth(), 5.0)}), InvalidInput);
  EXPECT_THROW(evaluate(cands, hand_truth(), 0.0), InvalidInput);

  // Without lesions of a group the sensitivity is undefined (null in JSON).
  const EvaluationResult empty = evaluate(cands, EvaluationTruth{}, 10.0);
  EXPECT_FALSE(empty.detector(K::kContrastCluster).contrast_flat.value().has_value());
  EXPECT_TRUE(evaluation_to_json(empty)["detectors"][0]["sensitivity"]["contrast_flat"]["sensitivity"].is_null());
  EXPECT_EQ(empty.detector(K::kContrastCluster).false_positives, 5u);
}

TEST(Evaluation, ReadsThePhantomTruthAndRejectsMalformedTruth) {
  const PhantomTruth phantom = make_phantom_truth(small_phantom(2));
  const EvaluationTruth t = evaluation_truth_from_json(truth_to_json(phantom));
  ASSERT_EQ(t.lesions.size(), phantom.lesions.size());
  for (std::size_t i = 0; i < t.lesions.size(); ++i) {
    EXPECT_EQ(t.lesions[i].id, phantom.lesions[i].id);
    EXPECT_EQ(t.lesions[i].kind, lesion_kind_name(phantom.lesions[i].kind));
    EXPECT_EQ(t.lesions[i].center, phantom.lesions[i].center);
    EXPECT_EQ(t.lesions[i].contrast, phantom.lesions[i].contrast);
  }
  EXPECT_EQ(t.distractors.size(), phantom.distractors.size());

  auto rejected = [](const nlohmann::json& j, const std::string& where) {
    try {
      evaluation_truth_from_json(j);
      ADD_FAILURE() << "accepted: " << j.dump();
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(where), std::string::npos) << e.what();
    }
  };
  rejected(nlohmann::json::array(), "<root>");
  rejected(nlohmann::json::object(), "lesions");
  rejected({{"lesions", {{{"id", "a"}, {"kind", "flat"}}}}}, "lesions[0].center");
  rejected({{"lesions", {{{"id", "a"}, {"kind", ""}, {"center", {0, 0, 0}}}}}}, "lesions[0].kind");
  rejected({{"lesions", {{{"id", "a"}, {"kind", "flat"}, {"center", {0, 0, 0}}, {"contrast", 1}}}}},
           "lesions[0].contrast");
  rejected({{"lesions", nlohmann::json::array()}, {"distractors", {{{"id", "p"}, {"kind", "x"}}}}},
           "distractors[0].center");
  TempDir dir;
  const auto path = dir.path() / "truth.json";
  std::ofstream(path) << R"({"lesions": [{"id": 7, "kind": "flat", "center": [0, 0, 0]}]})";
  try {
    read_evaluation_truth_json(path);
    ADD_FAILURE() << "accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("truth.json"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("lesions[0].id"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace colonray
