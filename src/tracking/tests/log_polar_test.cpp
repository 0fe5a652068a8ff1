#include "tracking/log_polar.h"
#include "tracking_test_texture.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace palpation::tracking {
namespace {

using test::patch;
using test::transformed;

struct Case {
  double scale;
  double rotation_deg;
};

// Scale 0.7-1.4 and rotation +/-45 degrees about the template centre, with a small
// off-centre shift like a predicted window has.
TEST(LogPolarRegistration, RecoversScaleAndRotationOfRealTexture) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  LogPolarRegistration lp{LogPolarOptions{}};
  const cv::Point centres[] = {{150, 130}, {300, 220}};
  const Case cases[] = {{1.0, 0.0},   {0.7, 0.0},  {1.4, 0.0},   {1.0, 45.0}, {1.0, -45.0}, {0.8, 30.0},
                        {1.25, -30}, {0.9, 12.5}, {1.1, -7.3}, {1.4, 45.0}, {0.7, -45.0}, {1.05, 2.0}};
  double scale_sq = 0, rot_sq = 0;
  int n = 0;
  for (const auto& c : centres) {
    lp.set_reference(patch(img, c, 128));
    for (const auto& k : cases) {
      const cv::Mat cur = patch(transformed(img, c, k.scale, k.rotation_deg, {1.5, -1.0}), c, 64);
      const ScaleRotation r = lp.estimate(cur);
      const double scale_err = r.scale / k.scale - 1.0;
      EXPECT_NEAR(scale_err, 0.0, 0.02) << c << " s=" << k.scale << " th=" << k.rotation_deg;
      EXPECT_NEAR(r.rotation_deg, k.rotation_deg, 1.0) << c << " s=" << k.scale << " th=" << k.rotation_deg;
      if (std::getenv("LP_VERBOSE")) std::printf("s=%.2f th=%.1f -> s=%.4f (%.2f%%) th=%.2f\n", k.scale, k.rotation_deg, r.scale, 100 * scale_err, r.rotation_deg);
      scale_sq += scale_err * scale_err;
      rot_sq += std::pow(r.rotation_deg - k.rotation_deg, 2);
      ++n;
    }
  }
  const double scale_rms = std::sqrt(scale_sq / n), rot_rms = std::sqrt(rot_sq / n);
  std::printf("log-polar on real texture: scale error %.2f %% RMS, rotation error %.2f deg RMS (%d cases)\n",
              100 * scale_rms, rot_rms, n);
  EXPECT_LT(scale_rms, 0.01);  // target: scale error <= 1 %
  EXPECT_LT(rot_rms, 0.5);     // target: rotation error <= 0.5 degree
}

// A tracker passes the previous frame's estimate and runs one pass per frame: a sequence
// changing by a few percent and degrees per frame must be followed without lag building up.
TEST(LogPolarRegistration, OnePassPerFrameFollowsASequenceFromThePreviousEstimate) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  LogPolarRegistration lp{LogPolarOptions{}};
  const cv::Point c(220, 180);
  lp.set_reference(patch(img, c, 128));
  ScaleRotation prior;
  double worst_scale = 0, worst_rot = 0;
  for (int k = 1; k <= 20; ++k) {
    const double s = 1.0 + 0.25 * std::sin(k * 0.3), th = 30.0 * std::sin(k * 0.2);
    const cv::Mat cur = patch(transformed(img, c, s, th, {0.7, -0.4}), c, 64);
    prior = lp.estimate(cur, prior, 1);
    if (k > 3) {
      worst_scale = std::max(worst_scale, std::abs(prior.scale / s - 1));
      worst_rot = std::max(worst_rot, std::abs(prior.rotation_deg - th));
    }
  }
  EXPECT_LT(worst_scale, 0.02);
  EXPECT_LT(worst_rot, 1.0);
}

TEST(LogPolarRegistration, IdentityGivesUnitScaleZeroRotation) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  LogPolarRegistration lp{LogPolarOptions{}};
  const cv::Mat ref = patch(img, {200, 200}, 64);
  lp.set_reference(patch(img, {200, 200}, 128));
  const ScaleRotation r = lp.estimate(ref);
  EXPECT_NEAR(r.scale, 1.0, 1e-6);
  EXPECT_NEAR(r.rotation_deg, 0.0, 1e-6);
  EXPECT_GT(r.response, 0.9);
}

}  // namespace
}  // namespace palpation::tracking
