#include <stiffness/overlay.h>
#include <stiffness/region.h>

#include <opencv2/imgproc.hpp>

#include <gtest/gtest.h>

#include <cmath>

using namespace palpation::stiffness;

namespace {
// A grid of points over [100, 500] x [100, 400] with depth 4 mm inside `mask`, 8 mm outside.
struct GridCase {
  std::vector<cv::Point2d> px;
  std::vector<double> depth;
};
GridCase grid(const cv::Mat& mask, int step = 30) {
  GridCase g;
  for (int y = 100; y <= 400; y += step)
    for (int x = 100; x <= 500; x += step) {
      g.px.emplace_back(x, y);
      g.depth.push_back(mask.at<uchar>(y, x) ? 4.0 : 8.0);
    }
  return g;
}
}  // namespace

TEST(Regions, ThesisRectangleIsTheBoxOfTheStiffPoints) {
  const std::vector<cv::Point2d> p = {{10, 20}, {30, 5}, {50, 50}, {25, 40}};
  const std::vector<StiffnessClass> c = {StiffnessClass::Stiff, StiffnessClass::Stiff, StiffnessClass::Soft, StiffnessClass::Stiff};
  const auto r = thesis_rectangle(p, c);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(*r, cv::Rect2d(10, 5, 20, 35));
  EXPECT_FALSE(thesis_rectangle(p, std::vector<StiffnessClass>(4, StiffnessClass::Soft)).has_value());
}

TEST(Regions, OvalBoundaryFollowsTheInclusionBetterThanTheRectangle) {
  cv::Mat mask = cv::Mat::zeros(480, 640, CV_8U);
  cv::ellipse(mask, cv::RotatedRect({300, 250}, {200, 120}, 30), 255, -1);
  const auto g = grid(mask);
  const auto grouping = group_points(g.depth, Feature::DepthAtTarget);
  ASSERT_TRUE(grouping.contrast());
  const auto est = estimate_regions(g.px, g.depth, grouping, mask.size());
  ASSERT_EQ(est.regions.size(), 1u);
  const double d = dice(est.stiff_mask, mask);
  cv::Mat box = cv::Mat::zeros(mask.size(), CV_8U);
  const auto r = thesis_rectangle(g.px, grouping.cls);
  cv::rectangle(box, r->tl(), r->br(), 255, -1);
  EXPECT_GT(d, 0.8);
  EXPECT_GT(d, dice(box, mask));
  EXPECT_NEAR(est.regions[0].centroid.x, 300, 10);
  EXPECT_NEAR(est.regions[0].centroid.y, 250, 10);
  EXPECT_GT(est.regions[0].supporting_points, 10);
  EXPECT_NEAR(est.regions[0].area_px, cv::countNonZero(mask), 0.3 * cv::countNonZero(mask));
}

// A surgeon who presses every place twice (the second press a pixel or two off, its value
// scattered) gets the same region: the repeats do not shrink the Gaussian field's length.
TEST(Regions, RepeatedPressesAtAPlaceGiveTheSameRegion) {
  cv::Mat mask = cv::Mat::zeros(480, 640, CV_8U);
  cv::ellipse(mask, cv::RotatedRect({300, 250}, {200, 120}, 30), 255, -1);
  const auto once = grid(mask, 60);
  GridCase twice = once;
  for (std::size_t i = 0; i < once.px.size(); ++i) {
    twice.px.push_back(once.px[i] + cv::Point2d(1.0 + 0.1 * static_cast<double>(i % 3), -1.0));
    twice.depth.push_back(once.depth[i] * (i % 2 ? 1.03 : 0.97));
  }
  const auto g1 = group_points(once.depth, Feature::DepthAtTarget);
  const auto g2 = group_points(twice.depth, Feature::DepthAtTarget);
  ASSERT_TRUE(g1.contrast());
  ASSERT_TRUE(g2.contrast());
  const auto e1 = estimate_regions(once.px, once.depth, g1, mask.size());
  const auto e2 = estimate_regions(twice.px, twice.depth, g2, mask.size());
  ASSERT_EQ(e1.regions.size(), 1u);
  ASSERT_EQ(e2.regions.size(), 1u);
  EXPECT_GT(dice(e1.stiff_mask, e2.stiff_mask), 0.9);
  EXPECT_GT(dice(e2.stiff_mask, mask), 0.75);
}

