#include <stiffness/grouping.h>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

using namespace palpation::stiffness;

namespace {
// Thesis Table 2.1: d_max of the eight sampled points; points 1-3 lie in Region A (stiffer).
const std::vector<double> kTable21DMax = {4.0506, 3.7203, 4.6906, 8.3410, 7.5510, 10.614, 9.8145, 7.7777};
}  // namespace

TEST(KMeans, SplitsTwoObviousClustersWithAscendingCentres) {
  const std::vector<double> x = {10.1, 1.0, 10.0, 1.2, 9.9, 0.8};
  const auto r = kmeans_1d(x, {});
  ASSERT_EQ(r.centers.size(), 2u);
  EXPECT_NEAR(r.centers[0], 1.0, 1e-9);
  EXPECT_NEAR(r.centers[1], 10.0, 1e-9);
  EXPECT_EQ(r.labels, (std::vector<int>{1, 0, 1, 0, 1, 0}));
  EXPECT_GT(r.explained(), 0.99);
}

TEST(KMeans, IsDeterministicForAFixedSeed) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(5.0, 1.0);
  std::vector<double> x(40);
  for (double& v : x) v = g(rng);
  KMeansOptions o;
  o.k = 3;
  const auto a = kmeans_1d(x, o), b = kmeans_1d(x, o);
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_EQ(a.centers, b.centers);
}

TEST(KMeans, ReducesKToDistinctValues) {
  const auto r = kmeans_1d({2.0, 2.0, 5.0}, {});
  EXPECT_EQ(r.centers.size(), 2u);
  const auto one = kmeans_1d({2.0, 2.0, 2.0}, {});
  EXPECT_EQ(one.centers.size(), 1u);
}

TEST(Grouping, ThesisTable21SplitsPoints1To3StiffAnd4To8Soft) {
  const auto g = group_points(kTable21DMax, Feature::DMax);
  ASSERT_EQ(g.cls.size(), 8u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(g.cluster_of[static_cast<std::size_t>(i)], g.groups.front().cluster) << i;
  for (int i = 3; i < 8; ++i) EXPECT_EQ(g.cluster_of[static_cast<std::size_t>(i)], g.groups.back().cluster) << i;
  EXPECT_NEAR(g.groups.front().mean, (4.0506 + 3.7203 + 4.6906) / 3.0, 1e-9);
  EXPECT_NEAR(g.groups.back().mean, (8.3410 + 7.5510 + 10.614 + 9.8145 + 7.7777) / 5.0, 1e-9);
  RecordProperty("p_value", std::to_string(g.p_value));
  std::printf("Table 2.1: R^2 %.3f p %.4f ratio %.2f status %s\n", g.explained, g.p_value, g.ratio, to_string(g.status));
  EXPECT_TRUE(g.contrast()) << g.message;
  for (int i = 0; i < 3; ++i) EXPECT_EQ(g.cls[static_cast<std::size_t>(i)], StiffnessClass::Stiff);
  for (int i = 3; i < 8; ++i) EXPECT_EQ(g.cls[static_cast<std::size_t>(i)], StiffnessClass::Soft);
}

TEST(Grouping, HomogeneousScatterGivesNoContrastInAtLeast95PercentOfSeeds) {
  int no_contrast = 0;
  const int trials = 100;
  for (int s = 0; s < trials; ++s) {
    std::mt19937_64 rng(static_cast<std::uint64_t>(s) + 100);
    std::normal_distribution<double> g(9.0, 9.0 * 0.05);  // depth 9 mm, 5% scatter
    std::vector<double> x(20);
    for (double& v : x) v = g(rng);
    ContrastOptions co;
    co.null_samples = 200;
    if (!group_points(x, Feature::DepthAtTarget, {}, co).contrast()) ++no_contrast;
  }
  EXPECT_GE(no_contrast, 95);
}

TEST(Grouping, DetectsADepthRatioOfTwoStiffnessRatioAndLabelsTheShallowGroupStiff) {
  // K ratio 2 with n = 1.5: depth ratio at equal force 2^(1/1.5) = 1.59.
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 0.04);
  std::vector<double> x;
  for (int i = 0; i < 14; ++i) x.push_back(9.0 * (1 + noise(rng)));
  for (int i = 0; i < 6; ++i) x.push_back(9.0 / 1.587 * (1 + noise(rng)));
  const auto g = group_points(x, Feature::DepthAtTarget);
  ASSERT_TRUE(g.contrast()) << g.message;
  for (int i = 0; i < 14; ++i) EXPECT_EQ(g.cls[static_cast<std::size_t>(i)], StiffnessClass::Soft);
  for (int i = 14; i < 20; ++i) EXPECT_EQ(g.cls[static_cast<std::size_t>(i)], StiffnessClass::Stiff);
}

