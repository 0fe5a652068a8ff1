#include "tracking/subpixel.h"

#include <gtest/gtest.h>

#include <cmath>

namespace palpation::tracking {
namespace {

cv::Matx33d sample(const QuadraticCoefficients& q) {
  cv::Matx33d z;
  for (int v = -1; v <= 1; ++v)
    for (int u = -1; u <= 1; ++u)
      z(v + 1, u + 1) = q.a * u * u + q.b * v * v + q.c * u * v + q.d * u + q.e * v + q.f;
  return z;
}

TEST(QuadraticFit, RecoversCoefficientsOfAnExactQuadratic) {
  const QuadraticCoefficients truth{-0.3, -0.2, 0.05, 0.04, -0.07, 0.9};
  const QuadraticCoefficients q = fit_quadratic_3x3(sample(truth));
  EXPECT_NEAR(q.a, truth.a, 1e-12);
  EXPECT_NEAR(q.b, truth.b, 1e-12);
  EXPECT_NEAR(q.c, truth.c, 1e-12);
  EXPECT_NEAR(q.d, truth.d, 1e-12);
  EXPECT_NEAR(q.e, truth.e, 1e-12);
  EXPECT_NEAR(q.f, truth.f, 1e-12);
}

TEST(QuadraticFit, PeakOfAnalyticQuadraticsMatchesTheirMaximum) {
  // Quadratics with known maxima (u0, v0) and tilted, anisotropic curvature.
  for (double u0 : {-0.45, -0.1, 0.0, 0.3}) {
    for (double v0 : {-0.4, 0.0, 0.25, 0.49}) {
      // z = f - [u-u0 v-v0] H [u-u0 v-v0]^T / 2 with H positive definite.
      const double h11 = 0.8, h22 = 0.5, h12 = 0.2;
      QuadraticCoefficients q;
      q.a = -h11 / 2;
      q.b = -h22 / 2;
      q.c = -h12;
      q.d = h11 * u0 + h12 * v0;
      q.e = h22 * v0 + h12 * u0;
      q.f = 1.0;
      const SubpixelPeak p = quadratic_peak(sample(q));
      ASSERT_EQ(p.status, PeakFitStatus::ok);
      EXPECT_NEAR(p.dx, u0, 1e-12);
      EXPECT_NEAR(p.dy, v0, 1e-12);
    }
  }
}

TEST(QuadraticFit, GuardsDegenerateSurfaces) {
  cv::Matx33d flat;
  flat = cv::Matx33d::ones();
  EXPECT_EQ(quadratic_peak(flat).status, PeakFitStatus::not_a_maximum);
  // A ridge along v (no curvature in v): c^2 - 4ab = 0.
  const QuadraticCoefficients ridge{-0.5, 0.0, 0.0, 0.1, 0.0, 1.0};
  EXPECT_EQ(quadratic_peak(sample(ridge)).status, PeakFitStatus::not_a_maximum);
  // A saddle and a minimum.
  EXPECT_EQ(quadratic_peak(sample({-0.5, 0.5, 0.0, 0.0, 0.0, 1.0})).status, PeakFitStatus::not_a_maximum);
  EXPECT_EQ(quadratic_peak(sample({0.5, 0.5, 0.0, 0.0, 0.0, 1.0})).status, PeakFitStatus::not_a_maximum);
  // A maximum far outside the neighbourhood is extrapolation, not a peak.
  const QuadraticCoefficients far{-0.1, -0.1, 0.0, 0.6, 0.0, 1.0};  // u0 = 3
  const SubpixelPeak p = quadratic_peak(sample(far));
  EXPECT_EQ(p.status, PeakFitStatus::outside);
  EXPECT_EQ(p.dx, 0.0);
  // NaN input must not produce a peak.
  cv::Matx33d nan_z = flat;
  nan_z(1, 1) = std::nan("");
  EXPECT_NE(quadratic_peak(nan_z).status, PeakFitStatus::ok);
}

TEST(SubpixelPeak, BorderPeakHasNoNeighbourhood) {
  cv::Mat s(5, 5, CV_32F, cv::Scalar(0));
  s.at<float>(0, 2) = 1.0f;
  EXPECT_EQ(subpixel_peak(s, {2, 0}).status, PeakFitStatus::at_border);
  EXPECT_EQ(subpixel_peak(s, {4, 4}).status, PeakFitStatus::at_border);
}

TEST(SubpixelPeak, GaussianSurfaceLocatedToAHundredthOfAPixel) {
  // A broad bell like a smoothed-gradient NCC peak (sigma 2 px): the quadratic fit's bias
  // stays small.
  const double x0 = 10.3, y0 = 7.8, s = 2.0;
  cv::Mat surf(16, 20, CV_32F);
  for (int y = 0; y < surf.rows; ++y)
    for (int x = 0; x < surf.cols; ++x)
      surf.at<float>(y, x) = static_cast<float>(std::exp(-((x - x0) * (x - x0) + (y - y0) * (y - y0)) / (2 * s * s)));
  const SubpixelPeak p = subpixel_peak(surf, {10, 8});
  ASSERT_EQ(p.status, PeakFitStatus::ok);
  EXPECT_NEAR(10 + p.dx, x0, 0.03);
  EXPECT_NEAR(8 + p.dy, y0, 0.03);
}

}  // namespace
}  // namespace palpation::tracking