TEST(Regions, SeparateLumpsGiveSeparateRegions) {
  cv::Mat mask = cv::Mat::zeros(480, 640, CV_8U);
  cv::circle(mask, {180, 200}, 45, 255, -1);
  cv::circle(mask, {420, 320}, 45, 255, -1);
  const auto g = grid(mask);
  const auto grouping = group_points(g.depth, Feature::DepthAtTarget);
  ASSERT_TRUE(grouping.contrast());
  const auto est = estimate_regions(g.px, g.depth, grouping, mask.size());
  ASSERT_EQ(est.regions.size(), 2u);
  for (const auto& r : est.regions) {
    const bool near_a = cv::norm(r.centroid - cv::Point2d(180, 200)) < 20, near_b = cv::norm(r.centroid - cv::Point2d(420, 320)) < 20;
    EXPECT_TRUE(near_a || near_b) << r.centroid;
  }
}

TEST(Regions, NoContrastNeverGivesARegion) {
  cv::Mat none = cv::Mat::zeros(480, 640, CV_8U);
  auto g = grid(none);
  for (std::size_t i = 0; i < g.depth.size(); ++i) g.depth[i] += 0.1 * std::sin(static_cast<double>(i));
  const auto grouping = group_points(g.depth, Feature::DepthAtTarget);
  EXPECT_FALSE(grouping.contrast()) << grouping.message;
  const auto est = estimate_regions(g.px, g.depth, grouping, none.size());
  EXPECT_TRUE(est.regions.empty());
  EXPECT_EQ(cv::countNonZero(est.stiff_mask), 0);
  EXPECT_GT(cv::countNonZero(est.palpated_mask), 0);
}

TEST(Regions, PalpatedAreaIsTheDilatedHull) {
  const std::vector<cv::Point2d> p = {{100, 100}, {300, 100}, {300, 300}, {100, 300}, {200, 200}};
  const cv::Mat m = palpated_area_mask(p, {640, 480});
  EXPECT_EQ(m.at<uchar>(200, 200), 255);
  EXPECT_EQ(m.at<uchar>(100, 95), 255);   // inside the margin
  EXPECT_EQ(m.at<uchar>(200, 400), 0);
  EXPECT_EQ(m.at<uchar>(20, 20), 0);
}

TEST(Regions, InterpolationPassesThroughThePoints) {
  const std::vector<cv::Point2d> p = {{100, 100}, {300, 120}, {200, 300}, {420, 330}};
  const std::vector<double> v = {1, 5, 3, 2};
  for (FieldKernel k : {FieldKernel::Gaussian, FieldKernel::ThinPlate}) {
    RegionOptions o;
    o.kernel = k;
    o.tps_smoothing = 0;
    o.gaussian_smoothing = 0;
    o.grid_step_px = 1;
    const cv::Mat f = interpolate_field(p, v, {640, 480}, o);
    for (std::size_t i = 0; i < p.size(); ++i) EXPECT_NEAR(f.at<float>(cvRound(p[i].y), cvRound(p[i].x)), v[i], 1e-3) << to_string(k);
  }
}

// Far from every press the Gaussian field returns to its constant mean instead of following a
// trend, and with smoothing it does not pass exactly through the values.
TEST(Regions, GaussianFieldIsLocalAndSmoothed) {
  const std::vector<cv::Point2d> p = {{100, 100}, {200, 100}, {300, 100}, {100, 200}, {200, 200}, {300, 200}};
  const std::vector<double> v = {1, 2, 3, 1, 2, 3};
  RegionOptions o;
  o.grid_step_px = 1;
  const cv::Mat g = interpolate_field(p, v, {640, 480}, o);
  o.kernel = FieldKernel::ThinPlate;
  const cv::Mat t = interpolate_field(p, v, {640, 480}, o);
  EXPECT_NEAR(t.at<float>(150, 600), 6.0, 0.05);  // the thin plate extends the linear trend (v = x / 100)
  EXPECT_GT(g.at<float>(150, 600), 1.0);          // the Gaussian field tends to the mean of the values
  EXPECT_LT(g.at<float>(150, 600), 3.0);
  EXPECT_GT(std::abs(g.at<float>(100, 300) - 3.0), 0.01);  // smoothed: not through the value
  EXPECT_NEAR(g.at<float>(100, 300), 3.0, 0.5);
}