TEST(Grouping, HcKFeatureCallsTheLargerKStiff) {
  const std::vector<double> k = {0.25, 0.26, 0.24, 0.72, 0.70, 0.25, 0.74};
  const auto g = group_points(k, Feature::HcK);
  ASSERT_TRUE(g.contrast()) << g.message;
  EXPECT_EQ(g.cls[3], StiffnessClass::Stiff);
  EXPECT_EQ(g.cls[0], StiffnessClass::Soft);
  EXPECT_NEAR(g.groups.front().mean, 0.72, 1e-9);
}

TEST(Grouping, OnePointGivesNoGrouping) {
  const auto g = group_points({5.0}, Feature::DepthAtTarget);
  EXPECT_EQ(g.status, GroupingStatus::TooFewPoints);
  EXPECT_EQ(g.message.rfind("1 point: no grouping", 0), 0u) << g.message;
  EXPECT_EQ(g.cls[0], StiffnessClass::None);
}

TEST(Grouping, AllIdenticalGivesNoContrast) {
  const auto g = group_points(std::vector<double>(10, 6.5), Feature::DMax);
  EXPECT_EQ(g.status, GroupingStatus::AllIdentical);
  for (auto c : g.cls) EXPECT_EQ(c, StiffnessClass::None);
}

TEST(Grouping, NaNValuesAreLeftOutNotGrouped) {
  std::vector<double> x = {4.0, 4.1, std::nan(""), 9.0, 9.2, 3.9, 9.1};
  const auto g = group_points(x, Feature::DepthAtTarget);
  ASSERT_TRUE(g.contrast()) << g.message;
  EXPECT_EQ(g.cluster_of[2], -1);
  EXPECT_EQ(g.cls[2], StiffnessClass::None);
}

TEST(Grouping, PriorKOfThreeKeepsTwoStiffLevels) {
  const std::vector<double> x = {3.0, 3.1, 2.9, 6.0, 6.1, 5.9, 10.0, 10.2, 9.8, 10.1};
  KMeansOptions km;
  km.k = 3;
  const auto g = group_points(x, Feature::DepthAtTarget, km);
  ASSERT_TRUE(g.contrast()) << g.message;
  ASSERT_EQ(g.groups.size(), 3u);
  EXPECT_EQ(g.cls[0], StiffnessClass::Stiff);
  EXPECT_EQ(g.cls[3], StiffnessClass::Stiff);
  EXPECT_EQ(g.cls[6], StiffnessClass::Soft);
  EXPECT_NE(g.cluster_of[0], g.cluster_of[3]);
}

TEST(Grouping, PriorKAboveTheNumberOfLevelsKeepsTheSplitHealthyTissueSoft) {
  // Two stiffness levels, k = 3: k-means also splits the scattered healthy group.
  std::mt19937_64 rng(9);
  std::normal_distribution<double> noise(0.0, 0.05);
  std::vector<double> x;
  for (int i = 0; i < 24; ++i) x.push_back(8.0 * (1 + noise(rng)));
  for (int i = 0; i < 6; ++i) x.push_back(4.5 * (1 + noise(rng)));
  KMeansOptions km;
  km.k = 3;
  const auto g = group_points(x, Feature::DepthAtTarget, km);
  ASSERT_TRUE(g.contrast()) << g.message;
  for (int i = 0; i < 24; ++i) EXPECT_EQ(g.cls[static_cast<std::size_t>(i)], StiffnessClass::Soft) << i;
  for (int i = 24; i < 30; ++i) EXPECT_EQ(g.cls[static_cast<std::size_t>(i)], StiffnessClass::Stiff) << i;
  EXPECT_NEAR(g.stiff_level, 4.5, 0.3);
}

