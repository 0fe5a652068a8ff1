#include "tracking/ncc_matcher.h"
#include "tracking_test_texture.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace palpation::tracking {
namespace {

// Gradient-magnitude window and a template cut from a transformed copy of the same scene.
struct Case {
  cv::Mat window, templ;
};

Case gradient_case(const cv::Mat& img, cv::Rect window, cv::Point2d shift) {
  GradientMagnitude g;
  Case c;
  g.compute(img, window, c.window);
  const cv::Mat moved = test::transformed(img, {window.x + 75.0, window.y + 75.0}, 1.02, 1.5, shift);
  g.compute(moved, cv::Rect(window.x + 40, window.y + 45, 50, 50), c.templ);
  return c;
}

TEST(NccMatcher, SameSurfaceAndMatchAsMatchTemplate) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  NccMatcher matcher;
  // Both a 150 px window and a larger one (another DFT size) through the same buffers.
  for (const cv::Rect w : {cv::Rect(100, 80, 150, 150), cv::Rect(20, 10, 300, 260), cv::Rect(120, 90, 150, 150)}) {
    const Case c = gradient_case(img, w, {0.3, -0.6});
    cv::Mat reference_surface;
    const NccMatch a = match_ncc(c.window, c.templ, reference_surface);
    const NccMatch b = matcher.match(c.window, c.templ);
    ASSERT_EQ(matcher.surface().size(), reference_surface.size());
    EXPECT_LT(cv::norm(matcher.surface(), reference_surface, cv::NORM_INF), 1e-5) << w;
    ASSERT_TRUE(a.found && b.found);
    EXPECT_EQ(a.peak, b.peak);
    EXPECT_NEAR(a.position.x, b.position.x, 1e-4);
    EXPECT_NEAR(a.position.y, b.position.y, 1e-4);
    EXPECT_NEAR(a.score, b.score, 1e-5);
  }
}

TEST(NccMatcher, FlatPatchScoresZeroNotRoundingNoise) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  cv::Mat covered = img.clone();
  covered(cv::Rect(110, 90, 120, 120)).setTo(80);  // an occluder inside the window
  Case c = gradient_case(img, cv::Rect(100, 80, 150, 150), {0, 0});
  GradientMagnitude g;
  g.compute(covered, cv::Rect(100, 80, 150, 150), c.window);
  NccMatcher matcher;
  matcher.match(c.window, c.templ);
  // Template positions wholly on the flat patch (window offsets 14..66 px).
  const cv::Mat inside = matcher.surface()(cv::Rect(16, 16, 50, 50));
  EXPECT_EQ(cv::countNonZero(inside), 0);
}

// The reacquisition's use: one window, many templates (and sizes), set_window() once. Each
// surface is the one match() gives for that pair, and cv::matchTemplate's to float rounding.
TEST(NccMatcher, ManyTemplatesAgainstOneWindowMatchEachAlone) {
  cv::Mat window(120, 160, CV_32F), scene(200, 200, CV_32F);
  cv::RNG rng(7);
  rng.fill(scene, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::GaussianBlur(scene, scene, cv::Size(7, 7), 1.5);
  scene(cv::Rect(10, 20, 160, 120)).copyTo(window);
  NccMatcher shared, alone;
  shared.set_window(window);
  const cv::Rect cuts[] = {cv::Rect(60, 50, 32, 32), cv::Rect(5, 80, 32, 32), cv::Rect(100, 10, 21, 17)};
  for (int k = 0; k < 4; ++k) {
    // Cut from the window's scene (a peak of ~1 at the cut) or, last, unrelated texture.
    cv::Mat templ;
    if (k < 3) {
      templ = scene(cv::Rect(cuts[k].x + 10, cuts[k].y + 20, cuts[k].width, cuts[k].height)).clone();
    } else {
      templ.create(32, 32, CV_32F);
      rng.fill(templ, cv::RNG::UNIFORM, 0.0, 1.0);
    }
    const NccMatch a = shared.match_in_window(templ);
    const cv::Mat surface_shared = shared.surface().clone();
    const NccMatch b = alone.match(window, templ);
    EXPECT_EQ(cv::norm(surface_shared, alone.surface(), cv::NORM_INF), 0.0) << k;
    EXPECT_EQ(a.peak, b.peak) << k;
    EXPECT_EQ(a.score, b.score) << k;
    cv::Mat theirs;
    cv::matchTemplate(window, templ, theirs, cv::TM_CCOEFF_NORMED);
    EXPECT_LT(cv::norm(surface_shared, theirs, cv::NORM_INF), 1e-4) << k;
    if (k < 3) {
      EXPECT_EQ(a.peak, cuts[k].tl()) << k;
      EXPECT_GT(a.score, 0.999) << k;
    } else {
      EXPECT_LT(a.score, 0.6);
    }
  }
  // A template larger than the window finds nothing.
  EXPECT_FALSE(shared.match_in_window(cv::Mat(130, 40, CV_32F, cv::Scalar(1))).found);
}

}  // namespace
}  // namespace palpation::tracking