TEST(Dice, KnownOverlap) {
  cv::Mat a = cv::Mat::zeros(10, 10, CV_8U), b = a.clone();
  a(cv::Rect(0, 0, 5, 10)) = 255;
  b(cv::Rect(0, 0, 10, 5)) = 255;
  EXPECT_NEAR(dice(a, b), 2.0 * 25 / 100, 1e-12);
  EXPECT_EQ(dice(cv::Mat::zeros(3, 3, CV_8U), cv::Mat::zeros(3, 3, CV_8U)), 1.0);
}

TEST(ForceCue, InvalidForceDrawsTheSameDashesWhateverTheStaleValue) {
  cv::Mat base(120, 320, CV_8UC3, cv::Scalar(50, 90, 130));
  cv::Mat a = base.clone(), b = base.clone(), c = base.clone(), d = base.clone();
  draw_force_cue(a, 7.3, 8.0, false);
  draw_force_cue(b, std::nan(""), 8.0, true);   // NaN counts as invalid
  draw_force_cue(c, 2.0, 8.0, false);
  draw_force_cue(d, 7.3, 8.0, true);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_L1), 0.0);
  EXPECT_EQ(cv::norm(a, c, cv::NORM_L1), 0.0);
  EXPECT_GT(cv::norm(a, d, cv::NORM_L1), 0.0);  // a valid value is drawn differently
  EXPECT_GT(cv::norm(a, base, cv::NORM_L1), 0.0);
}

TEST(ForceCue, ColourSaysBelowOnOrAboveTarget) {
  auto bar_colour = [](double f) {
    cv::Mat img(120, 320, CV_8UC3, cv::Scalar(0, 0, 0));
    draw_force_cue(img, f, 8.0, true);
    return img.at<cv::Vec3b>(12 + 30 + 7, 12 + 8 + 3);  // inside the bar, near its start
  };
  const cv::Vec3b on = bar_colour(8.2), hard = bar_colour(10.5), soft = bar_colour(5.0);
  EXPECT_GT(on[1], on[2]);      // green
  EXPECT_GT(hard[2], hard[1]);  // red
  EXPECT_NE(soft, on);
}

TEST(Overlay, DrawsPointsBoundaryAndLegendOnlyWithContrast) {
  cv::Mat mask = cv::Mat::zeros(480, 640, CV_8U);
  cv::circle(mask, {300, 250}, 80, 255, -1);
  const auto g = grid(mask, 40);
  PalpationAnalysis a;
  a.status = AnalysisStatus::Contrast;
  a.feature = Feature::DepthAtTarget;  // the values below are depths at the target
  a.grouping = group_points(g.depth, Feature::DepthAtTarget);
  ASSERT_TRUE(a.grouping.contrast());
  a.regions = estimate_regions(g.px, g.depth, a.grouping, mask.size());
  for (std::size_t i = 0; i < g.px.size(); ++i) {
    PointAnalysis p;
    p.press.contact_px = g.px[i];
    p.press.index = static_cast<int>(i) + 1;
    p.feature = g.depth[i];
    p.cls = a.grouping.cls[i];
    a.points.push_back(p);
  }
  const StiffnessMap m = make_stiffness_map(a);
  cv::Mat img(480, 640, CV_8UC3, cv::Scalar(100, 100, 100));
  draw_stiffness_overlay(img, m);
  // a stiff point is drawn red, a soft point blue
  const cv::Vec3b stiff = img.at<cv::Vec3b>(250, 300), soft = img.at<cv::Vec3b>(100, 100);
  EXPECT_GT(stiff[2], stiff[0]);
  EXPECT_GT(soft[0], soft[2]);
  // half-size output frame: same drawing, scaled
  cv::Mat small(240, 320, CV_8UC3, cv::Scalar(100, 100, 100));
  draw_stiffness_overlay(small, m);
  const cv::Vec3b s2 = small.at<cv::Vec3b>(125, 150);
  EXPECT_GT(s2[2], s2[0]);

  a.status = AnalysisStatus::NoContrast;
  cv::Mat none(480, 640, CV_8UC3, cv::Scalar(100, 100, 100));
  draw_stiffness_overlay(none, make_stiffness_map(a));
  EXPECT_EQ(none.at<cv::Vec3b>(200, 200), cv::Vec3b(100, 100, 100));  // no colour field without contrast
}

