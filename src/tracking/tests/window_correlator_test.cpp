// WindowCorrelator against cv::matchTemplate(TM_CCOEFF_NORMED) on the same inputs.
#include <tracking/window_correlator.h>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

using namespace palpation::tracking;

namespace {

cv::Mat texture(int w, int h, int seed) {
  cv::Mat m(h, w, CV_32F);
  cv::RNG rng(static_cast<std::uint64_t>(seed));
  rng.fill(m, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::GaussianBlur(m, m, cv::Size(5, 5), 1.2);
  return m;
}

}  // namespace

TEST(WindowCorrelator, SurfaceIsMatchTemplatesCcoeffNormed) {
  const cv::Mat window = texture(160, 120, 1);
  WindowCorrelator c;
  c.set_window(window, cv::Size(32, 32));
  ASSERT_FALSE(c.empty());
  EXPECT_EQ(c.result_size(), cv::Size(129, 89));
  for (int seed = 2; seed < 6; ++seed) {
    // Unrelated templates (scores near 0) and one cut from the window (a peak of 1).
    const cv::Mat templ = seed == 5 ? window(cv::Rect(70, 40, 32, 32)).clone() : texture(32, 32, seed);
    cv::Mat ours, theirs;
    c.surface(templ, ours);
    cv::matchTemplate(window, templ, theirs, cv::TM_CCOEFF_NORMED);
    ASSERT_EQ(ours.size(), theirs.size());
    EXPECT_LT(cv::norm(ours, theirs, cv::NORM_INF), 1e-4) << seed;
  }
  const WindowCorrelator::Peak p = c.best(window(cv::Rect(70, 40, 32, 32)).clone());
  ASSERT_TRUE(p.found);
  EXPECT_EQ(p.at, cv::Point(70, 40));
  EXPECT_NEAR(p.score, 1.0, 1e-4);
}

TEST(WindowCorrelator, NonSquareTemplateAndOddSizes) {
  const cv::Mat window = texture(101, 77, 7);
  const cv::Mat templ = window(cv::Rect(20, 30, 25, 17)).clone();
  WindowCorrelator c;
  c.set_window(window, templ.size());
  cv::Mat ours, theirs;
  c.surface(templ, ours);
  cv::matchTemplate(window, templ, theirs, cv::TM_CCOEFF_NORMED);
  EXPECT_LT(cv::norm(ours, theirs, cv::NORM_INF), 1e-4);
  EXPECT_EQ(c.best(templ).at, cv::Point(20, 30));
}

TEST(WindowCorrelator, FlatWindowPartsScoreAsMatchTemplateDoes) {
  // Half of the window is constant: no energy there, so no correlation (0), as matchTemplate.
  cv::Mat window = texture(96, 64, 8);
  window(cv::Rect(0, 0, 48, 64)).setTo(0.5);
  const cv::Mat templ = texture(16, 16, 9);
  WindowCorrelator c;
  c.set_window(window, templ.size());
  cv::Mat ours, theirs;
  c.surface(templ, ours);
  cv::matchTemplate(window, templ, theirs, cv::TM_CCOEFF_NORMED);
  EXPECT_LT(cv::norm(ours(cv::Rect(0, 0, 30, 49)), cv::NORM_INF), 1e-6);
  EXPECT_LT(cv::norm(ours, theirs, cv::NORM_INF), 1e-3);
  // A flat template has no T' either: nothing correlates.
  cv::Mat ours_flat;
  c.surface(cv::Mat(16, 16, CV_32F, cv::Scalar(0.3)), ours_flat);
  EXPECT_LT(cv::norm(ours_flat, cv::NORM_INF), 1e-6);
}

TEST(WindowCorrelator, WindowSmallerThanTheTemplateFindsNothing) {
  WindowCorrelator c;
  c.set_window(texture(20, 40, 3), cv::Size(32, 32));
  EXPECT_TRUE(c.empty());
  EXPECT_FALSE(c.best(texture(32, 32, 4)).found);
}