// Issue 9: one tissue that scatters twice as much as the ratio test assumes (CV 0.16 against
// 0.08: the real logs that reported four false tumours). The ratio test alone calls contrast in
// most sessions; with the evidence-for-two-groups requirement it stays at most alpha.
TEST(Grouping, WiderScatterThanAssumedNeedsEvidenceOfTwoGroups) {
  std::mt19937_64 rng(99);
  std::normal_distribution<double> g(9.0, 0.16 * 9.0);
  ContrastOptions ratio_only;
  ratio_only.require_gap = false;
  int false_ratio_only = 0, false_with_gap = 0;
  const int trials = 60;
  for (int t = 0; t < trials; ++t) {
    std::vector<double> x(30);
    for (double& v : x) v = std::max(1.0, g(rng));
    false_ratio_only += group_points(x, Feature::ElasticDepth, {}, ratio_only).contrast() ? 1 : 0;
    const auto with_gap = group_points(x, Feature::ElasticDepth);
    false_with_gap += with_gap.contrast() ? 1 : 0;
    if (!with_gap.contrast() && with_gap.p_value < 0.05 && with_gap.ratio >= 1.15) {  // the ratio test alone would call it
      EXPECT_NE(with_gap.message.find("no evidence of two groups"), std::string::npos) << with_gap.message;
    }
  }
  RecordProperty("false_ratio_only", false_ratio_only);
  RecordProperty("false_with_gap", false_with_gap);
  EXPECT_GT(false_ratio_only, trials / 2);
  // Either branch may fire by chance: the gap test (gap_alpha 0.05) or the ratio against a
  // tissue of twice the assumed CV, which is exactly this one (alpha 0.05): at most ~10 %.
  EXPECT_LE(false_with_gap, 6);
}

// ... while a lump of 1.5x contrast (depth 6.5 vs 10 mm, +/-10 % tissue scatter) among 30
// points, 6 of them on it, is found.
TEST(Grouping, LowContrastLumpIsFoundWithTheGapTest) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> spread(0.9, 1.1);
  int found = 0;
  const int trials = 40;
  for (int t = 0; t < trials; ++t) {
    std::vector<double> x;
    for (int i = 0; i < 24; ++i) x.push_back(10.0 * spread(rng));
    for (int i = 0; i < 6; ++i) x.push_back(6.5 * spread(rng));
    const auto gr = group_points(x, Feature::ElasticDepth);
    found += gr.contrast() ? 1 : 0;
    if (gr.contrast()) {
      EXPECT_TRUE(gr.gap_p < 0.05 || gr.wide_p_value < 0.05) << gr.message;
    }
  }
  EXPECT_GE(found, trials - 1);
}

TEST(Grouping, GapOfClustersWithoutSpreadIsInfinite) {
  KMeansResult r = kmeans_1d({4.0, 4.0, 8.0, 8.0, 8.0}, {});
  EXPECT_TRUE(std::isinf(group_gap(r)));
  r = kmeans_1d({4.0, 5.0, 8.0, 9.0}, {});
  EXPECT_NEAR(group_gap(r), 4.0 / std::sqrt(1.0 / 2.0), 1e-9);  // centres 4.5, 8.5; within SS 1, dof 2
}

// The k = 2 nulls are grown by one draw per sample when the live analysis regroups with one
// point more; a null asked for out of that order is drawn from scratch. Both must be the same
// distribution, value for value, or the live and offline analyses would disagree. (The k = 2
// nulls do not depend on KMeansOptions::restarts, which is part of their cache key: asking with
// another restarts count is a way to get the same null computed again along the other path.)
TEST(Grouping, NullGrownPointByPointEqualsNullDrawnFromScratch) {
  ContrastOptions co;
  co.seed = 987654321;  // a seed no other test uses, so the order of requests below is the only one
  co.null_samples = 300;
  KMeansOptions grown_km, scratch_km;
  grown_km.restarts = 1;
  scratch_km.restarts = 2;
  for (int n = 4; n <= 21; ++n) {  // the samples grow to 21; each n's nulls are cached as grown
    (void)homogeneous_ratio_p_value(1.2, n, false, grown_km, co);
    (void)gap_p_value(2.0, n, grown_km, co);
  }
  int differing = 0, informative = 0;
  for (double ratio = 1.0; ratio <= 1.6; ratio += 0.01) {
    const double grown = homogeneous_ratio_p_value(ratio, 20, false, grown_km, co);       // cached at 20
    const double scratch = homogeneous_ratio_p_value(ratio, 20, false, scratch_km, co);   // 20 < 21: from scratch
    differing += grown != scratch;
    informative += grown > 1.0 / 301 && grown < 1.0;
  }
  EXPECT_EQ(differing, 0);
  EXPECT_GT(informative, 5);  // the ratios probe the body of the distribution, not only its ends
  for (double gap = 0.0; gap <= 6.0; gap += 0.1)
    EXPECT_EQ(gap_p_value(gap, 20, grown_km, co), gap_p_value(gap, 20, scratch_km, co)) << gap;
}
