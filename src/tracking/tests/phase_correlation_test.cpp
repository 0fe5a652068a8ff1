#include "tracking/phase_correlation.h"
#include "tracking_test_texture.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

namespace palpation::tracking {
namespace {

using test::patch;
using test::transformed;

TEST(GaussianPeakOffset, ExactForSampledGaussian) {
  for (double t : {-0.45, -0.2, 0.0, 0.13, 0.37}) {
    const auto g = [&](double x) { return std::exp(-0.5 * (x - t) * (x - t)); };
    EXPECT_NEAR(gaussian_peak_offset(g(-1), g(0), g(1)), t, 1e-12);
  }
  EXPECT_EQ(gaussian_peak_offset(1, 1, 1), 0.0);  // flat: no offset invented
}

TEST(PhaseCorrelation, RecoversSubpixelShiftOfRealTexture) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  PhaseCorrelator pc(cv::Size(64, 64));
  const cv::Point centres[] = {{120, 120}, {300, 200}, {220, 300}};
  const cv::Point2d shifts[] = {{0.25, -0.5}, {1.7, 0.3}, {-3.35, 2.05}, {0.0, 0.0}, {6.5, -4.75}};
  double sq = 0;
  int n = 0;
  for (const auto& c : centres) {
    const cv::Mat a = patch(img, c, 64);
    for (const auto& s : shifts) {
      const cv::Mat b = patch(transformed(img, c, 1.0, 0.0, s), c, 64);
      const PhaseShift r = pc.correlate(a, b);
      EXPECT_NEAR(r.shift.x, s.x, 0.08) << c << s;
      EXPECT_NEAR(r.shift.y, s.y, 0.08) << c << s;
      EXPECT_GT(r.response, 0.3);
      sq += std::pow(r.shift.x - s.x, 2) + std::pow(r.shift.y - s.y, 2);
      n += 2;
    }
  }
  const double rms = std::sqrt(sq / n);
  RecordProperty("shift_rms_px", std::to_string(rms));
  std::printf("phase correlation on real texture: shift error %.4f px RMS per axis (%d values)\n", rms, n);
  EXPECT_LT(rms, 0.04);
}

TEST(PhaseCorrelation, DoesNotModifyInputsAndIsRepeatable) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  const cv::Mat a = patch(img, {200, 150}, 64);
  const cv::Mat b = patch(transformed(img, {200, 150}, 1.0, 0.0, {1.25, 0.5}), {200, 150}, 64);
  const cv::Mat a0 = a.clone(), b0 = b.clone();
  PhaseCorrelator pc(a.size());
  const PhaseShift r1 = pc.correlate(a, b);
  const PhaseShift r2 = pc.correlate(a, b);
  EXPECT_EQ(cv::norm(a, a0, cv::NORM_INF), 0.0);  // the cv::phaseCorrelate pitfall
  EXPECT_EQ(cv::norm(b, b0, cv::NORM_INF), 0.0);
  EXPECT_EQ(r1.shift, r2.shift);
  pc.set_reference(a);
  const PhaseShift r3 = pc.correlate_with_reference(b);
  EXPECT_EQ(r1.shift, r3.shift);
}

TEST(PhaseCorrelation, UnrelatedPatchesGiveLowResponse) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  const PhaseShift same = phase_correlate(patch(img, {150, 150}, 64), patch(img, {151, 150}, 64));
  const PhaseShift other = phase_correlate(patch(img, {150, 150}, 64), patch(img, {330, 260}, 64));
  EXPECT_GT(same.response, 0.5);
  EXPECT_LT(other.response, 0.5 * same.response);
}

}  // namespace
}  // namespace palpation::tracking