TEST(Overlay, WarpToTheRightEyeMovesEverythingByTheDisparity) {
  StiffnessMap m;
  m.image_size = {640, 480};
  m.contrast = true;
  m.points.push_back({{300, 200}, StiffnessClass::Stiff, false, 1});
  StiffRegion r;
  r.polygon = {{280, 180}, {320, 180}, {320, 220}, {280, 220}};
  r.centroid = {300, 200};
  m.regions.push_back(r);
  m.rectangle = cv::Rect2d(290, 190, 20, 20);
  m.palpated_mask = cv::Mat::zeros(480, 640, CV_8U);
  m.palpated_mask(cv::Rect(250, 150, 100, 100)) = 255;
  m.stiffness_index = cv::Mat::zeros(480, 640, CV_32F);
  const cv::Matx33d shift(1, 0, -40, 0, 1, 0, 0, 0, 1);  // disparity 40 px
  const StiffnessMap w = warp_stiffness_map(m, shift, {640, 480});
  EXPECT_NEAR(w.points[0].px.x, 260, 1e-9);
  EXPECT_NEAR(w.regions[0].centroid.x, 260, 1e-9);
  EXPECT_EQ(w.regions[0].polygon[0], cv::Point(240, 180));
  EXPECT_NEAR(w.rectangle->x, 250, 1e-9);
  EXPECT_EQ(w.palpated_mask.at<uchar>(200, 215), 255);
  EXPECT_EQ(w.palpated_mask.at<uchar>(200, 330), 0);
}

