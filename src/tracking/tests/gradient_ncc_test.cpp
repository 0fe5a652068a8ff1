#include "tracking/gradient_ncc.h"
#include "tracking_test_texture.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

namespace palpation::tracking {
namespace {

using test::transformed;

TEST(GradientMagnitude, RoiUsesRealNeighboursLikeTheWholeImage) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  GradientMagnitude g;
  cv::Mat whole, part;
  g.compute(img, whole);
  const cv::Rect roi(100, 80, 70, 50);
  g.compute(img, roi, part);
  ASSERT_EQ(part.size(), roi.size());
  EXPECT_LT(cv::norm(part, whole(roi), cv::NORM_INF), 1e-3);
  // At the image corner the margin is replicated, never read outside the image.
  g.compute(img, cv::Rect(0, 0, 20, 20), part);
  EXPECT_EQ(part.size(), cv::Size(20, 20));
}

TEST(GradientMagnitude, ConstantImageHasNoGradientEnergy) {
  const cv::Mat flat(64, 64, CV_8U, cv::Scalar(128));
  GradientMagnitude g;
  cv::Mat out;
  g.compute(flat, out);
  EXPECT_LT(mean_gradient(out), 1e-6);
}

// Subpixel NCC on real NCC peaks: a template cut from the image is found in a window of the
// same scene shifted by known subpixel amounts.
TEST(GradientNcc, LocatesSubpixelShiftsOfRealTexture) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  GradientMagnitude g;
  cv::Mat grad, shifted_grad, surface;
  g.compute(img, grad);
  const int n = 64, margin = 20;
  const cv::Point centres[] = {{120, 120}, {300, 200}, {220, 300}, {350, 100}};
  const cv::Point2d shifts[] = {{0.0, 0.0}, {0.25, -0.5}, {0.5, 0.5}, {-1.3, 2.75}, {7.6, -3.1}, {-0.1, 0.15}};
  double sq = 0;
  int count = 0;
  for (const auto& c : centres) {
    const cv::Rect trect(c.x - n / 2, c.y - n / 2, n, n);
    const cv::Mat templ = grad(trect).clone();
    for (const auto& s : shifts) {
      g.compute(transformed(img, c, 1.0, 0.0, s), shifted_grad);
      const cv::Rect wrect(trect.x - margin, trect.y - margin, n + 2 * margin, n + 2 * margin);
      const NccMatch m = match_ncc(shifted_grad(wrect), templ, surface);
      ASSERT_TRUE(m.found);
      const double ex = m.position.x - margin - s.x, ey = m.position.y - margin - s.y;
      EXPECT_NEAR(ex, 0.0, 0.1) << c << s;
      EXPECT_NEAR(ey, 0.0, 0.1) << c << s;
      EXPECT_GT(m.score, 0.95);
      sq += ex * ex + ey * ey;
      count += 2;
    }
  }
  const double rms = std::sqrt(sq / count);
  std::printf("gradient NCC + quadratic fit on real texture: %.3f px RMS per axis\n", rms);
  EXPECT_LT(rms, 0.05);
}

TEST(GradientNcc, WrongTemplateScoresLow) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  GradientMagnitude g;
  cv::Mat grad, surface;
  g.compute(img, grad);
  const cv::Mat templ = grad(cv::Rect(60, 60, 48, 48)).clone();
  const NccMatch m = match_ncc(grad(cv::Rect(300, 250, 100, 100)), templ, surface);
  EXPECT_LT(m.score, 0.6);
}

// The tool's template in front of a background that changed (the tissue behind a moving
// tool): with the weight mask only the foreground counts, so the match is exact although the
// window's background no longer resembles the template's.
TEST(GradientNcc, MaskedMatchIgnoresAChangedBackground) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  GradientMagnitude g;
  cv::Mat grad, surface;
  g.compute(img, grad);
  const cv::Rect t(150, 120, 48, 48);
  const cv::Mat templ = grad(t).clone();
  cv::Mat mask(t.size(), CV_32F, cv::Scalar(0));
  mask(cv::Rect(0, 0, 20, 48)).setTo(1);  // the left part is the "tool", soft edge as in the tracker
  cv::GaussianBlur(mask, mask, cv::Size(0, 0), 2.0);
  cv::Mat window = grad(cv::Rect(t.x - 20, t.y - 20, t.width + 40, t.height + 40)).clone();
  // Background of the template's area, clear of the mask's soft edge, replaced by other
  // texture 3x stronger.
  const cv::Rect bg(20 + 30, 20, 18, 48);
  cv::Mat other = 3.0 * grad(cv::Rect(300, 250, 18, 48));
  other.copyTo(window(bg));
  const NccMatch m = match_ncc(window, templ, mask, surface);
  ASSERT_TRUE(m.found);
  EXPECT_NEAR(m.position.x, 20.0, 0.05);
  EXPECT_NEAR(m.position.y, 20.0, 0.05);
  EXPECT_GT(m.score, 0.99);
}

TEST(GradientNcc, WindowTooSmallIsNotFound) {
  const cv::Mat w(40, 40, CV_32F, cv::Scalar(1)), t(40, 40, CV_32F, cv::Scalar(1));
  cv::Mat surface;
  EXPECT_FALSE(match_ncc(w, t, surface).found);
}

}  // namespace
}  // namespace palpation::tracking