TEST(Overlay, WarpLeavesTheSourceMapUntouched) {
  StiffnessMap m;
  m.image_size = {640, 480};
  m.contrast = true;
  m.palpated_mask = cv::Mat::zeros(480, 640, CV_8U);
  m.palpated_mask(cv::Rect(250, 150, 100, 100)) = 255;
  m.stiffness_index = cv::Mat::zeros(480, 640, CV_32F);
  m.stiffness_index(cv::Rect(250, 150, 100, 100)) = 1.0f;
  const cv::Mat mask_before = m.palpated_mask.clone(), index_before = m.stiffness_index.clone();
  const cv::Matx33d shift(1, 0, -40, 0, 1, 0, 0, 0, 1);
  const StiffnessMap first = warp_stiffness_map(m, shift, {640, 480});
  const StiffnessMap second = warp_stiffness_map(m, shift, {640, 480});
  EXPECT_EQ(cv::countNonZero(m.palpated_mask != mask_before), 0);
  EXPECT_EQ(cv::norm(m.stiffness_index, index_before, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::countNonZero(first.palpated_mask != second.palpated_mask), 0);
  EXPECT_EQ(first.palpated_mask.at<uchar>(200, 215), 255);
}

namespace {
// Soft points (depth 8 mm) on a 50 px grid over [100, 500] x [100, 400] without the listed
// grid nodes, plus the given stiff (4 mm) and extra soft points. Grouped as in the analysis.
struct Constructed {
  std::vector<cv::Point2d> px;
  std::vector<double> depth;
  Grouping grouping;
};
Constructed constructed(const std::vector<cv::Point2d>& stiff, const std::vector<cv::Point2d>& extra_soft,
                        const std::vector<cv::Point2d>& removed) {
  Constructed c;
  for (int y = 100; y <= 400; y += 50)
    for (int x = 100; x <= 500; x += 50) {
      const cv::Point2d q(x, y);
      bool skip = false;
      for (const auto& r : removed) skip |= cv::norm(r - q) < 1e-9;
      for (const auto& s : stiff) skip |= cv::norm(s - q) < 1e-9;
      if (skip) continue;
      c.px.push_back(q);
      c.depth.push_back(8.0 + 0.1 * std::sin(static_cast<double>(c.px.size())));
    }
  for (const auto& q : extra_soft) { c.px.push_back(q); c.depth.push_back(8.0); }
  for (const auto& q : stiff) { c.px.push_back(q); c.depth.push_back(4.0); }
  c.grouping = group_points(c.depth, Feature::DepthAtTarget);
  return c;
}
int region_holding(const RegionEstimate& est, cv::Point2d q) {
  for (std::size_t i = 0; i < est.regions.size(); ++i)
    if (cv::pointPolygonTest(est.regions[i].polygon, cv::Point2f(q), false) >= 0) return static_cast<int>(i);
  return -1;
}
}  // namespace

TEST(Regions, SoftPointBetweenIsInsideTheCircleOnTheSegment) {
  EXPECT_TRUE(soft_point_between({0, 0}, {2, 0}, {1, 0.9}));
  EXPECT_TRUE(soft_point_between({0, 0}, {2, 0}, {0.2, 0.3}));
  EXPECT_FALSE(soft_point_between({0, 0}, {2, 0}, {1, 1.1}));
  EXPECT_FALSE(soft_point_between({0, 0}, {2, 0}, {3, 0}));  // beyond an end
  EXPECT_FALSE(soft_point_between({0, 0}, {2, 0}, {0, 0}));  // on an end: not between
}

TEST(Regions, StiffComponentsAreJoinedTransitivelyAndCutBySoftPoints) {
  using C = StiffnessClass;
  // a-b and b-c touch, a-c has a soft point between it but b joins them; d is cut off by s.
  const std::vector<cv::Point2d> p = {{0, 0}, {10, 0}, {20, 0}, {40, 0}, {30, 0}, {10, 30}};
  const std::vector<C> cls = {C::Stiff, C::Stiff, C::Stiff, C::Stiff, C::Soft, C::Soft};
  const auto comp = stiff_point_components(p, cls);
  ASSERT_EQ(comp.size(), p.size());
  EXPECT_EQ(comp[0], 0);
  EXPECT_EQ(comp[1], 0);
  EXPECT_EQ(comp[2], 0);
  EXPECT_EQ(comp[3], 1);
  EXPECT_EQ(comp[4], -1);
  EXPECT_EQ(comp[5], -1);
}

TEST(Regions, TwoLumpsSeparatedByOneSoftPointGiveTwoRegions) {
  // Stiff presses 100 px apart; the only press between them is one soft point 30 px off the
  // segment (the grid nodes on, above and below the gap are missing): a single field bridges it.
  const cv::Point2d a(250, 250), b(350, 250), between(300, 220);
  const auto c = constructed({a, b}, {between}, {{300, 250}, {300, 200}, {300, 300}});
  ASSERT_TRUE(c.grouping.contrast()) << c.grouping.message;
  const auto est = estimate_regions(c.px, c.depth, c.grouping, {640, 480});
  ASSERT_EQ(est.regions.size(), 2u);
  const int ra = region_holding(est, a), rb = region_holding(est, b);
  EXPECT_GE(ra, 0);
  EXPECT_GE(rb, 0);
  EXPECT_NE(ra, rb);
  for (const auto& r : est.regions) EXPECT_EQ(r.supporting_points, 1);
  EXPECT_EQ(est.stiff_mask.at<uchar>(250, 300), 0);  // the gap between them is not stiff

  RegionOptions one;
  one.separate_by_soft_points = false;
  const auto merged = estimate_regions(c.px, c.depth, c.grouping, {640, 480}, one);
  EXPECT_EQ(merged.regions.size(), 1u) << "the construction no longer shows the bridge it is meant to test";
}

TEST(Regions, TwoAdjacentStiffPointsFormOneRegion) {
  // No soft point between two neighbouring stiff presses: one lump, both its support.
  const cv::Point2d a(250, 250), b(300, 250);
  const auto c = constructed({a, b}, {}, {});
  ASSERT_TRUE(c.grouping.contrast()) << c.grouping.message;
  const auto est = estimate_regions(c.px, c.depth, c.grouping, {640, 480});
  ASSERT_EQ(est.regions.size(), 1u);
  EXPECT_EQ(est.regions[0].supporting_points, 2);
  EXPECT_EQ(region_holding(est, a), 0);
  EXPECT_EQ(region_holding(est, b), 0);
  EXPECT_EQ(est.stiff_mask.at<uchar>(250, 275), 255);
  EXPECT_NEAR(est.regions[0].centroid.x, 275, 5);
  EXPECT_NEAR(est.regions[0].centroid.y, 250, 5);
}

TEST(Regions, ComponentsThatBridgeNoLumpsAreTheSingleFieldsRegions) {
  // Two lumps the single field already separates, and a grid with an oval: the lump rule
  // changes nothing there, pixel for pixel.
  for (int shape = 0; shape < 2; ++shape) {
    cv::Mat mask = cv::Mat::zeros(480, 640, CV_8U);
    if (shape == 0) {
      cv::circle(mask, {180, 200}, 45, 255, -1);
      cv::circle(mask, {420, 320}, 45, 255, -1);
    } else {
      cv::ellipse(mask, cv::RotatedRect({300, 250}, {200, 120}, 30), 255, -1);
    }
    const auto g = grid(mask);
    const auto grouping = group_points(g.depth, Feature::DepthAtTarget);
    ASSERT_TRUE(grouping.contrast());
    RegionOptions one;
    one.separate_by_soft_points = false;
    const auto split = estimate_regions(g.px, g.depth, grouping, mask.size());
    const auto single = estimate_regions(g.px, g.depth, grouping, mask.size(), one);
    ASSERT_EQ(split.regions.size(), single.regions.size());
    EXPECT_EQ(cv::countNonZero(split.stiff_mask != single.stiff_mask), 0);
    EXPECT_EQ(cv::norm(split.stiffness_index, single.stiffness_index, cv::NORM_INF), 0.0);
  }
}

// Issue 9: with separating_index_max below 0.5, an edge press between two stiff presses of one
// lump, softer than the boundary level but far from the healthy level, is ambiguous: it does
// not split the lump in two. (The default, 0.5, lets every soft point separate: on the variable
// operator's bench 0.25 changed nothing for single lumps and merged some separate ones.)
TEST(Regions, OnlyAClearlySoftPointSeparatesLumps) {
  const std::vector<cv::Point2d> p = {{100, 100}, {140, 101}, {180, 100}, {140, 200}};
  const std::vector<StiffnessClass> c = {StiffnessClass::Stiff, StiffnessClass::Soft, StiffnessClass::Stiff, StiffnessClass::Soft};
  const auto apart = stiff_point_components(p, c);  // every soft point separates
  EXPECT_EQ(apart[0], 0);
  EXPECT_EQ(apart[2], 1);
  const auto joined = stiff_point_components(p, c, {true, false, true, true});  // the middle one is ambiguous
  EXPECT_EQ(joined[0], 0);
  EXPECT_EQ(joined[2], 0);
  EXPECT_EQ(joined[1], -1);

  // Through estimate_regions: stiff 5 mm, healthy 10 mm; the middle point at 8 mm is soft
  // (k-means) but its stiffness index 0.4 is above a separating_index_max of 0.25: one lump.
  std::vector<cv::Point2d> px;
  std::vector<double> v;
  for (int y = 20; y <= 260; y += 40)  // rows 60 and 140 pass 40 px from the middle: on the circle, not inside
    for (int x = 20; x <= 260; x += 40) {
      if (y == 100 && (x == 100 || x == 140 || x == 180)) continue;
      px.emplace_back(x, y);
      v.push_back(10.0);
    }
  px.insert(px.end(), {{100, 100}, {140, 100}, {180, 100}});
  v.insert(v.end(), {5.0, 8.0, 5.0});
  const auto g = group_points(v, Feature::ElasticDepth);
  ASSERT_TRUE(g.contrast()) << g.message;
  ASSERT_EQ(g.cls[v.size() - 2], StiffnessClass::Soft);
  std::vector<StiffnessClass> cls = g.cls;
  const auto lumps_strict = stiff_point_components(px, cls);  // the previous rule: every soft point separates
  EXPECT_NE(lumps_strict[v.size() - 3], lumps_strict[v.size() - 1]);
  std::vector<bool> separates(px.size());
  for (std::size_t i = 0; i < px.size(); ++i)
    separates[i] = (v[i] - g.soft_level) / (g.stiff_level - g.soft_level) <= 0.25;
  EXPECT_FALSE(separates[v.size() - 2]);
  const auto lumps = stiff_point_components(px, cls, separates);
  EXPECT_EQ(lumps[v.size() - 3], lumps[v.size() - 1]);
}
